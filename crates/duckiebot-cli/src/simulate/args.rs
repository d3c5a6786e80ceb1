//! `duckiebot simulate`'s flags, and their checks.

use crate::units::choice;
use crate::{CliError, RobotArgs};
use anyhow::anyhow;
use clap::Args;
use duckiebot::options::{defaults, limits};
use duckiebot::{
    Direction, EncoderLog, Imperfections, IntegratorKind, ModelKind, RobotParams, Scenario,
    SimOptions,
};
use duckiebot_io::simout::SimFormat;
use duckiebot_io::{CommandInput, OutputError};
use std::path::{Path, PathBuf};

/// The pictures of a run: beside an MCAP file (its extension replaced by
/// the first), or in the folder (the second).
pub(super) const PICTURES: [(&str, &str); 3] = [
    ("svg", "trajectory.svg"),
    ("speed.svg", "speed.svg"),
    ("heading.svg", "heading.svg"),
];
#[derive(Args)]
#[command(group = clap::ArgGroup::new("drive").required(true))]
pub struct SimulateArgs {
    /// Also print the run's document (docs/RESULTS.md: `model`,
    /// `integrator`, `steps`, `dt`, `duration`, `final_pose`, `distance`)
    /// with `files` (those written) as one JSON object on standard output.
    #[arg(long)]
    pub(super) json: bool,
    /// The model simulated (MODEL.md §8.5).
    #[arg(long, default_value_t = defaults::MODEL, value_parser = choice::<ModelKind>())]
    pub(super) model: ModelKind,
    /// How the model is integrated over each step (dopri5 is adaptive).
    #[arg(long, default_value_t = defaults::INTEGRATOR, value_parser = choice::<IntegratorKind>())]
    pub(super) integrator: IntegratorKind,
    /// dopri5's absolute and relative tolerance (1e-14 to 0.1).
    #[arg(long, default_value_t = defaults::TOLERANCE, allow_negative_numbers = true)]
    pub(super) tolerance: f64,
    /// A built-in manoeuvre, followed by a controller on the true pose.
    #[arg(long, group = "drive", value_parser = choice::<Scenario>())]
    pub(super) scenario: Option<Scenario>,
    /// Send the scenario's commands whatever the robot does (the squares
    /// always steer by their corners).
    #[arg(long)]
    pub(super) open_loop: bool,
    /// Commands CSV `t,left,right` (see --input) or `t,v,omega`, each row
    /// held until the next, over their own time span (epoch stamps
    /// included); or a bag's or MCAP file's wheel commands.
    #[arg(long, group = "drive", value_name = "FILE.csv")]
    pub(super) commands: Option<PathBuf>,
    /// How the left/right columns of --commands are read.
    #[arg(long, default_value = "duty", value_parser = choice::<CommandInput>())]
    pub(super) input: CommandInput,
    /// Time step, s.
    #[arg(long, default_value_t = defaults::DT, allow_negative_numbers = true)]
    pub(super) dt: f64,
    /// Length of the run, s (default: the scenario's, or the commands' span).
    #[arg(long, allow_negative_numbers = true)]
    pub(super) duration: Option<f64>,
    /// Rows of truth.csv per second (at most one per step).
    #[arg(long, default_value_t = defaults::TRUTH_RATE, allow_negative_numbers = true)]
    pub(super) truth_rate: f64,
    /// Seed of every random part (jitter, slip noise, missed pulses, the IMU's turn-on bias and noise).
    #[arg(long, default_value_t = defaults::SEED)]
    pub(super) seed: u64,
    /// Folder for truth.csv, encoders.csv, imu.csv and trajectory.svg; or a `.mcap`
    /// file (truth as foxglove.PoseInFrame, encoder ticks, IMU) or a `.bag` (a
    /// robot's ROS 1 bag: encoder ticks, IMU, wheel commands, truth), with a `.svg`
    /// beside it.
    #[arg(long)]
    pub(super) out: PathBuf,

    /// The most steps a run may take.
    #[arg(long, default_value_t = limits::MAX_STEPS)]
    pub(super) max_steps: u64,
    /// The most output a run may write: bytes, or with a unit (500MB, 2GB, 1GiB).
    #[arg(long, default_value_t = limits::MAX_SIM_OUTPUT, value_parser = crate::units::parse_size)]
    pub(super) max_output: u64,
    #[command(flatten)]
    pub(super) geometry: TrueGeometry,
    /// Slip fractions of the left and right wheel, e.g. 0.02,0.
    #[arg(long, value_name = "L,R", allow_hyphen_values = true)]
    pub(super) slip: Option<String>,
    /// Standard deviation of random slip per step.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(super) slip_noise: f64,
    /// Probability that an encoder misses a pulse.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(super) missed_pulse: f64,
    /// Yaw disturbance torque on the chassis (dynamic model), N·m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(super) torque_disturbance: f64,
    /// Encoder publish rate per wheel, Hz (at most 10 kHz).
    #[arg(long, default_value_t = defaults::ENCODER_RATE, allow_negative_numbers = true)]
    pub(super) encoder_rate: f64,
    /// Encoders with a direction channel (the Duckiebot's take the sign of
    /// the last command).
    #[arg(long)]
    pub(super) quadrature: bool,
    #[command(flatten)]
    pub(super) topics: crate::logs::TopicArgs,
    #[command(flatten)]
    pub(super) robot: RobotArgs,
}

