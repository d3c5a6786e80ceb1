//! UMBmark (Borenstein & Feng 1996; MODEL.md §9): the return errors of five
//! clockwise and five counter-clockwise runs of an L_s square give the
//! wheel-diameter ratio E_d and the wheelbase scale E_b.
//!
//! Convention (MODEL.md §9): each run starts at the origin heading along +x,
//! "cw" turns right at every corner, a return error is the true end
//! position (x, y) in that frame, m. With x_cw, x_ccw the centres of gravity
//! of the x errors: α = (x_cw + x_ccw)/(−4L_s), β = (x_cw − x_ccw)/(−4L_s)
//! (rad), R_c = (L_s/2)/sin(β/2), E_d = (R_c + b/2)/(R_c − b/2),
//! E_b = (π/2)/(π/2 − α); corrections c_l = 2/(E_d + 1), c_r = 2/(1/E_d + 1)
//! on the wheel radii, E_b on the baseline. The measure of systematic error
//! is E_max,syst = max(r_cw, r_ccw), r = √(x_cg² + y_cg²).
//!
//! Those closed forms are first order, and a Duckiebot's 0.1 m baseline
//! makes its errors large: 0.5 % between the wheels bends each 4 m leg by
//! 0.2 rad. So the estimate solves the square's geometry exactly: each leg
//! an arc of length L_s turning by β (the curvature of E_d), each corner a
//! turn of ±(π/2)(1 + ε) (ε from E_b), the four centre-of-gravity
//! coordinates matched by Gauss–Newton from the first-order values. Then
//! E_d = (1 + βb/(2L_s))/(1 − βb/(2L_s)) (the same relation as above, with
//! R_c = L_s/β) and E_b = 1/(1 + ε). The first-order values are reported
//! in the notes. UMBmark sees the wheel ratio and the baseline relative to
//! the mean wheel radius; the mean radius itself is kept.

use super::{Calibration, CalibrationError, Estimate, Param};
use crate::options::{Opt, Remedy};
use crate::params::RobotParams;
use std::f64::consts::FRAC_PI_2;

/// One run's return error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReturnError {
    /// Clockwise (true) or counter-clockwise.
    pub clockwise: bool,
    /// m.
    pub x: f64,
    /// m.
    pub y: f64,
}

/// A point (x, y), m.
pub type Point = (f64, f64);

/// Centres of gravity of the cw and ccw runs.
pub fn centres(errors: &[ReturnError]) -> Result<(Point, Point), CalibrationError> {
    let cg = |cw: bool| {
        let runs: Vec<&ReturnError> = errors.iter().filter(|e| e.clockwise == cw).collect();
        let n = runs.len() as f64;
        (
            runs.len(),
            (
                runs.iter().map(|e| e.x).sum::<f64>() / n,
                runs.iter().map(|e| e.y).sum::<f64>() / n,
            ),
        )
    };
    let ((n_cw, cw), (n_ccw, ccw)) = (cg(true), cg(false));
    if n_cw == 0 || n_ccw == 0 {
        return Err(CalibrationError::TooFew {
            what: if n_cw == 0 {
                "clockwise runs"
            } else {
                "counter-clockwise runs"
            },
            got: 0,
            needed: 1,
        });
    }
    Ok((cw, ccw))
}

/// E_max,syst of a set of runs, m.
pub fn e_max(errors: &[ReturnError]) -> Result<f64, CalibrationError> {
    let (cw, ccw) = centres(errors)?;
    Ok(cw.0.hypot(cw.1).max(ccw.0.hypot(ccw.1)))
}

/// End position of an ideal UMBmark run: four legs, each an arc of length
/// `side` turning by `leg_turn`, with turns of `sign`·(π/2)(1 + `excess`)
/// between them (none after the last).
pub fn square_end(side: f64, leg_turn: f64, excess: f64, sign: f64) -> (f64, f64) {
    let mut q = crate::Pose2::default();
    for k in 0..4 {
        q = crate::PoseStep::Exact.apply(q, side, leg_turn);
        if k < 3 {
            q.theta += sign * FRAC_PI_2 * (1.0 + excess);
        }
    }
    (q.x, q.y)
}

