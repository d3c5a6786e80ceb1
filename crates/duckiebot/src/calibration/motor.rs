//! Motor identification (MODEL.md §7, §9): a step-response log → first-order
//! gain and time constant, the dead band, and the steady-state line
//! command → φ̇; with voltages and currents, the DC motor's constants.
//!
//! The log is cut where the command changes. Each piece is fitted with
//! φ̇(t) = s + (φ̇₀ − s)·e^(−(t − t₀)/τ) by Levenberg–Marquardt (its initial
//! speed φ̇₀ measured, its steady speed s and τ free). The steady speeds
//! against the commands give the line φ̇ = slope·u + intercept (least
//! squares); the dead band is the largest command that did not move the
//! wheel. With voltage commands and a current log, every sample obeys
//! V = R_a i + K_b ω_m (ω_m = nφ̇, n the gear ratio, L_a neglected): a
//! linear fit over the transients gives R_a and K_b, then K_i = K_b (SI
//! units), b = K_i i/ω_m at no-load steady state, and the inertia at the
//! motor shaft J = τ (R_a b + K_i K_b)/R_a.

use super::{Calibration, CalibrationError, Estimate, Param, least_squares};
use crate::params::RobotParams;
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn, U2, Vector2};

/// One sample of a step-response log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSample {
    /// s.
    pub t: f64,
    /// Duty cycle or voltage (V), as the log says.
    pub command: f64,
    /// Wheel speed, rad/s.
    pub speed: f64,
    /// Armature current, A, when logged.
    pub current: Option<f64>,
}

/// One piece's fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFit {
    /// When the command changed, s.
    pub t0: f64,
    /// The command held.
    pub command: f64,
    /// Steady speed, rad/s.
    pub steady: f64,
    /// Time constant, s.
    pub time_constant: f64,
    /// Mean current over the last fifth of the piece, A.
    pub current: Option<f64>,
}

struct Exponential<'a> {
    t: &'a [f64],
    y: &'a [f64],
    y0: f64,
    p: Vector2<f64>,
}

impl LeastSquaresProblem<f64, Dyn, U2> for Exponential<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U2>;
    type ParameterStorage = Owned<f64, U2>;

    fn set_params(&mut self, x: &Vector2<f64>) {
        self.p = *x;
    }

    fn params(&self) -> Vector2<f64> {
        self.p
    }

    /// Parameters (s, ln τ): the logarithm keeps τ positive.
    fn residuals(&self) -> Option<DVector<f64>> {
        let (s, tau) = (self.p[0], self.p[1].exp());
        Some(DVector::from_iterator(
            self.t.len(),
            self.t
                .iter()
                .zip(self.y)
                .map(|(&t, &y)| s + (self.y0 - s) * (-t / tau).exp() - y),
        ))
    }

    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U2>> {
        let (s, tau) = (self.p[0], self.p[1].exp());
        let mut j = nalgebra::OMatrix::<f64, Dyn, U2>::zeros(self.t.len());
        for (i, &t) in self.t.iter().enumerate() {
            let e = (-t / tau).exp();
            j[(i, 0)] = 1.0 - e;
            j[(i, 1)] = (self.y0 - s) * e * t / tau;
        }
        Some(j)
    }
}

/// Fits every piece of constant command with at least 10 samples.
pub fn fit_steps(samples: &[MotorSample]) -> Vec<StepFit> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < samples.len() {
        let mut end = start;
        while end < samples.len() && samples[end].command == samples[start].command {
            end += 1;
        }
        let piece = &samples[start..end];
        if piece.len() >= 10 {
            let t0 = piece[0].t;
            let t: Vec<f64> = piece.iter().map(|s| s.t - t0).collect();
            let y: Vec<f64> = piece.iter().map(|s| s.speed).collect();
            let tail = &y[y.len() * 4 / 5..];
            let guess = tail.iter().sum::<f64>() / tail.len() as f64;
            let problem = Exponential {
                t: &t,
                y: &y,
                y0: y[0],
                p: Vector2::new(guess, (t[t.len() - 1] / 5.0).ln()),
            };
            let (fit, report) = LevenbergMarquardt::new().minimize(problem);
            let moved = (fit.p[0] - y[0]).abs() > 1e-6;
            let current_tail: Vec<f64> = piece[piece.len() * 4 / 5..]
                .iter()
                .filter_map(|s| s.current)
                .collect();
            out.push(StepFit {
                t0,
                command: piece[0].command,
                steady: if report.termination.was_successful() {
                    fit.p[0]
                } else {
                    guess
                },
                time_constant: if report.termination.was_successful() && moved {
                    fit.p[1].exp()
                } else {
                    f64::NAN
                },
                current: (!current_tail.is_empty())
                    .then(|| current_tail.iter().sum::<f64>() / current_tail.len() as f64),
            });
        }
        start = end;
    }
    out
}

