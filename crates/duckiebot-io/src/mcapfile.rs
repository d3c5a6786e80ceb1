//! MCAP files (feature `mcap`): the `mcap` crate reads the records, this
//! module the Duckietown messages in ROS 1, ROS 2 (CDR) and JSON encodings.
//! Topics, selection and output are those of [`crate::bag`].

use crate::bag::{
    Encoding, Extract, LogMessages, Message, Selection, Topic, Visit, extract_of, info_of,
};
use crate::error::InputError;
use std::path::Path;

/// `pkg/msg/Type` (ROS 2) → `pkg/Type` (ROS 1), the names `bag` matches.
fn normalise(name: &str) -> String {
    name.replacen("/msg/", "/", 1)
}

fn encoding(name: &str) -> Option<Encoding> {
    match name {
        "ros1" => Some(Encoding::Ros1),
        "cdr" => Some(Encoding::Cdr),
        "json" => Some(Encoding::Json),
        _ => None,
    }
}

/// The file's bytes: the `mcap` crate's readers take the whole file as one
/// slice, and a memory map needs `unsafe`, which this crate forbids. (So an
/// MCAP file is held in memory while it is read, unlike a bag; streaming
/// through the crate's sans-io reader is the way to lift that.)
fn map(path: &Path) -> Result<Vec<u8>, InputError> {
    std::fs::read(path).map_err(|e| InputError::io(path, e))
}

fn mcap_error(path: &Path, e: mcap::McapError) -> InputError {
    InputError::at(path, None, None, format!("not a readable MCAP file: {e}"))
}

/// An MCAP file's messages, in file order.
pub(crate) struct McapMessages<'a>(pub &'a Path);

impl LogMessages for McapMessages<'_> {
    fn topics(&self) -> Result<Vec<(String, String)>, InputError> {
        let buf = map(self.0)?;
        if let Ok(Some(summary)) = mcap::Summary::read(&buf) {
            return Ok(summary
                .channels
                .values()
                .map(|c| {
                    (
                        c.topic.clone(),
                        c.schema
                            .as_ref()
                            .map_or(String::new(), |s| normalise(&s.name)),
                    )
                })
                .collect());
        }
        let mut out: Vec<(String, String)> = Vec::new();
        for m in mcap::MessageStream::new(&buf).map_err(|e| mcap_error(self.0, e))? {
            let m = m.map_err(|e| mcap_error(self.0, e))?;
            if !out.iter().any(|(t, _)| *t == m.channel.topic) {
                out.push((
                    m.channel.topic.clone(),
                    m.channel
                        .schema
                        .as_ref()
                        .map_or(String::new(), |s| normalise(&s.name)),
                ));
            }
        }
        Ok(out)
    }

    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError> {
        let path = self.0;
        let buf = map(path)?;
        for m in mcap::MessageStream::new(&buf).map_err(|e| mcap_error(path, e))? {
            let m = m.map_err(|e| mcap_error(path, e))?;
            let tp = m
                .channel
                .schema
                .as_ref()
                .map_or(String::new(), |s| normalise(&s.name));
            let Some(enc) = encoding(&m.channel.message_encoding) else {
                continue; // other encodings (protobuf, …) carry nothing this tool reads
            };
            f(&m.channel.topic, &tp, m.log_time, enc, &m.data)?;
        }
        Ok(())
    }
}

/// The topics of an MCAP file.
pub fn info(path: &Path) -> Result<Vec<Topic>, InputError> {
    info_of(&McapMessages(path))
}

/// The encoder, command and ground-truth topics of an MCAP file.
pub fn extract(path: &Path, sel: &Selection) -> Result<Extract, InputError> {
    extract_of(path, &McapMessages(path), sel)
}

