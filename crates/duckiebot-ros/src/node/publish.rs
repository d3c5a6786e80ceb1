//! The node's messages: ROS times and stamps, the wheel encoders' message
//! it reads, and the estimates it publishes as `nav_msgs/Odometry` and the
//! odom → base transform on /tf.

use super::Topics;
use duckiebot_io::Stamp;
use duckiebot_ros::live::Published;
use duckiebot_ros::msgs::{geometry_msgs, nav_msgs, std_msgs, tf2_msgs};
use roslibrust::RosMessageType;
use roslibrust::codegen::integral_types::Time;

/// Duckietown's `duckietown_msgs/WheelEncoderStamped`, subscribed with the
/// wildcard MD5 (robots' images differ in whether the definition carries
/// its two constants, which changes the MD5; the fields do not).
#[derive(serde::Deserialize, serde::Serialize, Debug, Default, Clone)]
pub(super) struct WheelEncoderStamped {
    pub(super) header: std_msgs::Header,
    pub(super) data: i32,
    pub(super) resolution: u16,
    r#type: u8,
}

impl WheelEncoderStamped {
    /// What the message says, as the offline reader reads it.
    pub(super) fn reading(&self) -> duckiebot_io::log::EncoderReading {
        duckiebot_io::log::EncoderReading {
            count: i64::from(self.data),
            resolution: Some(self.resolution),
            absolute: self.r#type == duckiebot_io::log::ENCODER_TYPE_ABSOLUTE,
        }
    }
}

impl RosMessageType for WheelEncoderStamped {
    const DESCRIPTION: roslibrust::MessageDescriptor = roslibrust::MessageDescriptor::new::<Self>(
        "duckietown_msgs/WheelEncoderStamped",
        "*",
        "std_msgs/Header header\nint32 data\nuint16 resolution\nuint8 type\n",
        "",
        &[0; 32],
    );
}

/// A ROS time from a stamp ([`Stamp::to_ros1`]; a live stream cannot be
/// refused, so a stamp beyond ROS 1's range, which no ROS message or
/// clock of this century gives, is held at its nearest end).
fn ros_time(t: Stamp) -> Time {
    let (secs, nsecs) = t.to_ros1().unwrap_or(if t < Stamp::default() {
        (0, 0)
    } else {
        (u32::MAX, 999_999_999)
    });
    Time {
        secs: secs as i32,
        nsecs: nsecs as i32,
    }
}

/// A message's stamp (ROS 1's unsigned fields, held in roslibrust's i32s).
fn stamp(t: &Time) -> Stamp {
    Stamp::from_ros1(t.secs as u32, t.nsecs as u32)
}

/// A message's stamp, or its arrival on the wall clock when the publisher
/// left it zero (as the offline reader falls back on the recorder's
/// receive times), said once.
pub(super) fn stamp_or_now(t: &Time, topic: &str) -> Stamp {
    let s = stamp(t);
    if s.nanos() != 0 {
        return s;
    }
    static SAID: std::sync::Once = std::sync::Once::new();
    SAID.call_once(|| {
        eprintln!(
            "duckiebot-node: warning: {topic}: header stamps of zero: using the arrival times"
        )
    });
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    Stamp::from_nanos(now.as_nanos().min(i64::MAX as u128) as i64)
}

/// Publishes estimates as messages.
pub(super) struct OdomOut {
    pub(super) seq: u32,
    pub(super) last_tf: Option<Stamp>,
}

impl OdomOut {
    pub(super) fn odometry(&mut self, p: &Published, topics: &Topics) -> nav_msgs::Odometry {
        let (qz, qw) = (0.5 * p.pose.theta).sin_cos();
        let mut o = nav_msgs::Odometry::default();
        o.header.seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        o.header.stamp = ros_time(p.t);
        o.header.frame_id = topics.frame.clone();
        o.child_frame_id = topics.child.clone();
        o.pose.pose.position.x = p.pose.x;
        o.pose.pose.position.y = p.pose.y;
        o.pose.pose.orientation.z = qz;
        o.pose.pose.orientation.w = qw;
        o.pose.covariance = duckiebot_io::bagout::pose_covariance(Some(&p.covariance));
        o.twist.twist.linear.x = p.twist.0;
        o.twist.twist.angular.z = p.twist.1;
        o.twist.covariance = p.twist_covariance;
        o
    }

    /// The transform of `o`, unless it is a heartbeat or of the stamp of
    /// the last one sent (tf refuses repeated stamps).
    pub(super) fn transform(
        &mut self,
        p: &Published,
        o: &nav_msgs::Odometry,
        topics: &Topics,
    ) -> Option<tf2_msgs::TFMessage> {
        // (Only a repeated stamp: after the clock went back the stamps go
        // on from the new clock.)
        if !topics.tf || p.heartbeat || self.last_tf == Some(p.t) {
            return None;
        }
        self.last_tf = Some(p.t);
        let mut t = geometry_msgs::TransformStamped {
            header: o.header.clone(),
            child_frame_id: o.child_frame_id.clone(),
            ..Default::default()
        };
        t.transform.translation.x = o.pose.pose.position.x;
        t.transform.translation.y = o.pose.pose.position.y;
        t.transform.rotation = o.pose.pose.orientation.clone();
        Some(tf2_msgs::TFMessage {
            transforms: vec![t],
        })
    }
}
