//! The calibration's report and the stretches set aside (MODEL.md §9.2).

use super::*;

/// The calibration's report: estimates with standard errors, the robot,
/// residuals before and after, and notes (windows set aside, weights,
/// what the prior settled).
pub(super) fn report(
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
        crate::calibration::plausible(what, value, nominal, 1.4, &[])?;
    }
    let mut params = nominal.clone();
    params.wheel_radius_left = u.r_l;
    params.wheel_radius_right = u.r_r;
    params.half_axle = 0.5 * u.b;
    params.kinematics = params.whole_kinematics(nominal);
    crate::calibration::loadable(&params)?;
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
pub(super) const MERGE_GAP: f64 = 0.5;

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
    pub(super) fn note(&self) -> String {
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

pub(super) fn set_aside(
    windows: &[Window],
    keep: &[bool],
    heading: &[Option<f64>],
) -> Vec<SetAside> {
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
