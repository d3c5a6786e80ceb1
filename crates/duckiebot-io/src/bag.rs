//! ROS 1 bags (v2.0): [`crate::bagread`] streams the records and chunks
//! (uncompressed, bz2, lz4) one at a time; the Duckietown messages are
//! decoded here, since they are few and simple (ROS 1 serialisation:
//! little-endian, strings as a u32 length and bytes).
//!
//! Topics are found by message type and name: `…/left_wheel_encoder_node/tick`
//! and `…/right_wheel_encoder_node/tick` (`duckietown_msgs/WheelEncoderStamped`),
//! `…/wheels_driver_node/wheels_cmd` (`duckietown_msgs/WheelsCmdStamped`),
//! and ground truth (`geometry_msgs/PoseStamped`, `nav_msgs/Odometry`,
//! `duckietown_msgs/Pose2DStamped`); each can be named instead. Times are
//! the header stamps, or the recorder's receive times when asked.

use crate::error::InputError;
use duckiebot::Wheel;
use std::collections::HashMap;
use std::path::Path;

/// Message types the tool reads.
pub const ENCODER: &str = "duckietown_msgs/WheelEncoderStamped";
/// The older encoder message: `Header header, float32 vel_encoder, int64
/// count` (`count` the cumulative ticks of the wheel its topic names).
pub const ENCODER_OLD: &str = "duckietown_msgs/EncoderStamped";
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

/// One topic of a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct Topic {
    /// Its name.
    pub name: String,
    /// Its message type.
    pub msg_type: String,
    /// Messages.
    pub count: u64,
    /// Receive time of the first and last message, s.
    pub span: Option<(f64, f64)>,
    /// Longest time between two messages, s.
    pub max_gap: f64,
}

/// How a message's bytes are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// ROS 1 serialisation.
    Ros1,
    /// ROS 2 CDR (little-endian).
    Cdr,
    /// JSON.
    Json,
}

/// `f(topic, type, receive time ns, encoding, data)` for one message.
pub(crate) type Visit<'a> =
    dyn FnMut(&str, &str, u64, Encoding, &[u8]) -> Result<(), InputError> + 'a;

/// A recorded log: its topics (name, type) and its messages in file order.
pub(crate) trait LogMessages {
    /// Topic names and types, without a pass over the messages.
    fn topics(&self) -> Result<Vec<(String, String)>, InputError>;
    /// Visits every message; types are written `package/Type`.
    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError>;
}

/// A ROS 1 bag's messages, chunk by chunk (one decompressed chunk in
/// memory at a time).
pub(crate) struct BagMessages<'a>(pub &'a Path);

impl LogMessages for BagMessages<'_> {
    fn topics(&self) -> Result<Vec<(String, String)>, InputError> {
        Ok(crate::bagread::connections(self.0)?.into_values().collect())
    }

    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError> {
        let path = self.0;
        // The index must be intact too: a bag cut short is refused even if
        // its chunks happen to end on a record boundary.
        crate::bagread::connections(path)?;
        let mut conns: HashMap<u32, (String, String)> = HashMap::new();
        let conns = std::cell::RefCell::new(&mut conns);
        crate::bagread::stream(
            path,
            |id, topic, tp| {
                conns
                    .borrow_mut()
                    .insert(id, (topic.to_owned(), tp.to_owned()));
            },
            |id, time, data| {
                let c = conns.borrow();
                let (topic, tp) = c.get(&id).ok_or_else(|| {
                    InputError::at(
                        path,
                        None,
                        None,
                        format!("a message of unknown connection {id}"),
                    )
                })?;
                f(topic, tp, time, Encoding::Ros1, data)
            },
        )
    }
}

/// The topics of a bag with their counts, time spans and longest gaps.
pub fn info(path: &Path) -> Result<Vec<Topic>, InputError> {
    info_of(&BagMessages(path))
}

