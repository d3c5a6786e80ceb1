//! # duckiebot-io — the files Duckietown users have
//!
//! | module | what |
//! |---|---|
//! | [`csvlog`] | encoder logs (`t,left,right`, `t,wheel,ticks`) and ground truth (`t,x,y[,theta]`) |
//! | [`csvout`] | a fast CSV row writer |
//! | [`pipeline`] | the streaming odometry job: log in, poses out, summary |
//! | [`yaml`] | Duckietown's kinematics calibration YAML |
//! | [`robot`] | robot parameters as TOML, presets by name |
//! | `bag` | ROS 1 bags: topics, Duckietown messages (feature `rosbag`) |
//! | `mcapfile` | MCAP files, ROS 1 / CDR / JSON messages (feature `mcap`) |
//! | `logfile` | a bag or an MCAP file, by extension |
//! | [`calib`] | calibration inputs: wheel angles, truth tracks, UMBmark errors |
//! | [`atomic`] | output files that appear whole or not at all |
//!
//! Every input error names the file, the line and the field
//! ([`InputError`]).

pub mod atomic;
#[cfg(feature = "rosbag")]
pub mod bag;
#[cfg(feature = "rosbag")]
mod bagread;
pub mod calib;
pub mod csvlog;
pub mod csvout;
pub mod error;
#[cfg(feature = "rosbag")]
pub mod logfile;
#[cfg(feature = "mcap")]
pub mod mcapfile;
pub mod pipeline;
pub mod robot;
pub mod yaml;

pub use atomic::{AtomicFile, BackgroundWriter, write_atomic};
pub use calib::{read_motor_log, read_return_errors, read_wheel_angles};
pub use csvlog::{CommandInput, EncoderCsv, EncoderRow, LogFormat, Truth, read_commands};
pub use csvout::CsvOut;
pub use error::{InputError, Location};
pub use pipeline::{
    EncoderSource, ErrorSummary, EventList, OdometryConfig, OdometrySummary, PipelineError,
    PoseSink, pose_header, run_odometry,
};
pub use robot::{load_robot, parse_robot, robot_toml};
pub use yaml::{apply_calibration, calibration_yaml, read_calibration};
