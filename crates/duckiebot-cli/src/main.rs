//! `duckiebot`: the Duckiebot's kinematics, encoder odometry and simulation
//! from the command line. Thin over `duckiebot` (the model) and
//! `duckiebot-io` (the files): parse, validate, call, report.
//!
//! Exit codes: 0 success, 1 failure (e.g. a write failed), 2 bad usage or
//! bad input. A closed pipe on standard output is not an error.

mod bench;
mod calibrate;
mod demo;
mod kinematics;
mod logs;
mod odometry;
mod plot;
mod progress;
mod simulate;

use clap::{Args, Parser, Subcommand};
use duckiebot::RobotParams;
use duckiebot_io::{InputError, PipelineError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "duckiebot", version, about = "A usable, fast and honest model of the Duckiebot", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a robot's parameters as TOML (loadable by --robot).
    Params {
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Wheel speeds and duty cycles <-> body twist, with the ICC.
    Kinematics {
        #[command(subcommand)]
        direction: kinematics::Direction,
        #[command(flatten)]
        robot: RobotArgs,
        /// Print one JSON object instead of a table.
        #[arg(long, global = true)]
        json: bool,
    },
    /// Dead reckoning from a wheel-encoder log (CSV).
    Odometry(odometry::OdometryArgs),
    /// Read ROS 1 bags: list their topics, export the CSV files.
    Logs {
        #[command(subcommand)]
        command: logs::LogsCommand,
    },
    /// Simulate a model of the robot driven by a scenario or a commands file.
    Simulate(Box<simulate::SimulateArgs>),
    /// Drive built-in paths, generate encoder events, compare every odometry
    /// method with the truth, and write CSVs and pictures.
    Demo(demo::DemoArgs),
    /// Calibrate the robot: least-squares, umbmark, two-step, gain-trim or motor.
    Calibrate(Box<calibrate::CalibrateArgs>),
    /// Time the hot paths on this machine (ns per sample).
    Bench(bench::BenchArgs),
}

/// Which robot: a preset or a TOML file, optionally with Duckietown's
/// kinematics calibration on top.
#[derive(Args, Clone)]
pub struct RobotArgs {
    /// Preset (DB21M, DB21J, DB19, DB18) or a TOML file from `duckiebot params`.
    #[arg(long, default_value = "DB21M", global = true)]
    robot: String,
    /// Duckietown kinematics calibration YAML (baseline, gain, k, limit,
    /// radius, trim, v_max, omega_max); sets the wheel radius and baseline too.
    #[arg(long, value_name = "FILE.yaml", global = true)]
    calibration: Option<PathBuf>,
}

impl RobotArgs {
    /// The validated robot.
    pub fn load(&self) -> Result<RobotParams, CliError> {
        let mut p = duckiebot_io::load_robot(&self.robot)?;
        if let Some(c) = &self.calibration {
            p = duckiebot_io::read_calibration(&p, c)?;
        }
        Ok(p)
    }
}

/// An error with the exit code it deserves.
#[derive(Debug)]
pub struct CliError {
    code: u8,
    error: anyhow::Error,
}

impl CliError {
    /// Bad usage or input: exit code 2.
    pub fn input(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 2,
            error: error.into(),
        }
    }

    /// Anything else that failed: exit code 1.
    pub fn failure(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 1,
            error: error.into(),
        }
    }

    /// A write failure (exit 1), or a closed pipe (exit 0, quietly).
    pub fn output(error: std::io::Error) -> Self {
        if error.kind() == std::io::ErrorKind::BrokenPipe {
            Self {
                code: 0,
                error: error.into(),
            }
        } else {
            Self::failure(error)
        }
    }
}

impl From<InputError> for CliError {
    fn from(e: InputError) -> Self {
        Self::input(e)
    }
}

impl From<PipelineError> for CliError {
    fn from(e: PipelineError) -> Self {
        match e {
            PipelineError::Input(e) => Self::input(e),
            PipelineError::Output(e) => Self::output(e),
        }
    }
}

/// Writes a whole CSV file atomically: `rows` fills it after `header`; a
/// failure names the file (exit 1).
pub fn write_csv(
    path: &std::path::Path,
    header: &str,
    rows: impl FnOnce(&mut duckiebot_io::CsvOut<duckiebot_io::AtomicFile>) -> std::io::Result<()>,
) -> Result<(), CliError> {
    let run = || -> std::io::Result<()> {
        let mut out = duckiebot_io::CsvOut::new(duckiebot_io::AtomicFile::create(path)?, header)?;
        rows(&mut out)?;
        out.finish()?.commit()
    };
    run().map_err(|e| CliError::failure(anyhow::anyhow!("{}: {e}", path.display())))
}

/// Refuses a non-finite number given on the command line.
pub fn finite(name: &str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::input(anyhow::anyhow!(
            "--{name} must be a finite number, got {v}"
        )))
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let result = match cli.command {
        Command::Params { robot } => robot.load().and_then(|p| {
            use std::io::Write;
            std::io::stdout()
                .write_all(duckiebot_io::robot_toml(&p).as_bytes())
                .map_err(CliError::output)
        }),
        Command::Kinematics {
            direction,
            robot,
            json,
        } => robot
            .load()
            .and_then(|p| kinematics::run(&p, &direction, json)),
        Command::Odometry(args) => odometry::run(&args),
        Command::Logs { command } => logs::run(&command),
        Command::Simulate(args) => simulate::run_simulate(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Bench(args) => bench::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.code == 0 => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("duckiebot: {:#}", e.error);
            ExitCode::from(e.code)
        }
    }
}
