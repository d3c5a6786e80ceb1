//! `duckiebot`: the Duckiebot's kinematics, encoder odometry and simulation
//! from the command line. Thin over `duckiebot` (the model) and
//! `duckiebot-io` (the files): parse, validate, call, report.
//!
//! Exit codes: 0 success, 1 failure (e.g. a write failed), 2 bad usage or
//! bad input, 128 + the signal's number when interrupted (130 for Ctrl-C,
//! 143 for SIGTERM, 129 for SIGHUP, 131 for SIGQUIT). A closed pipe is not
//! an error. Nothing here prints with `println!` (it panics when the write
//! fails): see [`console`].

#![deny(clippy::print_stdout, clippy::print_stderr)]

mod bench;
mod calibrate;
mod console;
mod demo;
mod error;
mod kinematics;
mod logreport;
mod logs;
mod odometry;
pub(crate) use duckiebot_report::plot;
mod progress;
mod report;
mod simulate;
mod umbmark;
mod units;

use clap::{Args, Parser, Subcommand};
use duckiebot::RobotParams;
pub use error::{CliError, Flags, finite};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "duckiebot", version, about = "A usable, fast and honest model of the Duckiebot", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Each subcommand's examples: they run as written after `duckiebot demo`
/// (a test runs every one).
const EXAMPLES_PARAMS: &str = "Examples:\n  $ duckiebot params --robot DB18\n  $ duckiebot params > my-robot.toml && duckiebot params --robot my-robot.toml";
const EXAMPLES_KINEMATICS: &str = "Examples:\n  $ duckiebot kinematics inverse --v 0.3 --omega 1\n  $ duckiebot kinematics forward --left 0.5 --right 0.6 --json";
const EXAMPLES_ODOMETRY: &str = "Examples (on `duckiebot demo`'s outputs):\n  $ duckiebot odometry duckiebot-demo/circle/encoders.csv --truth duckiebot-demo/circle/truth.csv --out poses.csv\n  $ duckiebot odometry duckiebot-demo/square/encoders.csv --imu duckiebot-demo/square/imu.csv --out fused.csv --json\n  $ duckiebot odometry duckiebot-demo/square/encoders.csv --method euler --covariance 1e-4,1e-4 --out euler.csv";
const EXAMPLES_REPORT: &str = "Examples (on `duckiebot demo`'s outputs):\n  $ duckiebot report duckiebot-demo/square/encoders.csv --truth duckiebot-demo/square/truth.csv --imu duckiebot-demo/square/imu.csv --out square-report\n  $ duckiebot simulate --scenario figure-eight --out fig8.mcap && duckiebot report fig8.mcap --gyro --out fig8-report";
const EXAMPLES_LOGS: &str = "Examples:\n  $ duckiebot simulate --scenario circle --out circle.mcap && duckiebot logs info circle.mcap\n  $ duckiebot simulate --scenario circle --out circle.mcap && duckiebot logs export circle.mcap --out circle-csv";
const EXAMPLES_SIMULATE: &str = "Examples:\n  $ duckiebot simulate --scenario square-ccw --out sim\n  $ duckiebot simulate --scenario figure-eight --model kinematic --slip 0,0.05 --out slipping --json\n  $ duckiebot simulate --scenario circle --wheel-radius-left 0.0315 --out flawed.mcap";
const EXAMPLES_DEMO: &str =
    "Examples:\n  $ duckiebot demo\n  $ duckiebot demo --out my-demo --robot DB18";
const EXAMPLES_CALIBRATE: &str = "Examples (on `duckiebot demo`'s outputs):\n  $ duckiebot calibrate --out cal.toml least-squares --encoders duckiebot-demo/square/encoders.csv --truth duckiebot-demo/square/truth.csv --time-offset 0\n  $ duckiebot simulate --scenario spin --model kinematic --duration 12 --out spin && duckiebot calibrate gyro --encoders spin/encoders.csv --imu spin/imu.csv\n  $ duckiebot calibrate gain-trim --speed 0.3 --duration 5 --x 150cm --y -2cm --duckietown cal.yaml";
const EXAMPLES_UMBMARK: &str = "Examples:\n  $ duckiebot umbmark --runs 1 --wheel-radius-left 0.0316 --out errors.csv && duckiebot calibrate umbmark --errors errors.csv --side 4";
const EXAMPLES_BENCH: &str = "Examples:\n  $ duckiebot bench --samples 10000 --runs 1\n  $ duckiebot bench --samples 10000 --runs 1 --json";

