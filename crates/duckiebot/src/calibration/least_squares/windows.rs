//! The windows of a log and what the fit compares in each (MODEL.md §9.2).

use super::*;
use nalgebra::{Matrix3, Vector3};

/// One window: its ends (encoder clock), the encoder samples inside, and
/// the wheel rates at its ends (rad/s, left and right).
#[derive(Debug, Clone)]
pub(super) struct Window {
    pub(super) t0: f64,
    pub(super) t1: f64,
    /// The wheel angles (left, right; rad) from t0 through the encoder
    /// samples inside to t1.
    pub(super) phi: Vec<(f64, f64)>,
    pub(super) rates: [[f64; 2]; 2],
    /// How fast the tracked point moves at each end, m/s (1 when the truth
    /// has headings): its heading's noise goes as one over it.
    pub(super) speed: [f64; 2],
}

/// The truth as the fit reads it.
pub(super) struct Truth<'a> {
    pub(super) track: &'a Trajectory,
    /// The noise of one end heading times the tracked point's speed there
    /// (m/s; rad when the truth has headings), from the track's own
    /// jitter: its second differences' robust spread, through the kernel.
    pub(super) noise: f64,
}

impl<'a> Truth<'a> {
    pub(super) fn new(track: &'a Trajectory) -> Self {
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

    /// P's position at `t` (m). Without the truth's headings, a parabola
    /// fitted to the positions within ±[`KERNEL`] by the same triangle as
    /// [`Truth::velocity`]: the windows end only where the motion is steady
    /// over the kernel, and there it averages the capture's noise without
    /// bending the path (its error is of fourth order). Elsewhere, and
    /// where fewer than five samples fall within, the samples
    /// interpolated.
    pub(super) fn position(&self, t: f64) -> Option<(f64, f64)> {
        let tr = &self.track;
        let i0 = tr.t.partition_point(|&s| s <= t - KERNEL);
        let i1 = tr.t.partition_point(|&s| s < t + KERNEL);
        if tr.theta.is_some() || i1 < i0 + 5 || i0 == 0 || i1 >= tr.t.len() {
            return tr.position(t);
        }
        let mut a = Matrix3::<f64>::zeros();
        let (mut bx, mut by) = (Vector3::<f64>::zeros(), Vector3::<f64>::zeros());
        for i in i0..i1 {
            let d = (tr.t[i] - t) / KERNEL;
            let f = Vector3::new(1.0, d, d * d);
            let w = 1.0 - d.abs();
            a += w * f * f.transpose();
            bx += w * tr.x[i] * f;
            by += w * tr.y[i] * f;
        }
        let inv = a.try_inverse()?;
        Some(((inv * bx)[0], (inv * by)[0]))
    }

    /// P's velocity at `t` (m/s): a line fitted to the positions within
    /// ±[`KERNEL`], weighted by a triangle (so it moves smoothly with `t`).
    pub(super) fn velocity(&self, t: f64) -> Option<(f64, f64)> {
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
pub(super) struct Unknowns {
    pub(super) r_l: f64,
    pub(super) r_r: f64,
    pub(super) b: f64,
    pub(super) marker: (f64, f64),
    pub(super) offset: f64,
}

/// The odometry of a window with `u`'s robot: (Δx, Δy, Δθ) in its start
/// frame (MODEL.md §3, midpoint headings over the encoder samples).
pub(super) fn window_odometry(w: &Window, u: &Unknowns) -> (f64, f64, f64) {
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
pub(super) fn window_residual(truth: &Truth, w: &Window, u: &Unknowns) -> Option<(f64, [f64; 2])> {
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
pub(super) fn wheel_rates(angles: &WheelAngles, t: f64) -> [f64; 2] {
    let (l0, r0) = angles.at(t - KERNEL);
    let (l1, r1) = angles.at(t + KERNEL);
    [(l1 - l0) / (2.0 * KERNEL), (r1 - r0) / (2.0 * KERNEL)]
}

/// Wheel rates (rad/s) over the half kernel before (`side` −1) or after
/// (+1) `t`.
pub(super) fn half_rates(angles: &WheelAngles, t: f64, side: f64) -> [f64; 2] {
    let (l0, r0) = angles.at(t);
    let (l1, r1) = angles.at(t + side * KERNEL);
    [side * (l1 - l0) / KERNEL, side * (r1 - r0) / KERNEL]
}

/// Cuts the log into windows by motion under the clock offset `offset`,
/// their ends where the truth's heading can be trusted (anywhere when the
/// truth has headings; else where the tracked point moves at least
/// [`MIN_TANGENT_SPEED`] and the wheels turn).
pub(super) fn windows(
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
    let mut open: Option<f64> = None; // the open window's start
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
            Some(s) if ok && (travel >= opt.travel || turn >= opt.turn) => {
                out.push(make_window(angles, truth, offset, s, t));
                open = Some(t);
                (travel, turn) = (0.0, 0.0);
            }
            Some(s) if t - s >= opt.max_window - 1e-9 => {
                // As long as a window may be: kept if it moved (a
                // centimetre or a degree) and ends trusted, else dropped;
                // the next starts at the next trusted instant.
                if ok && (travel >= 0.01 || turn >= 0.02) {
                    out.push(make_window(angles, truth, offset, s, t));
                }
                open = ok.then_some(t);
                (travel, turn) = (0.0, 0.0);
            }
            None if ok => {
                open = Some(t);
                (travel, turn) = (0.0, 0.0);
            }
            _ => {}
        }
    }
    out
}

pub(super) fn make_window(
    angles: &WheelAngles,
    truth: &Truth,
    offset: f64,
    t0: f64,
    t1: f64,
) -> Window {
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
