//! `duckiebot simulate`'s flags, and their checks.

use crate::units::choice;
use crate::{CliError, RobotArgs, finite};
use anyhow::anyhow;
use clap::Args;
use duckiebot::{
    Direction, EncoderLog, Imperfections, Integrator, IntegratorKind, ModelKind, RobotParams,
    RunPlan, Scenario, TimeConstant,
};
use duckiebot_io::simout::estimated_bytes;
use duckiebot_io::{CommandInput, OutputError};
use std::path::{Path, PathBuf};

#[derive(Args)]
#[command(group = clap::ArgGroup::new("drive").required(true))]
pub struct SimulateArgs {
    /// Also print the summary as one JSON object on standard output: keys
    /// `model`, `integrator`, `steps`, `dt`, `duration` (s), `final_pose`
    /// {x, y, theta}, `distance` (m), `files` (those written).
    #[arg(long)]
    pub(super) json: bool,
    /// The model simulated (MODEL.md §8.5).
    #[arg(long, default_value = "dynamic", value_parser = choice::<ModelKind>())]
    pub(super) model: ModelKind,
    /// How the model is integrated over each step (dopri5 is adaptive).
    #[arg(long, default_value = "rk4", value_parser = choice::<IntegratorKind>())]
    pub(super) integrator: IntegratorKind,
    /// dopri5's absolute and relative tolerance (1e-14 to 0.1).
    #[arg(long, default_value_t = 1e-9, allow_negative_numbers = true)]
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
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    pub(super) dt: f64,
    /// Length of the run, s (default: the scenario's, or the commands' span).
    #[arg(long, allow_negative_numbers = true)]
    pub(super) duration: Option<f64>,
    /// Rows of truth.csv per second (at most one per step).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    pub(super) truth_rate: f64,
    /// Seed of every random part (jitter, slip noise, missed pulses, the IMU's turn-on bias and noise).
    #[arg(long, default_value_t = 1)]
    pub(super) seed: u64,
    /// Folder for truth.csv, encoders.csv, imu.csv and trajectory.svg; or a `.mcap`
    /// file (truth as foxglove.PoseInFrame, encoder ticks) with a `.svg` beside it.
    #[arg(long)]
    pub(super) out: PathBuf,
    /// The most steps a run may take.
    #[arg(long, default_value_t = MAX_STEPS)]
    pub(super) max_steps: u64,
    /// The most output a run may write: bytes, or with a unit (500MB, 2GB, 1GiB).
    #[arg(long, default_value = "2GB", value_parser = crate::units::parse_size)]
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
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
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

/// The default limit on steps: 10⁸ (about 15 s of the dynamic model on
/// RK4 here, 10 GB of truth at one row per step).
const MAX_STEPS: u64 = 100_000_000;

/// The largest yaw disturbance torque, N·m.
const MAX_TORQUE_DISTURBANCE: f64 = 10.0;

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
            p.wheel_radius_left = r;
        }
        if let Some(r) = self.wheel_radius_right {
            p.wheel_radius_right = r;
        }
        if let Some(b) = self.baseline {
            // Named as given: 2 mm to 20 m (the robot's half axle, 1 mm to 10 m).
            if !(2e-3..=20.0).contains(&b) {
                return Err(bad(format!(
                    "--baseline must lie in 0.002 to 20 m, got {}",
                    duckiebot::Shown(b)
                )));
            }
            p.half_axle = b / 2.0;
        }
        p.validate()
            .map_err(|e| bad(format!("the simulated robot: {e}")))?;
        Ok(p)
    }
}

fn parse_pair(name: &str, text: &str) -> Result<[f64; 2], CliError> {
    let parsed = text
        .split_once(',')
        .and_then(|(a, b)| Some([a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?]))
        .filter(|v| v.iter().all(|x| x.is_finite()));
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

    pub(super) fn is_mcap(&self) -> bool {
        self.out
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    }

    /// The files this writes.
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        Ok(if self.is_mcap() {
            vec![
                self.out.clone(),
                self.out.with_extension("svg"),
                self.out.with_extension("speed.svg"),
                self.out.with_extension("heading.svg"),
            ]
        } else {
            duckiebot_io::output::check_dir(&self.out)?;
            [
                "truth.csv",
                "encoders.csv",
                "imu.csv",
                "trajectory.svg",
                "speed.svg",
                "heading.svg",
            ]
            .iter()
            .map(|f| self.out.join(f))
            .collect()
        })
    }
}

