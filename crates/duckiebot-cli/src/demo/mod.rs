//! `duckiebot demo`: the main job on built-in defaults.

mod calibration;
mod dynamic;

use crate::plot::{Series, against_time, trajectories};
use crate::{CliError, RobotArgs, outln};
use clap::Args;
use duckiebot::{
    EncoderLog, PATH_NAMES, POSE_STEPS, Pairing, Path, PoseStep, dead_reckon, encoder_events,
    track_error,
};
use duckiebot_io::simout::{EVENTS_HEADER, POSE_HEADER, event_row, pose_row};
use duckiebot_io::{FileSet, Stamp};
use std::path::{Path as FsPath, PathBuf};

#[derive(Args)]
pub struct DemoArgs {
    /// Folder for the CSVs and pictures (created if missing).
    #[arg(long, default_value = "duckiebot-demo")]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

impl DemoArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&FsPath> {
        self.robot.inputs()
    }

    /// The files this writes (checked as they are written: there are many;
    /// the folder itself now).
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        duckiebot_io::output::check_dir(&self.out)?;
        Ok(vec![self.out.join("report.html")])
    }
}

pub fn run(args: &DemoArgs) -> Result<(), CliError> {
    // The demo's own data are sound for the presets; with a robot of the
    // user's, a step that cannot run is that robot's doing: exit 2,
    // named.
    run_with(args).map_err(|e| {
        if e.code == 1 && duckiebot::RobotParams::preset(&args.robot.robot).is_none() {
            CliError::input(anyhow::anyhow!(
                "the demo cannot run with the robot {}: {:#}",
                args.robot.robot,
                e.error
            ))
        } else {
            e
        }
    })
}

/// Event odometry over a simulated log (whose events are never refused:
/// if one were, the demo has a bug, exit 1).
pub(super) fn reckon(
    params: &duckiebot::RobotParams,
    method: PoseStep,
    pairing: Pairing,
    events: &[duckiebot::EncoderEvent],
) -> Result<Vec<duckiebot::OdometrySample>, CliError> {
    dead_reckon(params, method, pairing, events)
        .map_err(|e| CliError::failure(anyhow::anyhow!("odometry of a simulated log: {e}")))
}

/// A time in seconds from the run's start as a stamp.
pub(super) fn seconds(t: f64) -> Stamp {
    Stamp::from_secs_f64(t).unwrap_or_default()
}

