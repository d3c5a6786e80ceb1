//! The node's parameters read into its [`Settings`]: ROS's text (the
//! command line's `_key:=value`, else the parameter server's) parsed here,
//! every value checked by the library's rules ([`Settings::validate`]),
//! every error worded with ROS's names ([`Ros`]: `~max_gap`).

use crate::live::Settings;
use duckiebot::options::defaults;
use duckiebot::{Explain, Naming, Opt, OptionError, WheelNoise};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// ROS's spelling of an option: a private parameter, `~max_gap`.
pub struct Ros;

impl Naming for Ros {
    fn name(&self, opt: Opt) -> String {
        format!("~{}", opt.key())
    }
    fn assign(&self, opt: Opt, value: &str) -> String {
        format!("_{}:={value}", opt.key())
    }
}

/// A bad parameter, worded for a ROS user.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ParamError(pub String);

impl ParamError {
    fn of(e: &dyn Explain) -> Self {
        Self(e.explain(&Ros))
    }
}

/// The private parameters the node reads.
pub const NAMES: [&str; 16] = [
    "robot",
    "calibration",
    "calibration_dir",
    "covariance",
    "method",
    "pairing",
    "max_gap",
    "max_wheel_speed",
    "use_imu",
    "fusion",
    "timeout",
    "stale_speed",
    "frame_id",
    "child_frame_id",
    "publish_tf",
    "veh",
];

/// Parameters: the command line's, else the parameter server's.
#[derive(Debug, Clone, Default)]
pub struct Params {
    /// From the command line (`_key:=value`).
    pub given: BTreeMap<String, String>,
    /// From the parameter server.
    pub server: HashMap<String, String>,
}

impl Params {
    /// The value of `key`, as text.
    pub fn get(&self, key: &str) -> Option<String> {
        self.given
            .get(key)
            .or_else(|| self.server.get(key))
            .cloned()
    }

    /// `key` parsed as a `T`, or `default` when not given.
    pub fn parse<T: std::str::FromStr>(&self, key: &str, default: T) -> Result<T, ParamError>
    where
        T::Err: std::fmt::Display,
    {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse()
                .map_err(|e| ParamError(format!("parameter ~{key}: '{v}': {e}"))),
        }
    }

    /// `key` as a boolean, as ROS reads one (YAML: `true`, `True`,
    /// `TRUE`, `yes`, `on`, `1`, and their opposites), or `default`.
    pub fn flag(&self, key: &str, default: bool) -> Result<bool, ParamError> {
        let Some(v) = self.get(key) else {
            return Ok(default);
        };
        match v.trim().to_ascii_lowercase().as_str() {
            "true" | "yes" | "on" | "1" => Ok(true),
            "false" | "no" | "off" | "0" => Ok(false),
            _ => Err(ParamError(format!(
                "parameter ~{key}: '{v}' is not a boolean (true or false)"
            ))),
        }
    }

    fn choice<T: duckiebot::Choice>(&self, key: &str, default: T) -> Result<T, ParamError> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => {
                duckiebot::parse_choice(&v).map_err(|e| ParamError::of(&OptionError::from(e)))
            }
        }
    }

    /// The odometry's frame and the robot's (`~frame_id`,
    /// `~child_frame_id`; by default `<veh>/odom` and `<veh>/footprint`):
    /// refused when one is not a frame name, or both are one frame (tf
    /// takes no transform of a frame to itself).
    pub fn frames(
        &self,
        names: &duckiebot_io::names::Names,
    ) -> Result<(String, String), ParamError> {
        let frame = self.frame("frame_id", names.odom_frame())?;
        let child = self.frame("child_frame_id", names.base_frame())?;
        if frame.trim_matches('/') == child.trim_matches('/') {
            return Err(ParamError(format!(
                "parameters ~frame_id and ~child_frame_id are both '{frame}': the odometry's frame and the robot's are two frames"
            )));
        }
        Ok((frame, child))
    }

    /// A frame name: the parameter's, or `default`; refused when empty or
    /// with characters tf does not take.
    fn frame(&self, key: &str, default: String) -> Result<String, ParamError> {
        let name = self.get(key).unwrap_or(default);
        let ok = name.chars().any(|c| c.is_ascii_alphanumeric())
            && name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_/-.".contains(c))
            && !name.split('/').any(|part| part == "..");
        if ok {
            Ok(name)
        } else {
            Err(ParamError(format!(
                "parameter ~{key}: '{name}' is not a frame name (letters, digits, _ - . and /)"
            )))
        }
    }
}

/// A file parameter that is a FIFO or a device would block the start:
/// refused.
fn regular_file(key: &str, path: &std::path::Path) -> Result<(), ParamError> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::metadata(path) {
        Ok(m)
            if m.file_type().is_fifo()
                || m.file_type().is_char_device()
                || m.file_type().is_block_device()
                || m.file_type().is_socket() =>
        {
            Err(ParamError(format!(
                "parameter ~{key}: {} is not a regular file",
                path.display()
            )))
        }
        _ => Ok(()),
    }
}

/// Where a Duckiebot keeps its calibrations (`~calibration_dir`'s
/// default).
pub const CALIBRATION_DIR: &str = "/data/config/calibrations";

/// What the node runs with, and what its robot was made of (one line each:
/// the robot, the kinematics calibration used or not found, the encoders'
/// resolution; `duckiebot_io::load_robot_with`'s rule, the command's).
pub fn settings(p: &Params, veh: &str) -> Result<(Settings, Vec<String>), ParamError> {
    let spec = p.get("robot").unwrap_or_else(|| "DB21M".into());
    regular_file("robot", std::path::Path::new(&spec))?;
    let calibration = p.get("calibration").map(PathBuf::from);
    if let Some(path) = &calibration {
        regular_file("calibration", path)?;
    }
    let dir = PathBuf::from(
        p.get("calibration_dir")
            .unwrap_or_else(|| CALIBRATION_DIR.into()),
    );
    let loaded = duckiebot_io::load_robot_with(&spec, calibration.as_deref(), Some(&dir), veh)
        .map_err(|e| ParamError::of(&e))?;
    let d = Settings::defaults(loaded.params);
    let noise = match p.get("covariance") {
        Some(text) => WheelNoise::parse(&text).map_err(|e| ParamError::of(&e))?,
        None => WheelNoise::FLOOR,
    };
    let use_imu = p.flag("use_imu", true)?;
    // (Checked whether or not it is used: a bad name is a bad name.)
    let fusion = p.choice("fusion", d.fusion.unwrap_or(defaults::FUSION))?;
    let c = &d.config;
    let timeout = p.parse("timeout", defaults::TIMEOUT)?;
    let settings = Settings {
        config: duckiebot_io::OdometryConfig {
            method: p.choice("method", c.method)?,
            pairing: p.choice("pairing", c.pairing)?,
            max_gap: p.parse("max_gap", c.max_gap)?,
            noise: Some(noise),
            max_wheel_speed: p.parse("max_wheel_speed", c.max_wheel_speed)?,
            params: c.params.clone(),
        },
        fusion: use_imu.then_some(fusion),
        timeout: Settings::timeout_of(timeout).map_err(|e| ParamError::of(&e))?,
        stale_speed: p.parse("stale_speed", d.stale_speed)?,
    };
    settings.validate().map_err(|e| ParamError::of(&e))?;
    Ok((settings, loaded.said))
}
