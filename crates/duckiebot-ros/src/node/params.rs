//! The node's help text, and its usage errors (exit 2); the parameters
//! themselves are read by the library (`duckiebot_ros::params`).

use anyhow::anyhow;

/// The node's help: its parameters with the library's defaults.
pub(crate) fn help() -> String {
    use duckiebot::Shown;
    use duckiebot::options::defaults as d;
    let noise = duckiebot::WheelNoise::FLOOR;
    format!(
        "\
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
                    [<calibration_dir>/kinematics/<veh>.yaml when it exists]
  ~calibration_dir  the robot's calibrations: kinematics/<veh>.yaml and
                    encoder/{{left,right}}/<veh>.yaml (their resolution), when they
                    exist [/data/config/calibrations]
  ~covariance       wheel noise k_r,k_l, m²/m [{kr},{kl}]
  ~method           exact | midpoint | euler | euler-new-heading [{method}]
  ~pairing          interpolate | hold [{pairing}]
  ~max_gap          longest one-wheel silence bridged by interpolation, s [{max_gap}]
  ~max_wheel_speed  faster count changes are counter resets, rad/s [{max_wheel_speed}]
  ~use_imu          gyro-aided when the IMU streams [true]
  ~fusion           ekf | gyrodometry [{fusion}]
  ~timeout          silence after which a stream has stopped, s [{timeout}]
  ~stale_speed      how fast the robot may move unseen in a silence, m/s [{stale_speed}]
  ~frame_id         [<veh>/odom]     ~child_frame_id [<veh>/footprint]
  ~publish_tf       [true]
Topics (remap with from:=to): left_wheel_encoder_node/tick, right_wheel_encoder_node/tick
(duckietown_msgs/WheelEncoderStamped), imu_node/data (sensor_msgs/Imu; also read on its
older name imu_node/imu_data, whichever sends first), ~odom (nav_msgs/Odometry), /tf.

Example (on a Duckiebot, in its ROS container):
  $ duckiebot-node _veh:=$VEHICLE_NAME _use_imu:=true",
        kr = Shown(noise.k_right),
        kl = Shown(noise.k_left),
        method = d::METHOD,
        pairing = d::PAIRING,
        max_gap = Shown(d::MAX_GAP),
        max_wheel_speed = Shown(duckiebot::MAX_WHEEL_SPEED),
        fusion = d::FUSION,
        timeout = Shown(d::TIMEOUT),
        stale_speed = Shown(d::STALE_SPEED),
    )
}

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