/// Little-endian CDR with alignment relative to the payload after the
/// 4-byte encapsulation header.
struct Cdr<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Cdr<'a> {
    fn align(&mut self, n: usize) {
        let rel = self.at - 4;
        self.at += (n - rel % n) % n;
    }
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        self.align(n.min(8));
        let s = self.data.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn i32(&mut self) -> Option<i32> {
        Some(i32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn f32(&mut self) -> Option<f64> {
        Some(f64::from(f32::from_le_bytes(
            self.take(4)?.try_into().ok()?,
        )))
    }
    fn f64(&mut self) -> Option<f64> {
        Some(f64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<()> {
        let n = self.u32()? as usize;
        let s = self.data.get(self.at..self.at.checked_add(n)?)?;
        self.at += s.len();
        Some(())
    }
    /// std_msgs/Header (ROS 2): stamp (int32 sec, uint32 nanosec), frame_id.
    fn header(&mut self) -> Option<u64> {
        let sec = self.i32()?;
        let nsec = self.u32()?;
        self.string()?;
        Some(u64::try_from(sec).ok()? * 1_000_000_000 + u64::from(nsec))
    }
    fn pose(&mut self) -> Option<(f64, f64, f64)> {
        let (x, y, _z) = (self.f64()?, self.f64()?, self.f64()?);
        let (qx, qy, qz, qw) = (self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Some((
            x,
            y,
            (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz)),
        ))
    }
}

/// Decodes one ROS 2 (CDR) message; see [`crate::bag::decode`].
pub fn decode_cdr(tp: &str, data: &[u8]) -> Option<(u64, Message)> {
    // Encapsulation: 0x00 0x01 (CDR, little-endian) and two option bytes.
    if data.len() < 4 || data[1] != 0x01 {
        return None;
    }
    let mut r = Cdr { data, at: 4 };
    let stamp = r.header()?;
    let m = match tp {
        crate::bag::ENCODER => Message::Encoder(r.i32()?),
        crate::bag::WHEELS_CMD => Message::WheelsCmd(r.f32()?, r.f32()?),
        crate::bag::TWIST => Message::Twist(r.f32()?, r.f32()?),
        crate::bag::POSE2D => Message::Pose(r.f64()?, r.f64()?, r.f64()?),
        crate::bag::POSE_STAMPED => {
            let (x, y, th) = r.pose()?;
            Message::Pose(x, y, th)
        }
        crate::bag::ODOMETRY => {
            r.string()?;
            let (x, y, th) = r.pose()?;
            Message::Pose(x, y, th)
        }
        _ => return None,
    };
    Some((stamp, m))
}

/// Decodes one JSON message (the field names of the message definitions).
pub fn decode_json(tp: &str, data: &[u8]) -> Option<(u64, Message)> {
    let v: serde_json::Value = serde_json::from_slice(data).ok()?;
    let stamp = &v["header"]["stamp"];
    let sec = stamp["sec"].as_u64().or_else(|| stamp["secs"].as_u64())?;
    let nsec = stamp["nanosec"]
        .as_u64()
        .or_else(|| stamp["nsecs"].as_u64())
        .unwrap_or(0);
    let t = sec.checked_mul(1_000_000_000)?.checked_add(nsec)?;
    let num = |x: &serde_json::Value| x.as_f64();
    let pose = |p: &serde_json::Value| -> Option<Message> {
        let (x, y) = (num(&p["position"]["x"])?, num(&p["position"]["y"])?);
        let q = &p["orientation"];
        let (qx, qy, qz, qw) = (num(&q["x"])?, num(&q["y"])?, num(&q["z"])?, num(&q["w"])?);
        Some(Message::Pose(
            x,
            y,
            (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz)),
        ))
    };
    let m = match tp {
        crate::bag::ENCODER => Message::Encoder(i32::try_from(v["data"].as_i64()?).ok()?),
        crate::bag::WHEELS_CMD => Message::WheelsCmd(num(&v["vel_left"])?, num(&v["vel_right"])?),
        crate::bag::TWIST => Message::Twist(num(&v["v"])?, num(&v["omega"])?),
        crate::bag::POSE2D => Message::Pose(num(&v["x"])?, num(&v["y"])?, num(&v["theta"])?),
        crate::bag::POSE_STAMPED => pose(&v["pose"])?,
        crate::bag::ODOMETRY => pose(&v["pose"]["pose"])?,
        _ => return None,
    };
    Some((t, m))
}