/// The topics of a log with their counts, time spans and longest gaps.
pub(crate) fn info_of(log: &impl LogMessages) -> Result<Vec<Topic>, InputError> {
    let mut topics: Vec<Topic> = Vec::new();
    let mut last: HashMap<String, u64> = HashMap::new();
    log.for_each(&mut |topic, tp, t, _, _| {
        let i = match topics.iter().position(|x| x.name == topic) {
            Some(i) => i,
            None => {
                topics.push(Topic {
                    name: topic.to_owned(),
                    msg_type: tp.to_owned(),
                    count: 0,
                    span: None,
                    max_gap: 0.0,
                });
                topics.len() - 1
            }
        };
        let x = &mut topics[i];
        let ts = t as f64 / 1e9;
        x.count += 1;
        x.span = Some(x.span.map_or((ts, ts), |(a, b)| (a.min(ts), b.max(ts))));
        if let Some(prev) = last.insert(topic.to_owned(), t) {
            x.max_gap = x.max_gap.max(t.saturating_sub(prev) as f64 / 1e9);
        }
        Ok(())
    })?;
    topics.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(topics)
}

/// Which topics to read; `None` finds them by type and name.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Left encoder topic.
    pub left: Option<String>,
    /// Right encoder topic.
    pub right: Option<String>,
    /// Wheel command topic.
    pub cmd: Option<String>,
    /// Ground-truth topic.
    pub truth: Option<String>,
    /// Use the recorder's receive times instead of the header stamps.
    pub use_receive_time: bool,
}

/// What a bag holds for this tool, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extract {
    /// Encoder messages (t, wheel, cumulative count).
    pub events: Vec<(f64, Wheel, i64)>,
    /// Wheel commands (t, left, right) duty cycles.
    pub commands: Vec<(f64, f64, f64)>,
    /// Ground truth (t, x, y, θ).
    pub truth: Vec<(f64, f64, f64, f64)>,
    /// The topics used: left, right, commands, truth.
    pub topics: [Option<String>; 4],
}

/// Little-endian ROS 1 deserialisation with bounds checks.
struct Reader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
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
    fn string(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    /// std_msgs/Header: seq, stamp (sec, nsec), frame_id → stamp in ns.
    fn header(&mut self) -> Option<u64> {
        self.u32()?;
        let (sec, nsec) = (self.u32()?, self.u32()?);
        self.string()?;
        Some(u64::from(sec) * 1_000_000_000 + u64::from(nsec))
    }
    /// geometry_msgs/Pose → (x, y, yaw).
    fn pose(&mut self) -> Option<(f64, f64, f64)> {
        let (x, y, _z) = (self.f64()?, self.f64()?, self.f64()?);
        let (qx, qy, qz, qw) = (self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Some((x, y, duckiebot::yaw_from_quaternion(qx, qy, qz, qw)))
    }
}

/// A decoded message of the types this tool reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// WheelEncoderStamped or EncoderStamped: the cumulative count.
    Encoder(i64),
    /// WheelsCmdStamped: duty cycles (left, right).
    WheelsCmd(f64, f64),
    /// Twist2DStamped: (v, ω).
    Twist(f64, f64),
    /// A pose (x, y, yaw) from Pose2DStamped, PoseStamped or Odometry.
    Pose(f64, f64, f64),
}

/// Decodes one ROS 1 message of type `tp`: its header stamp (ns) and
/// content, or `None` if it is truncated or of another type.
pub fn decode(tp: &str, data: &[u8]) -> Option<(u64, Message)> {
    let mut r = Reader { data, at: 0 };
    let stamp = r.header()?;
    let m = match tp {
        ENCODER => Message::Encoder(i64::from(r.i32()?)),
        ENCODER_OLD => {
            r.f32()?;
            Message::Encoder(i64::from_le_bytes(r.take(8)?.try_into().ok()?))
        }
        WHEELS_CMD => Message::WheelsCmd(r.f32()?, r.f32()?),
        TWIST => Message::Twist(r.f32()?, r.f32()?),
        POSE2D => Message::Pose(r.f64()?, r.f64()?, r.f64()?),
        POSE_STAMPED => {
            let (x, y, th) = r.pose()?;
            Message::Pose(x, y, th)
        }
        ODOMETRY => {
            r.string()?;
            let (x, y, th) = r.pose()?;
            Message::Pose(x, y, th)
        }
        _ => return None,
    };
    Some((stamp, m))
}

