//! The two-experiment method (MODEL.md §9): a straight run of measured length
//! gives the wheel radius, a spin in place of measured angle the baseline.
//!
//! Straight: the wheels turn Φ_l, Φ_r (rad) while A travels s, so
//! R_r Φ_r + R_l Φ_l = 2s. With a measured lateral drift y at the end of a
//! run of length D along its start heading, the path is taken as an arc:
//! its end heading is θ = 2·atan2(y, D), its length s = c·(θ/2)/sin(θ/2)
//! with chord c = √(D² + y²), and R_r Φ_r − R_l Φ_l = 2Lθ. Spin: the wheels
//! turn Φ'_l, Φ'_r while the robot turns A: R_r Φ'_r − R_l Φ'_l = 2LA.
//! Without drift R_l = R_r = R = 2s/(Φ_l + Φ_r) and L = R(Φ'_r − Φ'_l)/(2A);
//! with drift the three equations give R_l, R_r and L.

use super::{Calibration, CalibrationError, Estimate, Param, WheelAngles};
use crate::options::{Opt, Remedy};
use crate::params::RobotParams;

/// The measurements of the two experiments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Distance driven along the start heading, m.
    pub distance: f64,
    /// Lateral drift at the end of the straight run, m (left positive), if measured.
    pub drift: Option<f64>,
    /// Angle turned in the spin, rad (counter-clockwise positive).
    pub angle: f64,
}

impl Measured {
    /// Each measurement a finite number.
    pub fn validate(&self) -> Result<(), crate::OptionError> {
        Opt::Distance.check(self.distance)?;
        Opt::Drift.check_opt(self.drift)?;
        Opt::Angle.check(self.angle)?;
        Ok(())
    }
}

/// Calibrates from the two logs and the measurements.
pub fn calibrate(
    nominal: &RobotParams,
    straight: &WheelAngles,
    spin: &WheelAngles,
    m: &Measured,
) -> Result<Calibration, CalibrationError> {
    m.validate()?;
    if !(m.distance.is_finite() && m.distance > 0.0) {
        return Err(CalibrationError::inconsistent(
            format!(
                "the measured distance must be positive, got {}",
                crate::Shown(m.distance)
            ),
            &[Remedy::Check(Opt::Distance)],
        ));
    }
    if !(m.angle.is_finite() && m.angle != 0.0) {
        return Err(CalibrationError::inconsistent(
            format!(
                "the measured spin angle must be non-zero, got {}",
                crate::Shown(m.angle)
            ),
            &[Remedy::Check(Opt::Angle)],
        ));
    }
    let (pl, pr) = straight.span();
    let (ql, qr) = spin.span();
    if pl + pr <= 0.0 {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the wheel radius",
            why: "the wheels did not turn forward in the straight log".into(),
        });
    }
    // A spin in place turns the wheels against each other: their
    // difference is most of their travel (at least twice their common
    // part), whatever small drift it has.
    if (qr - ql).abs() < 1e-6 || (qr - ql).abs() < 2.0 * (qr + ql).abs() {
        return Err(CalibrationError::Unobservable {
            remedies: Vec::new(),
            what: "the baseline",
            why: "the wheels did not turn against each other in the spin log (is it a spin in place?)".into(),
        });
    }
    let (r_l, r_r, l) = match m.drift {
        None => {
            let r = 2.0 * m.distance / (pl + pr);
            (r, r, r * (qr - ql) / (2.0 * m.angle))
        }
        Some(y) => {
            let theta = 2.0 * y.atan2(m.distance);
            let chord = m.distance.hypot(y);
            let h = 0.5 * theta;
            let s = if h.abs() < 1e-9 {
                chord
            } else {
                chord * h / h.sin()
            };
            // Unknowns (R_r, R_l, L):
            //   Φ_r R_r + Φ_l R_l          = 2s
            //   Φ_r R_r − Φ_l R_l − 2θ L   = 0
            //   Φ'_r R_r − Φ'_l R_l − 2A L = 0
            let a =
                nalgebra::Matrix3::new(pr, pl, 0.0, pr, -pl, -2.0 * theta, qr, -ql, -2.0 * m.angle);
            let b = nalgebra::Vector3::new(2.0 * s, 0.0, 0.0);
            let x = a
                .lu()
                .solve(&b)
                .ok_or_else(|| CalibrationError::Unobservable {
                    remedies: Vec::new(),
                    what: "the wheel radii",
                    why: "the straight and spin runs do not separate the two wheels".into(),
                })?;
            (x[1], x[0], x[2])
        }
    };
    // A radius scales with the distance given, the baseline with the
    // radius over the angle: unit mix-ups show as these ratios.
    const DISTANCE: &[Remedy] = &[Remedy::Check(Opt::Distance)];
    const ANGLE: &[Remedy] = &[Remedy::Check(Opt::Angle)];
    const RADIUS_CAUSES: [super::Cause; 3] = [
        (
            100.0,
            "the distance looks like centimetres: metres are expected",
            DISTANCE,
        ),
        (
            1000.0,
            "the distance looks like millimetres: metres are expected",
            DISTANCE,
        ),
        (
            0.01,
            "the distance looks too short a hundredfold: metres are expected",
            DISTANCE,
        ),
    ];
    const BASELINE_CAUSES: [super::Cause; 4] = [
        (
            180.0 / std::f64::consts::PI,
            "the angle looks like radians given where degrees were read, or the spin log is not of this spin",
            ANGLE,
        ),
        (
            std::f64::consts::PI / 180.0,
            "the angle looks like degrees: radians are expected",
            ANGLE,
        ),
        (
            -1.0,
            "the angle has the wrong sign: counter-clockwise is positive",
            ANGLE,
        ),
        (
            -std::f64::consts::PI / 180.0,
            "the angle looks like degrees, and has the wrong sign (counter-clockwise is positive)",
            ANGLE,
        ),
    ];
    for (what, v, n) in [
        ("wheel_radius_left", r_l, nominal.wheel_radius_left),
        ("wheel_radius_right", r_r, nominal.wheel_radius_right),
    ] {
        super::plausible(what, v, n, 1.5, &RADIUS_CAUSES)?;
    }
    super::plausible(
        "baseline",
        2.0 * l,
        nominal.baseline(),
        1.5,
        &BASELINE_CAUSES,
    )?;
    let mut params = nominal.clone();
    params.wheel_radius_left = r_l;
    params.wheel_radius_right = r_r;
    params.half_axle = l;
    params.kinematics = params.whole_kinematics(nominal);
    super::loadable(&params)?;
    // Residual: distance and angle errors of dead reckoning before and after.
    let predicted = |p: &RobotParams| {
        let s = 0.5 * (p.wheel_radius_right * pr + p.wheel_radius_left * pl);
        let a = (p.wheel_radius_right * qr - p.wheel_radius_left * ql) / p.baseline();
        ((s - m.distance).powi(2) + (p.half_axle * (a - m.angle)).powi(2)).sqrt()
    };
    Ok(Calibration {
        method: "two-step",
        estimates: vec![
            Estimate {
                param: Param::WheelRadiusLeft,
                value: r_l,
                stderr: None,
                unit: "m",
            },
            Estimate {
                param: Param::WheelRadiusRight,
                value: r_r,
                stderr: None,
                unit: "m",
            },
            Estimate {
                param: Param::Baseline,
                value: 2.0 * l,
                stderr: None,
                unit: "m",
            },
        ],
        residual: Some((predicted(nominal), predicted(&params))),
        residual_unit: "error of the two measurements as a distance, m",
        params,
        notes: Vec::new(),
        set_aside: Vec::new(),
    })
}
