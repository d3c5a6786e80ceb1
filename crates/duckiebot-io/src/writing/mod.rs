//! Writing: every output by one rule (whole or not at all, devices,
//! standard output, never an input), CSV rows, poses on a thread of their
//! own, ROS 1 bags and MCAP files of estimates, and what a simulation
//! writes.

#[cfg(feature = "rosbag")]
pub mod bagout;
pub mod csvout;
#[cfg(feature = "mcap")]
pub mod mcapout;
pub mod output;
pub mod poseout;
pub mod set;
pub mod simout;
