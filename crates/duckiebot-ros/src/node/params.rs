//! The node's parameters: the help text, the parameter names, their values
//! (the command line's, else the parameter server's) and the settings read
//! from them; a bad one is a usage error (exit 2).

use anyhow::anyhow;
use duckiebot::WheelNoise;
use duckiebot_io::pipeline::OdometryConfig;
use duckiebot_io::{load_robot, read_calibration};
use duckiebot_ros::live::Settings;
use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Duration;

pub(crate) const HELP: &str = "\
Subscribes to a Duckiebot's two wheel-encoder topics (and its IMU's) and publishes
nav_msgs/Odometry (pose with orientation, twist, covariance; stamped with the
encoders' time) and the odom → base transform on /tf: the numbers of `duckiebot
odometry` on the same messages.

Arguments are ROS's: `_param:=value`, `from:=to`, `__name:=`, `__ns:=`, `__master:=`.
The master is ROS_MASTER_URI's (or __master's). Private parameters (from the
command line, else the parameter server, else the default):
  ~veh              robot name (default: $VEHICLE_NAME, else duckiebot); the
                    namespace is /<veh> unless __ns or ROS_NAMESPACE says
  ~robot            preset (DB21M, DB21J, DB19, DB18) or a duckiebot TOML file [DB21M]
  ~calibration      Duckietown kinematics calibration YAML
                    [/data/config/calibrations/kinematics/<veh>.yaml when it exists]
  ~covariance       wheel noise k_r,k_l, m²/m [1e-5,1e-5]
  ~method           exact | midpoint | euler | euler-new-heading [exact]
  ~pairing          interpolate | hold [interpolate]
  ~max_gap          longest one-wheel silence bridged by interpolation, s [0.5]
  ~max_wheel_speed  faster count changes are counter resets, rad/s [100]
  ~use_imu          gyro-aided when the IMU streams [true]
  ~fusion           ekf | gyrodometry [ekf]
  ~timeout          silence after which a stream has stopped, s [0.5]
  ~stale_speed      how fast the robot may move unseen in a silence, m/s [0.5]
  ~frame_id         [<veh>/odom]     ~child_frame_id [<veh>/footprint]
  ~publish_tf       [true]
Topics (remap with from:=to): left_wheel_encoder_node/tick, right_wheel_encoder_node/tick
(duckietown_msgs/WheelEncoderStamped), imu_node/imu_data (sensor_msgs/Imu), ~odom
(nav_msgs/Odometry), /tf.

Example (on a Duckiebot, in its ROS container):
  $ duckiebot-node _veh:=$VEHICLE_NAME _use_imu:=true";

/// A bad parameter or argument: exit 2.
#[derive(Debug)]
pub(crate) struct Usage(anyhow::Error);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}
impl std::error::Error for Usage {}

pub(super) fn usage(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(Usage(anyhow!("{e}")))
}

/// Parameters: the command line's, else the parameter server's.
pub(super) struct Params<'a> {
    pub(super) given: &'a std::collections::BTreeMap<String, String>,
    pub(super) server: HashMap<String, String>,
}

impl Params<'_> {
    fn get(&self, key: &str) -> Option<String> {
        self.given
            .get(key)
            .or_else(|| self.server.get(key))
            .cloned()
    }
    pub(super) fn parse<T: std::str::FromStr>(&self, key: &str, default: T) -> anyhow::Result<T>
    where
        T::Err: std::fmt::Display,
    {
        match self.get(key) {
            None => Ok(default),
            Some(v) => v
                .parse()
                .map_err(|e| usage(format!("parameter ~{key}: '{v}': {e}"))),
        }
    }
    fn seconds(&self, key: &str, default: f64, max: f64) -> anyhow::Result<f64> {
        let v: f64 = self.parse(key, default)?;
        if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(usage(format!(
                "parameter ~{key} must be a number above 0 and at most {max}, got {v}"
            )))
        }
    }
    fn choice<T: duckiebot::Choice>(&self, key: &str, default: T) -> anyhow::Result<T> {
        match self.get(key) {
            None => Ok(default),
            Some(v) => {
                duckiebot::parse_choice(&v).map_err(|e| usage(format!("parameter ~{key}: {e}")))
            }
        }
    }
}

pub(super) const PARAMS: [&str; 15] = [
    "robot",
    "calibration",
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

/// A frame name: the parameter's, or `default`; refused when empty or
/// with characters tf does not take.
pub(super) fn frame(p: &Params<'_>, key: &str, default: String) -> anyhow::Result<String> {
    let name = p.get(key).unwrap_or(default);
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_/-.".contains(c))
        && !name.split('/').any(|part| part == "..");
    if ok {
        Ok(name)
    } else {
        Err(usage(format!(
            "parameter ~{key}: '{name}' is not a frame name (letters, digits, _ - . and /)"
        )))
    }
}

/// A file parameter that is a FIFO or a device would block the start:
/// refused (exit 2).
fn regular_file(key: &str, path: &std::path::Path) -> anyhow::Result<()> {
    use std::os::unix::fs::FileTypeExt;
    match std::fs::metadata(path) {
        Ok(m)
            if m.file_type().is_fifo()
                || m.file_type().is_char_device()
                || m.file_type().is_block_device()
                || m.file_type().is_socket() =>
        {
            Err(usage(format!(
                "parameter ~{key}: {} is not a regular file",
                path.display()
            )))
        }
        _ => Ok(()),
    }
}

pub(super) fn settings(p: &Params<'_>, veh: &str) -> anyhow::Result<Settings> {
    let spec = p.get("robot").unwrap_or_else(|| "DB21M".into());
    regular_file("robot", std::path::Path::new(&spec))?;
    let mut robot = load_robot(&spec).map_err(usage)?;
    let calibration = match p.get("calibration") {
        Some(path) => Some(PathBuf::from(path)),
        None => {
            let default = PathBuf::from(format!("/data/config/calibrations/kinematics/{veh}.yaml"));
            default.is_file().then_some(default)
        }
    };
    if let Some(path) = &calibration {
        regular_file("calibration", path)?;
        robot = read_calibration(&robot, path).map_err(usage)?;
        eprintln!("duckiebot-node: calibration from {}", path.display());
    }
    let noise = {
        let text = p.get("covariance").unwrap_or_else(|| "1e-5,1e-5".into());
        let parts: Vec<f64> = text
            .split(',')
            .map(|s| s.trim().parse().unwrap_or(f64::NAN))
            .collect();
        match parts[..] {
            [k_right, k_left] if [k_right, k_left].iter().all(|k| (0.0..=1.0).contains(k)) => {
                WheelNoise { k_right, k_left }
            }
            _ => {
                return Err(usage(format!(
                    "parameter ~covariance takes k_r,k_l (two numbers from 0 to 1), got '{text}'"
                )));
            }
        }
    };
    let use_imu: bool = p.parse("use_imu", true)?;
    let d = Settings::defaults(robot);
    let stale_speed: f64 = p.parse("stale_speed", d.stale_speed)?;
    if !(0.0..=100.0).contains(&stale_speed) {
        return Err(usage(format!(
            "parameter ~stale_speed must be a speed from 0 to 100 m/s, got {stale_speed}"
        )));
    }
    let c = &d.config;
    Ok(Settings {
        config: OdometryConfig {
            method: p.choice("method", c.method)?,
            pairing: p.choice("pairing", c.pairing)?,
            max_gap: p.seconds("max_gap", c.max_gap, 60.0)?,
            noise: Some(noise),
            max_wheel_speed: p.seconds("max_wheel_speed", c.max_wheel_speed, f64::INFINITY)?,
            params: d.config.params.clone(),
        },
        fusion: match (use_imu, d.fusion) {
            (true, Some(f)) => Some(p.choice("fusion", f)?),
            _ => None,
        },
        timeout: Duration::from_secs_f64(p.seconds("timeout", d.timeout.as_secs_f64(), 60.0)?),
        stale_speed,
    })
}
