//! `duckiebot simulate`: a model driven by a scenario or a commands file;
//! writes the truth, the encoder events and a picture.
//!
//! Before anything runs, the run is sized: steps, encoder messages, truth
//! rows and bytes of output, each against a limit the user can lift
//! (`--max-steps`, `--max-output`), and the step against the model's
//! shortest time constant.

use crate::plot::{Series, trajectories};
use crate::units::choice;
use crate::{CliError, RobotArgs, errln, finite};
use anyhow::anyhow;
use clap::Args;
use duckiebot::{
    Command, Direction, EncoderBank, EncoderLog, Imperfections, Integrator, IntegratorKind,
    ModelKind, Output, RobotParams, Scenario, Schedule, Simulator, TimeConstant, TruthSample, run,
};
use duckiebot_io::logfile::read_schedule;
use duckiebot_io::simout::SimOutputs;
use duckiebot_io::{CommandInput, OutputError, Stamp, write_file};
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

#[derive(Args)]
#[command(group = clap::ArgGroup::new("drive").required(true))]
pub struct SimulateArgs {
    /// The model simulated (MODEL.md §8.5).
    #[arg(long, default_value = "dynamic", value_parser = choice::<ModelKind>())]
    model: ModelKind,
    /// How the model is integrated over each step (dopri5 is adaptive).
    #[arg(long, default_value = "rk4", value_parser = choice::<IntegratorKind>())]
    integrator: IntegratorKind,
    /// dopri5's absolute and relative tolerance (1e-14 to 0.1).
    #[arg(long, default_value_t = 1e-9, allow_negative_numbers = true)]
    tolerance: f64,
    /// A built-in manoeuvre.
    #[arg(long, group = "drive", value_parser = choice::<Scenario>())]
    scenario: Option<Scenario>,
    /// Commands CSV `t,left,right` (see --input) or `t,v,omega`, each row
    /// held until the next, over their own time span (epoch stamps
    /// included); or a bag's or MCAP file's wheel commands.
    #[arg(long, group = "drive", value_name = "FILE.csv")]
    commands: Option<PathBuf>,
    /// How the left/right columns of --commands are read.
    #[arg(long, default_value = "duty", value_parser = choice::<CommandInput>())]
    input: CommandInput,
    /// Time step, s.
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    dt: f64,
    /// Length of the run, s (default: the scenario's, or the commands' span).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Rows of truth.csv per second (at most one per step).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    truth_rate: f64,
    /// Seed of every random part (jitter, slip noise, missed pulses).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for truth.csv, encoders.csv and trajectory.svg; or a `.mcap`
    /// file (truth as foxglove.PoseInFrame, encoder ticks) with a `.svg` beside it.
    #[arg(long)]
    out: PathBuf,
    /// The most steps a run may take.
    #[arg(long, default_value_t = MAX_STEPS)]
    max_steps: u64,
    /// The most output a run may write: bytes, or with a unit (500MB, 2GB, 1GiB).
    #[arg(long, default_value = "2GB", value_parser = crate::units::parse_size)]
    max_output: u64,
    /// The true left wheel radius, m (an imperfect robot).
    #[arg(long, allow_negative_numbers = true)]
    wheel_radius_left: Option<f64>,
    /// The true right wheel radius, m.
    #[arg(long, allow_negative_numbers = true)]
    wheel_radius_right: Option<f64>,
    /// The true baseline, m.
    #[arg(long, allow_negative_numbers = true)]
    baseline: Option<f64>,
    /// Slip fractions of the left and right wheel, e.g. 0.02,0.
    #[arg(long, value_name = "L,R", allow_hyphen_values = true)]
    slip: Option<String>,
    /// Standard deviation of random slip per step.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    slip_noise: f64,
    /// Probability that an encoder misses a pulse.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    missed_pulse: f64,
    /// Yaw disturbance torque on the chassis (dynamic model), N·m.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    torque_disturbance: f64,
    /// Encoder publish rate per wheel, Hz (at most 10 kHz).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    encoder_rate: f64,
    /// Encoders with a direction channel (the Duckiebot's take the sign of
    /// the last command).
    #[arg(long)]
    quadrature: bool,
    #[command(flatten)]
    topics: crate::logs::TopicArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

/// The default limit on steps: 10⁸ (about 15 s of the dynamic model on
/// RK4 here, 10 GB of truth at one row per step).
const MAX_STEPS: u64 = 100_000_000;

/// The largest yaw disturbance torque, N·m.
const MAX_TORQUE_DISTURBANCE: f64 = 10.0;

/// Bytes per row, roughly, of each output (for the size estimate).
const TRUTH_ROW_BYTES: u64 = 160;
const EVENT_ROW_BYTES: u64 = 32;
const MCAP_POSE_BYTES: u64 = 260;
const MCAP_TICK_BYTES: u64 = 160;

fn bad(message: String) -> CliError {
    CliError::input(anyhow!(message))
}

/// The true robot: the chosen one with the flaws the flags give.
fn true_robot(args: &SimulateArgs) -> Result<RobotParams, CliError> {
    let mut p = args.robot.load()?;
    if let Some(r) = args.wheel_radius_left {
        p.wheel_radius_left = r;
    }
    if let Some(r) = args.wheel_radius_right {
        p.wheel_radius_right = r;
    }
    if let Some(b) = args.baseline {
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

fn parse_pair(name: &str, text: &str) -> Result<[f64; 2], CliError> {
    let parsed = text
        .split_once(',')
        .and_then(|(a, b)| Some([a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?]))
        .filter(|v| v.iter().all(|x| x.is_finite()));
    parsed.ok_or_else(|| bad(format!("--{name} takes two numbers L,R, got '{text}'")))
}

fn io_failure(path: &Path, e: std::io::Error) -> CliError {
    OutputError::io(path, e).into()
}

impl SimulateArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.commands.iter().map(PathBuf::as_path).collect();
        v.extend(self.robot.inputs());
        v
    }

    fn is_mcap(&self) -> bool {
        self.out
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
    }

    /// The files this writes.
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        Ok(if self.is_mcap() {
            vec![self.out.clone(), self.out.with_extension("svg")]
        } else {
            duckiebot_io::output::check_dir(&self.out)?;
            ["truth.csv", "encoders.csv", "trajectory.svg"]
                .iter()
                .map(|f| self.out.join(f))
                .collect()
        })
    }
}

