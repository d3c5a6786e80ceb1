//! `duckiebot simulate`: a model driven by a scenario or a commands file;
//! writes the truth, the encoder events and a picture.

use crate::plot::{Series, trajectories};
use crate::{CliError, RobotArgs, errln, finite};
use anyhow::anyhow;
use clap::Args;
use duckiebot::{
    Command, Direction, EncoderBank, EncoderLog, Imperfections, Integrator, ModelKind, Output,
    RobotParams, Scenario, Simulator, TruthSample, run,
};
use duckiebot_io::{
    BackgroundWriter, CommandInput, CsvOut, OutputError, read_commands, write_file,
};
use plotters::style::RGBColor;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct SimulateArgs {
    /// kinematic, pwm, dc-motor or dynamic.
    #[arg(long, default_value = "dynamic")]
    model: ModelKind,
    /// euler, rk4 or dopri5 (adaptive).
    #[arg(long, default_value = "rk4")]
    integrator: String,
    /// dopri5's absolute and relative tolerance.
    #[arg(long, default_value_t = 1e-9, allow_negative_numbers = true)]
    tolerance: f64,
    /// A built-in manoeuvre: straight, spin, circle, square-cw, square-ccw,
    /// figure-eight, step.
    #[arg(
        long,
        conflicts_with = "commands",
        required_unless_present = "commands"
    )]
    scenario: Option<Scenario>,
    /// Commands CSV `t,left,right` (see --input) or `t,v,omega`, each row
    /// held until the next; or a ROS 1 bag's wheel commands.
    #[arg(long, value_name = "FILE.csv")]
    commands: Option<PathBuf>,
    /// How the left/right columns of --commands are read.
    #[arg(long, default_value = "duty", value_parser = ["duty", "voltage", "wheel-speed", "twist"])]
    input: String,
    /// Time step, s.
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    dt: f64,
    /// Length of the run, s (default: the scenario's, or the last command's time).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Seed of every random part (jitter, slip noise, missed pulses).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for truth.csv, encoders.csv and trajectory.svg; or a `.mcap`
    /// file (truth as foxglove.PoseInFrame, encoder ticks) with a `.svg` beside it.
    #[arg(long)]
    out: PathBuf,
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
    /// Encoder publish rate per wheel, Hz.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    encoder_rate: f64,
    /// Encoders with a direction channel (the Duckiebot's take the sign of
    /// the last command).
    #[arg(long)]
    quadrature: bool,
    #[command(flatten)]
    robot: RobotArgs,
}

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
        p.half_axle = b / 2.0;
    }
    p.validate()
        .map_err(|e| bad(format!("the simulated robot: {e}")))?;
    Ok(p)
}

fn parse_pair(name: &str, text: &str) -> Result<[f64; 2], CliError> {
    let parsed = text
        .split_once(',')
        .and_then(|(a, b)| Some([a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?]));
    parsed.ok_or_else(|| bad(format!("--{name} takes two numbers L,R, got '{text}'")))
}

fn io_failure(path: &Path, e: std::io::Error) -> CliError {
    OutputError::io(path, e).into()
}

/// A streaming CSV output that appears only when committed.
struct OutFile {
    path: PathBuf,
    csv: CsvOut<BackgroundWriter<duckiebot_io::Output>>,
}

impl OutFile {
    fn create(path: PathBuf, header: &str) -> Result<Self, CliError> {
        let file = duckiebot_io::Output::create(&path)?;
        let csv =
            CsvOut::new(BackgroundWriter::new(file), header).map_err(|e| io_failure(&path, e))?;
        Ok(Self { path, csv })
    }

    fn commit(self) -> Result<(), CliError> {
        let path = self.path;
        self.csv
            .finish()
            .and_then(BackgroundWriter::finish)
            .map_err(|e| io_failure(&path, e))?
            .commit()?;
        Ok(())
    }
}

/// Where a run's truth and encoder messages go: two CSV files in a folder,
/// or one MCAP file for Foxglove. (One per run: the variants' sizes do
/// not matter.)
#[allow(clippy::large_enum_variant)]
enum Outputs {
    Csv { truth: OutFile, events: OutFile },
    Mcap(duckiebot_io::mcapfile::McapPoses),
}

impl Outputs {
    fn truth(&mut self, s: &TruthSample) -> std::io::Result<()> {
        match self {
            Outputs::Csv { truth, .. } => {
                let w = truth
                    .csv
                    .float(s.t)
                    .float(s.pose.x)
                    .float(s.pose.y)
                    .float(s.pose.theta);
                w.float(s.twist.v).float(s.twist.omega);
                w.float(s.wheel_speeds.left).float(s.wheel_speeds.right);
                truth.csv.end()
            }
            Outputs::Mcap(m) => {
                use duckiebot_io::PoseSink;
                m.pose(
                    &duckiebot::OdometrySample {
                        t: s.t,
                        pose: s.pose,
                    },
                    None,
                )
            }
        }
    }

    fn event(&mut self, e: &duckiebot::EncoderEvent) -> std::io::Result<()> {
        match self {
            Outputs::Csv { events, .. } => events
                .csv
                .float(e.t())
                .text(e.wheel.name())
                .int(e.count)
                .end(),
            Outputs::Mcap(m) => m.tick(e.t(), e.wheel, e.count),
        }
    }