/// `DIR/encoders.csv` of a run's encoder messages, in the demo's set.
pub(super) fn write_events(
    set: &mut FileSet,
    dir: &str,
    events: &[duckiebot::EncoderEvent],
) -> Result<(), CliError> {
    set.csv(&format!("{dir}/encoders.csv"), EVENTS_HEADER, |out| {
        for e in events {
            event_row(out, Stamp::from_nanos(e.t_ns), e)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn run_with(args: &DemoArgs) -> Result<(), CliError> {
    let params = args.robot.load()?;
    // All of it appears at the end, or none; what it prints, after.
    let mut set = FileSet::new(&args.out, "demo", ["report.html"])?;
    crate::console::hold_stdout();
    let log = EncoderLog::default();
    outln!(
        "duckiebot demo: {} (R = {} m, baseline = {} m, {} ticks/rev), encoders at {} Hz per wheel, right {} ms after left, ±{} ms jitter",
        params.name,
        params.wheel_radius_left,
        params.baseline(),
        params.ticks_per_revolution,
        log.rate_hz[0],
        log.phase[1] * 1e3,
        log.jitter * 1e3
    )?;
    outln!()?;
    outln!(
        "{:<13} {:>7} {:<18} {:<12} {:>10} {:>9} {:>9}",
        "path",
        "dist m",
        "method",
        "pairing",
        "final mm",
        "RMS mm",
        "max mm"
    )?;
    let mut methods = Vec::new();
    for name in PATH_NAMES {
        let path = Path::builtin(&params, name).expect("built-in path");
        let events = encoder_events(&params, &path, &log);
        let dir = name;
        write_events(&mut set, dir, &events)?;
        set.csv(&format!("{dir}/truth.csv"), POSE_HEADER, |out| {
            for e in &events {
                pose_row(out, Stamp::from_nanos(e.t_ns), &path.pose_at(e.t()))?;
            }
            Ok(())
        })?;
        // The robot's IMU on the same run, for gyro-aided odometry.
        let imu = duckiebot::GyroSim::new(&params.imu, 0.0, 1)
            .record(path.duration(), |t| path.pose_at(t).theta);
        set.csv(
            &format!("{dir}/imu.csv"),
            duckiebot_io::imulog::IMU_HEADER,
            |out| {
                for s in &imu {
                    out.stamp(Stamp::from_secs_f64(s.t).unwrap_or_default())
                        .float(s.gyro_z);
                    out.end()?;
                }
                Ok(())
            },
        )?;
        let mut plotted = Vec::new();
        for pairing in [Pairing::Interpolate, Pairing::Hold] {
            for method in POSE_STEPS {
                let est = reckon(&params, method, pairing, &events)?;
                let e = track_error(&path, &est);
                let row = vec![
                    name.to_string(),
                    format!("{:.2}", path.distance()),
                    method.name().to_string(),
                    pairing.name().to_string(),
                    format!("{:.2}", e.final_error * 1e3),
                    format!("{:.2}", e.rms_error * 1e3),
                    format!("{:.2}", e.max_error * 1e3),
                ];
                outln!(
                    "{:<13} {:>7} {:<18} {:<12} {:>10} {:>9} {:>9}",
                    row[0],
                    row[1],
                    row[2],
                    row[3],
                    row[4],
                    row[5],
                    row[6]
                )?;
                methods.push(row);
                if method == PoseStep::Exact {
                    let file = format!("{dir}/odometry-{}.csv", pairing.name());
                    set.csv(&file, POSE_HEADER, |out| {
                        for s in &est {
                            pose_row(out, seconds(s.t), &s.pose)?;
                        }
                        Ok(())
                    })?;
                    plotted.push((pairing, est));
                }
            }
        }
        let truth: Vec<(f64, f64)> = events
            .iter()
            .map(|e| path.pose_at(e.t()))
            .map(|q| (q.x, q.y))
            .collect();
        let mut paths = vec![Series::truth("truth", truth)];
        let mut errors = Vec::new();
        for (k, (pairing, est)) in plotted.iter().enumerate() {
            let label = match pairing {
                Pairing::Interpolate => "odometry, interpolated pairing",
                Pairing::Hold => "odometry, held pairing",
            };
            paths.push(Series::nth(
                k,
                label,
                est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
            ));
            errors.push(Series::nth(
                k,
                label,
                est.iter()
                    .map(|s| (s.t, 1e3 * s.pose.distance(&path.pose_at(s.t))))
                    .collect(),
            ));
        }
        let plot_failed = |e: String| CliError::failure(anyhow::anyhow!("plotting {name}: {e}"));
        let title = format!(
            "{name}: truth and encoder odometry ({}, exact steps)",
            params.name
        );
        let svg = trajectories(&title, &paths).map_err(plot_failed)?;
        set.add(&format!("{dir}/trajectory.svg"), svg.as_bytes())?;
        let title = format!("{name}: position error of encoder odometry");
        let svg = against_time(&title, "position error (mm)", &errors).map_err(plot_failed)?;
        set.add(&format!("{dir}/error.svg"), svg.as_bytes())?;
    }
    let (chain_svg, dynamic) = dynamic::chain(&params, &mut set)?;
    let html = calibration::run(&params, &chain_svg, &methods, &dynamic)?;
    set.add("report.html", html.as_bytes())?;
    set.commit()?;
    crate::console::release_stdout()?;
    let report = args.out.join("report.html");
    outln!()?;
    outln!(
        "Wrote {}/<path>/{{encoders,truth,odometry-interpolate,odometry-hold}}.csv, trajectory.svg and error.svg,",
        args.out.display()
    )?;
    outln!(
        "and {}/dynamic/<scenario>/{{encoders,truth}}.csv and trajectory.svg",
        args.out.display()
    )?;
    outln!(
        "Report (parameters before and after, errors, pictures): {}",
        report.display()
    )?;
    // As the tool was run (`target/release/duckiebot` after `cargo run`,
    // `duckiebot` once installed), so that the line runs as printed.
    let me = std::env::args_os()
        .next()
        .map_or_else(|| "duckiebot".into(), |a| a.to_string_lossy().into_owned());
    outln!(
        "Try: {me} odometry {}/circle/encoders.csv --truth {}/circle/truth.csv --out circle-odometry.csv",
        args.out.display(),
        args.out.display()
    )?;
    Ok(())
}
