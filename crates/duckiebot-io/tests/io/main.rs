//! The I/O crate's one integration-test binary.

mod bag;
mod calibration;
mod csv;
mod files;
mod job;
mod pipeline;
