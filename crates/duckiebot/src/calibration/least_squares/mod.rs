//! Least squares from an encoder log and ground truth (MODEL.md §9.2, §9.6;
//! after Antonelli, Chiaverini & Fusco 2005 and Censi et al. 2013), window by
//! window, built for real motion-capture logs.
//!
//! The log is cut into windows by motion (each closes once the robot has
//! travelled `travel` metres or turned `turn` radians, at most `max_window`
//! seconds), their ends placed where the truth's heading can be trusted. In
//! window j the odometry of the robot x = (R_l, R_r, 2L) gives the pose
//! change (Δx, Δy, Δθ) in the window's start frame; the truth gives a
//! tracked point P's positions q and headings h at both ends. P is the axle
//! midpoint A moved by (p_x, p_y) in the body frame, and the truth's clock
//! runs τ ahead of the encoders'. The residuals are
//!
//! - heading: wrap(h_e − h_s − Δθ) / σ_h (wrapped after the odometry's
//!   turn is taken off, so a window may turn any amount without aliasing);
//! - displacement: R(−h_s)(q_e − q_s) − [(Δx, Δy) + (R(Δθ) − I)(p_x, p_y)],
//!   over σ_d;
//!
//! plus a weak prior from the nominal robot (radii ± 5 %, baseline ± 3 %,
//! marker ± 10 cm), which settles what a weakly exciting log leaves open
//! and is negligible otherwise. Without a heading in the truth, h is the
//! direction of P's velocity (a kernel-weighted line fit to its positions
//! over ±80 ms) less its angle in the body frame, atan2(p_x ω, v − p_y ω)
//! with v, ω from the wheels: only where P moves fast enough for the
//! direction to be meaningful.
//!
//! Phase A fits (x, p, τ) together by Levenberg–Marquardt from the nominal
//! robot, no offset, and τ from cross-correlating the speeds: first with
//! τ held and Huber's weights on each window, so that no slip skews it,
//! then plainly. σ_h and σ_d are each group's robust spread of residuals,
//! re-estimated after every fit, so that neither can be bought with a wrong
//! asymmetry; windows whose heading residual exceeds `reject_sigma` robust
//! σ are set aside with their same-signed neighbours and named (slip),
//! re-decided after every fit. Phase B, for a truth without headings,
//! fits the kept windows' displacements chained along the odometry's own
//! headings (MODEL.md §9.2), so the noisy tangent no longer enters. The
//! covariance is s²(JᵀJ)⁻¹ at the solution, s² the weighted residuals'
//! variance.

use super::{Calibration, CalibrationError, Estimate, Param, WheelAngles, robust_sigma};
use crate::options::{Allowed, Opt, OptionError, Remedy, defaults};
use crate::params::RobotParams;
use crate::truth::Trajectory;
use crate::wrap_angle;
use nalgebra::{DMatrix, DVector, Dyn, Owned};

mod fit;
mod report;
mod windows;

use fit::Solved;
pub use report::SetAside;
use report::report;
use windows::{Truth, Unknowns, Window, window_odometry, window_residual, windows};

/// Options of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Truth clock − encoder clock, s: `None` estimates it (the default:
    /// two computers' clocks never agree), searching ±`max_offset`.
    pub offset: Option<f64>,
    /// Search range of the offset, s.
    pub max_offset: f64,
    /// The tracked point in the body frame (forward, left), m: `None`
    /// estimates it.
    pub marker: Option<(f64, f64)>,
    /// A window closes once the robot has travelled this far, m…
    pub travel: f64,
    /// … or turned this much, rad …
    pub turn: f64,
    /// … or lasted this long, s.
    pub max_window: f64,
    /// Set aside windows whose heading residual exceeds this many robust σ.
    pub reject_sigma: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            offset: None,
            max_offset: defaults::MAX_OFFSET,
            marker: None,
            travel: defaults::TRAVEL,
            turn: defaults::TURN,
            max_window: defaults::MAX_WINDOW,
            reject_sigma: 4.0,
        }
    }
}

impl Options {
    /// Each option within what it takes ([`Opt::range`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        Opt::TimeOffset.check_opt(self.offset)?;
        Opt::MaxOffset.check(self.max_offset)?;
        Opt::Travel.check(self.travel)?;
        Opt::Turn.check(self.turn)?;
        Opt::MaxWindow.check(self.max_window)?;
        if let Some((x, y)) = self.marker
            && !(x.is_finite() && y.is_finite() && x.hypot(y) <= 1.0)
        {
            return Err(OptionError::new(
                Opt::Marker,
                format!("({}, {}) m", crate::Shown(x), crate::Shown(y)),
                Allowed::Words("a point (forward, left) within 1 m of the axle midpoint"),
            ));
        }
        Ok(())
    }
}

