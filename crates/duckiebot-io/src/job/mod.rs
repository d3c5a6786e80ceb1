//! The streaming odometry jobs: encoder rows (and IMU samples) in, poses
//! and a summary out.

pub mod odometry;
pub mod pipeline;
