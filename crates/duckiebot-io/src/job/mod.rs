//! The streaming odometry jobs: encoder rows (and IMU samples) in, poses
//! and a summary out.

mod exchange;
pub mod odometry;
pub mod pipeline;