const EXAMPLES_COMPLETIONS: &str = "Examples:\n  $ duckiebot completions bash > duckiebot.bash && . ./duckiebot.bash\n  $ duckiebot completions zsh > _duckiebot";
const EXAMPLES_MAN: &str = "Examples:\n  $ duckiebot man > duckiebot.1\n  $ duckiebot man calibrate least-squares | grep -c SH\n  $ duckiebot man --dir man1 && ls man1";

/// The leaf subcommands' examples, by their path (each runs as written
/// after `duckiebot demo`; a test runs every one).
const LEAF_EXAMPLES: &[(&[&str], &[&str])] = &[
    (
        &["kinematics", "inverse"],
        &["duckiebot kinematics inverse --v 0.3 --omega 1 --json"],
    ),
    (
        &["kinematics", "forward"],
        &[
            "duckiebot kinematics forward --left 0.5 --right 0.6",
            "duckiebot kinematics forward --left 9 --right 10 --wheel-speed",
        ],
    ),
    (
        &["logs", "info"],
        &[
            "duckiebot simulate --scenario circle --out circle.bag && duckiebot logs info circle.bag --json",
        ],
    ),
    (
        &["logs", "export"],
        &[
            "duckiebot simulate --scenario circle --out circle.bag && duckiebot logs export circle.bag --out circle-csv",
        ],
    ),
    (
        &["calibrate", "least-squares"],
        &[
            "duckiebot calibrate --out cal.toml least-squares --encoders duckiebot-demo/square/encoders.csv --truth duckiebot-demo/square/truth.csv --time-offset 0",
        ],
    ),
    (
        &["calibrate", "umbmark"],
        &[
            "duckiebot umbmark --runs 2 --wheel-radius-left 0.0316 --out errors.csv && duckiebot calibrate umbmark --errors errors.csv --side 4",
        ],
    ),
    (
        &["calibrate", "two-step"],
        &[
            "duckiebot simulate --scenario straight --model kinematic --out st && duckiebot simulate --scenario spin --model kinematic --out sp && duckiebot calibrate two-step --straight st/encoders.csv --distance 1.5 --spin sp/encoders.csv --angle 1turn",
        ],
    ),
    (
        &["calibrate", "motor"],
        &[
            "duckiebot simulate --scenario motor-step --out ms && duckiebot calibrate motor --log ms/motor.csv",
        ],
    ),
    (
        &["calibrate", "gyro"],
        &[
            "duckiebot simulate --scenario spin --model kinematic --duration 12 --out spin && duckiebot calibrate gyro --encoders spin/encoders.csv --imu spin/imu.csv",
        ],
    ),
    (
        &["calibrate", "gain-trim"],
        &[
            "duckiebot calibrate gain-trim --speed 0.3 --duration 5 --x 150cm --y -2cm --duckietown cal.yaml",
        ],
    ),
];

/// The command line with every leaf subcommand's examples after its help
/// (said to run on the demo's outputs where they use them).
fn command_line() -> clap::Command {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    for (path, examples) in LEAF_EXAMPLES {
        let on_demo = examples.iter().any(|e| e.contains("duckiebot-demo/"));
        let text = format!(
            "{}\n{}",
            if on_demo {
                "Examples (on `duckiebot demo`'s outputs):"
            } else {
                "Examples:"
            },
            examples
                .iter()
                .map(|e| format!("  $ {e}"))
                .collect::<Vec<_>>()
                .join("\n")
        );
        let [parent, leaf] = path else { continue };
        cmd = cmd.mut_subcommand(*parent, |p| p.mut_subcommand(*leaf, |l| l.after_help(text)));
    }
    cmd
}

