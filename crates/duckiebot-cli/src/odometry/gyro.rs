//! `duckiebot odometry LOG --imu IMU` (or `--gyro`): gyro-aided odometry.

use super::{Container, OdometryArgs};
use crate::{CliError, errln};
use duckiebot_io::logfile::{open_encoders, open_imu};
use duckiebot_io::pipeline::{FUSED_HEADER, GyroSummary, run_gyro_odometry};
use duckiebot_io::{OdometryConfig, Truth};
use std::path::Path;

/// Slip stretches listed one by one; the rest are counted.
const LISTED: usize = 20;

pub fn run(
    args: &OdometryArgs,
    imu_path: &Path,
    config: &OdometryConfig,
    compared: Option<(&Truth, &duckiebot_io::ClockOffset)>,
) -> Result<(), CliError> {
    let truth = compared.map(|(t, _)| t);
    let unit = args.topics.time_unit;
    let sel = args
        .topics
        .for_log(&args.log[0], args.truth.as_deref(), Some(imu_path));
    let fusion = args.fusion.unwrap_or(duckiebot::options::defaults::FUSION);
    let (mut log, mut warnings) =
        open_encoders(&args.log, &sel, unit, config.params.ticks_per_revolution)?;
    let (mut imu, more) = open_imu(imu_path, &args.topics.selection(), unit)?;
    // (The same bag read twice says the same things twice.)
    warnings.extend(
        more.into_iter()
            .filter(|w| !warnings.contains(w))
            .collect::<Vec<_>>(),
    );
    if args.method != duckiebot::PoseStep::Exact {
        warnings.push(format!(
            "--method {} is for wheel-only odometry: gyro-aided odometry steps along the fused heading by the exact chord",
            args.method
        ));
    }
    match args.container() {
        Some(Container::Mcap(_)) => warnings.push(
            "an MCAP output holds the poses and the ticks: the variances, the gyro's bias and the slip column are in the CSV output".into(),
        ),
        Some(Container::Bag(_)) => warnings.push(
            "a bag holds the poses, twists and covariances: the gyro's bias and the slip column are in the CSV output".into(),
        ),
        None => {}
    }
    crate::console::warnings(warnings)?;
    let (summary, gyro) = super::into_out(args, &mut log, config, FUSED_HEADER, |log, out| {
        run_gyro_odometry(log, &mut imu, out, config, fusion, truth)
    })?;
    crate::console::warnings(&gyro.warnings)?;
    super::report(&args.log[0], &summary, compared)?;
    report(&gyro, fusion)?;
    if args.json {
        let g = duckiebot_io::pipeline::GyroDocument {
            fusion,
            summary: &gyro,
        };
        super::document(&args.log[0], &summary, compared.map(|(_, o)| o), Some(g))?;
    }
    Ok(())
}

fn report(g: &GyroSummary, fusion: duckiebot::Fusion) -> Result<(), CliError> {
    errln!(
        "gyro ({}): {} IMU samples; bias at the end {:.5} ± {:.5} rad/s; {} slip stretch{} set aside",
        fusion,
        g.imu_samples,
        g.bias.0,
        g.bias.1,
        g.slips.len() as u64 + g.more_slips,
        if g.slips.len() as u64 + g.more_slips == 1 {
            ""
        } else {
            "es"
        }
    )?;
    for (a, b, turn) in g.slips.iter().take(LISTED) {
        errln!("  slip {a} s to {b} s: the wheels missed {turn:+.3} rad")?;
    }
    let rest = (g.slips.len() as u64 + g.more_slips).saturating_sub(LISTED as u64);
    if rest > 0 {
        errln!("  … and {rest} more (the `slip` column marks them all)")?;
    }
    Ok(())
}