/// The widest search for the clock offset, s.
pub const MAX_OFFSET: f64 = crate::options::limits::MAX_OFFSET;
/// The shortest window: 10 ms, a third of an encoder period at 30 Hz.
pub const MIN_WINDOW: f64 = crate::options::limits::MIN_WINDOW;
/// The most windows one fit takes.
pub const MAX_WINDOWS: usize = 1_000_000;
/// The longest log one fit takes, s: [`MAX_WINDOWS`] window ends on the
/// 20 ms grid (5.6 h).
pub const MAX_SPAN: f64 = MAX_WINDOWS as f64 * GRID;
/// Half-width of the kernel that fits P's velocity, s.
const KERNEL: f64 = 0.08;
/// Spacing of the instants a window may end at, s.
const GRID: f64 = 0.02;
/// The slowest a tracked point may move for its path's direction to give a
/// heading, m/s.
const MIN_TANGENT_SPEED: f64 = 0.03;
/// Huber's constant for phase A's first fits, in σ.
const HUBER: f64 = 2.0;
/// The longest chain of windows phase B aligns as one, s.
const CHAIN: f64 = 10.0;
/// The prior's relative spread of each radius and of the baseline, and of
/// the marker offset (m).
const PRIOR: (f64, f64, f64) = (0.05, 0.03, 0.1);