pub(super) fn bad(message: String) -> CliError {
    CliError::input(anyhow!(message))
}

/// The true robot: the chosen one with the flaws the flags give.
impl SimulateArgs {
    /// The robot the encoders' odometry is drawn for: the robot file's,
    /// without the true geometry the flags give.
    pub(super) fn believed(&self) -> Result<RobotParams, CliError> {
        self.robot.load()
    }
}

fn true_robot(args: &SimulateArgs) -> Result<RobotParams, CliError> {
    args.geometry.apply(args.robot.load()?)
}

/// An imperfect robot's true geometry, where it is not the robot file's.
#[derive(clap::Args, Clone, Default)]
pub struct TrueGeometry {
    /// The true left wheel radius, m (an imperfect robot).
    #[arg(long, allow_negative_numbers = true)]
    wheel_radius_left: Option<f64>,
    /// The true right wheel radius, m.
    #[arg(long, allow_negative_numbers = true)]
    wheel_radius_right: Option<f64>,
    /// The true baseline, m.
    #[arg(long, allow_negative_numbers = true)]
    baseline: Option<f64>,
}

impl TrueGeometry {
    /// `p` with this geometry, validated.
    pub fn apply(&self, mut p: RobotParams) -> Result<RobotParams, CliError> {
        if let Some(r) = self.wheel_radius_left {
            p.wheel_radius_left = duckiebot::Opt::WheelRadiusLeft.check(r)?;
        }
        if let Some(r) = self.wheel_radius_right {
            p.wheel_radius_right = duckiebot::Opt::WheelRadiusRight.check(r)?;
        }
        if let Some(b) = self.baseline {
            // Named as given: 2 mm to 20 m (the robot's half axle, 1 mm to 10 m).
            p.half_axle = duckiebot::Opt::Baseline.check(b)? / 2.0;
        }
        p.validate()
            .map_err(|e| bad(format!("the simulated robot: {e}")))?;
        Ok(p)
    }
}

pub(crate) fn parse_pair(name: &str, text: &str) -> Result<[f64; 2], CliError> {
    let parsed = text
        .split_once(',')
        .and_then(|(a, b)| Some([a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?]));
    parsed.ok_or_else(|| bad(format!("--{name} takes two numbers L,R, got '{text}'")))
}

pub(super) fn io_failure(path: &Path, e: std::io::Error) -> CliError {
    OutputError::io(path, e).into()
}

impl SimulateArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.commands.iter().map(PathBuf::as_path).collect();
        v.extend(self.robot.inputs());
        v
    }

    pub(super) fn format(&self) -> SimFormat {
        SimFormat::of(&self.out)
    }

    /// The files this writes.
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        Ok(if self.format() != SimFormat::Csv {
            let mut files = vec![self.out.clone()];
            files.extend(PICTURES.map(|(ext, _)| self.out.with_extension(ext)));
            files
        } else {
            duckiebot_io::output::check_dir(&self.out)?;
            ["truth.csv", "encoders.csv", "imu.csv"]
                .into_iter()
                .chain(PICTURES.map(|(_, name)| name))
                .map(|f| self.out.join(f))
                .collect()
        })
    }
}

/// What the flags ask for.
pub(super) struct Setup {
    pub params: RobotParams,
    pub options: SimOptions,
    pub log: EncoderLog,
}

impl SimulateArgs {
    /// The robot, options and encoders the flags give; the options are
    /// checked by the library's rules when the run is planned.
    pub(super) fn setup(&self) -> Result<Setup, CliError> {
        let args = self;
        let options = SimOptions {
            model: args.model,
            integrator: args.integrator,
            tolerance: args.tolerance,
            dt: args.dt,
            duration: args.duration,
            truth_rate: args.truth_rate,
            encoder_rate: args.encoder_rate,
            flaws: Imperfections {
                slip: args
                    .slip
                    .as_deref()
                    .map(|s| parse_pair("slip", s))
                    .transpose()?
                    .unwrap_or([0.0; 2]),
                slip_noise: args.slip_noise,
                missed_pulse: args.missed_pulse,
                torque_disturbance: args.torque_disturbance,
            },
            max_steps: args.max_steps,
        };
        options.validate()?;
        let log = EncoderLog {
            rate_hz: [args.encoder_rate; 2],
            direction: if args.quadrature {
                Direction::Quadrature
            } else {
                Direction::LastCommand
            },
            seed: args.seed,
            ..EncoderLog::default()
        };
        Ok(Setup {
            params: true_robot(args)?,
            options,
            log,
        })
    }
}
