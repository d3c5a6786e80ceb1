//! Least squares from an encoder log and ground truth (MODEL.md §9; Antonelli,
//! Chiaverini & Fusco 2005), window by window.
//!
//! The log is cut into windows (1 s by default). In window j the wheels turn
//! by Φ_l, Φ_r (rad) and the truth turns by Δθ_j and moves by (Δx_j, Δy_j):
//!
//! 1. Δθ_j = c_r Φ_r,j − c_l Φ_l,j with c = R/(2L): linear in (c_r, c_l);
//! 2. with the heading rebuilt from c_r, c_l inside each window and
//!    R = 2L·c, Δx_j = 2L (c_r Σ ½δφ_r cos θ + c_l Σ ½δφ_l cos θ) (and y
//!    with sin): linear in the baseline 2L alone; R_l, R_r = 2L·c.
//!
//! Fitting increments of short windows, not the whole trajectory, keeps one
//! slip from biasing everything after it; windows whose heading residual is
//! far beyond the others (4 robust σ) are set aside and named. The clock
//! offset between the logs is found by cross-correlating the speeds, then
//! refined on the fit itself.
//!
//! 3. The two linear stages start a joint nonlinear fit of (R_l, R_r, 2L)
//!    to every kept window's heading change and displacement together
//!    (Levenberg–Marquardt); the standard errors come from its residuals
//!    and Jacobian, σ²(JᵀJ)⁻¹. (If it fails to converge, the linear stages'
//!    answer is reported with their propagated errors.)

use super::{
    Calibration, CalibrationError, Estimate, Param, TruthTrack, WheelAngles, least_squares,
    robust_sigma,
};
use crate::params::RobotParams;
use crate::wrap_angle;
use nalgebra::{DMatrix, DVector};

/// Options of the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Window length, s.
    pub window: f64,
    /// Estimate the clock offset (truth time − encoder time), searching
    /// ±`max_offset` seconds; otherwise `offset` is used as given.
    pub estimate_offset: bool,
    /// Search range of the offset, s.
    pub max_offset: f64,
    /// The offset to use when not estimated, s.
    pub offset: f64,
    /// Set aside windows whose heading residual exceeds this many robust σ.
    pub reject_sigma: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            window: 1.0,
            estimate_offset: false,
            max_offset: 2.0,
            offset: 0.0,
            reject_sigma: 4.0,
        }
    }
}

/// One window's data.
#[derive(Debug, Clone, Copy)]
struct Window {
    t0: f64,
    t1: f64,
    phi_l: f64,
    phi_r: f64,
    d_theta: f64,
    start_heading: f64,
    dx: f64,
    dy: f64,
}

/// Heading of the path at `t` from the positions (direction of motion),
/// `None` when the robot barely moves there.
fn path_heading(truth: &TruthTrack, t: f64, backwards: bool) -> Option<f64> {
    let h = 0.05;
    let (x0, y0) = truth.position(t - h)?;
    let (x1, y1) = truth.position(t + h)?;
    let (dx, dy) = (x1 - x0, y1 - y0);
    if dx.hypot(dy) < 0.005 {
        return None;
    }
    let a = dy.atan2(dx);
    Some(if backwards {
        a + std::f64::consts::PI
    } else {
        a
    })
}

/// The shortest window: 10 ms, a third of an encoder period at 30 Hz.
pub const MIN_WINDOW: f64 = 0.01;
/// The most windows one fit takes.
pub const MAX_WINDOWS: usize = 1_000_000;

