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

use super::{
    Calibration, CalibrationError, Estimate, Param, TruthTrack, WheelAngles, robust_sigma,
};
use crate::params::RobotParams;
use crate::wrap_angle;
use nalgebra::{DMatrix, DVector, Dyn, Owned};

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
            max_offset: 2.0,
            marker: None,
            travel: 0.15,
            turn: 0.5,
            max_window: 3.0,
            reject_sigma: 4.0,
        }
    }
}

/// The shortest window: 10 ms, a third of an encoder period at 30 Hz.
pub const MIN_WINDOW: f64 = 0.01;
/// The most windows one fit takes.
pub const MAX_WINDOWS: usize = 1_000_000;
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

/// One window: its ends (encoder clock), the encoder samples inside, and
/// the wheel rates at its ends (rad/s, left and right).
#[derive(Debug, Clone)]
struct Window {
    t0: f64,
    t1: f64,
    /// The wheel angles (left, right; rad) from t0 through the encoder
    /// samples inside to t1.
    phi: Vec<(f64, f64)>,
    rates: [[f64; 2]; 2],
    /// How fast the tracked point moves at each end, m/s (1 when the truth
    /// has headings): its heading's noise goes as one over it.
    speed: [f64; 2],
}

/// The truth as the fit reads it.
struct Truth<'a> {
    track: &'a TruthTrack,
    /// The noise of one end heading times the tracked point's speed there
    /// (m/s; rad when the truth has headings), from the track's own
    /// jitter: its second differences' robust spread, through the kernel.
    noise: f64,
}

impl<'a> Truth<'a> {
    fn new(track: &'a TruthTrack) -> Self {
        let jitter = |v: &[f64]| {
            let d: Vec<f64> = v.windows(3).map(|w| w[2] - 2.0 * w[1] + w[0]).collect();
            robust_sigma(&d) / 6f64.sqrt()
        };
        let noise = match &track.theta {
            Some(th) => {
                let mut acc = th.first().copied().unwrap_or(0.0);
                let mut unwrapped = vec![acc];
                for w in th.windows(2) {
                    acc += wrap_angle(w[1] - w[0]);
                    unwrapped.push(acc);
                }
                jitter(&unwrapped)
            }
            None => {
                // A line fit's slope noise with the kernel's weights at the
                // track's median spacing.
                let mut dt: Vec<f64> = track.t.windows(2).map(|w| w[1] - w[0]).collect();
                dt.sort_by(f64::total_cmp);
                let step = dt.get(dt.len() / 2).copied().unwrap_or(0.01).max(1e-4);
                let (mut swd, mut sw2d) = (0.0, 0.0);
                let k = (KERNEL / step) as i64;
                for i in -k..=k {
                    let d = i as f64 * step;
                    let w = 1.0 - d.abs() / KERNEL;
                    swd += w * d * d;
                    sw2d += w * w * d * d;
                }
                let pos = 0.5 * (jitter(&track.x) + jitter(&track.y));
                pos * sw2d.sqrt() / swd.max(1e-300)
            }
        };
        Self {
            track,
            noise: noise.max(1e-6),
        }
    }

    fn position(&self, t: f64) -> Option<(f64, f64)> {
        self.track.position(t)
    }

    /// P's velocity at `t` (m/s): a line fitted to the positions within
    /// ±[`KERNEL`], weighted by a triangle (so it moves smoothly with `t`).
    fn velocity(&self, t: f64) -> Option<(f64, f64)> {
        let tr = &self.track;
        let i0 = tr.t.partition_point(|&s| s <= t - KERNEL);
        let i1 = tr.t.partition_point(|&s| s < t + KERNEL);
        if i1 < i0 + 3 || i0 == 0 || i1 >= tr.t.len() {
            return None;
        }
        let (mut sw, mut st, mut sx, mut sy) = (0.0, 0.0, 0.0, 0.0);
        for i in i0..i1 {
            let w = 1.0 - (tr.t[i] - t).abs() / KERNEL;
            sw += w;
            st += w * (tr.t[i] - t);
            sx += w * tr.x[i];
            sy += w * tr.y[i];
        }
        let (tm, xm, ym) = (st / sw, sx / sw, sy / sw);
        let (mut stt, mut stx, mut sty) = (0.0, 0.0, 0.0);
        for i in i0..i1 {
            let w = 1.0 - (tr.t[i] - t).abs() / KERNEL;
            let d = tr.t[i] - t - tm;
            stt += w * d * d;
            stx += w * d * (tr.x[i] - xm);
            sty += w * d * (tr.y[i] - ym);
        }
        (stt > 0.0).then(|| (stx / stt, sty / stt))
    }
}

/// The unknowns: the robot, the marker and the clock offset.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Unknowns {
    r_l: f64,
    r_r: f64,
    b: f64,
    marker: (f64, f64),
    offset: f64,
}