/// Identifies the motor from a step-response log; `voltage` says the
/// commands are volts (else duty cycles, and the result's `k` is the
/// kinematics node's motor constant).
pub fn calibrate(
    nominal: &RobotParams,
    samples: &[MotorSample],
    voltage: bool,
) -> Result<Calibration, CalibrationError> {
    if samples.len() < 20 {
        return Err(CalibrationError::TooFew {
            what: "samples",
            got: samples.len(),
            needed: 20,
        });
    }
    if samples
        .windows(2)
        .any(|w| w[1].t <= w[0].t || w[1].t.is_nan())
    {
        return Err(CalibrationError::inconsistent(
            "times must increase strictly",
            &[],
        ));
    }
    let fits = fit_steps(samples);
    let max_speed = fits.iter().map(|f| f.steady.abs()).fold(0.0, f64::max);
    let moving: Vec<&StepFit> = fits
        .iter()
        .filter(|f| f.command != 0.0 && f.steady.abs() > 0.02 * max_speed)
        .collect();
    if moving.len() < 2 {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the steady-state line",
            why: format!(
                "{} step(s) moved the wheel: give at least two different non-zero commands",
                moving.len()
            ),
        });
    }
    let a = DMatrix::from_fn(moving.len(), 2, |i, j| {
        if j == 0 { moving[i].command } else { 1.0 }
    });
    let b = DVector::from_fn(moving.len(), |i, _| moving[i].steady);
    let Some((line, cov, _)) = least_squares(&a, &b) else {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the steady-state line",
            why: "all moving steps had the same command".into(),
        });
    };
    let taus: Vec<f64> = moving
        .iter()
        .map(|f| f.time_constant)
        .filter(|t| t.is_finite())
        .collect();
    let tau = median(&taus);
    let tau_se = if taus.len() > 1 {
        let m = taus.iter().sum::<f64>() / taus.len() as f64;
        (taus.iter().map(|t| (t - m).powi(2)).sum::<f64>()
            / (taus.len() - 1) as f64
            / taus.len() as f64)
            .sqrt()
    } else {
        f64::NAN
    };
    let still = fits
        .iter()
        .filter(|f| f.command != 0.0 && f.steady.abs() <= 0.02 * max_speed)
        .map(|f| f.command.abs())
        .fold(0.0, f64::max);
    let dead_band = if still > 0.0 {
        still
    } else {
        (-line[1] / line[0]).max(0.0)
    };
    let mut params = nominal.clone();
    let mut estimates = vec![
        Estimate {
            param: Param::Slope,
            value: line[0],
            stderr: Some(cov[(0, 0)].sqrt()),
            unit: if voltage {
                "rad/s per V"
            } else {
                "rad/s per unit duty"
            },
        },
        Estimate {
            param: Param::Intercept,
            value: line[1],
            stderr: Some(cov[(1, 1)].sqrt()),
            unit: "rad/s",
        },
        Estimate {
            param: Param::TimeConstant,
            value: tau,
            stderr: tau_se.is_finite().then_some(tau_se),
            unit: "s",
        },
        Estimate {
            param: Param::DeadBand,
            value: dead_band,
            stderr: None,
            unit: if voltage { "V" } else { "duty" },
        },
    ];
    let mut notes = vec![format!(
        "{} steps fitted, {} moved the wheel",
        fits.len(),
        moving.len()
    )];
    // The slope is k (rad/s per unit duty) or its analogue per volt.
    let nominal_slope = if voltage {
        nominal.kinematics.k / nominal.physics.driver.supply_voltage
    } else {
        nominal.kinematics.k
    };
    let as_duty: &[super::Cause] = if voltage {
        &[(
            nominal.physics.driver.supply_voltage,
            "the commands look like duty cycles, not volts",
            &[crate::Remedy::Drop(crate::Opt::Voltage)],
        )]
    } else {
        &[]
    };
    let causes: Vec<super::Cause> = as_duty
        .iter()
        .copied()
        .chain::<[super::Cause; 4]>([
            (
                -1.0,
                "the speed falls as the command rises: the command's or the speed's sign is reversed (a left wheel logged mirrored?)",
                &[],
            ),
            (
                180.0 / std::f64::consts::PI,
                "the speed looks like degrees per second: rad/s expected",
                &[],
            ),
            (
                60.0 / std::f64::consts::TAU,
                "the speed looks like revolutions per minute: rad/s expected",
                &[],
            ),
            (
                1.0 / std::f64::consts::TAU,
                "the speed looks like revolutions per second: rad/s expected",
                &[],
            ),
        ])
        .collect();
    super::plausible("slope", line[0], nominal_slope, 3.0, &causes)?;
    if !tau.is_finite() {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the time constant",
            why: "the speed follows each step within one sample: log faster than the motor responds (every 10 ms or quicker)".into(),
        });
    }
    if !(tau > 0.0 && tau < 10.0) {
        return Err(CalibrationError::Implausible {
            what: "time_constant",
            value: tau,
            low: 0.0,
            high: 10.0,
            why: "a motor settles in well under a second: check the time column's units",
            remedies: &[],
        });
    }
    if !voltage {
        params.kinematics.k = line[0];
        params.kinematics.offset = line[1].max(0.0);
        notes.push(
            "the slope is the kinematics node's k (rad/s per unit duty), the intercept the mapping's offset (which Duckietown's YAML cannot hold)"
                .into(),
        );
    }
    let with_current: Vec<&&StepFit> = moving.iter().filter(|f| f.current.is_some()).collect();
    if voltage && with_current.len() >= 2 {
        // V = R_a i + K_b ω_m + V₀ sign(V) holds at every instant beyond
        // the dead zone V₀ (inductance neglected; MODEL.md §7, §8.3); the
        // transients, where i and ω_m move apart, separate R_a from K_b, and
        // the steps' different voltages give V₀. A sample at rest with no
        // current is inside the dead zone (or off) and says nothing.
        let n = nominal.physics.motor.gear_ratio;
        let rows: Vec<(f64, f64, f64)> = samples
            .iter()
            .filter_map(|s| s.current.map(|i| (i, n * s.speed, s.command)))
            .filter(|&(i, w, _)| i != 0.0 || w != 0.0)
            .collect();
        let a = DMatrix::from_fn(rows.len(), 3, |r, j| match j {
            0 => rows[r].0,
            1 => rows[r].1,
            _ => rows[r].2.signum(),
        });
        let v = DVector::from_fn(rows.len(), |r, _| rows[r].2);
        let Some((k, kcov, _)) = least_squares(&a, &v) else {
            return Err(CalibrationError::Unobservable {
                remedies: Vec::new(),
                what: "the armature resistance",
                why: "current and speed never moved apart: log the transients after each step"
                    .into(),
            });
        };
        let (r_a, k_b, dead_zone) = (k[0], k[1], k[2].max(0.0));
        if !(r_a > 0.0 && k_b > 0.0) {
            return Err(CalibrationError::Implausible {
                what: if r_a > 0.0 {
                    "back_emf"
                } else {
                    "armature_resistance"
                },
                value: if r_a > 0.0 { k_b } else { r_a },
                low: 0.0,
                high: f64::INFINITY,
                why: "a motor's resistance and back-EMF constant are positive: the current's sign or units (A), or the voltages, are off",
                remedies: &[],
            });
        }
        // At no-load steady state K_i i = b ω_m.
        let b_visc = with_current
            .iter()
            .map(|f| k_b * f.current.unwrap_or(0.0) / (n * f.steady))
            .sum::<f64>()
            / with_current.len() as f64;
        let inertia = tau * (r_a * b_visc + k_b * k_b) / r_a;
        estimates.push(Estimate {
            param: Param::ArmatureResistance,
            value: r_a,
            stderr: Some(kcov[(0, 0)].sqrt()),
            unit: "ohm",
        });
        estimates.push(Estimate {
            param: Param::BackEmf,
            value: k_b,
            stderr: Some(kcov[(1, 1)].sqrt()),
            unit: "V s/rad",
        });
        estimates.push(Estimate {
            param: Param::DeadZone,
            value: dead_zone,
            stderr: Some(kcov[(2, 2)].sqrt()),
            unit: "V",
        });
        estimates.push(Estimate {
            param: Param::Friction,
            value: b_visc,
            stderr: None,
            unit: "N m s/rad",
        });
        estimates.push(Estimate {
            param: Param::ShaftInertia,
            value: inertia,
            stderr: None,
            unit: "kg m^2",
        });
        let m = &mut params.physics.motor;
        m.resistance = r_a;
        m.back_emf = k_b;
        m.torque_constant = k_b;
        m.friction = b_visc;
        m.dead_zone = dead_zone;
        notes.push("shaft_inertia is everything the motor accelerates, seen at its shaft".into());
    }
    super::loadable(&params)?;
    Ok(Calibration {
        method: "motor",
        estimates,
        residual: None,
        residual_unit: "",
        params,
        notes,
        set_aside: Vec::new(),
    })
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        f64::NAN
    } else {
        s[s.len() / 2]
    }
}