fn windows(
    angles: &WheelAngles,
    truth: &TruthTrack,
    params: &RobotParams,
    offset: f64,
    length: f64,
) -> Vec<Window> {
    let (Some(&a0), Some(&a1), Some((t0, t1))) = (angles.t.first(), angles.t.last(), truth.span())
    else {
        return Vec::new();
    };
    let (start, end) = (a0.max(t0 - offset), a1.min(t1 - offset));
    let mut out = Vec::new();
    let r = 0.5 * (params.wheel_radius_left + params.wheel_radius_right);
    let mut s = start;
    while s + length <= end + 1e-9 {
        let e = s + length;
        let (l0, r0) = angles.at(s);
        let (l1, r1) = angles.at(e);
        let (phi_l, phi_r) = (l1 - l0, r1 - r0);
        // Direction of travel from the encoders at each end (for backing up).
        let backwards = |t: f64| {
            let (la, ra) = angles.at(t - 0.05);
            let (lb, rb) = angles.at(t + 0.05);
            (lb - la) + (rb - ra) < 0.0
        };
        let heading = |t: f64| match truth.theta {
            Some(_) => truth.heading(t + offset),
            None => path_heading(truth, t + offset, backwards(t)),
        };
        if let (Some(h0), Some(h1), Some(p0), Some(p1)) = (
            heading(s),
            heading(e),
            truth.position(s + offset),
            truth.position(e + offset),
        ) {
            // Skip windows where the wheels hardly turn.
            if r * (phi_l.abs() + phi_r.abs()) > 0.01 {
                out.push(Window {
                    t0: s,
                    t1: e,
                    phi_l,
                    phi_r,
                    d_theta: wrap_angle(h1 - h0),
                    start_heading: h0,
                    dx: p1.0 - p0.0,
                    dy: p1.1 - p0.1,
                });
            }
        }
        s = e;
    }
    out
}

/// Stage 1 on `ws`: (c_r, c_l), covariance, residuals; `None` when the
/// windows do not separate c_r from c_l (every window turning the wheels in
/// the same proportion: a condition number above 10⁴).
fn heading_fit(ws: &[&Window]) -> Option<(DVector<f64>, DMatrix<f64>, DVector<f64>)> {
    let a = DMatrix::from_fn(
        ws.len(),
        2,
        |i, j| if j == 0 { ws[i].phi_r } else { -ws[i].phi_l },
    );
    let b = DVector::from_fn(ws.len(), |i, _| ws[i].d_theta);
    let s = a.singular_values();
    if s.min().is_nan() || s.min() <= 1e-4 * s.max() {
        return None;
    }
    least_squares(&a, &b)
}

/// Stage 2 design: per window two rows (x, y), columns (R_r, R_l).
fn displacement_rows(angles: &WheelAngles, w: &Window, c_r: f64, c_l: f64) -> [[f64; 3]; 2] {
    // Integrate along the encoder samples inside the window.
    let mut times: Vec<f64> = vec![w.t0];
    let i0 = angles.t.partition_point(|&t| t <= w.t0);
    let i1 = angles.t.partition_point(|&t| t < w.t1);
    times.extend_from_slice(&angles.t[i0..i1]);
    times.push(w.t1);
    let (mut ar, mut al) = ([0.0; 2], [0.0; 2]);
    let (l_start, r_start) = angles.at(w.t0);
    let mut prev = (l_start, r_start);
    let mut theta = w.start_heading;
    for &t in &times[1..] {
        let (l, r) = angles.at(t);
        let (dl, dr) = (l - prev.0, r - prev.1);
        let dth = c_r * dr - c_l * dl;
        let mid = theta + 0.5 * dth;
        let (s, c) = mid.sin_cos();
        ar[0] += 0.5 * dr * c;
        ar[1] += 0.5 * dr * s;
        al[0] += 0.5 * dl * c;
        al[1] += 0.5 * dl * s;
        theta += dth;
        prev = (l, r);
    }
    [[ar[0], al[0], w.dx], [ar[1], al[1], w.dy]]
}

/// Heading residual RSS of the stage-1 fit at clock offset `offset`.
fn offset_cost(
    angles: &WheelAngles,
    truth: &TruthTrack,
    params: &RobotParams,
    offset: f64,
    opt: &Options,
) -> f64 {
    let ws = windows(angles, truth, params, offset, opt.window);
    let refs: Vec<&Window> = ws.iter().collect();
    match heading_fit(&refs) {
        Some((_, _, r)) => {
            // Robust: the median squared residual, so slips do not steer it.
            let mut sq: Vec<f64> = r.iter().map(|v| v * v).collect();
            sq.sort_by(f64::total_cmp);
            sq[sq.len() / 2]
        }
        None => f64::INFINITY,
    }
}

