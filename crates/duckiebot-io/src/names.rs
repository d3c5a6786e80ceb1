//! A Duckiebot's topics and frames: one convention for the logs the tool
//! reads, the logs it writes and the node (MODEL.md §4), so that a bag
//! recorded off the node and one written offline compare topic by topic.
//!
//! Names relative to the robot's namespace (`/<veh>`) are those of
//! dt-duckiebot-interface's nodes; the odometry's are the node's own
//! (`duckiebot_odometry`, its private `~odom`).

use duckiebot::Wheel;

/// The robot's name when none is given (`~veh`, `--veh`, `$VEHICLE_NAME`).
pub const DEFAULT_VEH: &str = "duckiebot";

/// The wheel encoders' topics, relative to the robot's namespace.
pub const LEFT_TICKS: &str = "left_wheel_encoder_node/tick";
/// See [`LEFT_TICKS`].
pub const RIGHT_TICKS: &str = "right_wheel_encoder_node/tick";

/// The IMU's topic: dt-duckiebot-interface's `imu_node` publishes `~data`.
pub const IMU: &str = "imu_node/data";
/// The name older images (and older Duckietown docs) give it, still read.
pub const IMU_OLD: &str = "imu_node/imu_data";

/// The wheel commands (`WheelsCmdStamped`).
pub const WHEELS_CMD: &str = "wheels_driver_node/wheels_cmd";

/// The odometry node's name; it publishes on its private `~odom`.
pub const NODE: &str = "duckiebot_odometry";
/// See [`NODE`].
pub const ODOM: &str = "odom";

/// The topics and frames of the robot named `veh`, absolute.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Names {
    veh: String,
}

impl Names {
    /// The names of robot `veh`, a ROS name segment (a letter, then
    /// letters, digits or `_`), or why it is not one.
    pub fn new(veh: &str) -> Result<Self, String> {
        let mut chars = veh.chars();
        let legal = chars.next().is_some_and(|c| c.is_ascii_alphabetic())
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !legal {
            return Err(format!(
                "'{}' is not a robot name: a letter, then letters, digits or '_' (a ROS name)",
                crate::error::escaped(veh)
            ));
        }
        Ok(Self { veh: veh.into() })
    }

    /// The names of the robot `given`, else `$VEHICLE_NAME` (as a
    /// Duckiebot's containers set it), else [`DEFAULT_VEH`]: the rule of
    /// the node's `~veh` and the command's `--veh` alike.
    pub fn given_or_env(given: Option<&str>) -> Result<Self, String> {
        match given {
            Some(v) => Self::new(v),
            None => match std::env::var("VEHICLE_NAME") {
                Ok(v) if !v.is_empty() => Self::new(&v).map_err(|e| format!("$VEHICLE_NAME: {e}")),
                _ => Ok(Self::default()),
            },
        }
    }

    /// The robot's name.
    pub fn veh(&self) -> &str {
        &self.veh
    }

    /// `/<veh>/<relative>`.
    pub fn topic(&self, relative: &str) -> String {
        format!("/{}/{relative}", self.veh)
    }

    /// A wheel's encoder topic.
    pub fn ticks(&self, wheel: Wheel) -> String {
        self.topic(match wheel {
            Wheel::Left => LEFT_TICKS,
            Wheel::Right => RIGHT_TICKS,
        })
    }

    /// The IMU's topic (today's name).
    pub fn imu(&self) -> String {
        self.topic(IMU)
    }

    /// The wheel commands' topic.
    pub fn wheels_cmd(&self) -> String {
        self.topic(WHEELS_CMD)
    }

    /// The odometry's topic: the node's `~odom`.
    pub fn odometry(&self) -> String {
        self.topic(&format!("{NODE}/{ODOM}"))
    }

    /// A simulation's ground truth.
    pub fn truth(&self) -> String {
        self.topic("truth")
    }

    /// The frame the odometry's poses are in, `<veh>/odom`.
    pub fn odom_frame(&self) -> String {
        format!("{}/odom", self.veh)
    }

    /// The robot's frame, `<veh>/footprint` (Duckietown's base frame).
    pub fn base_frame(&self) -> String {
        format!("{}/footprint", self.veh)
    }
}

impl Default for Names {
    fn default() -> Self {
        Self {
            veh: DEFAULT_VEH.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robots_names_follow_duckietowns_nodes() {
        let n = Names::new("autobot01").unwrap();
        assert_eq!(
            n.ticks(Wheel::Left),
            "/autobot01/left_wheel_encoder_node/tick"
        );
        assert_eq!(n.imu(), "/autobot01/imu_node/data");
        assert_eq!(n.odometry(), "/autobot01/duckiebot_odometry/odom");
        assert_eq!(
            (n.odom_frame(), n.base_frame()),
            ("autobot01/odom".into(), "autobot01/footprint".into())
        );
        for bad in ["", "1bot", "a/b", "a b", "bot\u{1b}"] {
            assert!(Names::new(bad).is_err(), "{bad:?}");
        }
    }
}
