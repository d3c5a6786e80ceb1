//! `duckiebot odometry LOG.csv`.

use crate::{CliError, RobotArgs};
use clap::Args;
use duckiebot::{Pairing, PoseStep, WheelNoise};
use duckiebot_io::{
    BackgroundWriter, CsvOut, EncoderCsv, OdometryConfig, OdometrySummary, Output, OutputError,
    Truth, pose_header, run_odometry,
};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct OdometryArgs {
    /// Encoder log: `t,left,right` (paired cumulative ticks) or
    /// `t,wheel,ticks` (one row per encoder message), or a ROS 1 bag (.bag).
    log: PathBuf,
    #[command(flatten)]
    topics: crate::logs::TopicArgs,
    /// Pose step: euler, euler-new-heading, midpoint or exact.
    #[arg(long, default_value = "exact")]
    method: PoseStep,
    /// Output CSV `t,x,y,theta` (standard output when absent or `-`); with
    /// a bag or MCAP input, `.mcap` writes poses and ticks for Foxglove.
    #[arg(long, value_name = "OUT.csv")]
    out: Option<PathBuf>,
    /// Ground truth `t,x,y[,theta]`, for the final and RMS position error.
    #[arg(long, value_name = "TRUTH.csv")]
    truth: Option<PathBuf>,
    /// Wheel noise k_r,k_l (m): adds var_x,var_y,var_theta (SPEC §5).
    #[arg(long, value_name = "KR,KL")]
    covariance: Option<String>,
    /// For `t,wheel,ticks` logs: pair the wheels by interpolation (default)
    /// or by holding the other wheel's last count.
    #[arg(long, default_value = "interpolate", value_parser = ["interpolate", "hold"])]
    pairing: String,
    /// Longest silence of one wheel bridged by interpolation, s.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    max_gap: f64,
    #[command(flatten)]
    robot: RobotArgs,
}

fn parse_noise(text: &str) -> Result<WheelNoise, CliError> {
    let bad = || {
        CliError::input(anyhow::anyhow!(
            "--covariance takes KR,KL: two numbers ≥ 0, got '{text}'"
        ))
    };
    let (kr, kl) = text.split_once(',').ok_or_else(bad)?;
    let parse = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
    };
    Ok(WheelNoise {
        k_right: parse(kr).ok_or_else(bad)?,
        k_left: parse(kl).ok_or_else(bad)?,
    })
}

impl OdometryArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v = vec![self.log.as_path()];
        v.extend(self.truth.as_deref());
        v.extend(self.robot.inputs());
        v
    }

    /// The files this writes.
    pub fn outputs(&self) -> Vec<PathBuf> {
        self.out.iter().cloned().collect()
    }
}

pub fn run(args: &OdometryArgs) -> Result<(), CliError> {
    let params = args.robot.load()?;
    let noise = args.covariance.as_deref().map(parse_noise).transpose()?;
    if !(args.max_gap.is_finite() && args.max_gap >= 0.0) {
        return Err(CliError::input(anyhow::anyhow!(
            "--max-gap must be a number of seconds ≥ 0"
        )));
    }
    let config = OdometryConfig {
        params,
        method: args.method,
        pairing: if args.pairing == "hold" {
            Pairing::Hold
        } else {
            Pairing::Interpolate
        },
        max_gap: args.max_gap,
        noise,
    };
    let truth = args.truth.as_deref().map(Truth::read).transpose()?;
    if duckiebot_io::logfile::is_log(&args.log) {
        let x = duckiebot_io::logfile::extract(&args.log, &args.topics.selection())?;
        if let Some(path) = args
            .out
            .as_ref()
            .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        {
            let summary = write_mcap(path, &args.log, x.events, &config, truth.as_ref())?;
            return report(&args.log, &summary);
        }
        let mut log = duckiebot_io::EventList::new(x.events, &args.log);
        let summary = write_poses(
            args,
            &mut log,
            &config,
            truth.as_ref(),
            pose_header(noise.is_some()),
        )?;
        return report(&args.log, &summary);
    }
    let file = duckiebot_io::input::open(&args.log)?;
    let bar = crate::progress::bytes(
        file.metadata().map_or(0, |m| m.len()),
        args.log.display().to_string(),
    );
    let mut log = EncoderCsv::from_reader(bar.wrap_read(file), &args.log)?;
    let header = pose_header(noise.is_some());
    let summary = write_poses(args, &mut log, &config, truth.as_ref(), header)?;
    bar.finish_and_clear();
    report(&args.log, &summary)
}

/// Runs the job into an MCAP file: poses as foxglove.PoseInFrame on
/// /duckiebot/odometry and the encoder ticks beside them.
fn write_mcap(
    path: &Path,
    log: &Path,
    events: Vec<(f64, duckiebot::Wheel, i64)>,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<OdometrySummary, CliError> {
    let failed = |e: std::io::Error| OutputError::io(path, e);
    let mut out = duckiebot_io::mcapfile::McapPoses::create(path, "/duckiebot/odometry")?;
    for &(t, w, c) in &events {
        out.tick(t, w, c).map_err(failed)?;
    }
    let mut source = duckiebot_io::EventList::new(events, log);
    let summary = run_odometry(&mut source, &mut out, config, truth)?;
    out.commit()?;
    Ok(summary)
}

/// Runs the job from `log` into --out or standard output. Output goes
/// through a writer thread, so that writing overlaps the work.
fn write_poses(
    args: &OdometryArgs,
    log: &mut impl duckiebot_io::EncoderSource,
    config: &OdometryConfig,
    truth: Option<&Truth>,
    header: &str,
) -> Result<OdometrySummary, CliError> {
    let path = args.out.as_deref().unwrap_or(Path::new("-"));
    let failed = |e: std::io::Error| CliError::from(OutputError::io(path, e));
    let out = Output::create(path)?;
    let mut out = CsvOut::new(BackgroundWriter::new(out), header).map_err(failed)?;
    let summary = run_odometry(log, &mut out, config, truth).map_err(|e| match e {
        duckiebot_io::PipelineError::Output(e) => failed(e),
        e => e.into(),
    })?;
    out.finish()
        .and_then(BackgroundWriter::finish)
        .map_err(failed)?
        .commit()?;
    Ok(summary)
}

fn report(log: &Path, s: &OdometrySummary) -> Result<(), CliError> {
    let p = s.final_pose;
    crate::errln!(
        "{}: {} rows, {:.3} s to {:.3} s; final pose x = {:.4} m, y = {:.4} m, theta = {:.4} rad; distance {:.3} m",
        log.display(),
        s.rows,
        s.t_first,
        s.t_last,
        p.x,
        p.y,
        p.theta,
        s.distance
    )?;
    if let Some(e) = &s.error {
        if e.compared == 0 {
            crate::errln!("truth: no estimate falls inside the truth's time span")?;
        } else {
            crate::errln!(
                "truth: {} rows compared; final position error {:.2} mm, RMS {:.2} mm, max {:.2} mm",
                e.compared,
                e.final_error * 1e3,
                e.rms_error * 1e3,
                e.max_error * 1e3
            )?;
        }
    }
    Ok(())
}