/// Clock offset by cross-correlation of the speeds (20 ms grid over
/// ±`max`), refined by a golden-section search of the fit's cost.
fn estimate_offset(
    angles: &WheelAngles,
    truth: &TruthTrack,
    params: &RobotParams,
    opt: &Options,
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
    let speed_enc = |t: f64| {
        let (la, ra) = angles.at(t - g / 2.0);
        let (lb, rb) = angles.at(t + g / 2.0);
        (r * 0.5 * ((lb - la) + (rb - ra)) / g).abs()
    };
    let speed_truth = |t: f64| -> Option<f64> {
        let (x0, y0) = truth.position(t - g / 2.0)?;
        let (x1, y1) = truth.position(t + g / 2.0)?;
        Some((x1 - x0).hypot(y1 - y0) / g)
    };
    // Both speeds on one lattice a0 + k·g, so a lag of k steps is an index
    // shift: the truth's speed is sampled once, over the lags' reach too.
    let steps = (opt.max_offset / g).round() as i64;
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
    // Golden-section search of the fit cost within one grid step either side.
    let (mut lo, mut hi) = (best.1 - 1.5 * g, best.1 + 1.5 * g);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let cost = |o: f64| offset_cost(angles, truth, params, o, opt);
    let (mut x1, mut x2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut f1, mut f2) = (cost(x1), cost(x2));
    for _ in 0..30 {
        if f1 < f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - phi * (hi - lo);
            f1 = cost(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + phi * (hi - lo);
            f2 = cost(x2);
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Calibrates R_l, R_r and L of `nominal` from `angles` and `truth`.
pub fn calibrate(
    nominal: &RobotParams,
    angles: &WheelAngles,
    truth: &TruthTrack,
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    check_sizes(angles, truth, opt)?;
    let (offset, ws) = aligned_windows(nominal, angles, truth, opt)?;
    let stage1 = heading_stage(&ws, opt)?;
    let mut notes = stage1.notes;
    let kept: Vec<&Window> = ws
        .iter()
        .zip(&stage1.keep)
        .filter(|(_, k)| **k)
        .map(|(w, _)| w)
        .collect();
    let two = baseline_stage(angles, &kept, stage1.c, &stage1.cov)?;
    plausible_ls("wheel_radius_left", two.x[0], nominal.wheel_radius_left)?;
    plausible_ls("wheel_radius_right", two.x[1], nominal.wheel_radius_right)?;
    plausible_ls("baseline", two.x[2], nominal.baseline())?;
    // Stage 3: the two linear stages' answer refined jointly — every kept
    // window's heading change and displacement against (R_l, R_r, b), each
    // group weighted by its residual spread — by Levenberg–Marquardt; its
    // Jacobian gives the standard errors, σ²(JᵀJ)⁻¹.
    let (x, var) = match refine(angles, &kept, two.x) {
        Some((x, cov)) => ([x[0], x[1], x[2]], [cov[(0, 0)], cov[(1, 1)], cov[(2, 2)]]),
        None => {
            notes.push(
                "the joint refinement did not converge: the two-stage estimate is reported".into(),
            );
            (two.x, two.var)
        }
    };
    let [r_l, r_r, baseline] = x;
    plausible_ls("baseline", baseline, nominal.baseline())?;
    let mut params = nominal.clone();
    params.wheel_radius_left = r_l;
    params.wheel_radius_right = r_r;
    params.half_axle = 0.5 * baseline;
    let estimate = |param, value, var: f64| Estimate {
        param,
        value,
        stderr: Some(var.sqrt()),
        unit: "m",
    };
    let mut estimates = vec![
        estimate(Param::WheelRadiusLeft, r_l, var[0]),
        estimate(Param::WheelRadiusRight, r_r, var[1]),
        estimate(Param::Baseline, baseline, var[2]),
    ];
    if opt.estimate_offset {
        estimates.push(Estimate {
            param: Param::TimeOffset,
            value: offset,
            stderr: None,
            unit: "s",
        });
    }
    notes.push(format!(
        "{} of {} windows of {} s used",
        kept.len(),
        ws.len(),
        opt.window
    ));
    Ok(Calibration {
        method: "least-squares",
        estimates,
        residual: Some((
            residual_rms(angles, &kept, nominal),
            residual_rms(angles, &kept, &params),
        )),
        residual_unit: "RMS displacement error per window, m",
        params,
        notes,
    })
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
    if !(opt.window > 0.0 && opt.window.is_finite()) {
        return Err(CalibrationError::BadInput(format!(
            "the window must be a positive number of seconds, got {}",
            crate::Shown(opt.window)
        )));
    }
    let (a0, a1) = (angles.t[0], angles.t[angles.len() - 1]);
    // Bounded before the work: a window shorter than the encoders' own
    // period holds no tick, and a count of windows beyond this is no fit.
    let count = (a1 - a0) / opt.window;
    if opt.window < MIN_WINDOW || count > MAX_WINDOWS as f64 {
        return Err(CalibrationError::BadInput(format!(
            "a window of {} s is too short: at least {MIN_WINDOW} s, and at most {MAX_WINDOWS} windows over the log's {:.1} s (here {})",
            crate::Shown(opt.window),
            a1 - a0,
            crate::Shown(count)
        )));
    }
    Ok(())
}

/// The clock offset (estimated or given) and the windows with motion and
/// truth under it; refuses logs that do not overlap or never turn.
fn aligned_windows(
    nominal: &RobotParams,
    angles: &WheelAngles,
    truth: &TruthTrack,
    opt: &Options,
) -> Result<(f64, Vec<Window>), CalibrationError> {
    let (a0, a1) = (angles.t[0], angles.t[angles.len() - 1]);
    let (t0, t1) = truth.span().expect("checked non-empty");
    let offset = if opt.estimate_offset {
        estimate_offset(angles, truth, nominal, opt)?
    } else {
        opt.offset
    };
    if t1 - offset <= a0 || t0 - offset >= a1 {
        return Err(CalibrationError::NoOverlap {
            offset,
            truth_start: t0 - offset,
            truth_end: t1 - offset,
            log_start: a0,
            log_end: a1,
            hint: if opt.estimate_offset {
                ""
            } else {
                "; if the clocks differ, estimate the offset"
            },
        });
    }
    let ws = windows(angles, truth, nominal, offset, opt.window);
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
        .map(|w| (w.phi_r - w.phi_l).abs() / (w.phi_r.abs() + w.phi_l.abs()).max(1e-12))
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
    Ok((offset, ws))
}

/// Stage 1's answer: c = (R_r, R_l)/(2L) with its covariance, the windows
/// kept, and a note for each set aside.
struct HeadingStage {
    c: [f64; 2],
    cov: DMatrix<f64>,
    keep: Vec<bool>,
    notes: Vec<String>,
}

/// Stage 1, the heading changes, with rejection of outlying windows,
/// re-decided from all windows after every fit so that a window condemned
/// by a fit that the outliers still skewed can come back.
fn heading_stage(ws: &[Window], opt: &Options) -> Result<HeadingStage, CalibrationError> {
    let mut keep: Vec<bool> = vec![true; ws.len()];
    let mut sigma = 0.0;
    let mut res: Vec<f64> = Vec::new();
    let mut last = None;
    for _ in 0..20 {
        let used: Vec<&Window> = ws
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(w, _)| w)
            .collect();
        if used.len() < 4 {
            return Err(CalibrationError::TooFew {
                what: "consistent windows",
                got: used.len(),
                needed: 4,
            });
        }
        let Some((c, cov, _)) = heading_fit(&used) else {
            return Err(CalibrationError::Unobservable {
                what: "the baseline",
                why: "the wheels turned in the same proportion in every window: the run needs turns (a spin or curves), not only straight driving".into(),
            });
        };
        res = ws
            .iter()
            .map(|w| w.d_theta - (c[0] * w.phi_r - c[1] * w.phi_l))
            .collect();
        let kept: Vec<f64> = res
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| *r)
            .collect();
        sigma = robust_sigma(&kept).max(1e-6);
        let next: Vec<bool> = res
            .iter()
            .map(|r| r.abs() <= opt.reject_sigma * sigma)
            .collect();
        last = Some((c, cov));
        if next == keep {
            break;
        }
        keep = next;
    }
    let (c, cov) = last.expect("at least one fit");
    let notes = ws
        .iter()
        .zip(&keep)
        .zip(&res)
        .filter(|((_, k), _)| !**k)
        .map(|((w, _), r)| {
            format!(
                "window {:.2}–{:.2} s set aside: the truth turned {:+.3} rad more than the wheels say ({:.1} robust σ; slip?)",
                w.t0,
                w.t1,
                r,
                r.abs() / sigma
            )
        })
        .collect();
    Ok(HeadingStage {
        c: [c[0], c[1]],
        cov,
        keep,
        notes,
    })
}

/// The two linear stages' answer: (R_l, R_r, b) and their variances.
struct TwoStage {
    x: [f64; 3],
    var: [f64; 3],
}

/// Stage 2 on the kept windows: with R = 2L·c, every displacement is linear
/// in the baseline b = 2L alone. The baseline depends on stage 1's c too:
/// b(c) re-solved at c ± h gives its gradient g, and var(b) = var₂(b) +
/// gᵀ C g with C stage 1's covariance. R = c·b then has gradient (b + c_r
/// g_r, c_r g_l) for R_r and (c_l g_r, b + c_l g_l) for R_l (the delta
/// method).
fn baseline_stage(
    angles: &WheelAngles,
    kept: &[&Window],
    [c_r, c_l]: [f64; 2],
    c_cov: &DMatrix<f64>,
) -> Result<TwoStage, CalibrationError> {
    let rows: Vec<[f64; 3]> = kept
        .iter()
        .flat_map(|w| displacement_rows(angles, w, c_r, c_l))
        .collect();
    let a = DMatrix::from_fn(rows.len(), 1, |i, _| c_r * rows[i][0] + c_l * rows[i][1]);
    let b = DVector::from_fn(rows.len(), |i, _| rows[i][2]);
    let Some((bx, b_cov, _)) = least_squares(&a, &b) else {
        return Err(CalibrationError::Unobservable {
            what: "the wheel radii",
            why: "the robot hardly moved".into(),
        });
    };
    let baseline = bx[0];
    let solve_b = |cr: f64, cl: f64| {
        let rows: Vec<[f64; 3]> = kept
            .iter()
            .flat_map(|w| displacement_rows(angles, w, cr, cl))
            .collect();
        let (mut num, mut den) = (0.0, 0.0);
        for r in &rows {
            let a = cr * r[0] + cl * r[1];
            num += a * r[2];
            den += a * a;
        }
        num / den
    };
    let h = 1e-6 * c_r.abs().max(c_l.abs());
    let g = [
        (solve_b(c_r + h, c_l) - solve_b(c_r - h, c_l)) / (2.0 * h),
        (solve_b(c_r, c_l + h) - solve_b(c_r, c_l - h)) / (2.0 * h),
    ];
    let quad = |v: [f64; 2]| {
        v[0] * v[0] * c_cov[(0, 0)]
            + 2.0 * v[0] * v[1] * c_cov[(0, 1)]
            + v[1] * v[1] * c_cov[(1, 1)]
    };
    let var_b2 = b_cov[(0, 0)];
    let var_b = var_b2 + quad(g);
    let var_rr = c_r * c_r * var_b2 + quad([baseline + c_r * g[0], c_r * g[1]]);
    let var_rl = c_l * c_l * var_b2 + quad([c_l * g[0], baseline + c_l * g[1]]);
    Ok(TwoStage {
        x: [c_l * baseline, c_r * baseline, baseline],
        var: [var_rl, var_rr, var_b],
    })
}

/// Refuses an estimate more than 30 % from the nominal robot's.
fn plausible_ls(what: &'static str, value: f64, nominal: f64) -> Result<(), CalibrationError> {
    let (low, high) = (0.7 * nominal, 1.3 * nominal);
    if (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(CalibrationError::Implausible {
            what,
            value,
            low,
            high,
            why: "more than 30 % from the nominal robot: check the clock offset, units, or slip",
        })
    }
}

/// RMS displacement error per kept window with the robot `p`, m.
fn residual_rms(angles: &WheelAngles, kept: &[&Window], p: &RobotParams) -> f64 {
    let (cr, cl) = (
        p.wheel_radius_right / p.baseline(),
        p.wheel_radius_left / p.baseline(),
    );
    let mut sum = 0.0;
    for w in kept {
        let [rx, ry] = displacement_rows(angles, w, cr, cl);
        let ex = rx[0] * p.wheel_radius_right + rx[1] * p.wheel_radius_left - rx[2];
        let ey = ry[0] * p.wheel_radius_right + ry[1] * p.wheel_radius_left - ry[2];
        sum += ex * ex + ey * ey;
    }
    (sum / kept.len() as f64).sqrt()
}

struct Joint<'a> {
    angles: &'a WheelAngles,
    windows: &'a [&'a Window],
    weights: (f64, f64),
    x: nalgebra::Vector3<f64>,
}

