//! # duckiebot-io — the files Duckietown users have
//!
//! Laid out as the data flows: `reading` (inputs), `log` (recorded logs),
//! `job` (the streaming odometry), `writing` (outputs).
//!
//! | module | what |
//! |---|---|
//! | [`csvlog`] | encoder logs (`t,left,right`, `t,wheel,ticks`) and ground truth (`t,x,y[,theta]`) |
//! | [`csvout`] | a fast CSV row writer |
//! | [`imulog`] | IMU logs (`t,gyro_z[,accel_x,accel_y,accel_z]`), streamed, and `imu.csv` written |
//! | [`time`] | exact time stamps (integer nanoseconds), units |
//! | [`poseout`] | estimates formatted and written on a thread of their own |
//! | [`pipeline`] | the streaming odometry job: log in, poses out, summary |
//! | [`yaml`] | Duckietown's kinematics calibration YAML |
//! | [`robot`] | robot parameters as TOML, presets by name |
//! | [`log`] | recorded logs: messages, topics, selection, extraction; ROS 1 bags (feature `rosbag`) and MCAP files (feature `mcap`) beside it |
//! | `mcapout` | estimates written as MCAP for Foxglove (feature `mcap`) |
//! | [`logfile`] | any input by its content (CSV, bag, MCAP): encoders and truth |
//! | [`simout`] | what a simulation writes: truth and encoder rows, CSV or MCAP |
//! | [`calib`] | calibration inputs: wheel angles, truth tracks, UMBmark errors |
//! | [`output`] | every path the tool writes: files that appear whole or not at all, devices, standard output, never an input |
//! | [`input`] | opening inputs: format by content, bounded lines, short quotes |
//! | [`names`] | a Duckiebot's topics and frames, one convention for reading, writing and the node |
//!
//! Every input error names the file, the line and the field
//! ([`InputError`]).

// The data flow: reading → log (recorded logs) → job → writing; errors
// and time stamps beside them all.
pub mod cancel;
pub mod error;
pub mod job;
pub mod log;
pub mod names;
pub mod reading;
pub mod time;
pub mod writing;

// Each module by its own name too (`duckiebot_io::csvlog`, …).
pub use job::pipeline;
pub use reading::{calib, csvlog, imulog, input, logfile, robot, yaml};
#[cfg(feature = "rosbag")]
pub use writing::bagout;
#[cfg(feature = "mcap")]
pub use writing::mcapout;
pub use writing::{csvout, output, poseout, set, simout};

pub use calib::{
    ClockOffset, MotorCommand, read_motor_log, read_return_errors, read_wheel_angles,
    truth_clock_offset,
};
pub use csvlog::{CommandInput, EncoderCsv, EncoderRow, LogFormat, Truth, read_commands};
pub use csvout::CsvOut;
pub use error::{InputError, Location, Note};
pub use job::odometry::{
    Estimate, Input, JobSummary, OdometryJob, Refused, ResetPolicy, Stream, Take, Warning,
};
pub use output::{BackgroundWriter, Output, OutputError, write_file};
pub use pipeline::{
    EncoderSource, ErrorSummary, EventList, OdometryConfig, OdometrySummary, PipelineError,
    PoseSink, WheelPair, pose_header, run_odometry,
};
pub use robot::{load_robot, parse_robot, robot_toml, robot_toml_known, round_to_precision};
pub use set::FileSet;
pub use time::{NotRos1, Stamp, TimeUnit};
pub use yaml::{
    CalibrationFiles, LoadedRobot, apply_calibration, calibration_yaml, load_robot_with,
    read_calibration, read_encoder_calibration,
};
