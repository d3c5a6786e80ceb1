//! The demo's calibration loop: an imperfect robot, its odometry before
//! and after UMBmark and least squares, and the report.

use crate::plot::{Series, trajectories};
use crate::{CliError, outln};
use duckiebot::{
    EncoderLog, Imperfections, Integrator, ModelKind, Pairing, PoseStep, RobotParams, Scenario,
    simulate_scenario, track_error,
};

/// Closes the loop: an imperfect robot drives UMBmark squares, its
/// odometry drifts, it is calibrated (UMBmark, and least squares on a
/// figure-eight with ground truth), and the corrected odometry is shown
/// against the truth. Returns the page, `report.html`.
pub(super) fn run(
    believed: &RobotParams,
    chain_svg: &str,
    methods: &[Vec<String>],
    dynamic: &[Vec<String>],
) -> Result<String, CliError> {
    use duckiebot::calibration::{WheelAngles, least_squares, umbmark};
    use duckiebot::truth::Trajectory;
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
    let before = umbmark::simulate_runs(&truth, believed, &umbmark::RunsOptions::default())
        .map_err(|e| fail("UMBmark runs", e.to_string()))?;
    let umb =
        umbmark::calibrate(believed, &before, 4.0).map_err(|e| fail("UMBmark", e.to_string()))?;
    let after = umbmark::simulate_runs(&truth, &umb.params, &umbmark::RunsOptions::default())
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
    let track = Trajectory::from_samples(&rec.truth, false);
    // The simulator's truth: the axle midpoint, on the encoders' clock.
    let known = least_squares::Options {
        offset: Some(0.0),
        marker: Some((0.0, 0.0)),
        ..least_squares::Options::default()
    };
    let ls = least_squares::calibrate(believed, &angles, &track, &known)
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
    let mut paths = vec![Series::truth(
        "truth",
        rec.truth.iter().map(|x| (x.pose.x, x.pose.y)).collect(),
    )];
    for (k, (label, p)) in [
        ("nominal parameters", believed),
        ("after UMBmark", &umb.params),
        ("after least squares", &ls.params),
    ]
    .into_iter()
    .enumerate()
    {
        let est = super::reckon(p, PoseStep::Exact, Pairing::Interpolate, &rec.events)?;
        let e = track_error(&rec, &est);
        let (last, rms) = (e.final_error, e.rms_error);
        outln!(
            "  odometry on the square with {label:<20} final {:>7.1} mm, RMS {:>7.1} mm",
            last * 1e3,
            rms * 1e3
        )?;
        rows.push((label, last, rms));
        paths.push(Series::nth(
            k,
            label,
            est.iter().map(|s| (s.pose.x, s.pose.y)).collect(),
        ));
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
        methods,
        dynamic,
    }
    .html();
    Ok(html)
}
