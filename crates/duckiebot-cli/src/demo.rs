//! `duckiebot demo`: the main job on built-in defaults.

use crate::plot::{Series, against_time, trajectories};
use crate::{CliError, RobotArgs, outln};
use clap::Args;
use duckiebot::{
    Direction, EncoderLog, Imperfections, Integrator, ModelKind, PATH_NAMES, POSE_STEPS, Pairing,
    Path, PoseStep, RobotParams, Scenario, dead_reckon, encoder_events, simulate_scenario,
    track_error,
};
use duckiebot_io::output::prepare_dir;
use duckiebot_io::simout::{
    EVENTS_HEADER, POSE_HEADER, TRUTH_HEADER, event_row, pose_row, truth_row, write_csv,
};
use duckiebot_io::{Stamp, write_file};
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

/// A time in seconds from the run's start as a stamp.
fn seconds(t: f64) -> Stamp {
    Stamp::from_secs_f64(t).unwrap_or_default()
}

/// `encoders.csv` of a run's encoder messages in `dir`.
fn write_events(dir: &FsPath, events: &[duckiebot::EncoderEvent]) -> Result<(), CliError> {
    write_csv(&dir.join("encoders.csv"), EVENTS_HEADER, |out| {
        for e in events {
            event_row(out, Stamp(e.t_ns), e)?;
        }
        Ok(())
    })?;
    Ok(())
}

