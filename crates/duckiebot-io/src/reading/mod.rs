//! Reading what a user gives: opening inputs (format by content, bounded
//! lines), CSV encoder logs, truth and commands, IMU logs, calibration
//! inputs, Duckietown's calibration YAML, robot files, and any input by its
//! content (CSV, bag, MCAP: the recorded logs themselves are `log`).

pub mod calib;
pub mod csvlog;
pub mod imulog;
pub mod input;
pub mod logfile;
pub mod robot;
pub mod yaml;
