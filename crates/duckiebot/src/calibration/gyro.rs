//! The gyro's bias, scale error and mounting sign from a log with wheel
//! odometry; or, trusting the gyro's scale, the baseline from its turn
//! (MODEL.md §9.7, §12).
//!
//! The log is cut into windows of at least [`Options::window`] seconds at
//! the wheels' samples. In window j the gyro turns G_j = ∫ω_m dt (its
//! samples are each the mean rate since the one before) over T_j, and the
//! wheels Θ_j = (R_r Δφ_r − R_l Δφ_l)/2L. With ω_m = g·ω + b,
//!
//!   G_j = g·Θ_j + b·T_j,
//!
//! fitted by weighted least squares: a window at rest (no wheel moved since
//! [`Options::settle`] before it) has Θ_j = 0 exactly and weighs by the
//! gyro's noise (N²T_j), so rest pins b; a moving window weighs by the
//! ticks' quantisation as well, and pins g. Windows whose residual is
//! beyond [`Options::reject_sigma`] robust σ are slip, set aside, and the
//! fit repeated. g's sign is the mounting sign, |g| − 1 the scale error.
//! Θ_j is the wheels' turn for the robot's baseline: with the gyro's scale
//! taken as known instead, the same fit gives the baseline,
//! 2L = g_known·2L_nominal/g.

use super::{
    Calibration, CalibrationError, Estimate, Param, WheelAngles, least_squares, loadable,
    robust_sigma,
};
use crate::imu::ImuSample;
use crate::params::RobotParams;
use nalgebra::{DMatrix, DVector};

/// What the fit solves for besides the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Solve {
    /// The gyro's scale error and mounting sign (the baseline known).
    #[default]
    Scale,
    /// The baseline (the gyro's scale and sign known, `params.imu`).
    Baseline,
}

/// Settings of [`calibrate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Shortest window, s (0.5).
    pub window: f64,
    /// How long after the last wheel movement a window may count as rest,
    /// s (0.3).
    pub settle: f64,
    /// Residuals beyond this many robust σ are set aside (4).
    pub reject_sigma: f64,
    /// A gap between gyro samples longer than this ends a window's
    /// usefulness, s (0.25).
    pub max_gap: f64,
    /// What to solve for.
    pub solve: Solve,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            window: 0.5,
            settle: 0.3,
            reject_sigma: 4.0,
            max_gap: 0.25,
            solve: Solve::Scale,
        }
    }
}

/// The gyro's turn, cumulative over its samples.
struct GyroTurn {
    t: Vec<f64>,
    turn: Vec<f64>,
}

impl GyroTurn {
    fn new(imu: &[ImuSample]) -> Result<Self, CalibrationError> {
        let mut t = Vec::with_capacity(imu.len());
        let mut turn = Vec::with_capacity(imu.len());
        let mut acc = 0.0;
        for (k, s) in imu.iter().enumerate() {
            if !(s.t.is_finite() && s.gyro_z.is_finite()) {
                return Err(CalibrationError::inconsistent(
                    format!(
                        "IMU sample {k}: time {} and rate {} must be finite numbers",
                        s.t, s.gyro_z
                    ),
                    &[],
                ));
            }
            if let Some(&last) = t.last() {
                if s.t < last {
                    return Err(CalibrationError::inconsistent(
                        format!(
                            "IMU sample {k}: time {} is earlier than the previous one, {last}",
                            s.t
                        ),
                        &[],
                    ));
                }
                acc += s.gyro_z * (s.t - last);
            }
            t.push(s.t);
            turn.push(acc);
        }
        Ok(Self { t, turn })
    }

    /// The turn (rad of ω_m) at `t`; `None` outside the samples. Within a
    /// sample's interval the turn grows evenly (its mean rate).
    fn at(&self, t: f64) -> Option<f64> {
        let n = self.t.len();
        if n < 2 || t < self.t[0] || t > self.t[n - 1] {
            return None;
        }
        let i = self.t.partition_point(|&x| x < t).clamp(1, n - 1);
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        Some(self.turn[i - 1] + w * (self.turn[i] - self.turn[i - 1]))
    }

    /// The longest gap between samples within [a, b], s.
    fn gap(&self, a: f64, b: f64) -> f64 {
        let i0 = self.t.partition_point(|&x| x <= a).saturating_sub(1);
        let i1 = self.t.partition_point(|&x| x < b).min(self.t.len() - 1);
        (i0..i1)
            .map(|i| self.t[i + 1] - self.t[i])
            .fold(0.0, f64::max)
    }
}

/// One window: the gyro's turn (rad of ω_m), its duration (s), the
/// wheels' turn (rad), whether it is at rest.
struct Window {
    gyro: f64,
    duration: f64,
    wheels: f64,
    rest: bool,
}