/// Refuses a run beyond the limits, saying what it would be; its steps.
pub(super) fn check_size(args: &SimulateArgs, plan: &RunPlan) -> Result<u64, CliError> {
    use crate::units::show_size;
    use duckiebot::Shown;
    if plan.steps > args.max_steps as f64 {
        return Err(bad(format!(
            "this run would take {} steps (--duration / --dt), more than the limit of {}: give a larger --dt or a shorter --duration, or raise --max-steps",
            Shown(plan.steps),
            args.max_steps
        )));
    }
    let bytes = estimated_bytes(plan, args.is_mcap());
    if bytes > args.max_output as f64 {
        return Err(bad(format!(
            "this run would write about {} ({} truth rows, {} encoder messages, {} IMU samples), more than the limit of {}: lower --truth-rate or --encoder-rate (or the robot's [imu] rate_hz), shorten --duration, or raise --max-output",
            show_size(bytes),
            Shown(plan.truth_rows),
            Shown(plan.events),
            Shown(plan.imu_rows),
            show_size(args.max_output as f64)
        )));
    }
    Ok(plan.steps as u64)
}

/// Refuses a step the integrator cannot take stably on this model: above
/// its stability limit times the model's shortest time constant.
pub(super) fn check_step(
    model: ModelKind,
    integrator: &Integrator,
    fastest: Option<TimeConstant>,
    dt: f64,
) -> Result<(), CliError> {
    let (Some(limit), Some(fastest)) = (integrator.stability_limit(), fastest) else {
        return Ok(());
    };
    if dt > limit * fastest.seconds {
        return Err(bad(format!(
            "--dt {dt} s is too long for {} on the {} model: its shortest time constant is {} ({:.4} s), and {} is stable only for steps up to {limit} times that ({:.4} s); use --dt {:.2e} or less (a tenth of the time constant, for accuracy), or --integrator dopri5",
            integrator.name(),
            model,
            fastest.what,
            fastest.seconds,
            integrator.name(),
            limit * fastest.seconds,
            fastest.seconds / 10.0
        )));
    }
    Ok(())
}

/// What the flags ask for, checked.
pub(super) struct Setup {
    pub params: RobotParams,
    pub dt: f64,
    pub integrator: Integrator,
    pub flaws: Imperfections,
    pub log: EncoderLog,
}

impl SimulateArgs {
    /// The robot, step, integrator, flaws and encoders the flags give,
    /// each refused by name when out of range.
    pub(super) fn setup(&self) -> Result<Setup, CliError> {
        let args = self;
        let params = true_robot(args)?;
        let dt = finite("dt", args.dt)?;
        if dt <= 0.0 {
            return Err(bad(format!("--dt must be greater than zero, got {dt}")));
        }
        if !(args.tolerance.is_finite() && (1e-14..=0.1).contains(&args.tolerance)) {
            return Err(bad(format!(
                "--tolerance must lie in 1e-14..0.1, got {}",
                args.tolerance
            )));
        }
        let integrator = Integrator::of(args.integrator, args.tolerance);
        for (name, v) in [
            ("slip-noise", args.slip_noise),
            ("missed-pulse", args.missed_pulse),
            ("torque-disturbance", args.torque_disturbance),
        ] {
            finite(name, v)?;
        }
        // A Duckiebot's motors give about 0.1 N·m at the wheel: a hundred
        // times beyond that is a typo (and overflows the state).
        if args.torque_disturbance.abs() > MAX_TORQUE_DISTURBANCE {
            return Err(bad(format!(
                "--torque-disturbance must lie within ±{MAX_TORQUE_DISTURBANCE} N·m, got {}",
                duckiebot::Shown(args.torque_disturbance)
            )));
        }
        let flaws = Imperfections {
            slip: args
                .slip
                .as_deref()
                .map(|s| parse_pair("slip", s))
                .transpose()?
                .unwrap_or([0.0; 2]),
            slip_noise: args.slip_noise,
            missed_pulse: args.missed_pulse,
            torque_disturbance: args.torque_disturbance,
        };
        if !(args.encoder_rate > 0.0 && args.encoder_rate <= 1e4) {
            return Err(bad(format!(
                "--encoder-rate must be a number of Hz in (0, 10000], got {}",
                duckiebot::Shown(args.encoder_rate)
            )));
        }
        if !(args.truth_rate > 0.0 && args.truth_rate.is_finite()) {
            return Err(bad(format!(
                "--truth-rate must be a positive number of Hz, got {}",
                duckiebot::Shown(args.truth_rate)
            )));
        }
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
            params,
            dt,
            integrator,
            flaws,
            log,
        })
    }
}