    fn commit(self) -> Result<(), CliError> {
        match self {
            Outputs::Csv { truth, events } => {
                truth.commit()?;
                events.commit()
            }
            Outputs::Mcap(m) => Ok(m.commit()?),
        }
    }
}

impl SimulateArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.commands.iter().map(PathBuf::as_path).collect();
        v.extend(self.robot.inputs());
        v
    }

    fn is_mcap(&self) -> bool {
        self.out.extension().is_some_and(|e| e == "mcap")
    }

    /// The files this writes.
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        Ok(if self.is_mcap() {
            vec![self.out.clone(), self.out.with_extension("svg")]
        } else {
            crate::check_folder(&self.out)?;
            ["truth.csv", "encoders.csv", "trajectory.svg"]
                .iter()
                .map(|f| self.out.join(f))
                .collect()
        })
    }
}

pub fn run_simulate(args: &SimulateArgs) -> Result<(), CliError> {
    let params = true_robot(args)?;
    let dt = finite("dt", args.dt)?;
    if dt <= 0.0 {
        return Err(bad(format!("--dt must be greater than zero, got {dt}")));
    }
    let integrator = match args.integrator.as_str() {
        "dopri5" => Integrator::Dopri5 {
            atol: args.tolerance,
            rtol: args.tolerance,
        },
        other => other.parse::<Integrator>().map_err(CliError::input)?,
    };
    if !(args.tolerance > 0.0 && args.tolerance.is_finite()) {
        return Err(bad("--tolerance must be a positive number".into()));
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
    if !(args.encoder_rate > 0.0 && args.encoder_rate.is_finite()) {
        return Err(bad("--encoder-rate must be a positive number of Hz".into()));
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
    // The command source.
    let schedule = match &args.commands {
        // A bag: its wheel commands (duty cycles).
        Some(path) if duckiebot_io::logfile::is_log(path) => {
            let x = duckiebot_io::logfile::extract(path, &duckiebot_io::bag::Selection::default())?;
            if x.commands.is_empty() {
                return Err(bad(format!(
                    "{}: no duckietown_msgs/WheelsCmdStamped topic",
                    path.display()
                )));
            }
            let t0 = x.commands[0].0;
            // Times from the first command, as a commands file would have them.
            Some(
                x.commands
                    .iter()
                    .map(|&(t, l, r)| (t - t0, Command::Duty(l, r)))
                    .collect(),
            )
        }
        Some(path) => {
            let input = match args.input.as_str() {
                "voltage" => CommandInput::Voltage,
                "wheel-speed" => CommandInput::WheelSpeed,
                "twist" => CommandInput::Twist,
                _ => CommandInput::Duty,
            };
            Some(read_commands(
                duckiebot_io::input::open(path)?,
                path,
                input,
            )?)
        }
        None => None,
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
        (None, Some(rows), _) => rows.last().map_or(0.0, |r| r.0).max(dt),
        (None, None, Some(s)) => s.duration(),
        (None, None, None) => unreachable!("clap requires --scenario or --commands"),
    };
    let mut sim = Simulator::new(&params, args.model, integrator, flaws, args.seed)
        .map_err(CliError::input)?;
    let mut bank = EncoderBank::new(&params, &log, flaws.missed_pulse);
    let mcap = args.is_mcap();
    let mut outputs = if mcap {
        let m = duckiebot_io::mcapfile::McapPoses::create(&args.out, "/duckiebot/truth")?;
        Outputs::Mcap(m)
    } else {
        duckiebot_io::output::prepare_dir(&args.out)?;
        Outputs::Csv {
            truth: OutFile::create(
                args.out.join("truth.csv"),
                "t,x,y,theta,v,omega,wheel_speed_left,wheel_speed_right",
            )?,
            events: OutFile::create(args.out.join("encoders.csv"), "t,wheel,ticks")?,
        }
    };
    let steps = (duration / dt).round() as u64;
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
    let mut driver = args.scenario.map(Scenario::driver);
    let mut next_row = 0usize;
    let commands = |t: f64, truth: &TruthSample| -> Option<Command> {
        if let Some(d) = driver.as_mut() {
            return Some(d.command(t, &truth.pose));
        }
        let rows = schedule.as_ref()?;
        let mut c = None;
        // Zero-order hold: the last row at or before t (before the first
        // row, at rest).
        while next_row < rows.len() && rows[next_row].0 <= t + 1e-12 {
            c = Some(rows[next_row].1);
            next_row += 1;
        }
        c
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
            last = Some(s);
            if let Err(e) = outputs.truth(&s) {
                failed.get_or_insert(e);
            }
        }
        Output::Encoder(e) => {
            if let Err(e) = outputs.event(&e) {
                failed.get_or_insert(e);
            }
        }
    });
    bar.finish_and_clear();
    result.map_err(|e| {
        CliError::failure(anyhow!(
            "simulation stopped at t = {:.3} s: {e}",
            sim.time()
        ))
    })?;
    if let Some(e) = failed {
        return Err(io_failure(&args.out, e));
    }
    outputs.commit()?;
    let end = last.expect("the first sample is always written");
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
        )?;
    } else {
        errln!(
            "wrote {}/{{truth.csv,encoders.csv,trajectory.svg}}",
            args.out.display()
        )?;
    }
    Ok(())
}