/// The least turn, rad in all, a run must make for the gyro's scale (a
/// quarter turn).
pub const MIN_TURN: f64 = std::f64::consts::FRAC_PI_2;

/// Calibrates the gyro (or the baseline) from `angles` and `imu`, both on
/// the robot's clock.
pub fn calibrate(
    params: &RobotParams,
    angles: &WheelAngles,
    imu: &[ImuSample],
    opt: &Options,
) -> Result<Calibration, CalibrationError> {
    if !(opt.window > 0.0 && opt.window.is_finite() && opt.settle >= 0.0) {
        return Err(CalibrationError::inconsistent(
            format!(
                "the window ({} s) must be positive and the settling time ({} s) not negative",
                opt.window, opt.settle
            ),
            &[],
        ));
    }
    let gyro = GyroTurn::new(imu)?;
    if let (Some(&a0), Some(&a1), Some(&g0), Some(&g1)) = (
        angles.t.first(),
        angles.t.last(),
        gyro.t.first(),
        gyro.t.last(),
    ) && (g1 < a0 || g0 > a1)
    {
        return Err(CalibrationError::inconsistent(
            format!(
                "the IMU log ({g0:.3} s to {g1:.3} s) does not overlap the encoder log ({a0:.3} s to {a1:.3} s), both counted from the encoder log's first stamp: different clocks, or of different runs?"
            ),
            &[],
        ));
    }
    let windows = windows(params, angles, &gyro, opt);
    let rest = windows.iter().filter(|w| w.rest).count();
    let moving = windows.len() - rest;
    if moving < 3 {
        return Err(CalibrationError::TooFew {
            what: "windows in which the robot turns",
            got: moving,
            needed: 3,
        });
    }
    // A run that never turns tells no scale (nor a baseline): the gyro's
    // turn over the wheels' would be noise over noise.
    let turned: f64 = windows.iter().map(|w| w.wheels.abs()).sum();
    if turned < MIN_TURN {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the gyro's scale",
            why: format!(
                "the run never turns (the wheels turn {turned:.3} rad in all, over {moving} windows in motion): drive turns, both ways, at least a quarter turn in all"
            ),
        });
    }
    // The bias and the scale trade against each other when every window
    // turns at one rate (the columns Θ and T nearly parallel).
    let (tt, zz, zt) = windows.iter().fold((0.0, 0.0, 0.0), |(a, b, c), w| {
        (
            a + w.duration * w.duration,
            b + w.wheels * w.wheels,
            c + w.wheels * w.duration,
        )
    });
    if zt.abs() > 0.995 * (tt * zz).sqrt() {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the gyro's scale",
            why: "every window turns at about the same rate, so a bias explains the gyro as well as a scale: leave the robot still for a few seconds, and turn both ways".into(),
        });
    }
    let imu_p = params.imu;
    let q = quantisation(params);
    let noise = imu_p.noise_density;
    let mut keep = vec![true; windows.len()];
    let mut fit = None;
    for _ in 0..6 {
        let g0 = fit.as_ref().map_or(imu_p.gain(), |f: &Fit| f.x[0]);
        let weight = |w: &Window| {
            let var = noise * noise * w.duration + if w.rest { 0.0 } else { g0 * g0 * q } + 1e-12;
            1.0 / var.sqrt()
        };
        let rows: Vec<&Window> = windows
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(w, _)| w)
            .collect();
        let a = DMatrix::from_fn(rows.len(), 2, |i, j| {
            let w = rows[i];
            weight(w) * if j == 0 { w.wheels } else { w.duration }
        });
        let b = DVector::from_fn(rows.len(), |i, _| weight(rows[i]) * rows[i].gyro);
        let (x, cov, _) = least_squares(&a, &b).ok_or_else(|| CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the gyro's scale and bias",
            why: "the windows kept do not tell a turn from a bias (no rest, or no turn)".into(),
        })?;
        let z: Vec<f64> = windows
            .iter()
            .map(|w| weight(w) * (w.gyro - x[0] * w.wheels - x[1] * w.duration))
            .collect();
        let kept_z: Vec<f64> = z
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(z, _)| *z)
            .collect();
        let spread = robust_sigma(&kept_z).max(1e-9);
        let next: Vec<bool> = z
            .iter()
            .map(|z| z.abs() <= opt.reject_sigma * spread)
            .collect();
        let settled = next == keep;
        fit = Some(Fit { x, cov });
        if settled {
            break;
        }
        keep = next;
    }
    let Fit { x, cov } = fit.expect("at least one fit");
    let (g, b) = (x[0], x[1]);
    let (sd_g, sd_b) = (cov[(0, 0)].max(0.0).sqrt(), cov[(1, 1)].max(0.0).sqrt());
    let set_aside = keep.iter().filter(|k| !**k).count();
    let mut out = params.clone();
    out.imu.bias = b;
    let mut notes = vec![format!(
        "{} windows ({rest} at rest, {moving} turning), {set_aside} set aside as slip",
        windows.len()
    )];
    if rest == 0 {
        notes.push(
            "no rest in the log: the bias comes from the turns alone (leave the robot still for a few seconds first)"
                .into(),
        );
    }
    let mut estimates = vec![Estimate {
        param: Param::GyroBias,
        value: b,
        stderr: Some(sd_b),
        unit: "rad/s",
    }];
    match opt.solve {
        Solve::Scale => {
            super::plausible(
                "the gyro's gain |g|",
                g.abs(),
                1.0,
                1.5,
                &[(57.3, "the rates are in °/s, not rad/s", &[])],
            )?;
            let sign = g.signum();
            out.imu.mounting_sign = sign;
            out.imu.scale_error = g.abs() - 1.0;
            if sign != params.imu.mounting_sign {
                notes.push(format!(
                    "the gyro reads turns with the opposite sign: mounting_sign set to {sign}"
                ));
            }
            estimates.push(Estimate {
                param: Param::GyroScaleError,
                value: g.abs() - 1.0,
                stderr: Some(sd_g),
                unit: "1",
            });
        }
        Solve::Baseline => {
            let known = imu_p.gain();
            let baseline = known * params.baseline() / g;
            super::plausible(
                "baseline",
                baseline,
                params.baseline(),
                1.5,
                &[(
                    -1.0,
                    "the gyro turns the other way from the wheels: its mounting sign is not the robot file's [imu] mounting_sign (calibrating the gyro's scale finds it)",
                    &[crate::Remedy::Drop(crate::Opt::SolveBaseline)],
                )],
            )?;
            out.half_axle = 0.5 * baseline;
            out.kinematics = out.whole_kinematics(params);
            estimates.push(Estimate {
                param: Param::Baseline,
                value: baseline,
                stderr: Some(baseline * sd_g / g.abs()),
                unit: "m",
            });
        }
    }
    loadable(&out)?;
    let rms = |g: f64, b: f64| {
        let r: Vec<f64> = windows
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(w, _)| w.gyro - g * w.wheels - b * w.duration)
            .collect();
        (r.iter().map(|v| v * v).sum::<f64>() / r.len().max(1) as f64).sqrt()
    };
    Ok(Calibration {
        method: "gyro",
        estimates,
        residual: Some((rms(imu_p.gain(), imu_p.bias), rms(g, b))),
        residual_unit: "RMS of each window's gyro turn less the model's, rad",
        params: out,
        notes,
        set_aside: Vec::new(),
    })
}