/// (β, ε) whose ideal squares end at the measured centres of gravity:
/// Gauss–Newton on the four coordinates, starting from the first-order
/// E_d, E_b.
fn solve_square(
    side: f64,
    cw: Point,
    ccw: Point,
    e_d: f64,
    e_b: f64,
    b: f64,
) -> Result<(f64, f64, f64), CalibrationError> {
    let residual = |p: [f64; 2]| {
        let a = square_end(side, p[0], p[1], -1.0);
        let c = square_end(side, p[0], p[1], 1.0);
        [a.0 - cw.0, a.1 - cw.1, c.0 - ccw.0, c.1 - ccw.1]
    };
    // First-order start: β from E_d, ε from E_b.
    let mut p = [2.0 * side / b * (e_d - 1.0) / (e_d + 1.0), 1.0 / e_b - 1.0];
    for _ in 0..50 {
        let r = residual(p);
        let h = 1e-7;
        let mut jac = nalgebra::Matrix4x2::zeros();
        for j in 0..2 {
            let mut q = p;
            q[j] += h;
            let rq = residual(q);
            for i in 0..4 {
                jac[(i, j)] = (rq[i] - r[i]) / h;
            }
        }
        let rv = nalgebra::Vector4::from(r);
        let Some(step) = (jac.transpose() * jac)
            .try_inverse()
            .map(|m| m * jac.transpose() * rv)
        else {
            return Err(CalibrationError::Unobservable {
                remedies: Vec::new(),
                what: "E_d and E_b",
                why: "the clockwise and counter-clockwise errors do not separate them".into(),
            });
        };
        p = [p[0] - step[0], p[1] - step[1]];
        if step.norm() < 1e-13 {
            break;
        }
    }
    // What the square model cannot explain: the E_max,syst it predicts after.
    let r = residual(p);
    Ok((p[0], p[1], r[0].hypot(r[1]).max(r[2].hypot(r[3]))))
}

/// A UMBmark square's side, m: 0.3 to 20 m (Borenstein's is 4 m; a
/// Duckietown floor holds 0.5 m to a few), said when it looks like
/// centimetres.
pub fn check_side(side: f64) -> Result<(), CalibrationError> {
    Opt::Side.check(side)?;
    if !(side.is_finite() && side > 0.0) {
        return Err(CalibrationError::inconsistent(
            format!(
                "the side must be a positive length, got {}",
                crate::Shown(side)
            ),
            &[Remedy::Check(Opt::Side)],
        ));
    }
    // Borenstein's square is 4 m; a Duckietown floor holds 0.5 m to a few.
    if !(0.3..=20.0).contains(&side) {
        return Err(CalibrationError::inconsistent(
            format!(
                "a square of side {} m is not a UMBmark square (0.3 to 20 m; Borenstein's is 4 m){}",
                crate::Shown(side),
                if side > 20.0 && (0.3..=20.0).contains(&(side / 100.0)) {
                    ": the side looks like centimetres (metres are expected)"
                } else {
                    ""
                }
            ),
            &[Remedy::Check(Opt::Side)],
        ));
    }
    Ok(())
}

