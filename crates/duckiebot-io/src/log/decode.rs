//! Decoding the Duckietown messages: one [`Reader`] for the two binary
//! encodings (ROS 1 and ROS 2's CDR differ only in alignment and in the
//! header's layout), and JSON by field name.

use super::{EncoderReading, Encoding, ImuReading, Message};
use duckiebot::{DutyCycles, Pose2, Twist2};

/// Message types the tool reads.
pub const ENCODER: &str = "duckietown_msgs/WheelEncoderStamped";
/// The older encoder message: `Header header, float32 vel_encoder, int64
/// count` (`count` the cumulative ticks of the wheel its topic names).
pub const ENCODER_OLD: &str = "duckietown_msgs/EncoderStamped";

/// WheelEncoderStamped's `type` of an absolute encoder: its `data` is the
/// position modulo `resolution` (1 is ENCODER_TYPE_INCREMENTAL, a count).
pub const ENCODER_TYPE_ABSOLUTE: u8 = 0;
/// Wheel commands (duty cycles).
pub const WHEELS_CMD: &str = "duckietown_msgs/WheelsCmdStamped";
/// A twist command.
pub const TWIST: &str = "duckietown_msgs/Twist2DStamped";
/// A planar pose.
pub const POSE2D: &str = "duckietown_msgs/Pose2DStamped";
/// Ground truth.
pub const POSE_STAMPED: &str = "geometry_msgs/PoseStamped";
/// Ground truth or odometry.
pub const ODOMETRY: &str = "nav_msgs/Odometry";
/// Foxglove's pose (JSON only): what `simulate` and `odometry` write into
/// MCAP files, so that their truth and estimates read back.
pub const POSE_IN_FRAME: &str = "foxglove.PoseInFrame";
/// An IMU's rates and accelerations (and, when its covariance says so, an
/// orientation).
pub const IMU: &str = "sensor_msgs/Imu";

/// Decodes one message of type `tp` (written `package/Type`): its header
/// stamp (ns) and content, or `None` if it is truncated, malformed or of a
/// type this tool does not read.
pub fn decode(encoding: Encoding, tp: &str, data: &[u8]) -> Option<(u64, Message)> {
    match encoding {
        Encoding::Ros1 => binary(Reader::ros1(data), tp),
        Encoding::Cdr => binary(Reader::cdr(data)?, tp),
        Encoding::Json => json(tp, data),
    }
}

/// Little-endian deserialisation with bounds checks. ROS 1 packs fields
/// back to back; CDR aligns each primitive to its size, counted from the
/// payload after the 4-byte encapsulation header.
pub(crate) struct Reader<'a> {
    data: &'a [u8],
    at: usize,
    /// Where alignment counts from (CDR), or `None` (ROS 1: no alignment).
    origin: Option<usize>,
}

impl<'a> Reader<'a> {
    /// A ROS 1 message.
    pub(crate) fn ros1(data: &'a [u8]) -> Self {
        Self {
            data,
            at: 0,
            origin: None,
        }
    }

    /// A CDR message: its encapsulation header must say little-endian CDR
    /// (0x00 0x01, then two option bytes).
    pub(crate) fn cdr(data: &'a [u8]) -> Option<Self> {
        (data.len() >= 4 && data[1] == 0x01).then_some(Self {
            data,
            at: 4,
            origin: Some(4),
        })
    }

    fn bytes(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.data.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }

    /// `N` bytes of one primitive, aligned to `N` by the encoding's rule.
    fn prim<const N: usize>(&mut self) -> Option<[u8; N]> {
        if let Some(origin) = self.origin {
            let rel = self.at - origin;
            self.at = self.at.checked_add((N - rel % N) % N)?;
        }
        self.bytes(N)?.try_into().ok()
    }