/// The odometry of a window with `u`'s robot: (Δx, Δy, Δθ) in its start
/// frame (MODEL.md §3, midpoint headings over the encoder samples).
fn window_odometry(w: &Window, u: &Unknowns) -> (f64, f64, f64) {
    let (mut x, mut y, mut th) = (0.0, 0.0, 0.0);
    let mut prev = w.phi[0];
    for &now in &w.phi[1..] {
        let (dl, dr) = (u.r_l * (now.0 - prev.0), u.r_r * (now.1 - prev.1));
        let dth = (dr - dl) / u.b;
        let (s, c) = (th + 0.5 * dth).sin_cos();
        let d = 0.5 * (dl + dr);
        x += d * c;
        y += d * s;
        th += dth;
        prev = now;
    }
    (x, y, th)
}

/// What the fit compares for one window with unknowns `u`: the heading
/// residual (rad) and the displacement residual in the start frame (m), or
/// `None` where the truth does not reach.
fn window_residual(truth: &Truth, w: &Window, u: &Unknowns) -> Option<(f64, [f64; 2])> {
    let (dx, dy, dth) = window_odometry(w, u);
    let heading = |t: f64, rates: [f64; 2]| -> Option<f64> {
        let t = t + u.offset;
        if truth.track.theta.is_some() {
            return truth.track.heading(t);
        }
        let (vx, vy) = truth.velocity(t)?;
        let v = 0.5 * (u.r_l * rates[0] + u.r_r * rates[1]);
        let omega = (u.r_r * rates[1] - u.r_l * rates[0]) / u.b;
        let (px, py) = u.marker;
        Some(vy.atan2(vx) - (px * omega).atan2(v - py * omega))
    };
    let h0 = heading(w.t0, w.rates[0])?;
    let h1 = heading(w.t1, w.rates[1])?;
    let q0 = truth.position(w.t0 + u.offset)?;
    let q1 = truth.position(w.t1 + u.offset)?;
    let (s0, c0) = h0.sin_cos();
    let (ex, ey) = (q1.0 - q0.0, q1.1 - q0.1);
    let (bx, by) = (c0 * ex + s0 * ey, -s0 * ex + c0 * ey);
    let (s, c) = dth.sin_cos();
    let (px, py) = u.marker;
    let pred = (dx + c * px - s * py - px, dy + s * px + c * py - py);
    Some((wrap_angle(h1 - h0 - dth), [bx - pred.0, by - pred.1]))
}

/// Wheel rates (rad/s) at `t`: the angles' change over ±[`KERNEL`].
fn wheel_rates(angles: &WheelAngles, t: f64) -> [f64; 2] {
    let (l0, r0) = angles.at(t - KERNEL);
    let (l1, r1) = angles.at(t + KERNEL);
    [(l1 - l0) / (2.0 * KERNEL), (r1 - r0) / (2.0 * KERNEL)]
}

/// Wheel rates (rad/s) over the half kernel before (`side` −1) or after
/// (+1) `t`.
fn half_rates(angles: &WheelAngles, t: f64, side: f64) -> [f64; 2] {
    let (l0, r0) = angles.at(t);
    let (l1, r1) = angles.at(t + side * KERNEL);
    [side * (l1 - l0) / KERNEL, side * (r1 - r0) / KERNEL]
}

/// Cuts the log into windows by motion under the clock offset `offset`,
/// their ends where the truth's heading can be trusted (anywhere when the
/// truth has headings; else where the tracked point moves at least
/// [`MIN_TANGENT_SPEED`] and the wheels turn).
fn windows(
    angles: &WheelAngles,
    truth: &Truth,
    nominal: &RobotParams,
    offset: f64,
    opt: &Options,
) -> Vec<Window> {
    let (Some(&a0), Some(&a1), Some((t0, t1))) =
        (angles.t.first(), angles.t.last(), truth.track.span())
    else {
        return Vec::new();
    };
    // A margin for the kernel and for the offset to move in the fit.
    let margin = KERNEL + 0.2;
    let (start, end) = (a0.max(t0 - offset + margin), a1.min(t1 - offset - margin));
    if end <= start {
        return Vec::new();
    }
    let (rl, rr, b) = (
        nominal.wheel_radius_left,
        nominal.wheel_radius_right,
        nominal.baseline(),
    );
    let trusted = |t: f64| {
        if truth.track.theta.is_some() {
            return true;
        }
        // Moving, and steadily: the kernel's line fit and the wheels'
        // mean rates describe the same motion only where it does not change
        // within the kernel.
        let r = wheel_rates(angles, t);
        let (before, after) = (half_rates(angles, t, -1.0), half_rates(angles, t, 1.0));
        let steady = (0..2).all(|k| (after[k] - before[k]).abs() <= 0.1 * r[k].abs() + 0.2);
        let moving = r[0].abs() + r[1].abs() > 1e-3;
        moving
            && steady
            && truth
                .velocity(t + offset)
                .is_some_and(|(vx, vy)| vx.hypot(vy) >= MIN_TANGENT_SPEED)
    };
    let n = ((end - start) / GRID) as usize;
    let mut out = Vec::new();
    let mut open: Option<(f64, (f64, f64))> = None; // start time, angles there
    let (mut travel, mut turn) = (0.0, 0.0);
    let mut prev = angles.at(start);
    for k in 0..=n {
        let t = start + k as f64 * GRID;
        let now = angles.at(t);
        let (dl, dr) = (rl * (now.0 - prev.0), rr * (now.1 - prev.1));
        travel += 0.5 * (dl + dr).abs();
        turn += ((dr - dl) / b).abs();
        prev = now;
        let ok = trusted(t);
        match open {
            Some((s, _)) if ok && (travel >= opt.travel || turn >= opt.turn) => {
                out.push(make_window(angles, truth, offset, s, t));
                open = Some((t, now));
                (travel, turn) = (0.0, 0.0);
            }
            Some((s, _)) if t - s >= opt.max_window - 1e-9 => {
                // As long as a window may be: kept if it moved (a
                // centimetre or a degree) and ends trusted, else dropped;
                // the next starts at the next trusted instant.
                if ok && (travel >= 0.01 || turn >= 0.02) {
                    out.push(make_window(angles, truth, offset, s, t));
                }
                open = ok.then_some((t, now));
                (travel, turn) = (0.0, 0.0);
            }
            None if ok => {
                open = Some((t, now));
                (travel, turn) = (0.0, 0.0);
            }
            _ => {}
        }
    }
    out
}