#[derive(Subcommand)]
enum Command {
    /// Print a robot's parameters as TOML (loadable by --robot; reads a
    /// preset, a TOML file or Duckietown's calibration YAML).
    #[command(after_help = EXAMPLES_PARAMS)]
    Params {
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Wheel speeds and duty cycles <-> body twist, with the ICC.
    #[command(after_help = EXAMPLES_KINEMATICS)]
    Kinematics {
        #[command(subcommand)]
        direction: kinematics::Direction,
        #[command(flatten)]
        robot: RobotArgs,
        /// Print one JSON object instead of a table.
        #[arg(long, global = true)]
        json: bool,
    },
    /// Dead reckoning from a wheel-encoder log (CSV, ROS 1 bag or MCAP;
    /// gyro-aided with an IMU).
    #[command(after_help = EXAMPLES_ODOMETRY)]
    Odometry(Box<odometry::OdometryArgs>),
    /// One self-contained HTML page (and SVG pictures) for any log (CSV,
    /// bag or MCAP): the trajectory over the truth, errors, heading, wheel
    /// speeds, message timing, slip.
    #[command(after_help = EXAMPLES_REPORT)]
    Report(Box<logreport::ReportArgs>),
    /// Read ROS 1 bags and MCAP files: list their topics, export the CSV
    /// files (encoders, commands, truth, IMU).
    #[command(after_help = EXAMPLES_LOGS)]
    Logs {
        #[command(subcommand)]
        command: logs::LogsCommand,
    },
    /// Simulate a model of the robot driven by a scenario or a commands file
    /// (CSV, bag or MCAP); writes truth, encoder and IMU logs (CSV or MCAP).
    #[command(after_help = EXAMPLES_SIMULATE)]
    Simulate(Box<simulate::SimulateArgs>),
    /// Drive built-in paths, generate encoder events, compare every odometry
    /// method with the truth, and write CSVs, pictures and a report (no
    /// input).
    #[command(after_help = EXAMPLES_DEMO)]
    Demo(demo::DemoArgs),
    /// Calibrate the robot: least-squares (encoders + truth), umbmark (return
    /// errors), two-step, gain-trim, motor (a step log) or gyro (encoders +
    /// IMU); logs as CSV, bag or MCAP.
    #[command(after_help = EXAMPLES_CALIBRATE)]
    Calibrate(Box<calibrate::CalibrateArgs>),
    /// The UMBmark squares in simulation, steered by the robot's own
    /// odometry: return errors for `calibrate umbmark`. `--robot` is what
    /// the odometry believes, the geometry flags the true robot; each left
    /// out takes `--robot`'s value, so with a calibrated `--robot` give all
    /// three again to drive the same true robot.
    #[command(after_help = EXAMPLES_UMBMARK)]
    Umbmark(umbmark::UmbmarkArgs),
    /// Print a shell's completions for duckiebot (bash, zsh, fish, elvish,
    /// powershell) on standard output.
    #[command(after_help = EXAMPLES_COMPLETIONS)]
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Print duckiebot's man page (roff) on standard output, or a
    /// subcommand's.
    #[command(after_help = EXAMPLES_MAN)]
    Man {
        /// The subcommand (`report`, `calibrate least-squares`, …); none for
        /// the whole tool.
        #[arg(num_args = 0..=2, conflicts_with = "dir")]
        subcommand: Vec<String>,
        /// Write every page (the tool's and each subcommand's, as
        /// `duckiebot-calibrate-least-squares.1`) into this folder instead.
        #[arg(long, value_name = "DIR")]
        dir: Option<PathBuf>,
    },
    /// Time the hot paths on this machine (ns per sample).
    #[command(after_help = EXAMPLES_BENCH)]
    Bench(bench::BenchArgs),
}

/// Which robot: a preset or a TOML file, optionally with Duckietown's
/// kinematics calibration on top.
#[derive(Args, Clone)]
pub struct RobotArgs {
    /// Preset (DB21M, DB21J, DB19, DB18) or a TOML file from `duckiebot params`.
    #[arg(long, default_value = "DB21M", global = true, value_parser = RobotName, hide_possible_values = true)]
    robot: String,
    /// Duckietown kinematics calibration YAML (baseline, gain, k, limit,
    /// radius, trim, v_max, omega_max); sets the wheel radius and baseline too.
    #[arg(long, value_name = "FILE.yaml", global = true)]
    calibration: Option<PathBuf>,
    /// A robot's calibration folder, as Duckietown keeps it
    /// (`/data/config/calibrations` copied off the robot): its
    /// `kinematics/<veh>.yaml` (unless --calibration) and
    /// `encoder/{left,right}/<veh>.yaml` (their `resolution`) are read
    /// when they exist.
    #[arg(long, value_name = "DIR", global = true)]
    calibration_dir: Option<PathBuf>,
    /// The robot's name: its calibration files' and its topics' in a bag
    /// or MCAP output (`/<veh>/…`) [default: $VEHICLE_NAME, else duckiebot].
    #[arg(long, global = true)]
    veh: Option<String>,
}

/// `--robot`'s parser: any text (a preset or a file's path), offering the
/// presets to shell completion.
#[derive(Clone)]
struct RobotName;

impl clap::builder::TypedValueParser for RobotName {
    type Value = String;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<String, clap::Error> {
        clap::builder::StringValueParser::new().parse_ref(cmd, arg, value)
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(
            duckiebot::PRESET_NAMES
                .iter()
                .map(clap::builder::PossibleValue::new),
        ))
    }
}