/// Chooses a topic of `types`: the named one (checked), or the one whose
/// name contains `hint`, or the only one of those types.
fn choose(
    path: &Path,
    topics: &[Topic],
    named: &Option<String>,
    types: &[&str],
    hint: &str,
    what: &str,
) -> Result<Option<String>, InputError> {
    if let Some(name) = named {
        let t = topics.iter().find(|t| &t.name == name).ok_or_else(|| {
            InputError::at(path, None, None, format!("no topic '{name}' in the bag"))
        })?;
        if !types.contains(&t.msg_type.as_str()) {
            return Err(InputError::at(
                path,
                None,
                None,
                format!(
                    "topic '{name}' has type {}, expected {} for {what}",
                    t.msg_type,
                    types.join(" or ")
                ),
            ));
        }
        return Ok(Some(name.clone()));
    }
    let of_type: Vec<&Topic> = topics
        .iter()
        .filter(|t| types.contains(&t.msg_type.as_str()))
        .collect();
    Ok(of_type
        .iter()
        .find(|t| t.name.contains(hint))
        .or(if of_type.len() == 1 {
            of_type.first()
        } else {
            None
        })
        .map(|t| t.name.clone()))
}

/// Reads the encoder, command and ground-truth topics of a bag.
pub fn extract(path: &Path, sel: &Selection) -> Result<Extract, InputError> {
    extract_of(path, &BagMessages(path), sel)
}

/// Reads the encoder, command and ground-truth topics of a log.
pub(crate) fn extract_of(
    path: &Path,
    log: &impl LogMessages,
    sel: &Selection,
) -> Result<Extract, InputError> {
    // Topic choice needs names and types only, not a pass over every message.
    let mut topics: Vec<Topic> = log
        .topics()?
        .into_iter()
        .map(|(name, msg_type)| Topic {
            name,
            msg_type,
            count: 0,
            span: None,
            max_gap: 0.0,
        })
        .collect();
    topics.sort_by(|a, b| a.name.cmp(&b.name));
    topics.dedup_by(|a, b| a.name == b.name);
    let left = choose(
        path,
        &topics,
        &sel.left,
        &[ENCODER, ENCODER_OLD],
        "left_wheel_encoder",
        "the left encoder",
    )?;
    let right = choose(
        path,
        &topics,
        &sel.right,
        &[ENCODER, ENCODER_OLD],
        "right_wheel_encoder",
        "the right encoder",
    )?;
    let cmd = choose(
        path,
        &topics,
        &sel.cmd,
        &[WHEELS_CMD],
        "wheels_cmd",
        "the wheel commands",
    )?;
    let truth = choose(
        path,
        &topics,
        &sel.truth,
        &[POSE_STAMPED, ODOMETRY, POSE2D],
        "",
        "the ground truth",
    )?;
    let mut out = Extract {
        topics: [left.clone(), right.clone(), cmd.clone(), truth.clone()],
        ..Extract::default()
    };
    let mut counts: HashMap<String, u64> = HashMap::new();
    log.for_each(&mut |topic, tp, t_recv, encoding, data| {
        let n = counts.entry(topic.to_owned()).or_default();
        *n += 1;
        let bad = || {
            InputError::at(
                path,
                None,
                None,
                format!("topic '{topic}': message {n} is truncated or not a {tp}"),
            )
        };
        let is = |x: &Option<String>| x.as_deref() == Some(topic);
        if !(is(&left) || is(&right) || is(&cmd) || is(&truth)) {
            return Ok(());
        }
        let decoded = match encoding {
            Encoding::Ros1 => decode(tp, data),
            #[cfg(feature = "mcap")]
            Encoding::Cdr => crate::mcapfile::decode_cdr(tp, data),
            #[cfg(feature = "mcap")]
            Encoding::Json => crate::mcapfile::decode_json(tp, data),
            #[cfg(not(feature = "mcap"))]
            Encoding::Cdr | Encoding::Json => None,
        };
        let (stamp, message) = decoded.ok_or_else(bad)?;
        let t = if sel.use_receive_time { t_recv } else { stamp } as f64 / 1e9;
        match message {
            Message::Encoder(count) => {
                out.events
                    .push((t, if is(&left) { Wheel::Left } else { Wheel::Right }, count))
            }
            Message::WheelsCmd(l, r) => out.commands.push((t, l, r)),
            Message::Pose(x, y, th) => out.truth.push((t, x, y, th)),
            Message::Twist(..) => {}
        }
        Ok(())
    })?;
    if left.is_none() || right.is_none() || out.events.is_empty() {
        return Err(InputError::at(
            path,
            None,
            None,
            "no wheel-encoder messages: expected duckietown_msgs/WheelEncoderStamped on …/left_wheel_encoder_node/tick and …/right_wheel_encoder_node/tick (or name them with --left-topic/--right-topic)",
        ));
    }
    // Messages are recorded as received; order them by the times used.
    out.events.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.commands.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.truth.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}