/// Calibrates `nominal` from the return errors of squares of side `side` (m).
pub fn calibrate(
    nominal: &RobotParams,
    errors: &[ReturnError],
    side: f64,
) -> Result<Calibration, CalibrationError> {
    check_side(side)?;
    let (cw, ccw) = centres(errors)?;
    let alpha = (cw.0 + ccw.0) / (-4.0 * side);
    let beta = (cw.0 - ccw.0) / (-4.0 * side);
    let b = nominal.baseline();
    let first_e_d = if beta.abs() < 1e-12 {
        1.0
    } else {
        let r_c = (side / 2.0) / (beta / 2.0).sin();
        (r_c + b / 2.0) / (r_c - b / 2.0)
    };
    let first_e_b = FRAC_PI_2 / (FRAC_PI_2 - alpha);
    let (leg_turn, turn_excess, misfit) = solve_square(side, cw, ccw, first_e_d, first_e_b, b)?;
    let k = leg_turn * b / (2.0 * side);
    let e_d = (1.0 + k) / (1.0 - k);
    let e_b = 1.0 / (1.0 + turn_excess);
    if !(e_d > 0.0 && e_b > 0.0 && e_d.is_finite() && e_b.is_finite()) {
        return Err(CalibrationError::inconsistent(
            "the return errors are too large for a UMBmark correction",
            &[],
        ));
    }
    let (c_l, c_r) = (2.0 / (e_d + 1.0), 2.0 / (1.0 / e_d + 1.0));
    let mut params = nominal.clone();
    params.wheel_radius_left *= c_l;
    params.wheel_radius_right *= c_r;
    params.half_axle *= e_b;
    params.kinematics = params.whole_kinematics(nominal);
    for (what, v, n) in [
        (
            "wheel_radius_left",
            params.wheel_radius_left,
            nominal.wheel_radius_left,
        ),
        (
            "wheel_radius_right",
            params.wheel_radius_right,
            nominal.wheel_radius_right,
        ),
        ("baseline", params.baseline(), nominal.baseline()),
    ] {
        super::plausible(
            what,
            v,
            n,
            1.3,
            &[],
        )
        .map_err(|e| match e {
            CalibrationError::Implausible { what, value, low, high, .. } => CalibrationError::Implausible {
                what,
                value,
                low,
                high,
                why: "the return errors are too large for this square: check they are in metres (cw/ccw, the true end point) and that the side is the square's in metres",
                remedies: &[Remedy::Check(Opt::Side)],
            },
            e => e,
        })?;
    }
    super::loadable(&params)?;
    let before = cw.0.hypot(cw.1).max(ccw.0.hypot(ccw.1));
    let mut notes = vec![format!(
        "centres of gravity: cw ({:+.4}, {:+.4}) m, ccw ({:+.4}, {:+.4}) m; first-order α = {:+.5} rad, β = {:+.5} rad, E_d = {:.5}, E_b = {:.5}",
        cw.0, cw.1, ccw.0, ccw.1, alpha, beta, first_e_d, first_e_b
    )];
    if before > 0.25 * side {
        notes.push(format!(
            "the return errors are {:.0} % of the side: far beyond the small errors UMBmark assumes, so one round corrects only part of them; run the squares again with the corrected robot and calibrate once more (or start from two-step or least squares)",
            100.0 * before / side
        ));
    }
    if misfit > 0.5 * before {
        notes.push(format!(
            "the corrected robot explains little of the return errors ({misfit:.3} m of {before:.3} m are left): they are not mostly the systematic errors UMBmark corrects; check cw/ccw and that (x, y) is each run's true end point"
        ));
    }
    Ok(Calibration {
        method: "umbmark",
        estimates: vec![
            Estimate {
                param: Param::Ed,
                value: e_d,
                stderr: None,
                unit: "1",
            },
            Estimate {
                param: Param::Eb,
                value: e_b,
                stderr: None,
                unit: "1",
            },
            Estimate {
                param: Param::WheelRadiusLeft,
                value: params.wheel_radius_left,
                stderr: None,
                unit: "m",
            },
            Estimate {
                param: Param::WheelRadiusRight,
                value: params.wheel_radius_right,
                stderr: None,
                unit: "m",
            },
            Estimate {
                param: Param::Baseline,
                value: params.baseline(),
                stderr: None,
                unit: "m",
            },
        ],
        residual: Some((before, misfit)),
        residual_unit: "E_max,syst (after: what the square model leaves unexplained), m",
        params,
        notes,
        set_aside: Vec::new(),
    })
}

/// Why [`simulate_runs`] gave no return errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunsError {
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::SimError),
    /// A square was not driven: the true robot's travel is far from what
    /// its odometry counted (a wheel radius or baseline far off), or it
    /// never finished.
    #[error(
        "the {} square was not driven: the robot travelled {travelled:.2} m where its odometry counted {counted:.2} m{}; its true geometry is too far from what it believes for UMBmark",
        if *clockwise { "clockwise" } else { "counter-clockwise" },
        if *finished { "" } else { ", and it never finished" }
    )]
    NotDriven {
        /// Which way.
        clockwise: bool,
        /// The true travel, m.
        travelled: f64,
        /// What the odometry counted, m.
        counted: f64,
        /// Whether the driver reached its last corner.
        finished: bool,
    },
}