impl Joint<'_> {
    fn residuals_at(&self, x: &nalgebra::Vector3<f64>) -> DVector<f64> {
        let (r_l, r_r, b) = (x[0], x[1], x[2]);
        let (c_r, c_l) = (r_r / b, r_l / b);
        let mut out = Vec::with_capacity(3 * self.windows.len());
        for w in self.windows {
            out.push((w.d_theta - (c_r * w.phi_r - c_l * w.phi_l)) / self.weights.0);
            for row in displacement_rows(self.angles, w, c_r, c_l) {
                out.push((row[2] - (row[0] * r_r + row[1] * r_l)) / self.weights.1);
            }
        }
        DVector::from_vec(out)
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, nalgebra::Dyn, nalgebra::U3> for Joint<'_> {
    type ResidualStorage = nalgebra::storage::Owned<f64, nalgebra::Dyn>;
    type JacobianStorage = nalgebra::storage::Owned<f64, nalgebra::Dyn, nalgebra::U3>;
    type ParameterStorage = nalgebra::storage::Owned<f64, nalgebra::U3>;

    fn set_params(&mut self, x: &nalgebra::Vector3<f64>) {
        self.x = *x;
    }

    fn params(&self) -> nalgebra::Vector3<f64> {
        self.x
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        (self.x.iter().all(|v| *v > 0.0)).then(|| self.residuals_at(&self.x))
    }

    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, nalgebra::Dyn, nalgebra::U3>> {
        let r0 = self.residuals_at(&self.x);
        let mut j = nalgebra::OMatrix::<f64, nalgebra::Dyn, nalgebra::U3>::zeros(r0.len());
        for k in 0..3 {
            let h = 1e-7 * self.x[k];
            let mut x = self.x;
            x[k] += h;
            let r = self.residuals_at(&x);
            for i in 0..r0.len() {
                j[(i, k)] = (r[i] - r0[i]) / h;
            }
        }
        Some(j)
    }
}