/// How big a run is, computed before it starts (as reals: a run of 10³⁰⁰
/// steps is refused, not wrapped).
struct Size {
    steps: f64,
    truth_rows: f64,
    events: f64,
    bytes: f64,
}

impl Size {
    fn of(args: &SimulateArgs, duration: f64, dt: f64) -> Self {
        let steps = (duration / dt).round();
        let truth_rows = (duration * args.truth_rate).min(steps) + 2.0;
        let events = 2.0 * (duration * args.encoder_rate + 1.0);
        let (tb, eb) = if args.is_mcap() {
            (MCAP_POSE_BYTES, MCAP_TICK_BYTES)
        } else {
            (TRUTH_ROW_BYTES, EVENT_ROW_BYTES)
        };
        Self {
            steps,
            truth_rows,
            events,
            bytes: truth_rows * tb as f64 + events * eb as f64,
        }
    }

    /// Refuses a run beyond the limits, saying what it would be.
    fn check(&self, args: &SimulateArgs) -> Result<u64, CliError> {
        use crate::units::show_size;
        use duckiebot::Shown;
        if self.steps > args.max_steps as f64 {
            return Err(bad(format!(
                "this run would take {} steps (--duration / --dt), more than the limit of {}: give a larger --dt or a shorter --duration, or raise --max-steps",
                Shown(self.steps),
                args.max_steps
            )));
        }
        if self.bytes > args.max_output as f64 {
            return Err(bad(format!(
                "this run would write about {} ({} truth rows, {} encoder messages), more than the limit of {}: lower --truth-rate or --encoder-rate, shorten --duration, or raise --max-output",
                show_size(self.bytes),
                Shown(self.truth_rows),
                Shown(self.events),
                show_size(args.max_output as f64)
            )));
        }
        Ok(self.steps as u64)
    }
}

