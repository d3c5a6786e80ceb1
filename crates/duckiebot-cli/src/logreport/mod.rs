//! `duckiebot report LOG --out DIR`: one self-contained `report.html` (inline
//! SVG, no network) for any log the tool reads, with the pictures beside it.
//!
//! Three passes over the log, each streamed: the streams' timing (rates,
//! gaps, duplicates, back-steps) and the wheel speeds from the ticks; wheel
//! odometry; gyro-aided odometry when an IMU is given. What is drawn is
//! thinned to a few thousand points per line.

mod args;
mod html;
mod page;
mod passes;
mod pictures;
mod stream;
mod thin;

pub use args::ReportArgs;

use crate::{CliError, errln};
use duckiebot_io::OdometryConfig;
use page::Page;
use passes::Sources;
use std::path::PathBuf;

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    // The log (and the IMU) are read in several passes: a pipe gives one.
    for path in args
        .log
        .iter()
        .map(PathBuf::as_path)
        .chain(args.imu.as_deref())
    {
        if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) && path.exists() {
            return Err(CliError::input(anyhow::anyhow!(
                "{}: report reads its logs several times, and this is not a regular file (a pipe or a device): save it to a file first",
                path.display()
            )));
        }
    }
    let params = args.robot.load()?;
    if args.gyro && !duckiebot_io::log::is_log(&args.log[0]) {
        return Err(CliError::input(anyhow::anyhow!(
            "--gyro reads the IMU topic of a bag or MCAP file, and {} is neither: give the IMU log with --imu",
            args.log[0].display()
        )));
    }
    if let Some(o) = args.time_offset {
        duckiebot::Opt::TimeOffset.check(o)?;
    }
    duckiebot::Opt::MaxOffset.check(args.max_offset)?;
    let truth = args.topics.truth(args.truth.as_deref())?;
    let imu_path = args
        .imu
        .as_deref()
        .or(args.gyro.then_some(args.log[0].as_path()));
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        if imu_path.is_some() { 4 } else { 3 },
        format!("report on {}", args.log[0].display()),
    );
    bar.set_message("timing and wheel speeds");
    let sources = Sources::new(args)?;
    // Pass 1: timing and wheel speeds.
    let (origin, streams, speeds) = passes::timing(&mut sources.encoders()?, &params)?;
    let mut streams = streams;
    // A log's wheel commands, as the wheel speeds the duty mapping asks for.
    let commands: Vec<(f64, duckiebot::WheelSpeeds)> = match &sources.log {
        Some(x) => x
            .commands
            .iter()
            .map(|c| {
                (
                    c.t.seconds_since(origin),
                    params.kinematics.wheel_speeds_from_duty(c.duty),
                )
            })
            .collect(),
        None => Vec::new(),
    };
    if let Some(path) = imu_path {
        streams.push(passes::imu_timing(&sources, path, origin)?);
    }
    bar.inc(1);
    bar.set_message("wheel odometry");
    // The truth's clock against the encoders', as calibration finds it.
    let (offset, calibration) =
        passes::offset_and_calibration(args, &sources, truth.as_ref(), &params)?;
    // The truth on the encoders' clock, by the offset given or found.
    let truth = match (truth, &offset) {
        (Some(t), Some(Ok(o))) if *o != 0.0 => Some(t.shifted(*o)),
        (t, _) => t,
    };
    // Pass 2: wheel odometry.
    let config = OdometryConfig {
        params: params.clone(),
        method: duckiebot::PoseStep::Exact,
        pairing: duckiebot::Pairing::Interpolate,
        max_gap: 0.5,
        noise: None,
        max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
    };
    let (wheels, summary) = passes::odometry(&sources, &config, truth.as_ref())?;
    bar.inc(1);
    bar.set_message("gyro-aided odometry");
    // With the calibrated robot.
    let calibrated = match &calibration {
        Some(Ok(c)) => {
            let config = OdometryConfig {
                params: c.params.clone(),
                ..config.clone()
            };
            Some(passes::odometry(&sources, &config, truth.as_ref())?)
        }
        _ => None,
    };
    // Pass 3: gyro-aided.
    let gyro = match imu_path {
        Some(path) => Some(passes::gyro_odometry(
            &sources,
            path,
            &config,
            truth.as_ref(),
        )?),
        None => None,
    };
    bar.inc(1);
    bar.set_message("pictures");
    let page = Page {
        log: &args.log[0],
        params: &params,
        origin,
        truth: truth.as_ref(),
        wheels: (&wheels, &summary),
        gyro: gyro.as_ref().map(|(p, s, g)| (p, s, g)),
        streams: &streams,
        speeds: &speeds,
        commands: &commands,
        offset,
        offset_given: args.time_offset.is_some(),
        calibration: calibration.as_ref().map(|c| {
            c.as_ref()
                .map(|c| (c, calibrated.as_ref().expect("run")))
                .map_err(String::as_str)
        }),
    };
    let pictures = page
        .pictures()
        .map_err(|e| CliError::failure(anyhow::anyhow!("plotting: {e}")))?;
    let html = page.html(&pictures);
    bar.finish_and_clear();
    duckiebot_io::output::prepare_dir(&args.out)?;
    // The pictures and the page appear together, or none of them.
    let index = args.out.join("report.html");
    let mut files: Vec<(PathBuf, &[u8])> = pictures
        .iter()
        .map(|(name, svg)| (args.out.join(name), svg.as_bytes()))
        .collect();
    files.push((index.clone(), html.as_bytes()));
    duckiebot_io::output::write_files(&files)?;
    errln!(
        "wrote {} ({} kB) and {} pictures beside it",
        index.display(),
        html.len() / 1000,
        pictures.len()
    )
}