fn make_window(angles: &WheelAngles, truth: &Truth, offset: f64, t0: f64, t1: f64) -> Window {
    let i0 = angles.t.partition_point(|&t| t <= t0);
    let i1 = angles.t.partition_point(|&t| t < t1);
    let mut phi = Vec::with_capacity(i1.saturating_sub(i0) + 2);
    phi.push(angles.at(t0));
    phi.extend((i0..i1.max(i0)).map(|i| (angles.left[i], angles.right[i])));
    phi.push(angles.at(t1));
    Window {
        t0,
        t1,
        phi,
        rates: [wheel_rates(angles, t0), wheel_rates(angles, t1)],
        speed: [t0, t1].map(|t| match truth.track.theta {
            Some(_) => 1.0,
            None => truth
                .velocity(t + offset)
                .map_or(MIN_TANGENT_SPEED, |(x, y)| {
                    x.hypot(y).max(MIN_TANGENT_SPEED)
                }),
        }),
    }
}

/// Clock offset by cross-correlation of the speeds (20 ms grid over
/// ±`max`): the start of the fit, which refines it.
fn correlate_offset(
    angles: &WheelAngles,
    truth: &TruthTrack,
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
    let g = 0.02;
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
    let mut best = (f64::NEG_INFINITY, 0.0);
    for lag in -steps..=steps {
        let (mut n, mut se, mut sv, mut sev, mut see, mut svv) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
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
        if n < 50 {
            continue;
        }
        let nf = n as f64;
        let cov = sev - se * sv / nf;
        let (ve, vv) = (see - se * se / nf, svv - sv * sv / nf);
        let score = cov / (ve * vv).sqrt().max(1e-300);
        if score > best.0 {
            best = (score, lag as f64 * g);
        }
    }
    if !best.0.is_finite() || best.0 < 0.5 {
        return Err(CalibrationError::NoOverlap {
            offset: 0.0,
            truth_start: t0,
            truth_end: t1,
            log_start: a0,
            log_end: a1,
            hint: ": no clock offset within the search range makes the speeds agree",
        });
    }
    Ok(best.1)
}

/// Calibrates R_l, R_r and 2L of `nominal` (and the marker offset and the
/// clock offset, unless given) from `angles` and `truth`.
pub fn calibrate(
    nominal: &RobotParams,
    angles: &WheelAngles,
    truth: &TruthTrack,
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

/// The noise the fit weights by (MODEL.md §9.6). A window's heading
/// residual is the difference of its two end headings' errors (σ_end =
/// `end`/speed each: the path tangent's noise, shared with the
/// neighbouring window) plus noise of its own (`window`: ticks, small
/// slips); adjacent windows' heading residuals then correlate by
/// −σ_end², and each chain of contiguous windows is whitened by that
/// covariance's Cholesky factor, so a run's total turn weighs as much as
/// its ends' noise allows. Displacement residuals are independent,
/// `displacement` per component.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Weights {
    end: f64,
    window: f64,
    displacement: f64,
    /// Whether the ends' noise is shared along chains (else each window's
    /// heading residual is taken as independent).
    chained: bool,
}

impl Weights {
    /// The variance of one end heading of `w` (`k` 0 start, 1 end), rad².
    fn end_var(&self, w: &Window, k: usize) -> f64 {
        (self.end / w.speed[k]).powi(2)
    }

    /// A window's heading residual's own variance, rad².
    fn heading_var(&self, w: &Window) -> f64 {
        self.end_var(w, 0) + self.end_var(w, 1) + self.window * self.window
    }

    fn close_to(&self, o: &Weights) -> bool {
        let near = |a: f64, b: f64| (a - b).abs() <= 0.02 * a.max(b);
        near(self.window.max(1e-4), o.window.max(1e-4)) && near(self.displacement, o.displacement)
    }
}

/// The solution: unknowns, their covariance (in the order of
/// [`Fit::pack`]), the weights and the windows kept.
struct Solved {
    u: Unknowns,
    cov: DMatrix<f64>,
    sigma: Weights,
    keep: Vec<bool>,
    /// Each window's heading residual at phase A's solution (None: no
    /// truth).
    heading: Vec<Option<f64>>,
    converged: bool,
}

