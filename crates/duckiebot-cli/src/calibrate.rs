//! `duckiebot calibrate METHOD …`: estimates, standard errors, residuals,
//! and files the robot can load.

use crate::{CliError, RobotArgs};
use clap::{Args, Subcommand};
use duckiebot::RobotParams;
use duckiebot::calibration::{Calibration, gain_trim, least_squares, two_step, umbmark};
use duckiebot_io::logfile::{open_encoders, read_truth};
use duckiebot_io::{
    Stamp, calibration_yaml, read_return_errors, read_wheel_angles, robot_toml_known, write_file,
};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    method: Method,
    /// Write the calibrated robot as TOML (loadable by --robot); `-` for
    /// standard output.
    #[arg(long, global = true, value_name = "FILE.toml")]
    out: Option<PathBuf>,
    /// Write Duckietown's kinematics calibration YAML; `-` for standard
    /// output.
    #[arg(long, global = true, value_name = "FILE.yaml")]
    duckietown: Option<PathBuf>,
    /// Print the calibration's document (docs/RESULTS.md) as one JSON
    /// object instead of a report.
    #[arg(long, global = true)]
    json: bool,
    #[command(flatten)]
    topics: crate::logs::TopicArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

#[derive(Subcommand)]
enum Method {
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

/// An encoder log (CSV, bag, MCAP, or two one-wheel files) as wheel
/// angles, in seconds from its first stamp (returned too).
fn angles(
    paths: &[PathBuf],
    args: &CalibrateArgs,
    p: &RobotParams,
    (truth, imu): (Option<&Path>, Option<&Path>),
) -> Result<(duckiebot::calibration::WheelAngles, Stamp), CliError> {
    let sel = args.topics.for_log(&paths[0], truth, imu);
    let (mut log, warnings) = open_encoders(paths, &sel, args.topics.time_unit)?;
    crate::console::warnings(warnings)?;
    Ok(read_wheel_angles(&mut log, p)?)
}

/// The most IMU samples `calibrate gyro` reads (about 1 GB in memory at
/// most with the encoder log's angles).
const MAX_IMU_SAMPLES: usize = 10_000_000;

/// An IMU log's samples, in seconds from `origin` (the encoder log's
/// first stamp).
fn imu_samples(
    path: &Path,
    args: &CalibrateArgs,
    origin: Stamp,
) -> Result<Vec<duckiebot::ImuSample>, CliError> {
    use duckiebot_io::imulog::ImuSource;
    let (mut imu, warnings) =
        duckiebot_io::logfile::open_imu(path, &args.topics.selection(), args.topics.time_unit)?;
    crate::console::warnings(warnings)?;
    let mut out = Vec::new();
    while let Some(r) = imu.next_sample()? {
        if out.len() >= MAX_IMU_SAMPLES {
            return Err(CliError::input(anyhow::anyhow!(
                "{}: more than {MAX_IMU_SAMPLES} IMU samples (a day at 100 Hz): calibrate on a shorter stretch of the log",
                path.display()
            )));
        }
        out.push(duckiebot::ImuSample {
            t: r.t.seconds_since(origin),
            gyro_z: r.gyro_z,
            accel: r.accel,
        });
    }
    Ok(out)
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
    fn file_on_stdout(&self) -> bool {
        self.out
            .iter()
            .chain(&self.duckietown)
            .any(|p| duckiebot_io::output::is_stdout(p))
    }
}

pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let robot = args.robot.load()?;
    // Long logs take a while to read and fit: a bar on a terminal.
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        1,
        "calibrating".into(),
    );
    bar.set_message("reading the logs and fitting");
    let result = run_method(args, &robot);
    bar.finish_and_clear();
    let c = result?;
    report_calibration(args, &robot, c)
}

