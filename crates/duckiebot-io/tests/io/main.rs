//! The I/O crate's one integration-test binary.

mod calibration;
mod csv;
mod files;
mod pipeline;