impl Fit<'_> {
    fn pack(&self, u: &Unknowns) -> DVector<f64> {
        let mut v = vec![u.r_l, u.r_r, u.b];
        if self.free.marker {
            v.extend([u.marker.0, u.marker.1]);
        }
        if self.free.offset {
            v.push(u.offset);
        }
        DVector::from_vec(v)
    }

    fn unpack(&self, v: &DVector<f64>) -> Unknowns {
        let mut u = self.nominal;
        (u.r_l, u.r_r, u.b) = (v[0], v[1], v[2]);
        let mut k = 3;
        if self.free.marker {
            u.marker = (v[3], v[4]);
            k = 5;
        }
        if self.free.offset {
            u.offset = v[k];
        }
        u
    }

    /// Raw residuals of every window at `u`.
    fn raw(&self, u: &Unknowns) -> Vec<Option<(f64, [f64; 2])>> {
        self.windows
            .iter()
            .map(|w| window_residual(self.truth, w, u))
            .collect()
    }

    /// Phase A alternates weighted fits of the windows one by one (each
    /// window's heading and displacement residual independent), the
    /// weights re-estimated and slips set aside, until the windows kept
    /// settle: a slip moves its own windows only, so it is found robustly.
    /// Phase B fits the kept windows' displacements along chains (see
    /// [`Fit::chained`]) with the weights re-estimated until they settle:
    /// the heading no longer comes from the noisy path tangent but from the
    /// odometry itself, aligned once per chain.
    fn solve(&self, opt: &Options) -> Result<Solved, CalibrationError> {
        let n = self.windows.len();
        let mut u = self.nominal;
        let mut keep: Vec<bool> = self.headings(&u).iter().map(Option::is_some).collect();
        let mut sigma = self.spread(&u, &keep, false);
        let mut converged = false;
        let mut heading;
        // (Phase B only where the truth has no heading of its own.)
        let phases: &[bool] = if self.truth.track.theta.is_some() {
            &[false]
        } else {
            &[false, true]
        };
        heading = Vec::new();
        // Phase A starts robust: Huber's weights on each window (slips
        // weigh less and less), so that no slip skews the fit that decides
        // which windows to set aside.
        // The first fits hold the clock offset where the speeds put it: far
        // from the robot, the tangent headings' residuals would otherwise
        // pull it into a false minimum.
        let mut robust = vec![1.0; n];
        for round in 0..10 {
            let kept: Vec<usize> = (0..n).filter(|j| keep[*j]).collect();
            let weights: Vec<f64> = kept.iter().map(|j| robust[*j]).collect();
            let held = Fit {
                free: Free {
                    offset: false,
                    ..self.free
                },
                nominal: Unknowns {
                    offset: u.offset,
                    ..self.nominal
                },
                ..*self
            };
            let fit = if round < 3 { &held } else { self };
            let problem = Problem {
                fit,
                keep: &keep,
                robust: Some(&weights),
                sigma,
                x: fit.pack(&u),
            };
            let (done, _) = levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
            u = fit.unpack(&done.x);
            sigma = self.spread(&u, &keep, false);
            let heading = self.headings(&u);
            let next: Vec<f64> = (0..n)
                .map(|j| match heading[j] {
                    Some(h) => {
                        let z = h.abs() / sigma.heading_var(&self.windows[j]).sqrt();
                        (HUBER / z).min(1.0)
                    }
                    None => 0.0,
                })
                .collect();
            let moved = next
                .iter()
                .zip(&robust)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            robust = next;
            if moved < 1e-3 && round >= 3 {
                break;
            }
        }
        keep = self.consistent(&self.headings(&u), &sigma, opt.reject_sigma);
        for &chained in phases {
            if chained {
                // The windows set aside are judged at phase A's solution.
                heading = self.headings(&u);
            }
            for _ in 0..8 {
                let problem = Problem {
                    fit: self,
                    keep: &keep,
                    robust: None,
                    sigma: Weights { chained, ..sigma },
                    x: self.pack(&u),
                };
                let (done, report) =
                    levenberg_marquardt::LevenbergMarquardt::new().minimize(problem);
                converged = report.termination.was_successful();
                u = self.unpack(&done.x);
                let next_sigma = self.spread(&u, &keep, chained);
                let next_keep = if chained {
                    keep.clone()
                } else {
                    self.consistent(&self.headings(&u), &next_sigma, opt.reject_sigma)
                };
                let settled = next_keep == keep && next_sigma.close_to(&sigma);
                sigma = next_sigma;
                if settled {
                    break;
                }
                keep = next_keep;
                let kept = keep.iter().filter(|k| **k).count();
                if kept < 4 {
                    return Err(CalibrationError::TooFew {
                        what: "consistent windows",
                        got: kept,
                        needed: 4,
                    });
                }
            }
        }
        // The covariance at the solution with the final weights; each chain
        // took one degree of freedom (its heading).
        let problem = Problem {
            fit: self,
            keep: &keep,
            robust: None,
            sigma,
            x: self.pack(&u),
        };
        let chains = if sigma.chained {
            self.chains(&keep).len() as f64
        } else {
            0.0
        };
        use levenberg_marquardt::LeastSquaresProblem;
        let cov = problem
            .jacobian()
            .zip(problem.residuals())
            .and_then(|(j, r)| {
                let dof = (r.len() as f64 - j.ncols() as f64 - chains).max(1.0);
                let s2 = r.norm_squared() / dof * self.inflation(&u, &keep, sigma.chained);
                (j.transpose() * &j).try_inverse().map(|m| m * s2)
            })
            .ok_or_else(|| CalibrationError::Unobservable {
                what: "the wheel radii and baseline",
                why: "the fit's information matrix is singular: the log does not excite them"
                    .into(),
            })?;
        Ok(Solved {
            u,
            cov,
            sigma,
            heading: if heading.is_empty() {
                self.headings(&u)
            } else {
                heading
            },
            keep,
            converged,
        })
    }

    /// How much more the estimates vary than independent residuals would
    /// say: along a chain, neighbouring windows' displacement residuals
    /// share errors (an end's timing, the odometry's heading), so with
    /// their lag-one correlation ρ the variance grows by (1 + ρ)/(1 − ρ),
    /// as for an AR(1) series (ρ within [0, 0.9]; 1 outside phase B).
    fn inflation(&self, u: &Unknowns, keep: &[bool], chained: bool) -> f64 {
        if !chained {
            return 1.0;
        }
        let Some(r) = self.chained(u, keep) else {
            return 1.0;
        };
        let (mut lag, mut all) = (0.0, 0.0);
        for pair in r.windows(2) {
            let ((a, ra), (b, rb)) = (pair[0], pair[1]);
            if self.windows[a].t1 == self.windows[b].t0 {
                lag += ra[0] * rb[0] + ra[1] * rb[1];
            }
        }
        for (_, v) in &r {
            all += v[0] * v[0] + v[1] * v[1];
        }
        let rho = (lag / all.max(1e-300)).clamp(0.0, 0.9);
        (1.0 + rho) / (1.0 - rho)
    }

    /// Each window's heading residual at `u` (None where the truth gives
    /// none).
    fn headings(&self, u: &Unknowns) -> Vec<Option<f64>> {
        self.raw(u).iter().map(|r| r.map(|r| r.0)).collect()
    }

    /// The kept windows in chains: runs of contiguous windows (each starts
    /// where the one before ended) of at most [`CHAIN`] seconds.
    fn chains(&self, keep: &[bool]) -> Vec<Vec<usize>> {
        let mut out: Vec<Vec<usize>> = Vec::new();
        let mut last: Option<(f64, f64)> = None; // chain start, last end
        for (j, w) in self.windows.iter().enumerate().filter(|(j, _)| keep[*j]) {
            match (last, out.last_mut()) {
                (Some((start, end)), Some(chain)) if end == w.t0 && w.t1 - start <= CHAIN => {
                    chain.push(j);
                    last = Some((start, w.t1));
                }
                _ => {
                    out.push(vec![j]);
                    last = Some((w.t0, w.t1));
                }
            }
        }
        out
    }

    /// The chained displacement residuals at `u` (world frame, m), with
    /// their windows: along a chain the odometry's own headings rotate each
    /// window's predicted displacement (MODEL.md §9.6), and one heading per
    /// chain, the best in closed form (the angle that aligns the predicted
    /// displacements with the truth's, Procrustes in the plane), places
    /// the chain. `None` where the truth does not reach.
    fn chained(&self, u: &Unknowns, keep: &[bool]) -> Option<Vec<(usize, [f64; 2])>> {
        let mut out = Vec::with_capacity(self.windows.len());
        for chain in self.chains(keep) {
            let mut pairs = Vec::with_capacity(chain.len());
            let mut theta = 0.0f64;
            for &j in &chain {
                let w = &self.windows[j];
                let (dx, dy, dth) = window_odometry(w, u);
                let (s, c) = dth.sin_cos();
                let (px, py) = u.marker;
                let pred = (dx + c * px - s * py - px, dy + s * px + c * py - py);
                let (s, c) = theta.sin_cos();
                let p = (c * pred.0 - s * pred.1, s * pred.0 + c * pred.1);
                let q0 = self.truth.position(w.t0 + u.offset)?;
                let q1 = self.truth.position(w.t1 + u.offset)?;
                pairs.push((j, p, (q1.0 - q0.0, q1.1 - q0.1)));
                theta += dth;
            }
            let (mut dot, mut cross) = (0.0f64, 0.0f64);
            for (_, p, q) in &pairs {
                dot += p.0 * q.0 + p.1 * q.1;
                cross += p.0 * q.1 - p.1 * q.0;
            }
            let (s, c) = cross.atan2(dot).sin_cos();
            for (j, p, q) in pairs {
                out.push((j, [q.0 - (c * p.0 - s * p.1), q.1 - (s * p.0 + c * p.1)]));
            }
        }
        Some(out)
    }

    /// The windows whose heading residual is within `reject` σ of its own
    /// spread; and beside each one beyond, the neighbours that lean the
    /// same way by more than half that (a slip straddles window ends).
    fn consistent(&self, heading: &[Option<f64>], sigma: &Weights, reject: f64) -> Vec<bool> {
        let z: Vec<Option<f64>> = heading
            .iter()
            .zip(self.windows)
            .map(|(h, w)| h.map(|h| h / sigma.heading_var(w).sqrt()))
            .collect();
        let mut keep: Vec<bool> = z
            .iter()
            .map(|z| z.is_some_and(|z| z.abs() <= reject))
            .collect();
        let touches = |a: &Window, b: &Window| a.t1 == b.t0 || b.t1 == a.t0;
        for j in 0..z.len() {
            let Some(zj) = z[j].filter(|z| z.abs() > reject) else {
                continue;
            };
            for k in [j.wrapping_sub(1), j + 1] {
                if let (Some(Some(zk)), Some(wk)) = (z.get(k), self.windows.get(k))
                    && touches(wk, &self.windows[j])
                    && zk * zj > 0.0
                    && zk.abs() > 0.5 * reject
                {
                    keep[k] = false;
                }
            }
        }
        keep
    }

    /// The noise of the kept windows' residuals at `u` (see [`Weights`]):
    /// each group's robust spread; of a window's heading residual, what the
    /// ends' noise (from the track's jitter) does not explain is the
    /// window's own. The displacement residuals are the windows' own in
    /// phase A, the chains' in phase B (`chained`). Floors (0.1 mrad,
    /// 10 µm) keep noise-free logs finite.
    fn spread(&self, u: &Unknowns, keep: &[bool], chained: bool) -> Weights {
        let (mut h, mut d, mut ends) = (Vec::new(), Vec::new(), Vec::new());
        // Without the truth's headings, an end heading is the tangent less
        // the marker's angle, which the wheel rates' noise moves too: by
        // |p|·σ_ω across the marker's velocity.
        let end = if self.truth.track.theta.is_some() {
            self.truth.noise
        } else {
            let omega_noise = 2f64.sqrt() * 0.5 * (u.r_l + u.r_r) * self.rate_noise / u.b;
            self.truth
                .noise
                .hypot(u.marker.0.hypot(u.marker.1) * omega_noise)
        };
        let probe = Weights {
            end,
            window: 0.0,
            displacement: 0.0,
            chained,
        };
        for ((r, k), w) in self.raw(u).iter().zip(keep).zip(self.windows) {
            if let (Some((rh, rd)), true) = (r, k) {
                h.push(*rh);
                if !chained {
                    d.extend(rd);
                }
                ends.push(probe.heading_var(w));
            }
        }
        if chained {
            d = self
                .chained(u, keep)
                .unwrap_or_default()
                .iter()
                .flat_map(|(_, r)| *r)
                .collect();
        }
        let total = robust_sigma(&h);
        ends.sort_by(f64::total_cmp);
        let typical_ends = ends.get(ends.len() / 2).copied().unwrap_or(0.0);
        Weights {
            end,
            window: (total * total - typical_ends).max(1e-8).sqrt(),
            displacement: robust_sigma(&d).max(1e-5),
            chained,
        }
    }
}

