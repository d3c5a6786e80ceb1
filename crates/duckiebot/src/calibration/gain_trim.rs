//! Duckietown's gain/trim procedure (MODEL.md §8, §9): drive "straight" at a
//! commanded speed for a known time, measure where the robot ended.
//!
//! The node sends u_r = (g + t)/k·v/R and u_l = (g − t)/k·v/R for a twist
//! (v, 0). Each wheel's real rim speed is then v_r = v·w_r(g + t),
//! v_l = v·w_l(g − t) with unknown factors w (motor and wheel). From the end
//! point the run is an arc of length s and end heading θ (as in
//! [`super::two_step`]): v_r = (s + Lθ)/T, v_l = (s − Lθ)/T. The gain and
//! trim that make both wheels run at v are g' = (1/w_r + 1/w_l)/2 and
//! t' = (1/w_r − 1/w_l)/2.

use super::{Calibration, CalibrationError, Estimate, Param};
use crate::options::{Opt, Remedy};
use crate::params::RobotParams;

/// A straight run's command and measured outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// Commanded forward speed, m/s.
    pub speed: f64,
    /// How long it was commanded, s.
    pub duration: f64,
    /// Measured end point along the start heading, m.
    pub x: f64,
    /// Measured lateral end point (left positive), m.
    pub y: f64,
}

impl Run {
    /// Each measurement a finite number.
    pub fn validate(&self) -> Result<(), crate::OptionError> {
        Opt::Speed.check(self.speed)?;
        Opt::Duration.check(self.duration)?;
        Opt::X.check(self.x)?;
        Opt::Y.check(self.y)?;
        Ok(())
    }
}

/// New gain and trim for the robot that ran `run` with `current`'s.
pub fn calibrate(current: &RobotParams, run: &Run) -> Result<Calibration, CalibrationError> {
    run.validate()?;
    let (v, t) = (run.speed, run.duration);
    if !(v > 0.0 && t > 0.0 && v.is_finite() && t.is_finite() && run.x > 0.0 && run.y.is_finite()) {
        return Err(CalibrationError::inconsistent(
            "the run needs a positive speed, duration and forward distance",
            &[
                Remedy::Check(Opt::Speed),
                Remedy::Check(Opt::Duration),
                Remedy::Check(Opt::X),
            ],
        ));
    }
    if run.y.abs() > run.x {
        return Err(CalibrationError::inconsistent(
            format!(
                "a lateral drift of {} m over {} m forward is not a straight run (x along the start heading, y left positive, in metres)",
                crate::Shown(run.y),
                crate::Shown(run.x)
            ),
            &[Remedy::Check(Opt::X), Remedy::Check(Opt::Y)],
        ));
    }
    if !(v <= 10.0 && t <= 3600.0) {
        return Err(CalibrationError::inconsistent(
            format!(
                "a run at {} m/s for {} s is not a Duckiebot's: the speed is in m/s (about 0.2–0.5), the duration in s",
                crate::Shown(v),
                crate::Shown(t)
            ),
            &[],
        ));
    }
    let m = &current.kinematics;
    let theta = 2.0 * run.y.atan2(run.x);
    let chord = run.x.hypot(run.y);
    let h = 0.5 * theta;
    let s = if h.abs() < 1e-9 {
        chord
    } else {
        chord * h / h.sin()
    };
    let l = 0.5 * m.baseline;
    let (vr, vl) = ((s + l * theta) / t, (s - l * theta) / t);
    if vr <= 0.0 || vl <= 0.0 {
        return Err(CalibrationError::inconsistent(
            "the end point implies a wheel turning backwards: not a straight run",
            &[],
        ));
    }
    let w_r = vr / (v * (m.gain + m.trim));
    let w_l = vl / (v * (m.gain - m.trim));
    let gain = 0.5 * (1.0 / w_r + 1.0 / w_l);
    let trim = 0.5 * (1.0 / w_r - 1.0 / w_l);
    // The gain scales with speed·duration over the distance: a distance in
    // centimetres makes it a hundred times too small.
    super::plausible(
        "gain",
        gain,
        m.gain,
        3.0,
        &[
            (
                0.01,
                "the end point looks like centimetres: metres are expected",
                &[Remedy::Check(Opt::X)],
            ),
            (
                0.001,
                "the end point looks like millimetres: metres are expected",
                &[Remedy::Check(Opt::X)],
            ),
            (
                100.0,
                "the speed or duration looks too large a hundredfold (m/s and s expected)",
                &[Remedy::Check(Opt::Speed), Remedy::Check(Opt::Duration)],
            ),
        ],
    )?;
    if trim.abs() > 0.5 * gain {
        return Err(CalibrationError::Implausible {
            what: "trim",
            value: trim,
            low: -0.5 * gain,
            high: 0.5 * gain,
            why: "one wheel would need three times the other's drive (y is left positive, in metres; was the run meant straight?)",
            remedies: &[Remedy::Check(Opt::Y)],
        });
    }
    let mut params = current.clone();
    params.kinematics.gain = gain;
    params.kinematics.trim = trim;
    super::loadable(&params)?;
    Ok(Calibration {
        method: "gain-trim",
        estimates: vec![
            Estimate {
                param: Param::Gain,
                value: gain,
                stderr: None,
                unit: "1",
            },
            Estimate {
                param: Param::Trim,
                value: trim,
                stderr: None,
                unit: "1",
            },
        ],
        residual: Some((run.y.abs(), 0.0)),
        residual_unit: "predicted lateral drift of the same run, m",
        params,
        notes: if run.y.abs() > 0.10 {
            vec![format!(
                "lateral drift {:.3} m is above Duckietown's 0.10 m: the trim needed adjusting",
                run.y
            )]
        } else {
            Vec::new()
        },
        set_aside: Vec::new(),
    })
}