    fn u8(&mut self) -> Option<u8> {
        self.prim().map(u8::from_le_bytes)
    }
    fn u16(&mut self) -> Option<u16> {
        self.prim().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.prim().map(u32::from_le_bytes)
    }
    fn i32(&mut self) -> Option<i32> {
        self.prim().map(i32::from_le_bytes)
    }
    fn i64(&mut self) -> Option<i64> {
        self.prim().map(i64::from_le_bytes)
    }
    fn f32(&mut self) -> Option<f64> {
        self.prim().map(|b| f64::from(f32::from_le_bytes(b)))
    }
    fn f64(&mut self) -> Option<f64> {
        self.prim().map(f64::from_le_bytes)
    }
    fn vec3(&mut self) -> Option<[f64; 3]> {
        Some([self.f64()?, self.f64()?, self.f64()?])
    }
    /// A `float64[9]` covariance's first element (the rest skipped).
    fn covariance(&mut self) -> Option<f64> {
        let first = self.f64()?;
        for _ in 1..9 {
            self.f64()?;
        }
        Some(first)
    }
    /// A string: u32 length, then its bytes (no terminator counted here).
    fn string(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.bytes(n)
    }

    /// std_msgs/Header → its stamp in ns. ROS 1: seq, stamp (u32 sec, u32
    /// nsec), frame_id; ROS 2: stamp (i32 sec, u32 nanosec), frame_id.
    fn header(&mut self) -> Option<u64> {
        let sec = if self.origin.is_none() {
            self.u32()?;
            self.u32()?
        } else {
            // (A ROS 2 time before 1970 is no stamp of a log.)
            u32::try_from(self.i32()?).ok()?
        };
        let nsec = self.u32()?;
        self.string()?;
        Some(crate::time::Stamp::from_ros1(sec, nsec).nanos() as u64)
    }