/// One weighted fit for Levenberg–Marquardt.
struct Problem<'a> {
    fit: &'a Fit<'a>,
    keep: &'a [bool],
    /// Each window's robust weight (Huber's, phase A's first fits), or all
    /// 1.
    robust: Option<&'a [f64]>,
    sigma: Weights,
    x: DVector<f64>,
}

impl Problem<'_> {
    fn residuals_at(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        let u = self.fit.unpack(x);
        if !(u.r_l > 0.0 && u.r_r > 0.0 && u.b > 0.0) {
            return None;
        }
        let mut out = Vec::with_capacity(3 * self.fit.windows.len() + 5);
        let sigma = &self.sigma;
        let kept = self.fit.windows.iter().zip(self.keep).filter(|(_, k)| **k);
        if sigma.chained {
            for (_, d) in self.fit.chained(&u, self.keep)? {
                out.extend(d.map(|d| d / sigma.displacement));
            }
            // With the truth's own headings, their changes too.
            if self.fit.truth.track.theta.is_some() {
                for (w, _) in kept {
                    let (h, _) = window_residual(self.fit.truth, w, &u)?;
                    out.push(h / sigma.heading_var(w).sqrt());
                }
            }
        } else {
            for (j, (w, _)) in kept.enumerate() {
                let (h, d) = window_residual(self.fit.truth, w, &u)?;
                let r = self.robust.map_or(1.0, |r| r[j].sqrt());
                out.push(r * h / sigma.heading_var(w).sqrt());
                out.extend(d.map(|d| r * d / sigma.displacement));
            }
        }
        // The prior from the nominal robot.
        let n = &self.fit.nominal;
        out.push((u.r_l - n.r_l) / (PRIOR.0 * n.r_l));
        out.push((u.r_r - n.r_r) / (PRIOR.0 * n.r_r));
        out.push((u.b - n.b) / (PRIOR.1 * n.b));
        if self.fit.free.marker {
            out.push(u.marker.0 / PRIOR.2);
            out.push(u.marker.1 / PRIOR.2);
        }
        Some(DVector::from_vec(out))
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residuals_at(&self.x)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // Central differences; steps by scale: radii and baseline 10⁻⁶
        // relative, the marker 10 µm, the offset 0.1 ms.
        let offset_at = if self.fit.free.marker { 5 } else { 3 };
        let steps: Vec<f64> = (0..self.x.len())
            .map(|k| match k {
                0..3 => 1e-6 * self.x[k],
                k if k == offset_at => 1e-4,
                _ => 1e-5,
            })
            .collect();
        let mut columns = Vec::with_capacity(self.x.len());
        for (k, h) in steps.iter().enumerate() {
            let mut hi = self.x.clone();
            let mut lo = self.x.clone();
            hi[k] += h;
            lo[k] -= h;
            columns.push((self.residuals_at(&hi)? - self.residuals_at(&lo)?) / (2.0 * h));
        }
        Some(DMatrix::from_columns(&columns))
    }
}

