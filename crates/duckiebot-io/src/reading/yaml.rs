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
/// `baseline`; a file's `k` is Duckietown's proportional law, so it comes
/// with no offset (MODEL.md §8.3). The result is validated.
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
    // A file's k is Duckietown's proportional law: the preset's offset
    // (its motors' PWM floor) does not belong to it.
    if c.k.is_some() {
        p.kinematics.offset = 0.0;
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

/// Duckietown's encoder calibration file
/// (`/data/config/calibrations/encoder/<left|right>/<robot>.yaml`), as
/// dt-duckiebot-interface's wheel encoder node reads it: its `resolution`,
/// ticks per revolution, overriding the node's default (other keys are
/// ignored).
#[derive(Debug, Deserialize)]
struct EncoderFile {
    resolution: Option<serde_yaml_ng::Value>,
}

/// The `resolution` an encoder calibration file at `path` gives, ticks per
/// revolution: a whole number the encoder's message can hold (1 to 65535)
/// and a robot file takes.
pub fn read_encoder_calibration(path: &Path) -> Result<u32, InputError> {
    let text = crate::input::read_small_text(path, MAX_CALIBRATION_BYTES, "calibration file")?;
    crate::input::check_nesting(path, &text, 8, 16, "Duckietown encoder calibration file")?;
    let f: EncoderFile = serde_yaml_ng::from_str(&text).map_err(|e| {
        let line = e.location().map(|l| l.line() as u64);
        InputError::at(path, line, None, e.to_string())
    })?;
    let bad = |why: String| InputError::at(path, None, Some("resolution"), why);
    let value = f.resolution.ok_or_else(|| {
        bad("no 'resolution' key: expected the encoder's ticks per revolution".into())
    })?;
    let n = value
        .as_u64()
        .filter(|&n| (1..=u64::from(u16::MAX)).contains(&n))
        .ok_or_else(|| {
            bad(format!(
                "{} is not a resolution: a whole number of ticks per revolution, 1 to 65535",
                crate::error::escaped(serde_yaml_ng::to_string(&value).unwrap_or_default().trim())
            ))
        })?;
    Ok(n as u32)
}

/// The calibration files a Duckiebot keeps for robot `veh` under `dir`
/// (`/data/config/calibrations` on the robot): kinematics, and each
/// wheel's encoder.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CalibrationFiles {
    /// `kinematics/<veh>.yaml`.
    pub kinematics: std::path::PathBuf,
    /// `encoder/left/<veh>.yaml`, `encoder/right/<veh>.yaml`.
    pub encoders: [std::path::PathBuf; 2],
}

impl CalibrationFiles {
    /// Under `dir`, for robot `veh`.
    pub fn of(dir: &Path, veh: &str) -> Self {
        let file = format!("{veh}.yaml");
        Self {
            kinematics: dir.join("kinematics").join(&file),
            encoders: [
                dir.join("encoder").join("left").join(&file),
                dir.join("encoder").join("right").join(&file),
            ],
        }
    }
}

/// The robot the front-ends run with, and what it was made of: one rule
/// for the command (`--robot`, `--calibration`, `--calibration-dir`), the
/// node (`~robot`, `~calibration`, `~calibration_dir`) and the Python
/// package.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedRobot {
    /// The robot, validated.
    pub params: RobotParams,
    /// One line each: the robot (preset or file), the kinematics
    /// calibration used or not found, the encoders' resolution and where
    /// it came from.
    pub said: Vec<String>,
}

/// Loads the robot `spec` (a preset's name or a robot TOML file), then
/// Duckietown's calibrations on top: the kinematics YAML `calibration`, or
/// else `dir`'s for robot `veh` when it exists; and `dir`'s encoder files,
/// whose `resolution` (the same for both wheels: a robot has one
/// `ticks_per_revolution`) overrides the robot's.
pub fn load_robot_with(
    spec: &str,
    calibration: Option<&Path>,
    dir: Option<&Path>,
    veh: &str,
) -> Result<LoadedRobot, InputError> {
    let mut params = crate::load_robot(spec)?;
    let mut said = vec![match RobotParams::preset(spec) {
        Some(_) => format!("robot: the {} preset", params.name),
        None => format!("robot: {}", crate::error::escaped(spec)),
    }];
    let files = dir.map(|d| CalibrationFiles::of(d, veh));
    let kinematics = match (calibration, &files) {
        (Some(c), _) => Some(c.to_path_buf()),
        (None, Some(f)) if f.kinematics.is_file() => Some(f.kinematics.clone()),
        (None, Some(f)) => {
            said.push(format!(
                "kinematics calibration: none at {} (the robot's own numbers)",
                f.kinematics.display()
            ));
            None
        }
        (None, None) => None,
    };
    if let Some(path) = kinematics {
        params = read_calibration(&params, &path)?;
        said.push(format!("kinematics calibration: {}", path.display()));
    }
    if let Some(f) = &files {
        let mut found = [None, None];
        for (slot, path) in found.iter_mut().zip(&f.encoders) {
            if path.is_file() {
                *slot = Some(read_encoder_calibration(path)?);
            }
        }
        let robot = params.ticks_per_revolution;
        let [l, r] = found.map(|n| n.unwrap_or(robot));
        if l != r {
            let which = |k: usize| match found[k] {
                Some(n) => format!("{n} ({})", f.encoders[k].display()),
                None => format!(
                    "{robot} (the robot's: no file at {})",
                    f.encoders[k].display()
                ),
            };
            return Err(InputError::at(
                &f.encoders[usize::from(found[0].is_none())],
                None,
                Some("resolution"),
                format!(
                    "the two encoders' resolutions differ, left {} and right {}: a robot has one ticks_per_revolution (give both files the same, or set it in a robot file)",
                    which(0),
                    which(1)
                ),
            ));
        }
        if found.iter().any(Option::is_some) {
            let mut p = params.clone();
            p.ticks_per_revolution = l;
            p.validate().map_err(|e| {
                InputError::at(&f.encoders[0], None, Some("resolution"), e.to_string())
            })?;
            params = p;
            said.push(format!(
                "encoders: {l} ticks per revolution, from {}",
                f.encoders
                    .iter()
                    .zip(found)
                    .filter(|(_, n)| n.is_some())
                    .map(|(p, _)| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(" and ")
            ));
        } else {
            said.push(format!(
                "encoders: {robot} ticks per revolution (the robot's; no file at {} or {})",
                f.encoders[0].display(),
                f.encoders[1].display()
            ));
        }
    }
    Ok(LoadedRobot { params, said })
}