fn run_method(args: &CalibrateArgs, robot: &RobotParams) -> Result<Calibration, CliError> {
    let robot = robot.clone();
    let failed = CliError::from;
    let c = match &args.method {
        Method::LeastSquares {
            encoders,
            truth,
            time_offset,
            estimate_offset: _,
            max_offset,
            marker,
            travel,
            turn,
            max_window,
        } => {
            let opt = least_squares::Options {
                offset: *time_offset,
                max_offset: *max_offset,
                marker: match marker.as_deref() {
                    None => None,
                    Some([x, y]) => Some((*x, *y)),
                    Some(other) => {
                        return Err(CliError::input(anyhow::anyhow!(
                            "--marker takes two numbers, forward and left of the axle midpoint in metres (e.g. 0.03,-0.01), got {}",
                            other.len()
                        )));
                    }
                },
                travel: *travel,
                turn: *turn,
                max_window: *max_window,
                ..least_squares::Options::default()
            };
            opt.validate()?;
            let (angles, origin) = angles(encoders, args, &robot, (Some(truth), None))?;
            let (truth, warnings) =
                read_truth(truth, &args.topics.selection(), args.topics.time_unit)?;
            crate::console::warnings(warnings)?;
            least_squares::calibrate(&robot, &angles, &truth.track(origin), &opt).map_err(failed)?
        }
        Method::Umbmark { errors, side } => {
            let runs = read_return_errors(duckiebot_io::input::open(errors)?, errors)?;
            umbmark::calibrate(&robot, &runs, *side).map_err(failed)?
        }
        Method::TwoStep {
            straight,
            distance,
            drift,
            spin,
            angle,
        } => {
            let m = two_step::Measured {
                distance: *distance,
                drift: *drift,
                angle: *angle,
            };
            m.validate()?;
            two_step::calibrate(
                &robot,
                &angles(std::slice::from_ref(straight), args, &robot, (None, None))?.0,
                &angles(std::slice::from_ref(spin), args, &robot, (None, None))?.0,
                &m,
            )
            .map_err(failed)?
        }
        Method::Motor { log, voltage } => {
            let samples = duckiebot_io::read_motor_log(
                duckiebot_io::input::open(log)?,
                log,
                &robot,
                if *voltage {
                    duckiebot_io::MotorCommand::Voltage
                } else {
                    duckiebot_io::MotorCommand::Duty
                },
                args.topics.time_unit,
            )?;
            duckiebot::calibration::motor::calibrate(&robot, &samples, *voltage).map_err(failed)?
        }
        Method::Gyro {
            encoders,
            imu,
            baseline,
        } => {
            use duckiebot::calibration::gyro;
            if imu.is_none() && !duckiebot_io::log::is_log(&encoders[0]) {
                return Err(CliError::input(anyhow::anyhow!(
                    "{} is a CSV file, which holds no IMU: give the IMU log with --imu (or a bag or MCAP file with a sensor_msgs/Imu topic as --encoders)",
                    encoders[0].display()
                )));
            }
            let path = imu.as_deref().unwrap_or(encoders[0].as_path());
            let (angles, origin) = angles(encoders, args, &robot, (None, Some(path)))?;
            let samples = imu_samples(path, args, origin)?;
            let opt = gyro::Options {
                solve: if *baseline {
                    gyro::Solve::Baseline
                } else {
                    gyro::Solve::Scale
                },
                ..gyro::Options::default()
            };
            gyro::calibrate(&robot, &angles, &samples, &opt).map_err(failed)?
        }
        Method::GainTrim {
            speed,
            duration,
            x,
            y,
        } => {
            let run = gain_trim::Run {
                speed: *speed,
                duration: *duration,
                x: *x,
                y: *y,
            };
            gain_trim::calibrate(&robot, &run).map_err(failed)?
        }
    };
    Ok(c)
}

/// Writes the files and the report of `c`.
fn report_calibration(
    args: &CalibrateArgs,
    robot: &RobotParams,
    c: Calibration,
) -> Result<(), CliError> {
    let robot = robot.clone();
    // Only what `--robot` and `--calibration` will load back is written.
    // Estimates to their precision (the half axle is half the baseline).
    let mut known: Vec<(f64, f64)> = Vec::new();
    for e in &c.estimates {
        if let Some(s) = e.stderr {
            known.push((e.value, s));
            if e.param == duckiebot::calibration::Param::Baseline {
                known.push((0.5 * e.value, 0.5 * s));
            }
        }
    }
    let toml = robot_toml_known(&c.params, &known);
    let yaml = calibration_yaml(&c.duckietown_map());
    duckiebot_io::parse_robot(&toml, Path::new("the calibrated robot"))?;
    duckiebot_io::apply_calibration(&robot, &yaml, Path::new("the calibration YAML"))?;
    if let Some(path) = &args.out {
        write_file(path, toml.as_bytes())?;
    }
    if let Some(path) = &args.duckietown {
        write_file(path, yaml.as_bytes())?;
        crate::console::warnings(duckiebot_io::yaml::yaml_losses(&c.params))?;
    }
    if args.json {
        crate::console::json_out(serde_json::to_value(&c).expect("a calibration serializes"))
    } else {
        report(&c, args)
    }
}

fn report(c: &Calibration, args: &CalibrateArgs) -> Result<(), CliError> {
    // Standard output may hold the TOML or YAML: the report goes beside it.
    let to_stderr = args.file_on_stdout();
    let line = |text: std::fmt::Arguments<'_>| {
        if to_stderr {
            crate::console::err(format_args!("{text}\n"))
        } else {
            crate::console::out(format_args!("{text}\n"))
        }
    };
    line(format_args!(
        "{} calibration of {}:",
        c.method, c.params.name
    ))?;
    for e in &c.estimates {
        match e.stderr {
            Some(s) => line(format_args!(
                "  {:<20} {:>12.6} ± {:.6} {}  (3σ: {:.6} – {:.6})",
                e.key(),
                e.value,
                s,
                e.unit,
                e.value - 3.0 * s,
                e.value + 3.0 * s
            )),
            None => line(format_args!(
                "  {:<20} {:>12.6} {}",
                e.key(),
                e.value,
                e.unit
            )),
        }?;
    }
    if let Some((before, after)) = c.residual {
        line(format_args!(
            "  residual ({}): {before:.6} before, {after:.6} after",
            c.residual_unit
        ))?;
    }
    for n in &c.notes {
        line(format_args!("  note: {n}"))?;
    }
    for p in args.out.iter().chain(&args.duckietown) {
        if !duckiebot_io::output::is_stdout(p) {
            line(format_args!("wrote {}", p.display()))?;
        }
    }
    Ok(())
}