    /// geometry_msgs/Pose → the planar pose; the yaw is NaN for a zero
    /// quaternion (refused by the extraction, naming the message).
    fn pose(&mut self) -> Option<Pose2> {
        let (x, y, _z) = (self.f64()?, self.f64()?, self.f64()?);
        let (qx, qy, qz, qw) = (self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Some(Pose2::new(x, y, yaw_or_nan(qx, qy, qz, qw)))
    }
}

/// The yaw of a quaternion (normalised), NaN for a zero one.
fn yaw_or_nan(x: f64, y: f64, z: f64, w: f64) -> f64 {
    duckiebot::yaw_of_quaternion(x, y, z, w).unwrap_or(f64::NAN)
}

/// One ROS 1 or CDR message: the field layout of each type, written once.
fn binary(mut r: Reader<'_>, tp: &str) -> Option<(u64, Message)> {
    let stamp = r.header()?;
    let m = match tp {
        ENCODER => {
            let count = i64::from(r.i32()?);
            // resolution (uint16) and type (uint8): absent from messages
            // of an older definition.
            let resolution = r.u16();
            let kind = resolution.and(r.u8());
            Message::Encoder(EncoderReading {
                count,
                resolution,
                absolute: kind == Some(ENCODER_TYPE_ABSOLUTE),
            })
        }
        ENCODER_OLD => {
            r.f32()?;
            Message::Encoder(EncoderReading::count(r.i64()?))
        }
        WHEELS_CMD => Message::WheelsCmd(DutyCycles {
            left: r.f32()?,
            right: r.f32()?,
        }),
        TWIST => Message::Twist(Twist2::new(r.f32()?, r.f32()?)),
        POSE2D => Message::Pose(Pose2::new(r.f64()?, r.f64()?, r.f64()?)),
        POSE_STAMPED => Message::Pose(r.pose()?),
        ODOMETRY => {
            r.string()?; // child_frame_id
            Message::Pose(r.pose()?)
        }
        IMU => {
            let q = [r.f64()?, r.f64()?, r.f64()?, r.f64()?];
            let orientation = r.covariance()?;
            let gyro = r.vec3()?;
            r.covariance()?;
            let accel = r.vec3()?;
            r.covariance()?;
            imu(q, orientation, gyro, accel)
        }
        _ => return None,
    };
    Some((stamp, m))
}

/// An IMU message: the yaw only where the orientation's covariance does not
/// say "absent" (−1 in its first element, MODEL.md §12).
fn imu(q: [f64; 4], orientation_covariance: f64, gyro: [f64; 3], accel: [f64; 3]) -> Message {
    let yaw = (orientation_covariance != -1.0)
        .then(|| duckiebot::yaw_of_quaternion(q[0], q[1], q[2], q[3]))
        .flatten();
    Message::Imu(ImuReading { gyro, accel, yaw })
}

/// One JSON message (the field names of the message definitions; stamps
/// as ROS 2's `sec`/`nanosec` or ROS 1's `secs`/`nsecs`).
fn json(tp: &str, data: &[u8]) -> Option<(u64, Message)> {
    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
    // ROS 1's and ROS 2's header stamps; Foxglove's `timestamp`.
    let stamp = match tp {
        POSE_IN_FRAME => &v["timestamp"],
        _ => &v["header"]["stamp"],
    };
    let sec = stamp["sec"].as_u64().or_else(|| stamp["secs"].as_u64())?;
    let nsec = ["nanosec", "nsecs", "nsec"]
        .iter()
        .find_map(|k| stamp[k].as_u64())
        .unwrap_or(0);
    let t = sec.checked_mul(1_000_000_000)?.checked_add(nsec)?;
    let num = |x: &serde_json::Value| x.as_f64();
    let pose = |p: &serde_json::Value| -> Option<Message> {
        let (x, y) = (num(&p["position"]["x"])?, num(&p["position"]["y"])?);
        let q = &p["orientation"];
        let (qx, qy, qz, qw) = (num(&q["x"])?, num(&q["y"])?, num(&q["z"])?, num(&q["w"])?);
        Some(Message::Pose(Pose2::new(x, y, yaw_or_nan(qx, qy, qz, qw))))
    };
    let m = match tp {
        ENCODER => Message::Encoder(EncoderReading {
            count: i64::from(i32::try_from(v["data"].as_i64()?).ok()?),
            resolution: v["resolution"].as_u64().and_then(|r| u16::try_from(r).ok()),
            absolute: v["type"].as_u64() == Some(u64::from(ENCODER_TYPE_ABSOLUTE)),
        }),
        ENCODER_OLD => Message::Encoder(EncoderReading::count(v["count"].as_i64()?)),
        WHEELS_CMD => Message::WheelsCmd(DutyCycles {
            left: num(&v["vel_left"])?,
            right: num(&v["vel_right"])?,
        }),
        TWIST => Message::Twist(Twist2::new(num(&v["v"])?, num(&v["omega"])?)),
        POSE2D => Message::Pose(Pose2::new(num(&v["x"])?, num(&v["y"])?, num(&v["theta"])?)),
        POSE_STAMPED => pose(&v["pose"])?,
        ODOMETRY => pose(&v["pose"]["pose"])?,
        POSE_IN_FRAME => pose(&v["pose"])?,
        IMU => {
            let v3 = |x: &serde_json::Value| Some([num(&x["x"])?, num(&x["y"])?, num(&x["z"])?]);
            let o = &v["orientation"];
            let q = [num(&o["x"])?, num(&o["y"])?, num(&o["z"])?, num(&o["w"])?];
            let cov = v["orientation_covariance"][0].as_f64().unwrap_or(0.0);
            imu(
                q,
                cov,
                v3(&v["angular_velocity"])?,
                v3(&v["linear_acceleration"])?,
            )
        }
        _ => return None,
    };
    Some((t, m))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CDR header: sec 7, nanosec 5, frame "ab" (length 3 with its NUL).
    fn cdr_header() -> Vec<u8> {
        let mut m = vec![0, 1, 0, 0];
        m.extend(7i32.to_le_bytes());
        m.extend(5u32.to_le_bytes());
        m.extend(3u32.to_le_bytes());
        m.extend(b"ab\0");
        m
    }

    #[test]
    fn cdr_aligns_each_primitive_from_the_payload_and_ros1_packs() {
        // After the 3-byte frame the payload is at 15 bytes: an f64 starts
        // at the next multiple of 8 (16), after one byte of padding.
        let mut m = cdr_header();
        m.push(0xee);
        for v in [1.5f64, -2.0, 0.25] {
            m.extend(v.to_le_bytes());
        }
        let (t, msg) = decode(Encoding::Cdr, POSE2D, &m).unwrap();
        assert_eq!(t, 7_000_000_005);
        assert_eq!(msg, Message::Pose(Pose2::new(1.5, -2.0, 0.25)));
        // The same fields in ROS 1: seq, sec, nsec, frame, then packed.
        let mut r = Vec::new();
        for v in [1u32, 7, 5, 2] {
            r.extend(v.to_le_bytes());
        }
        r.extend(b"ab");
        for v in [1.5f64, -2.0, 0.25] {
            r.extend(v.to_le_bytes());
        }
        assert_eq!(decode(Encoding::Ros1, POSE2D, &r), Some((t, msg)));
        // One byte short: refused, not read past the end.
        assert_eq!(decode(Encoding::Ros1, POSE2D, &r[..r.len() - 1]), None);
    }

    #[test]
    fn cdr_refuses_a_big_endian_or_short_encapsulation() {
        let mut m = cdr_header();
        m.push(0); // to the next multiple of 4
        m.extend(9i32.to_le_bytes());
        assert_eq!(
            decode(Encoding::Cdr, ENCODER, &m).map(|x| x.1),
            Some(Message::Encoder(EncoderReading::count(9)))
        );
        // With the resolution and type of the full definition: an
        // absolute encoder of 270 ticks (after the count, u16 then u8).
        let mut full = m.clone();
        full.extend(270u16.to_le_bytes());
        full.push(ENCODER_TYPE_ABSOLUTE);
        assert_eq!(
            decode(Encoding::Cdr, ENCODER, &full).map(|x| x.1),
            Some(Message::Encoder(EncoderReading {
                count: 9,
                resolution: Some(270),
                absolute: true
            }))
        );
        m[1] = 0x00; // big-endian CDR
        assert_eq!(decode(Encoding::Cdr, ENCODER, &m), None);
        assert_eq!(decode(Encoding::Cdr, ENCODER, &[0, 1]), None);
    }

    #[test]
    fn json_reads_foxglove_pose_in_frame() {
        let m = br#"{"timestamp":{"sec":3,"nsec":40},"frame_id":"odom","pose":{"position":{"x":1.5,"y":-2,"z":0},"orientation":{"x":0,"y":0,"z":1,"w":0}}}"#;
        let (t, msg) = decode(Encoding::Json, POSE_IN_FRAME, m).unwrap();
        assert_eq!(t, 3_000_000_040);
        let Message::Pose(p) = msg else { panic!() };
        assert_eq!((p.x, p.y), (1.5, -2.0));
        assert!((p.theta.abs() - std::f64::consts::PI).abs() < 1e-12);
        // Only as JSON: a binary encoding of it is not read.
        assert_eq!(decode(Encoding::Ros1, POSE_IN_FRAME, m), None);
    }

    #[test]
    fn json_reads_ros1_and_ros2_stamps_and_refuses_a_count_beyond_i32() {
        let m = br#"{"header":{"stamp":{"secs":2,"nsecs":3}},"data":-4}"#;
        assert_eq!(
            decode(Encoding::Json, ENCODER, m),
            Some((2_000_000_003, Message::Encoder(EncoderReading::count(-4))))
        );
        let m = br#"{"header":{"stamp":{"sec":2}},"data":4294967296}"#;
        assert_eq!(decode(Encoding::Json, ENCODER, m), None);
        let m = br#"{"header":{"stamp":{"sec":1}},"vel_left":0.5,"vel_right":-0.25}"#;
        assert_eq!(
            decode(Encoding::Json, WHEELS_CMD, m).map(|x| x.1),
            Some(Message::WheelsCmd(DutyCycles {
                left: 0.5,
                right: -0.25
            }))
        );
    }
}