impl RobotArgs {
    /// `--robot` as given: a preset's name or a file's path.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v = Vec::new();
        if duckiebot::RobotParams::preset(&self.robot).is_none() {
            v.push(Path::new(&self.robot));
        }
        v.extend(self.calibration.as_deref());
        v.extend(self.calibration_dir.as_deref());
        v
    }

    /// The robot's names (`--veh`, else `$VEHICLE_NAME`, else duckiebot).
    pub fn names(&self) -> Result<duckiebot_io::names::Names, CliError> {
        duckiebot_io::names::Names::given_or_env(self.veh.as_deref())
            .map_err(|e| CliError::input(anyhow::anyhow!("--veh: {e}")))
    }

    /// The validated robot; what a calibration folder gave is said.
    pub fn load(&self) -> Result<RobotParams, CliError> {
        let names = self.names()?;
        let loaded = duckiebot_io::load_robot_with(
            &self.robot,
            self.calibration.as_deref(),
            self.calibration_dir.as_deref(),
            names.veh(),
        )?;
        if self.calibration_dir.is_some() {
            crate::console::notes(&loaded.said)?;
        }
        crate::console::warnings(loaded.params.inconsistencies())?;
        Ok(loaded.params)
    }
}

/// The files a command reads and the files it writes, declared before it
/// runs: no output may be an input or a folder, no two outputs the same.
fn plan(command: &Command) -> Result<(), CliError> {
    let (inputs, outputs): (Vec<&Path>, Vec<PathBuf>) = match command {
        Command::Params { robot } => (robot.inputs(), vec![]),
        Command::Kinematics { robot, .. } => (robot.inputs(), vec![]),
        Command::Odometry(a) => (a.inputs(), a.outputs()),
        Command::Report(a) => (a.inputs(), a.outputs()?),
        Command::Logs { command } => (command.inputs(), command.outputs()?),
        Command::Simulate(a) => (a.inputs(), a.outputs()?),
        Command::Demo(a) => (a.inputs(), a.outputs()?),
        Command::Calibrate(a) => (a.inputs(), a.outputs()),
        Command::Umbmark(a) => (a.inputs(), a.outputs()),
        Command::Bench(_) | Command::Completions { .. } | Command::Man { .. } => (vec![], vec![]),
    };
    duckiebot_io::output::declare_inputs(inputs);
    duckiebot_io::output::check_stdout()?;
    duckiebot_io::output::check_planned(outputs.iter().map(PathBuf::as_path))?;
    Ok(())
}