/// Stage 3: the joint fit from `start` = (R_l, R_r, b); the estimate and its
/// covariance, or `None` if it does not converge.
fn refine(
    angles: &WheelAngles,
    windows: &[&Window],
    start: [f64; 3],
) -> Option<(nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>)> {
    use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
    let x0 = nalgebra::Vector3::from(start);
    // Weights: each group's RMS residual at the start, so both count alike.
    let probe = Joint {
        angles,
        windows,
        weights: (1.0, 1.0),
        x: x0,
    };
    let r = probe.residuals_at(&x0);
    let (mut sh, mut sd) = (0.0, 0.0);
    for (i, v) in r.iter().enumerate() {
        if i % 3 == 0 { sh += v * v } else { sd += v * v }
    }
    let n = windows.len() as f64;
    let weights = ((sh / n).sqrt().max(1e-9), (sd / (2.0 * n)).sqrt().max(1e-9));
    let (fit, report) = LevenbergMarquardt::new().minimize(Joint {
        angles,
        windows,
        weights,
        x: x0,
    });
    if !report.termination.was_successful() {
        return None;
    }
    let j = fit.jacobian()?;
    let res = fit.residuals()?;
    let dof = (res.len() as f64 - 3.0).max(1.0);
    let sigma2 = res.norm_squared() / dof;
    let cov = (j.transpose() * &j).try_inverse()? * sigma2;
    Some((fit.x, cov))
}
