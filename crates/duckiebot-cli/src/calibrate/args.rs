//! `duckiebot calibrate`'s flags (one subcommand per method), and the files
//! it reads and writes.

use crate::RobotArgs;
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub(super) method: Method,
    /// Write the calibrated robot as TOML (loadable by --robot); `-` for
    /// standard output.
    #[arg(long, global = true, value_name = "FILE.toml")]
    pub(super) out: Option<PathBuf>,
    /// Write Duckietown's kinematics calibration YAML; `-` for standard
    /// output.
    #[arg(long, global = true, value_name = "FILE.yaml")]
    pub(super) duckietown: Option<PathBuf>,
    /// Print the calibration's document (docs/RESULTS.md) as one JSON
    /// object instead of a report.
    #[arg(long, global = true)]
    pub(super) json: bool,
    #[command(flatten)]
    pub(super) topics: crate::logs::TopicArgs,
    #[command(flatten)]
    pub(super) robot: RobotArgs,
}

#[derive(Subcommand)]
pub(super) enum Method {
    /// Encoder log + ground truth → R_l, R_r, baseline (and clock offset).
    LeastSquares {
        /// Encoder log (t,left,right or t,wheel,ticks, a bag or an MCAP
        /// file; or two one-wheel files, left then right).
        #[arg(long, required = true, num_args = 1..=2)]
        encoders: Vec<PathBuf>,
        /// Ground truth t,x,y[,theta] (or qz,qw; or a bag or MCAP file with a pose topic).
        #[arg(long)]
        truth: PathBuf,
        /// The clock offset, s (truth time − encoder time), when known
        /// (0 for simulated logs); by default it is estimated, within
        /// ±--max-offset.
        #[arg(
            long,
            alias = "offset",
            allow_negative_numbers = true,
            value_name = "S"
        )]
        time_offset: Option<f64>,
        /// (The default; kept for old scripts.)
        #[arg(long, hide = true, conflicts_with = "time_offset")]
        estimate_offset: bool,
        /// How far to search for the clock offset, s.
        #[arg(
            long,
            default_value_t = duckiebot::options::defaults::MAX_OFFSET,
            allow_negative_numbers = true,
            value_name = "S"
        )]
        max_offset: f64,
        /// The tracked point in the robot's frame, m forward and left of
        /// the axle midpoint (e.g. 0.03,-0.01), when known; by default it is
        /// estimated.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            value_name = "X,Y"
        )]
        marker: Option<Vec<f64>>,
        /// A window closes after this much travel, m…
        #[arg(
            long,
            default_value_t = duckiebot::options::defaults::TRAVEL,
            allow_negative_numbers = true,
            value_name = "M"
        )]
        travel: f64,
        /// … or this much turn, rad …
        #[arg(
            long,
            default_value_t = duckiebot::options::defaults::TURN,
            allow_negative_numbers = true,
            value_name = "RAD"
        )]
        turn: f64,
        /// … or this long, s.
        #[arg(
            long,
            alias = "window",
            default_value_t = duckiebot::options::defaults::MAX_WINDOW,
            allow_negative_numbers = true,
            value_name = "S"
        )]
        max_window: f64,
    },
    /// UMBmark return errors (direction,x,y) → E_d, E_b, corrected radii and baseline.
    Umbmark {
        /// CSV with header direction,x,y (cw/ccw, metres).
        #[arg(long)]
        errors: PathBuf,
        /// Side of the square, m (or with a unit: 400cm).
        #[arg(long, value_parser = crate::units::parse_length)]
        side: f64,
    },
    /// A straight run and a spin in place → radius (radii) and baseline.
    TwoStep {
        /// Encoder log of the straight run.
        #[arg(long)]
        straight: PathBuf,
        /// Measured distance along the start heading, m (or with a unit:
        /// 150cm, 1500mm).
        #[arg(long, value_parser = crate::units::parse_length)]
        distance: f64,
        /// Measured lateral drift at the end, m (left positive; units as
        /// --distance): gives R_l and R_r.
        #[arg(long, allow_hyphen_values = true, value_parser = crate::units::parse_length)]
        drift: Option<f64>,
        /// Encoder log of the spin.
        #[arg(long)]
        spin: PathBuf,
        /// Measured spin angle, rad (counter-clockwise positive; or with a
        /// unit: 360deg, 1turn).
        #[arg(long, allow_hyphen_values = true, value_parser = crate::units::parse_angle)]
        angle: f64,
    },
    /// A step-response log → gain, time constant, dead band; with --voltage and currents, the DC motor's constants.
    Motor {
        /// CSV t,command,speed (rad/s) or t,command,ticks, optionally current (A).
        #[arg(long)]
        log: PathBuf,
        /// The commands are volts (default: duty cycles).
        #[arg(long)]
        voltage: bool,
    },
    /// Encoder log + IMU → the gyro's bias, scale error and mounting sign;
    /// with --baseline, the baseline from the gyro's turn (MODEL.md §9.7).
    /// Leave the robot still for a few seconds, then turn in place both
    /// ways.
    Gyro {
        /// Encoder log (t,left,right or t,wheel,ticks, a bag or an MCAP
        /// file; or two one-wheel files, left then right).
        #[arg(long, required = true, num_args = 1..=2)]
        encoders: Vec<PathBuf>,
        /// IMU log (CSV t,gyro_z, or a bag or MCAP file with a
        /// sensor_msgs/Imu topic); by default the encoder log itself.
        #[arg(long)]
        imu: Option<PathBuf>,
        /// Estimate the baseline, taking the gyro's scale from --robot's
        /// [imu] (instead of the gyro's scale, taking the baseline).
        #[arg(long)]
        baseline: bool,
    },
    /// Duckietown's procedure: a straight run's command and end point → gain and trim.
    GainTrim {
        /// Commanded speed, m/s.
        #[arg(long)]
        speed: f64,
        /// Commanded for this long, s.
        #[arg(long)]
        duration: f64,
        /// Measured end point along the start heading, m (or 150cm).
        #[arg(long, value_parser = crate::units::parse_length)]
        x: f64,
        /// Measured lateral end point, m (left positive; or -3cm).
        #[arg(long, allow_hyphen_values = true, value_parser = crate::units::parse_length)]
        y: f64,
    },
}

impl CalibrateArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = match &self.method {
            Method::LeastSquares {
                encoders, truth, ..
            } => encoders
                .iter()
                .map(PathBuf::as_path)
                .chain([truth.as_path()])
                .collect(),
            Method::Umbmark { errors, .. } => vec![errors],
            Method::TwoStep { straight, spin, .. } => vec![straight, spin],
            Method::Motor { log, .. } => vec![log],
            Method::Gyro { encoders, imu, .. } => encoders
                .iter()
                .map(PathBuf::as_path)
                .chain(imu.as_deref())
                .collect(),
            Method::GainTrim { .. } => vec![],
        };
        v.extend(self.robot.inputs());
        v
    }

    /// The files this writes; with --json standard output is taken.
    pub fn outputs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.out.iter().chain(&self.duckietown).cloned().collect();
        if self.json {
            v.push(PathBuf::from("-"));
        }
        v
    }

    /// Whether a file goes to standard output (then the report goes to
    /// standard error).
    pub(super) fn file_on_stdout(&self) -> bool {
        self.out
            .iter()
            .chain(&self.duckietown)
            .any(|p| duckiebot_io::output::is_stdout(p))
    }
}