fn run(command: Command) -> Result<(), CliError> {
    plan(&command)?;
    match command {
        Command::Params { robot } => {
            let p = robot.load()?;
            console::out(format_args!("{}", duckiebot_io::robot_toml(&p)))
        }
        Command::Kinematics {
            direction,
            robot,
            json,
        } => kinematics::run(&robot.load()?, &direction, json),
        Command::Odometry(args) => odometry::run(&args),
        Command::Report(args) => logreport::run(&args),
        Command::Logs { command } => logs::run(&command),
        Command::Simulate(args) => simulate::run_simulate(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Umbmark(args) => umbmark::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Completions { shell } => {
            let mut out = Vec::new();
            clap_complete::generate(shell, &mut command_line(), "duckiebot", &mut out);
            console::out(format_args!("{}", String::from_utf8_lossy(&out)))
        }
        Command::Man { subcommand, dir } => {
            let top = command_line();
            let pages = man_pages(&top);
            let render = |page: &clap::Command| -> Result<Vec<u8>, CliError> {
                let mut out = Vec::new();
                clap_mangen::Man::new(page.clone())
                    .render(&mut out)
                    .map_err(|e| CliError::failure(anyhow::anyhow!("the man page: {e}")))?;
                Ok(out)
            };
            if let Some(dir) = dir {
                let set: Vec<(String, Vec<u8>)> = pages
                    .iter()
                    .map(|(name, page)| Ok((format!("{name}.1"), render(page)?)))
                    .collect::<Result<_, CliError>>()?;
                // One set: every page, or none (as every folder of outputs).
                let mut files =
                    duckiebot_io::FileSet::new(&dir, "man", set.iter().map(|(n, _)| n))?;
                for (name, bytes) in &set {
                    files.add(name, bytes)?;
                }
                files.commit()?;
                return console::err(format_args!(
                    "wrote {} pages into {}\n",
                    set.len(),
                    dir.display()
                ));
            }
            let name = std::iter::once("duckiebot")
                .chain(subcommand.iter().map(String::as_str))
                .collect::<Vec<_>>()
                .join("-");
            let Some((_, page)) = pages.iter().find(|(n, _)| *n == name) else {
                let names: Vec<String> = pages
                    .iter()
                    .skip(1)
                    .map(|(_, page)| {
                        let typed = page.get_bin_name().unwrap_or_default();
                        typed.trim_start_matches("duckiebot ").to_owned()
                    })
                    .collect();
                return Err(CliError::input(anyhow::anyhow!(
                    "no subcommand '{}': one of {}",
                    subcommand.join(" "),
                    names.join(", ")
                )));
            };
            let out = render(page)?;
            console::out(format_args!("{}", String::from_utf8_lossy(&out)))
        }
    }
}

/// Every man page: the tool's (`duckiebot`) and each subcommand's, named
/// as the tool's page refers to them (`duckiebot-calibrate`,
/// `duckiebot-calibrate-least-squares`).
fn man_pages(top: &clap::Command) -> Vec<(String, clap::Command)> {
    fn walk(cmd: &clap::Command, words: Vec<String>, out: &mut Vec<(String, clap::Command)>) {
        let name = std::iter::once("duckiebot".to_owned())
            .chain(words.iter().cloned())
            .collect::<Vec<_>>()
            .join("-");
        // (A page's title is its name, for the life of the run; its bin
        // name the command as typed.)
        let title: &'static str = name.clone().leak();
        let typed = std::iter::once("duckiebot".to_owned())
            .chain(words.iter().cloned())
            .collect::<Vec<_>>()
            .join(" ");
        let page = cmd
            .clone()
            .name(title)
            .bin_name(typed)
            .disable_help_subcommand(true);
        out.push((name, page));
        for sub in cmd.get_subcommands().filter(|s| s.get_name() != "help") {
            let mut w = words.clone();
            w.push(sub.get_name().to_owned());
            walk(sub, w, out);
        }
    }
    let mut out = Vec::new();
    walk(top, Vec::new(), &mut out);
    out
}

/// Ctrl-C, SIGTERM, SIGHUP and SIGQUIT (Ctrl-\\) remove the run's temporary files (and the
/// folders it created, while empty) and exit with 128 + the signal.
fn clean_up_on_signals() {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};
    if let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP, SIGQUIT])
    {
        std::thread::spawn(move || {
            if let Some(signal) = signals.forever().next() {
                duckiebot_io::output::clean_up_and_exit(128 + signal);
            }
        });
    }
}

fn main() -> ExitCode {
    use clap::FromArgMatches;
    use std::io::Write;
    let cli = match command_line()
        .try_get_matches()
        .and_then(|m| Cli::from_arg_matches(&m))
    {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            return match e.print() {
                Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => ExitCode::from(1),
                _ => ExitCode::from(code),
            };
        }
    };
    clean_up_on_signals();
    let result = run(cli.command).and_then(|()| {
        std::io::stdout()
            .flush()
            .map_err(|e| CliError::output_of("standard output", e))
    });
    if result.is_err() {
        // Cut short (even by a closed pipe): no temporary file or empty
        // folder of ours stays.
        duckiebot_io::output::clean_up();
    }
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.code == 0 => ExitCode::SUCCESS,
        Err(e) => {
            // Where standard error itself fails there is no one to tell.
            let _ = writeln!(std::io::stderr(), "duckiebot: {:#}", e.error);
            ExitCode::from(e.code)
        }
    }
}