/// How [`simulate_runs`] drives its squares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunsOptions {
    /// Runs each way.
    pub runs: usize,
    /// The square's side, m (UMBmark's 4 m by default).
    pub side: f64,
    /// The true robot's imperfections beyond its geometry: its slip, and
    /// the random slip that makes runs differ as real ones do.
    pub flaws: crate::sim::Imperfections,
    /// The seed of the random slip (each run draws its own from it).
    pub seed: u64,
}

impl Default for RunsOptions {
    /// Five 4 m squares each way; a random slip of σ 0.005 per 10 ms step
    /// (runs that differ by a few centimetres, as on a real floor); seed 1.
    fn default() -> Self {
        Self {
            runs: 5,
            side: crate::sim::scenario::SQUARE_SIDE,
            flaws: crate::sim::Imperfections {
                slip_noise: 0.005,
                ..Default::default()
            },
            seed: 1,
        }
    }
}

impl RunsOptions {
    /// The side and the imperfections within what they take (the number
    /// of runs is the caller's to bound).
    pub fn validate(&self) -> Result<(), CalibrationError> {
        check_side(self.side)?;
        Ok(self.flaws.validate()?)
    }
}

/// Drives UMBmark squares in simulation, as the procedure is done on a real
/// robot: the kinematic model with the `truth` robot and `opt`'s
/// imperfections, steered by a controller that sees only its dead
/// reckoning with the `believed` parameters (from the true wheel angles,
/// so the errors are the systematic ones UMBmark measures, and the random
/// slip's scatter). Returns `opt.runs` clockwise and `opt.runs`
/// counter-clockwise return errors; refuses a square the robot did not
/// drive ([`RunsError::NotDriven`]).
pub fn simulate_runs(
    truth: &RobotParams,
    believed: &RobotParams,
    opt: &RunsOptions,
) -> Result<Vec<ReturnError>, RunsError> {
    use crate::integrate::{Integrator, PoseStep};
    use crate::sim::{ModelKind, Scenario, Simulator};
    let mut out = Vec::new();
    for clockwise in [true, false] {
        for run in 0..opt.runs {
            let scenario = if clockwise {
                Scenario::SquareCw
            } else {
                Scenario::SquareCcw
            };
            // Each run its own draw of the slip.
            let seed = opt
                .seed
                .wrapping_mul(1000)
                .wrapping_add(2 * run as u64 + clockwise as u64);
            let mut sim = Simulator::new(
                truth,
                ModelKind::Kinematic,
                Integrator::Euler,
                opt.flaws,
                seed,
            )?;
            let mut driver = scenario.driver().with_side(opt.side);
            let mut estimate = crate::Pose2::default();
            let (mut travelled, mut believed_travel) = (0.0, 0.0);
            let dt = 0.01;
            let steps = (Scenario::square_time(opt.side) / dt).round() as usize;
            for _ in 0..steps {
                let c = driver.command(sim.time(), &estimate);
                sim.command(c)?;
                let before = sim.wheel_angles();
                sim.step(dt)?;
                let after = sim.wheel_angles();
                let (dl, dr) = (
                    believed.wheel_radius_left * (after[0] - before[0]),
                    believed.wheel_radius_right * (after[1] - before[1]),
                );
                estimate = PoseStep::Exact.apply(
                    estimate,
                    0.5 * (dl + dr),
                    (dr - dl) / believed.baseline(),
                );
                believed_travel += (0.5 * (dl + dr)).abs();
                let (rl, rr) = (truth.wheel_radius_left, truth.wheel_radius_right);
                travelled +=
                    (0.5 * (rl * (after[0] - before[0]) + rr * (after[1] - before[1]))).abs();
                if driver.done() {
                    break;
                }
            }
            // A square the robot did not drive (it travelled far from what
            // its odometry counted, or never finished) has no return error.
            let ratio = travelled / believed_travel;
            if !driver.done() || !(0.8..=1.25).contains(&ratio) {
                return Err(RunsError::NotDriven {
                    clockwise,
                    travelled,
                    counted: believed_travel,
                    finished: driver.done(),
                });
            }
            let p = sim.sample().pose;
            out.push(ReturnError {
                clockwise,
                x: p.x,
                y: p.y,
            });
        }
    }
    Ok(out)
}
