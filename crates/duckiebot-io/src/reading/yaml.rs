//! Duckietown's kinematics calibration file
//! (`/data/config/calibrations/kinematics/<robot>.yaml`, MODEL.md §8).

use crate::error::InputError;
use duckiebot::{DutyCycleMap, RobotParams};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file's keys. Absent keys keep the value they had (as the kinematics
/// node starts from its defaults); other keys (`calibration_time`, …) are
/// ignored.
#[derive(Debug, Default, Deserialize)]
struct CalibrationFile {
    baseline: Option<f64>,
    gain: Option<f64>,
    k: Option<f64>,
    limit: Option<f64>,
    radius: Option<f64>,
    trim: Option<f64>,
    v_max: Option<f64>,
    omega_max: Option<f64>,
}

/// Applies a calibration file's text onto `base`; `file` names it in errors.
/// The robot's wheel radii and half axle follow the file's `radius` and
/// `baseline`. The result is validated.
pub fn apply_calibration(
    base: &RobotParams,
    text: &str,
    file: &Path,
) -> Result<RobotParams, InputError> {
    let c: CalibrationFile = if text.trim().is_empty() {
        return Err(InputError::at(
            file,
            None,
            None,
            "empty file: expected Duckietown kinematics keys (baseline, gain, k, limit, radius, trim, v_max, omega_max)",
        ));
    } else {
        crate::input::check_nesting(file, text, 8, 16, "Duckietown calibration file")?;
        serde_yaml_ng::from_str(text).map_err(|e| {
            let line = e.location().map(|l| l.line() as u64);
            InputError::at(file, line, None, e.to_string())
        })?
    };
    if let Some(b) = c.baseline
        && let Err(e) = duckiebot::Opt::Baseline.check(b)
    {
        return Err(InputError::at(
            file,
            None,
            Some("baseline"),
            format!(
                "{} m is not a baseline ({})",
                duckiebot::Shown(b),
                e.allowed
            ),
        ));
    }
    let mut p = base.clone();
    let m = &mut p.kinematics;
    for (slot, value) in [
        (&mut m.baseline, c.baseline),
        (&mut m.gain, c.gain),
        (&mut m.k, c.k),
        (&mut m.limit, c.limit),
        (&mut m.radius, c.radius),
        (&mut m.trim, c.trim),
        (&mut m.v_max, c.v_max),
        (&mut m.omega_max, c.omega_max),
    ] {
        if let Some(v) = value {
            *slot = v;
        }
    }
    let p = p.with_geometry_from_calibration();
    p.validate()
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?;
    Ok(p)
}

/// The largest calibration file read: 64 KiB (real ones are about 200
/// bytes; the YAML parser takes seconds on a large deeply nested text).
pub const MAX_CALIBRATION_BYTES: u64 = 64 << 10;

/// Reads a calibration file and applies it onto `base`.
pub fn read_calibration(base: &RobotParams, path: &Path) -> Result<RobotParams, InputError> {
    let text = crate::input::read_small_text(path, MAX_CALIBRATION_BYTES, "calibration file")?;
    apply_calibration(base, &text, path)
}

#[derive(Serialize)]
struct Out<'a> {
    baseline: f64,
    gain: f64,
    k: f64,
    limit: f64,
    radius: f64,
    trim: f64,
    v_max: f64,
    omega_max: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    calibration_time: Option<&'a str>,
}

/// What Duckietown's calibration YAML cannot hold of `params` (MODEL.md
/// §8), in words: it has one wheel radius, so unequal wheels become their
/// mean and their difference lives only in the trim, which odometry read
/// back from the file (`--calibration`) does not use; and it has no motor
/// offset.
pub fn yaml_losses(params: &duckiebot::RobotParams) -> Vec<String> {
    let mut out = Vec::new();
    if params.kinematics.offset != 0.0 {
        out.push(format!(
            "Duckietown's calibration has no motor offset: the {:.3} rad/s above the dead band (the PWM floor) is dropped, so the node's proportional k over-drives slow wheels; the TOML keeps it",
            params.kinematics.offset
        ));
    }
    let (l, r) = (params.wheel_radius_left, params.wheel_radius_right);
    if (l / r - 1.0).abs() <= 1e-6 {
        return out;
    }
    out.push(format!(
        "Duckietown's calibration holds one wheel radius: the wheels' {:.5} m and {:.5} m become their mean {:.5} m, and their difference (R_r/R_l = {:.5}) lives only in the trim, which drives straight but which odometry read back from the YAML does not use: for odometry, load the TOML",
        l,
        r,
        0.5 * (l + r),
        r / l
    ));
    out
}

/// The calibration file's text for `map`.
pub fn calibration_yaml(map: &DutyCycleMap) -> String {
    let out = Out {
        baseline: map.baseline,
        gain: map.gain,
        k: map.k,
        limit: map.limit,
        radius: map.radius,
        trim: map.trim,
        v_max: map.v_max,
        omega_max: map.omega_max,
        calibration_time: None,
    };
    serde_yaml_ng::to_string(&out).expect("plain numbers serialise")
}