/// The truth's clock less the encoders' (s), by cross-correlation of the
/// wheels' rim speed with the tracked point's speed on a 20 ms grid over
/// ±`max` s, the peak placed between the grid's lags by the parabola
/// through it and its neighbours (MODEL.md §9.2): the start of the fit,
/// which refines it; alone, what every comparison with a truth uses. A
/// peak at the search's edge is refused: the clocks may lie further apart.
pub fn correlate_offset(
    angles: &WheelAngles,
    truth: &Trajectory,
    params: &RobotParams,
    max: f64,
) -> Result<f64, CalibrationError> {
    let (Some(&a0), Some(&a1), Some((t0, t1))) = (angles.t.first(), angles.t.last(), truth.span())
    else {
        return Err(CalibrationError::TooFew {
            what: "samples",
            got: 0,
            needed: 2,
        });
    };
    Opt::MaxOffset.check(max)?;
    let g = GRID;
    // Bounded before the work (the speeds are held on the grid).
    let span = (a1 - a0).max(t1 - t0);
    check_offset_search(span, max)?;
    if span / g > 1e8 {
        return Err(too_much_search(span, max));
    }
    let r = 0.5 * (params.wheel_radius_left + params.wheel_radius_right);
    // The wheels' rim speeds, both counted whichever way they turn: the
    // speed of a point about as far from the axle midpoint as a wheel, so
    // that turns in place, where a tracked point off the midpoint moves and
    // the midpoint does not, correlate too.
    let speed_enc = |t: f64| {
        let (la, ra) = angles.at(t - g / 2.0);
        let (lb, rb) = angles.at(t + g / 2.0);
        r * 0.5 * ((lb - la).abs() + (rb - ra).abs()) / g
    };
    let speed_truth = |t: f64| -> Option<f64> {
        let (x0, y0) = truth.position(t - g / 2.0)?;
        let (x1, y1) = truth.position(t + g / 2.0)?;
        Some((x1 - x0).hypot(y1 - y0) / g)
    };
    // Both speeds on one lattice a0 + k·g, so a lag of k steps is an index
    // shift: the truth's speed is sampled once, over the lags' reach too.
    let steps = (max / g).round() as i64;
    let n_enc = ((a1 - a0) / g) as i64;
    let enc: Vec<f64> = (0..n_enc).map(|k| speed_enc(a0 + g * k as f64)).collect();
    let truth_grid: Vec<Option<f64>> = (-steps..n_enc + steps)
        .map(|k| speed_truth(a0 + g * k as f64))
        .collect();
    // The correlation at each lag (none where fewer than 50 samples meet).
    let scores: Vec<Option<f64>> = (-steps..=steps)
        .map(|lag| {
            let (mut n, mut se, mut sv, mut sev, mut see, mut svv) =
                (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
            for (k, &e) in enc.iter().enumerate() {
                if let Some(v) = truth_grid[(k as i64 + lag + steps) as usize] {
                    n += 1;
                    se += e;
                    sv += v;
                    sev += e * v;
                    see += e * e;
                    svv += v * v;
                }
            }
            (n >= 50).then(|| {
                let nf = n as f64;
                let cov = sev - se * sv / nf;
                let (ve, vv) = (see - se * se / nf, svv - sv * sv / nf);
                cov / (ve * vv).sqrt().max(1e-300)
            })
        })
        .collect();
    let mut best = (f64::NEG_INFINITY, 0.0);
    let mut at = 0;
    for (i, s) in scores.iter().enumerate() {
        if let Some(s) = *s
            && s > best.0
        {
            best = (s, (i as i64 - steps) as f64 * g);
            at = i;
        }
    }
    if !best.0.is_finite() {
        return Err(CalibrationError::NoOverlap {
            offset: 0.0,
            truth_start: t0,
            truth_end: t1,
            log_start: a0,
            log_end: a1,
            hint: ", with any clock offset within the search range",
            remedies: &[Remedy::Raise(Opt::MaxOffset)],
        });
    }
    if best.0 < 0.5 {
        return Err(CalibrationError::Unobservable {
            what: "the clock offset",
            why: format!(
                "no offset within ±{} s makes the wheels' and the truth's speeds agree (the best, {:+.2} s, correlates {:.2}; a run at nearly constant speed, or a truth that does not move, shows none)",
                crate::Shown(max),
                best.1,
                best.0
            ),
            remedies: vec![Remedy::Give(Opt::TimeOffset), Remedy::Raise(Opt::MaxOffset)],
        });
    }
    // A peak at the search's edge is no peak: the clocks may be further
    // apart than the search reaches.
    let (before, after) = (
        at.checked_sub(1).and_then(|i| scores[i]),
        scores.get(at + 1).copied().flatten(),
    );
    let (Some(s0), Some(s2)) = (before, after) else {
        return Err(CalibrationError::Unobservable {
            what: "the clock offset",
            why: format!(
                "the wheels' and the truth's speeds agree best at {:+.2} s, the edge of the search (±{} s): the clocks may be further apart",
                best.1,
                crate::Shown(max)
            ),
            remedies: vec![Remedy::Give(Opt::TimeOffset), Remedy::Raise(Opt::MaxOffset)],
        });
    };
    // Between the grid's lags: the vertex of the parabola through the peak
    // and its neighbours.
    let curvature = s0 - 2.0 * best.0 + s2;
    let shift = if curvature < 0.0 {
        (0.5 * (s0 - s2) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Ok(best.1 + shift * g)
}

/// Refuses an offset search over `span` s within ±`max` s beyond 4·10⁸
/// steps (lags × 20 ms samples of the log).
fn check_offset_search(span: f64, max: f64) -> Result<(), CalibrationError> {
    if (2.0 * max / GRID) * (span / GRID) > 4e8 {
        return Err(too_much_search(span, max));
    }
    Ok(())
}

fn too_much_search(span: f64, max: f64) -> CalibrationError {
    CalibrationError::TooMuchWork {
        why: format!(
            "searching ±{} s for the clock offset over a log of {span:.0} s is too much work",
            crate::Shown(max)
        ),
        remedies: vec![Remedy::Give(Opt::TimeOffset), Remedy::Lower(Opt::MaxOffset)],
    }
}

/// Calibrates R_l, R_r and 2L of `nominal` (and the marker offset and the
/// clock offset, unless given) from `angles` and `truth`.
pub fn calibrate(
    nominal: &RobotParams,
    angles: &WheelAngles,
    truth: &Trajectory,
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    check_sizes(angles, truth, opt)?;
    let start_offset = match opt.offset {
        Some(o) => o,
        None => correlate_offset(angles, truth, nominal, opt.max_offset)?,
    };
    check_overlap(angles, truth, start_offset, opt)?;
    let view = Truth::new(truth);
    let rate_noise = std::f64::consts::TAU
        / f64::from(nominal.ticks_per_revolution)
        / 6f64.sqrt()
        / (2.0 * KERNEL);
    let free = Free {
        marker: opt.marker.is_none(),
        offset: opt.offset.is_none(),
    };
    let start = |offset| Unknowns {
        r_l: nominal.wheel_radius_left,
        r_r: nominal.wheel_radius_right,
        b: nominal.baseline(),
        marker: opt.marker.unwrap_or((0.0, 0.0)),
        offset,
    };
    let offset = start_offset;
    let ws = windows(angles, &view, nominal, offset, opt);
    check_windows(&ws, angles, nominal)?;
    check_truth_moves(&view, &ws, nominal, offset)?;
    let fit = Fit {
        truth: &view,
        windows: &ws,
        nominal: start(offset),
        free,
        rate_noise,
    };
    let solved = fit.solve(opt)?;
    report(nominal, &fit, &solved, opt)
}

/// Which of the marker and the clock offset are fitted.
#[derive(Debug, Clone, Copy)]
struct Free {
    marker: bool,
    offset: bool,
}

/// The fit over a log's windows.
#[derive(Clone, Copy)]
struct Fit<'a> {
    truth: &'a Truth<'a>,
    windows: &'a [Window],
    /// The nominal robot and the starting marker and offset (the prior's
    /// centre).
    nominal: Unknowns,
    free: Free,
    /// The noise of a wheel rate at a window end, rad/s: a tick's
    /// quantisation at both ends of the kernel, α/√6 over 2·[`KERNEL`].
    rate_noise: f64,
}

/// Refuses logs too short for a fit and windows out of bounds, before the
/// work.
fn check_sizes(
    angles: &WheelAngles,
    truth: &Trajectory,
    opt: &Options,
) -> Result<(), CalibrationError> {
    if angles.len() < 10 {
        return Err(CalibrationError::TooFew {
            what: "encoder samples",
            got: angles.len(),
            needed: 10,
        });
    }
    if truth.t.len() < 10 {
        return Err(CalibrationError::TooFew {
            what: "ground-truth samples",
            got: truth.t.len(),
            needed: 10,
        });
    }
    opt.validate()?;
    let (a0, a1) = (angles.t[0], angles.t[angles.len() - 1]);
    // Bounded before the work: the candidate window ends are a 20 ms grid,
    // and a window shorter than the encoders' own period holds no tick.
    let count = (a1 - a0) / GRID;
    if opt.offset.is_none() {
        check_offset_search(a1 - a0, opt.max_offset)?;
    }
    if count > MAX_WINDOWS as f64 {
        return Err(CalibrationError::TooMuchWork {
            why: format!(
                "a log of {:.0} s is too long for one fit: at most {:.0} s (cut it into parts)",
                a1 - a0,
                MAX_WINDOWS as f64 * GRID
            ),
            remedies: vec![],
        });
    }
    Ok(())
}

/// Refuses logs that do not overlap under `offset`.
fn check_overlap(
    angles: &WheelAngles,
    truth: &Trajectory,
    offset: f64,
    opt: &Options,
) -> Result<(), CalibrationError> {
    let (a0, a1) = (angles.t[0], angles.t[angles.len() - 1]);
    let (t0, t1) = truth.span().expect("checked non-empty");
    if t1 - offset <= a0 || t0 - offset >= a1 {
        return Err(CalibrationError::NoOverlap {
            offset,
            truth_start: t0 - offset,
            truth_end: t1 - offset,
            log_start: a0,
            log_end: a1,
            hint: if opt.offset.is_none() {
                ""
            } else {
                "; if the clocks differ, let the offset be estimated"
            },
            remedies: if opt.offset.is_none() {
                &[]
            } else {
                &[Remedy::Drop(Opt::TimeOffset)]
            },
        });
    }
    Ok(())
}

/// Refuses a truth that does not move with the wheels: over the windows its
/// travel must be within the bounds of [`crate::truth::check_scale`] of what
/// the nominal odometry says (a truth of another run, or in millimetres,
/// would otherwise give a confident wrong robot).
fn check_truth_moves(
    truth: &Truth,
    ws: &[Window],
    nominal: &RobotParams,
    offset: f64,
) -> Result<(), CalibrationError> {
    let u = Unknowns {
        r_l: nominal.wheel_radius_left,
        r_r: nominal.wheel_radius_right,
        b: nominal.baseline(),
        marker: (0.0, 0.0),
        offset,
    };
    let (mut wheels, mut moved) = (0.0, 0.0);
    for w in ws {
        let (dx, dy, _) = window_odometry(w, &u);
        wheels += dx.hypot(dy);
        if let (Some(a), Some(b)) = (truth.position(w.t0 + offset), truth.position(w.t1 + offset)) {
            moved += (b.0 - a.0).hypot(b.1 - a.1);
        }
    }
    crate::truth::check_scale(moved, wheels).map_err(|scale| CalibrationError::TruthScale {
        scale,
        truth: String::new(),
    })
}

/// Refuses too few windows, and runs that never turn.
fn check_windows(
    ws: &[Window],
    angles: &WheelAngles,
    nominal: &RobotParams,
) -> Result<(), CalibrationError> {
    if ws.len() < 4 {
        return Err(CalibrationError::TooFew {
            what: "windows with motion and truth",
            got: ws.len(),
            needed: 4,
        });
    }
    // Turning is what separates the baseline from the radii.
    let turning = ws
        .iter()
        .map(|w| {
            let (l0, r0) = angles.at(w.t0);
            let (l1, r1) = angles.at(w.t1);
            let (dl, dr) = (
                nominal.wheel_radius_left * (l1 - l0),
                nominal.wheel_radius_right * (r1 - r0),
            );
            (dr - dl).abs() / (dr.abs() + dl.abs()).max(1e-12)
        })
        .fold(0.0, f64::max);
    if turning < 0.02 {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the baseline",
            why: format!(
                "the run never turns (the wheels' travel differs by at most {:.1} % in any window): add a spin or curves",
                100.0 * turning
            ),
        });
    }
    Ok(())
}
