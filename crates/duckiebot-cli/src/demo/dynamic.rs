//! The demo's dynamic model: the whole chain from duty cycles to pose, and
//! encoder odometry against its truth.

use super::{seconds, write_events};
use crate::plot::{Series, trajectories};
use crate::{CliError, outln};
use duckiebot::{
    Direction, EncoderLog, Imperfections, Integrator, ModelKind, Pairing, PoseStep, RobotParams,
    Scenario, simulate_scenario, track_error,
};
use duckiebot_io::FileSet;
use duckiebot_io::simout::{TRUTH_HEADER, truth_row};

/// The whole chain on the dynamic model: duty cycles → motor voltage →
/// current → wheel torque → chassis → pose, the encoders it drives, and
/// their odometry against the truth.
/// The dynamic model's runs; the square's pictures (single-channel
/// encoders fail there, quadrature ones do not: the interesting case) and
/// the table's rows.
pub(super) fn chain(
    params: &RobotParams,
    set: &mut FileSet,
) -> Result<(String, Vec<Vec<String>>), CliError> {
    let mut rows = Vec::new();
    let mut page_svgs = String::new();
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
        let est = super::reckon(params, PoseStep::Exact, Pairing::Interpolate, &rec.events)?;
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
            e.rms_error * 1e3,
            e.max_error * 1e3
        )?;
        rows.push(vec![
            scenario.name().to_string(),
            encoders.to_string(),
            format!("{:.2}", rec.distance()),
            format!("{:.2}", e.final_error * 1e3),
            format!("{:.2}", e.rms_error * 1e3),
            format!("{:.2}", e.max_error * 1e3),
        ]);
        let dir = match direction {
            Direction::LastCommand => format!("dynamic/{}", scenario.name()),
            Direction::Quadrature => format!("dynamic/{}-quadrature", scenario.name()),
        };
        write_events(set, &dir, &rec.events)?;
        set.csv(&format!("{dir}/truth.csv"), TRUTH_HEADER, |w| {
            for x in &rec.truth {
                truth_row(w, seconds(x.t), x)?;
            }
            Ok(())
        })?;
        let paths = [
            Series::truth(
                "truth (dynamic model)",
                rec.truth.iter().map(|x| (x.pose.x, x.pose.y)).collect(),
            ),
            Series::nth(
                0,
                "encoder odometry",
                est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
            ),
        ];
        let title = format!("{scenario} on the dynamic model, {encoders} encoders");
        let svg = trajectories(&title, &paths)
            .map_err(|e| CliError::failure(anyhow::anyhow!("plotting: {e}")))?;
        set.add(&format!("{dir}/trajectory.svg"), svg.as_bytes())?;
        if scenario == Scenario::SquareCcw {
            page_svgs += &svg;
        }
    }
    outln!(
        "(Single-channel encoders count by the sign of the last command: a wheel still coasting forward after a reversal is counted backwards.)"
    )?;
    Ok((page_svgs, rows))
}