/// The calibration's report: estimates with standard errors, the robot,
/// residuals before and after, and notes (windows set aside, weights,
/// what the prior settled).
fn report(
    nominal: &RobotParams,
    fit: &Fit,
    s: &Solved,
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    let u = s.u;
    let sd = |k: usize| s.cov[(k, k)].max(0.0).sqrt();
    for (what, value, nominal) in [
        ("wheel_radius_left", u.r_l, nominal.wheel_radius_left),
        ("wheel_radius_right", u.r_r, nominal.wheel_radius_right),
        ("baseline", u.b, nominal.baseline()),
    ] {
        super::plausible(what, value, nominal, 1.4, &[])?;
    }
    let mut params = nominal.clone();
    params.wheel_radius_left = u.r_l;
    params.wheel_radius_right = u.r_r;
    params.half_axle = 0.5 * u.b;
    params.kinematics = params.whole_kinematics(nominal);
    super::loadable(&params)?;
    let est = |param, value, stderr: f64, unit| Estimate {
        param,
        value,
        stderr: Some(stderr),
        unit,
    };
    // The wheel ratio R_r/R_l by the delta method.
    let ratio = u.r_r / u.r_l;
    let var_ratio = ratio
        * ratio
        * (s.cov[(1, 1)] / (u.r_r * u.r_r) + s.cov[(0, 0)] / (u.r_l * u.r_l)
            - 2.0 * s.cov[(0, 1)] / (u.r_r * u.r_l));
    let mut estimates = vec![
        est(Param::WheelRadiusLeft, u.r_l, sd(0), "m"),
        est(Param::WheelRadiusRight, u.r_r, sd(1), "m"),
        est(Param::Baseline, u.b, sd(2), "m"),
        est(Param::WheelRatio, ratio, var_ratio.max(0.0).sqrt(), "1"),
    ];
    let mut k = 3;
    if fit.free.marker {
        estimates.push(est(Param::MarkerX, u.marker.0, sd(3), "m"));
        estimates.push(est(Param::MarkerY, u.marker.1, sd(4), "m"));
        k = 5;
    }
    if fit.free.offset {
        estimates.push(est(Param::TimeOffset, u.offset, sd(k), "s"));
    }
    let aside = set_aside(fit.windows, &s.keep, &s.heading);
    let mut notes: Vec<String> = aside.iter().map(SetAside::note).collect();
    let kept = s.keep.iter().filter(|k| **k).count();
    notes.push(format!(
        "{kept} of {} windows used (each {} m of travel or {} rad of turn, at most {} s); heading {}",
        fit.windows.len(),
        opt.travel,
        opt.turn,
        opt.max_window,
        if fit.truth.track.theta.is_some() {
            "from the truth"
        } else {
            "from the path's direction where the tracked point moves"
        }
    ));
    notes.push(format!(
        "weights: heading σ {:.2} mrad at each window's ends{} and {:.2} mrad within it, displacement σ {:.2} mm per window",
        1e3 * s.sigma.end,
        if fit.truth.track.theta.is_some() { "" } else { " at 1 m/s (as one over the tracked point's speed)" },
        1e3 * s.sigma.window,
        1e3 * s.sigma.displacement
    ));
    for (k, what, prior) in [
        (0, "wheel_radius_left", PRIOR.0 * nominal.wheel_radius_left),
        (
            1,
            "wheel_radius_right",
            PRIOR.0 * nominal.wheel_radius_right,
        ),
        (2, "baseline", PRIOR.1 * nominal.baseline()),
    ] {
        if sd(k) > 0.5 * prior {
            notes.push(format!(
                "the log hardly determines {what}: the nominal robot's prior (±{:.1} mm) settles it",
                1e3 * prior
            ));
        }
    }
    if !s.converged {
        notes.push("the fit stopped before converging: treat the estimates with care".into());
    }
    let rms = |u: &Unknowns| {
        let (mut sum, mut n) = (0.0, 0);
        for (w, _) in fit.windows.iter().zip(&s.keep).filter(|(_, k)| **k) {
            if let Some((_, d)) = window_residual(fit.truth, w, u) {
                sum += d[0] * d[0] + d[1] * d[1];
                n += 1;
            }
        }
        (sum / n.max(1) as f64).sqrt()
    };
    let before = Unknowns {
        r_l: nominal.wheel_radius_left,
        r_r: nominal.wheel_radius_right,
        b: nominal.baseline(),
        ..u
    };
    Ok(Calibration {
        method: "least-squares",
        estimates,
        residual: Some((rms(&before), rms(&u))),
        residual_unit: "RMS displacement error per window, m",
        params,
        notes,
        set_aside: aside,
    })
}