struct Fit {
    x: DVector<f64>,
    cov: DMatrix<f64>,
}

/// The ticks' quantisation in a window's wheel turn, rad²: four ends (two
/// wheels, start and end), each off by up to half a tick.
fn quantisation(params: &RobotParams) -> f64 {
    let (ml, mr) = params.metres_per_tick();
    2.0 * (ml * ml + mr * mr) / 12.0 / params.baseline().powi(2)
}

/// The windows of the log (see the module's documentation).
fn windows(
    params: &RobotParams,
    angles: &WheelAngles,
    gyro: &GyroTurn,
    opt: &Options,
) -> Vec<Window> {
    let (rl, rr, inv_b) = (
        params.wheel_radius_left,
        params.wheel_radius_right,
        1.0 / params.baseline(),
    );
    let a = angles;
    let mut out = Vec::new();
    let mut last_move = f64::NEG_INFINITY;
    // The open window's first sample and when a wheel last moved before it.
    let mut open: Option<(usize, f64)> = None;
    for k in 0..a.t.len() {
        if k > 0 && (a.left[k] != a.left[k - 1] || a.right[k] != a.right[k - 1]) {
            last_move = a.t[k];
        }
        let Some((s, moved_before)) = open else {
            open = Some((k, last_move));
            continue;
        };
        let (t0, t1) = (a.t[s], a.t[k]);
        if t1 - t0 < opt.window {
            continue;
        }
        open = Some((k, last_move));
        let rest = last_move == moved_before && t0 - moved_before >= opt.settle;
        let (Some(g0), Some(g1)) = (gyro.at(t0), gyro.at(t1)) else {
            continue;
        };
        if gyro.gap(t0, t1) > opt.max_gap {
            continue;
        }
        out.push(Window {
            gyro: g1 - g0,
            duration: t1 - t0,
            wheels: (rr * (a.right[k] - a.right[s]) - rl * (a.left[k] - a.left[s])) * inv_b,
            rest,
        });
    }
    out
}
