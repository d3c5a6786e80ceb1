//! `duckiebot demo`: the main job on built-in defaults.

use crate::plot::{Series, against_time, trajectories};
use crate::{CliError, RobotArgs};
use clap::Args;
use duckiebot::{
    EncoderLog, PATH_NAMES, POSE_STEPS, Pairing, Path, PoseStep, dead_reckon, encoder_events,
    track_error,
};
use duckiebot_io::{AtomicFile, CsvOut, write_atomic};
use plotters::style::RGBColor;
use std::path::{Path as FsPath, PathBuf};

#[derive(Args)]
pub struct DemoArgs {
    /// Folder for the CSVs and pictures (created if missing).
    #[arg(long, default_value = "duckiebot-demo")]
    out: PathBuf,
    #[command(flatten)]
    robot: RobotArgs,
}

fn io_failure(path: &FsPath, e: std::io::Error) -> CliError {
    CliError::failure(anyhow::anyhow!("{}: {e}", path.display()))
}

fn write_csv(
    path: &FsPath,
    header: &str,
    rows: impl FnOnce(&mut CsvOut<AtomicFile>) -> std::io::Result<()>,
) -> Result<(), CliError> {
    let run = || -> std::io::Result<()> {
        let mut out = CsvOut::new(AtomicFile::create(path)?, header)?;
        rows(&mut out)?;
        out.finish()?.commit()
    };
    run().map_err(|e| io_failure(path, e))
}

pub fn run(args: &DemoArgs) -> Result<(), CliError> {
    let params = args.robot.load()?;
    std::fs::create_dir_all(&args.out).map_err(|e| io_failure(&args.out, e))?;
    let log = EncoderLog::default();
    println!(
        "duckiebot demo: {} (R = {} m, baseline = {} m, {} ticks/rev), encoders at {} Hz per wheel, right {} ms after left, ±{} ms jitter",
        params.name,
        params.wheel_radius_left,
        params.baseline(),
        params.ticks_per_revolution,
        log.rate_hz[0],
        log.phase[1] * 1e3,
        log.jitter * 1e3
    );
    println!();
    println!(
        "{:<13} {:>7} {:<18} {:<12} {:>10} {:>9} {:>9}",
        "path", "dist m", "method", "pairing", "final mm", "RMS mm", "max mm"
    );
    for name in PATH_NAMES {
        let path = Path::builtin(&params, name).expect("built-in path");
        let events = encoder_events(&params, &path, &log);
        let dir = args.out.join(name);
        std::fs::create_dir_all(&dir).map_err(|e| io_failure(&dir, e))?;
        write_csv(&dir.join("encoders.csv"), "t,wheel,ticks", |out| {
            for e in &events {
                out.float(e.t()).text(e.wheel.name()).int(e.count).end()?;
            }
            Ok(())
        })?;
        write_csv(&dir.join("truth.csv"), "t,x,y,theta", |out| {
            for e in &events {
                let q = path.pose_at(e.t());
                out.float(e.t())
                    .float(q.x)
                    .float(q.y)
                    .float(q.theta)
                    .end()?;
            }
            Ok(())
        })?;
        let mut plotted = Vec::new();
        for pairing in [Pairing::Interpolate, Pairing::Hold] {
            for method in POSE_STEPS {
                let est = dead_reckon(&params, method, pairing, &events);
                let e = track_error(&path, &est);
                println!(
                    "{:<13} {:>7.2} {:<18} {:<12} {:>10.2} {:>9.2} {:>9.2}",
                    name,
                    path.distance(),
                    method.name(),
                    pairing.name(),
                    e.final_error * 1e3,
                    e.rms * 1e3,
                    e.max * 1e3
                );
                if method == PoseStep::Exact {
                    let file = dir.join(format!("odometry-{}.csv", pairing.name()));
                    write_csv(&file, "t,x,y,theta", |out| {
                        for s in &est {
                            out.float(s.t)
                                .float(s.pose.x)
                                .float(s.pose.y)
                                .float(s.pose.theta)
                                .end()?;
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
        let mut paths = vec![Series {
            label: "truth",
            points: truth,
            color: RGBColor(170, 170, 170),
            width: 6,
        }];
        let mut errors = Vec::new();
        for (pairing, est) in &plotted {
            let (label, color) = match pairing {
                Pairing::Interpolate => ("odometry, interpolated pairing", RGBColor(0, 114, 178)),
                Pairing::Hold => ("odometry, held pairing", RGBColor(213, 94, 0)),
            };
            paths.push(Series {
                label,
                points: est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
                color,
                width: 2,
            });
            errors.push(Series {
                label,
                points: est
                    .iter()
                    .map(|s| (s.t, 1e3 * s.pose.distance(&path.pose_at(s.t))))
                    .collect(),
                color,
                width: 2,
            });
        }
        let plot_failed = |e: String| CliError::failure(anyhow::anyhow!("plotting {name}: {e}"));
        let title = format!(
            "{name}: truth and encoder odometry ({}, exact steps)",
            params.name
        );
        let svg = trajectories(&title, &paths).map_err(plot_failed)?;
        let file = dir.join("trajectory.svg");
        write_atomic(&file, svg.as_bytes()).map_err(|e| io_failure(&file, e))?;
        let title = format!("{name}: position error of encoder odometry");
        let svg = against_time(&title, "position error (mm)", &errors).map_err(plot_failed)?;
        let file = dir.join("error.svg");
        write_atomic(&file, svg.as_bytes()).map_err(|e| io_failure(&file, e))?;
    }
    println!();
    println!(
        "Wrote {}/<path>/{{encoders,truth,odometry-interpolate,odometry-hold}}.csv, trajectory.svg and error.svg",
        args.out.display()
    );
    println!(
        "Try: duckiebot odometry {}/circle/encoders.csv --truth {}/circle/truth.csv --out circle-odometry.csv",
        args.out.display(),
        args.out.display()
    );
    Ok(())
}