/// Stretches set aside this close (s) are reported as one.
const MERGE_GAP: f64 = 0.5;

/// A stretch of touching windows the fit set aside: where (encoder clock),
/// how many windows, the extra turn the truth shows there, and whether it
/// looks like slip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetAside {
    /// Start, s.
    pub t0: f64,
    /// End, s.
    pub t1: f64,
    /// Windows in it.
    pub windows: usize,
    /// The truth's turn beyond the wheels', all its windows together, rad.
    pub turn: f64,
    /// The largest window's heading residual in robust σ.
    pub sigmas: f64,
    /// The largest window's extra turn, rad.
    pub largest: f64,
}

impl SetAside {
    /// Slip (the truth turned and the wheels did not), rather than one
    /// outlying truth heading at a shared window end (its two windows'
    /// turns then cancel).
    pub fn is_slip(&self) -> bool {
        !(self.windows > 1 && self.turn.abs() < 0.3 * self.largest)
    }

    /// Its note for the report.
    fn note(&self) -> String {
        let span = format!("{:.2}–{:.2} s", self.t0, self.t1);
        if !self.is_slip() {
            format!(
                "{span} set aside ({} windows): their turns cancel ({:+.3} rad net, {:.1} robust σ at most): an outlying heading in the truth, not slip",
                self.windows, self.turn, self.sigmas
            )
        } else {
            format!(
                "{span} set aside ({} window{}): the truth turned {:+.3} rad more than the wheels say ({:.1} robust σ; slip?)",
                self.windows,
                if self.windows == 1 { "" } else { "s" },
                self.turn,
                self.sigmas
            )
        }
    }
}

