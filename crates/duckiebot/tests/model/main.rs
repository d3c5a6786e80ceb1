//! The model crate's one integration-test binary.

mod calibration;
mod encoder;
mod gyro;
mod integrate;
mod kinematics;
mod odometry;
mod options;
mod params;
mod sim;