fn run_with(args: &DemoArgs) -> Result<(), CliError> {
    let params = args.robot.load()?;
    prepare_dir(&args.out)?;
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
    for name in PATH_NAMES {
        let path = Path::builtin(&params, name).expect("built-in path");
        let events = encoder_events(&params, &path, &log);
        let dir = args.out.join(name);
        prepare_dir(&dir)?;
        write_events(&dir, &events)?;
        write_csv(&dir.join("truth.csv"), POSE_HEADER, |out| {
            for e in &events {
                pose_row(out, Stamp(e.t_ns), &path.pose_at(e.t()))?;
            }
            Ok(())
        })?;
        let mut plotted = Vec::new();
        for pairing in [Pairing::Interpolate, Pairing::Hold] {
            for method in POSE_STEPS {
                let est = dead_reckon(&params, method, pairing, &events);
                let e = track_error(&path, &est);
                outln!(
                    "{:<13} {:>7.2} {:<18} {:<12} {:>10.2} {:>9.2} {:>9.2}",
                    name,
                    path.distance(),
                    method.name(),
                    pairing.name(),
                    e.final_error * 1e3,
                    e.rms * 1e3,
                    e.max * 1e3
                )?;
                if method == PoseStep::Exact {
                    let file = dir.join(format!("odometry-{}.csv", pairing.name()));
                    write_csv(&file, POSE_HEADER, |out| {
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
        write_file(&file, svg.as_bytes())?;
        let title = format!("{name}: position error of encoder odometry");
        let svg = against_time(&title, "position error (mm)", &errors).map_err(plot_failed)?;
        let file = dir.join("error.svg");
        write_file(&file, svg.as_bytes())?;
    }
    let chain_svg = dynamic_chain(&params, &args.out)?;
    let report = calibration_loop(&params, &args.out, &chain_svg)?;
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
    outln!(
        "Try: duckiebot odometry {}/circle/encoders.csv --truth {}/circle/truth.csv --out circle-odometry.csv",
        args.out.display(),
        args.out.display()
    )?;
    Ok(())
}

/// The whole chain on the dynamic model: duty cycles → motor voltage →
/// current → wheel torque → chassis → pose, the encoders it drives, and
/// their odometry against the truth.
fn dynamic_chain(params: &RobotParams, out: &FsPath) -> Result<String, CliError> {
    let mut first_svg = String::new();
    outln!()?;
    outln!(
        "{} on the dynamic model (voltage -> current -> torque -> chassis; RK4, 5 ms steps), odometry with exact steps:",
        params.name
    )?;
    outln!(
        "{:<13} {:<13} {:>7} {:>10} {:>9} {:>9}",
        "scenario",
        "encoders",
        "dist m",
        "final mm",
        "RMS mm",
        "max mm"
    )?;
    let cases = [
        (Scenario::Circle, Direction::LastCommand),
        (Scenario::FigureEight, Direction::LastCommand),
        (Scenario::SquareCcw, Direction::LastCommand),
        (Scenario::SquareCcw, Direction::Quadrature),
    ];
    for (scenario, direction) in cases {
        let log = EncoderLog {
            direction,
            ..EncoderLog::default()
        };
        let rec = simulate_scenario(
            params,
            ModelKind::Dynamic,
            Integrator::Rk4,
            scenario,
            0.005,
            &log,
            Imperfections::default(),
            1,
        )
        .map_err(|e| CliError::failure(anyhow::anyhow!("simulating {scenario}: {e}")))?;
        let est = dead_reckon(params, PoseStep::Exact, Pairing::Interpolate, &rec.events);
        let e = track_error(&rec, &est);
        let encoders = match direction {
            Direction::LastCommand => "single-channel",
            Direction::Quadrature => "quadrature",
        };
        outln!(
            "{:<13} {:<13} {:>7.2} {:>10.2} {:>9.2} {:>9.2}",
            scenario.name(),
            encoders,
            rec.distance(),
            e.final_error * 1e3,
            e.rms * 1e3,
            e.max * 1e3
        )?;
        let dir = out.join("dynamic").join(match direction {
            Direction::LastCommand => scenario.name().to_string(),
            Direction::Quadrature => format!("{}-quadrature", scenario.name()),
        });
        prepare_dir(&dir)?;
        write_events(&dir, &rec.events)?;
        write_csv(&dir.join("truth.csv"), TRUTH_HEADER, |w| {
            for x in &rec.truth {
                truth_row(w, seconds(x.t), x)?;
            }
            Ok(())
        })?;
        let paths = [
            Series {
                label: "truth (dynamic model)",
                points: rec.truth.iter().map(|x| (x.pose.x, x.pose.y)).collect(),
                color: RGBColor(170, 170, 170),
                width: 6,
            },
            Series {
                label: "encoder odometry",
                points: est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
                color: RGBColor(0, 114, 178),
                width: 2,
            },
        ];
        let title = format!("{scenario} on the dynamic model, {encoders} encoders");
        let svg = trajectories(&title, &paths)
            .map_err(|e| CliError::failure(anyhow::anyhow!("plotting: {e}")))?;
        let file = dir.join("trajectory.svg");
        write_file(&file, svg.as_bytes())?;
        if first_svg.is_empty() {
            first_svg = svg;
        }
    }
    outln!(
        "(Single-channel encoders count by the sign of the last command: a wheel still coasting forward after a reversal is counted backwards.)"
    )?;
    Ok(first_svg)
}

/// Closes the loop: an imperfect robot drives UMBmark squares, its
/// odometry drifts, it is calibrated (UMBmark, and least squares on a
/// figure-eight with ground truth), and the corrected odometry is shown
/// against the truth. Writes `report.html`; returns its path.
fn calibration_loop(
    believed: &RobotParams,
    out: &FsPath,
    chain_svg: &str,
) -> Result<std::path::PathBuf, CliError> {
    use duckiebot::calibration::{TruthTrack, WheelAngles, least_squares, umbmark};
    let fail = |what: &str, e: String| CliError::failure(anyhow::anyhow!("{what}: {e}"));
    let mut truth = believed.clone();
    truth.name = format!(
        "{} with a 0.5 % larger left wheel and a 2 % wider baseline",
        believed.name
    );
    truth.wheel_radius_left *= 1.005;
    truth.half_axle *= 1.02;
    outln!()?;
    outln!("Calibration: {}.", truth.name)?;
    // UMBmark: the squares driven by the robot's own odometry.
    let before = umbmark::simulate_runs(&truth, believed, 5)
        .map_err(|e| fail("UMBmark runs", e.to_string()))?;
    let umb =
        umbmark::calibrate(believed, &before, 4.0).map_err(|e| fail("UMBmark", e.to_string()))?;
    let after = umbmark::simulate_runs(&truth, &umb.params, 5)
        .map_err(|e| fail("UMBmark runs", e.to_string()))?;
    let (e0, e1) = (
        umbmark::e_max(&before).map_err(|e| fail("UMBmark", e.to_string()))?,
        umbmark::e_max(&after).map_err(|e| fail("UMBmark", e.to_string()))?,
    );
    outln!(
        "  UMBmark (4 m squares, 5 each way): E_max,syst {:.1} mm before, {:.1} mm after ({:.0}x smaller)",
        e0 * 1e3,
        e1 * 1e3,
        e0 / e1
    )?;
    // Least squares: a figure-eight logged with ground truth.
    let log = EncoderLog::default();
    let rec = simulate_scenario(
        &truth,
        ModelKind::Kinematic,
        Integrator::Euler,
        Scenario::FigureEight,
        0.01,
        &log,
        Imperfections::default(),
        3,
    )
    .map_err(|e| fail("simulating", e.to_string()))?;
    let angles = WheelAngles::from_events(
        believed,
        rec.events.iter().map(|e| (e.t(), e.wheel, e.count)),
    )
    .map_err(|(_, e)| fail("encoder log", e.to_string()))?;
    let track = TruthTrack::from_samples(&rec.truth, false);
    let ls = least_squares::calibrate(
        believed,
        &angles,
        &track,
        &least_squares::Options::default(),
    )
    .map_err(|e| fail("least squares", e.to_string()))?;
    // Odometry on a fresh run of the square, before and after.
    let rec = simulate_scenario(
        &truth,
        ModelKind::Kinematic,
        Integrator::Euler,
        Scenario::SquareCcw,
        0.01,
        &log,
        Imperfections::default(),
        4,
    )
    .map_err(|e| fail("simulating", e.to_string()))?;
    let mut rows = Vec::new();
    let mut paths = vec![Series {
        label: "truth",
        points: rec.truth.iter().map(|x| (x.pose.x, x.pose.y)).collect(),
        color: RGBColor(170, 170, 170),
        width: 6,
    }];
    for (label, p, color) in [
        ("nominal parameters", believed, RGBColor(213, 94, 0)),
        ("after UMBmark", &umb.params, RGBColor(0, 158, 115)),
        ("after least squares", &ls.params, RGBColor(0, 114, 178)),
    ] {
        let est = dead_reckon(p, PoseStep::Exact, Pairing::Interpolate, &rec.events);
        let e = track_error(&rec, &est);
        let (last, rms) = (e.final_error, e.rms);
        outln!(
            "  odometry on the square with {label:<20} final {:>7.1} mm, RMS {:>7.1} mm",
            last * 1e3,
            rms * 1e3
        )?;
        rows.push((label, last, rms));
        paths.push(Series {
            label,
            points: est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
            color,
            width: 2,
        });
    }
    let svg = trajectories(
        "UMBmark square (ccw): truth and odometry before and after calibration",
        &paths,
    )
    .map_err(|e| fail("plotting", e))?;
    let html = crate::report::CalibrationPage {
        truth: &truth,
        believed,
        umbmark: &umb,
        least_squares: &ls,
        umbmark_error: (e0, e1),
        odometry: &rows,
        square_svg: &svg,
        chain_svg,
    }
    .html();
    let file = out.join("report.html");
    write_file(&file, html.as_bytes())?;
    Ok(file)
}