fn set_aside(windows: &[Window], keep: &[bool], heading: &[Option<f64>]) -> Vec<SetAside> {
    let spread = {
        let kept: Vec<f64> = heading
            .iter()
            .zip(keep)
            .filter_map(|(h, k)| h.filter(|_| *k))
            .collect();
        robust_sigma(&kept).max(1e-4)
    };
    let mut out: Vec<SetAside> = Vec::new();
    for ((w, k), h) in windows.iter().zip(keep).zip(heading) {
        let (false, Some(h)) = (k, h) else {
            continue;
        };
        let sigmas = h.abs() / spread;
        match out.last_mut() {
            // Touching, or a short window apart (a slip's middle can fit).
            Some(a) if w.t0 - a.t1 <= MERGE_GAP => {
                a.t1 = w.t1;
                a.windows += 1;
                a.turn += h;
                a.sigmas = a.sigmas.max(sigmas);
                a.largest = a.largest.max(h.abs());
            }
            _ => out.push(SetAside {
                t0: w.t0,
                t1: w.t1,
                windows: 1,
                turn: *h,
                sigmas,
                largest: h.abs(),
            }),
        }
    }
    out
}

/// Refuses logs too short for a fit and windows out of bounds, before the
/// work.
fn check_sizes(
    angles: &WheelAngles,
    truth: &TruthTrack,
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
    let positive = |what: &str, v: f64| {
        if v > 0.0 && v.is_finite() {
            Ok(())
        } else {
            Err(CalibrationError::BadInput(format!(
                "{what} must be a positive number, got {}",
                crate::Shown(v)
            )))
        }
    };
    positive("the window's travel (m)", opt.travel)?;
    positive("the window's turn (rad)", opt.turn)?;
    positive("the longest window (s)", opt.max_window)?;
    positive("the offset's search range (s)", opt.max_offset)?;
    if let Some(o) = opt.offset.filter(|o| !o.is_finite()) {
        return Err(CalibrationError::BadInput(format!(
            "the clock offset must be a number of seconds, got {}",
            crate::Shown(o)
        )));
    }
    let (a0, a1) = (angles.t[0], angles.t[angles.len() - 1]);
    // Bounded before the work: the candidate window ends are a 20 ms grid,
    // and a window shorter than the encoders' own period holds no tick.
    let count = (a1 - a0) / GRID;
    if opt.max_window < MIN_WINDOW {
        return Err(CalibrationError::BadInput(format!(
            "a window of at most {} s is too short: at least {MIN_WINDOW} s (an encoder period)",
            crate::Shown(opt.max_window)
        )));
    }
    if count > MAX_WINDOWS as f64 {
        return Err(CalibrationError::BadInput(format!(
            "a log of {:.0} s is too long for one fit: at most {:.0} s (cut it into parts)",
            a1 - a0,
            MAX_WINDOWS as f64 * GRID
        )));
    }
    Ok(())
}

/// Refuses logs that do not overlap under `offset`.
fn check_overlap(
    angles: &WheelAngles,
    truth: &TruthTrack,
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
        });
    }
    Ok(())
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
            what: "the baseline",
            why: format!(
                "the run never turns (the wheels' travel differs by at most {:.1} % in any window): add a spin or curves",
                100.0 * turning
            ),
        });
    }
    Ok(())
}