/// Refuses a step the integrator cannot take stably on this model: above
/// its stability limit times the model's shortest time constant.
fn check_step(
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

pub fn run_simulate(args: &SimulateArgs) -> Result<(), CliError> {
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
    let (schedule, origin) = match &args.commands {
        Some(path) => {
            let s = read_schedule(
                path,
                &args.topics.selection(),
                args.input,
                args.topics.time_unit,
            )?;
            crate::console::warnings(s.warnings)?;
            (Some(Schedule::new(s.rows)), s.origin)
        }
        None => (None, Stamp::default()),
    };
    let duration = match (args.duration, &schedule, args.scenario) {
        (Some(d), _, _) => {
            let d = finite("duration", d)?;
            if d <= 0.0 {
                return Err(bad(format!(
                    "--duration must be greater than zero, got {d}"
                )));
            }
            d
        }
        (None, Some(s), _) if s.last_time() > 0.0 => s.last_time(),
        (None, Some(_), _) => {
            return Err(bad(
                "the commands span no time (one row, or all at one instant): give --duration"
                    .into(),
            ));
        }
        (None, None, Some(s)) => s.duration(),
        // clap's "drive" group requires one of the two.
        (None, None, None) => return Err(bad("give --scenario NAME or --commands FILE".into())),
    };
    if dt > duration {
        return Err(bad(format!(
            "--dt {} s is longer than the run ({} s): nothing would be simulated",
            duckiebot::Shown(dt),
            duckiebot::Shown(duration)
        )));
    }
    let steps = Size::of(args, duration, dt).check(args)?;
    let fastest = args.model.shortest_time_constant(&params);
    check_step(args.model, &integrator, fastest, dt)?;
    let mut sim = Simulator::new(&params, args.model, integrator, flaws, args.seed)
        .map_err(CliError::input)?;
    let mut bank = EncoderBank::new(&params, &log, flaws.missed_pulse);
    let mcap = args.is_mcap();
    let mut outputs = if mcap {
        SimOutputs::mcap(&args.out, params.ticks_per_revolution)?
    } else {
        SimOutputs::csv(&args.out)?
    };
    let what = args.scenario.map_or_else(
        || {
            args.commands
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string())
        },
        |s| s.to_string(),
    );
    let bar = crate::progress::steps(steps, format!("{} {}", args.model, what));
    let every = (steps / 4000).max(1);
    let mut plotted: Vec<(f64, f64)> = Vec::new();
    let (mut n, mut distance, mut last): (u64, f64, Option<TruthSample>) = (0, 0.0, None);
    let mut failed: Option<std::io::Error> = None;
    // Truth rows at the steps that reach each 1/truth-rate mark.
    let period = 1.0 / args.truth_rate;
    let mut next_row = 0.0;
    let mut driver = args.scenario.map(Scenario::driver);
    let mut schedule = schedule;
    let commands = |t: f64, truth: &TruthSample| -> Option<Command> {
        match (driver.as_mut(), schedule.as_mut()) {
            (Some(d), _) => Some(d.command(t, &truth.pose)),
            (None, Some(s)) => s.at(t),
            (None, None) => None,
        }
    };
    let result = run(&mut sim, &mut bank, duration, dt, commands, |o| match o {
        Output::Truth(s) => {
            if let Some(prev) = last {
                distance += s.pose.distance(&prev.pose);
            }
            if n % every == 0 {
                plotted.push((s.pose.x, s.pose.y));
                bar.set_position(n);
            }
            n += 1;
            let final_step = n > steps;
            if s.t >= next_row - 1e-9 * period || final_step {
                next_row = ((s.t / period + 1e-6).floor() + 1.0) * period;
                if let Err(e) = outputs.truth(origin.plus_seconds(s.t), &s) {
                    failed.get_or_insert(e);
                }
            }
            last = Some(s);
        }
        Output::Encoder(e) => {
            if let Err(e) = outputs.event(Stamp(origin.0.saturating_add(e.t_ns)), &e) {
                failed.get_or_insert(e);
            }
        }
    });
    bar.finish_and_clear();
    // A run that diverges does so because of what it was given: a step
    // too long for the model's time constants, or the robot's physics.
    result.map_err(|e| {
        let why = match fastest {
            Some(c) if dt > c.seconds / 10.0 => format!(
                "the model's shortest time constant is {} ({:.4} s): try --dt {:.2e} or --integrator dopri5",
                c.what,
                c.seconds,
                c.seconds / 10.0
            ),
            _ => format!(
                "the step is well inside the model's time constants: the robot's physics ({}) make this model blow up; check its [physics] values",
                params.name
            ),
        };
        bad(format!(
            "the simulation diverged at t = {:.3} s ({e}): {why}",
            sim.time()
        ))
    })?;
    if let Some(e) = failed {
        return Err(io_failure(&args.out, e));
    }
    outputs.commit()?;
    let end = last.ok_or_else(|| CliError::failure(anyhow!("the simulation produced nothing")))?;
    plotted.push((end.pose.x, end.pose.y));
    let svg = trajectories(
        &format!("{what}: {} model, {} (truth)", args.model, params.name),
        &[Series {
            label: "truth",
            points: plotted,
            color: RGBColor(0, 114, 178),
            width: 2,
        }],
    )
    .map_err(|e| CliError::failure(anyhow!("plotting: {e}")))?;
    let svg_path = if mcap {
        args.out.with_extension("svg")
    } else {
        args.out.join("trajectory.svg")
    };
    write_file(&svg_path, svg.as_bytes())?;
    let q = end.pose;
    errln!(
        "{} model, {}, {} steps of {} s: final pose x = {:.4} m, y = {:.4} m, theta = {:.4} rad; distance {:.3} m",
        args.model,
        integrator.name(),
        steps,
        dt,
        q.x,
        q.y,
        q.theta,
        distance
    )?;
    if mcap {
        errln!(
            "wrote {} (truth as foxglove.PoseInFrame on /duckiebot/truth, and the encoder ticks) and {}",
            args.out.display(),
            svg_path.display()
        )
    } else {
        errln!(
            "wrote {}/{{truth.csv,encoders.csv,trajectory.svg}}",
            args.out.display()
        )
    }
}
