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
use crate::time::Stamp;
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
    /// Receive time of the first and last message.
    pub span: Option<(Stamp, Stamp)>,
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

/// The topics of a log with their counts, time spans and longest gaps
/// (one pass; a topic is found by hash, so a log of many topics takes
/// linear time).
pub(crate) fn info_of(log: &impl LogMessages) -> Result<Vec<Topic>, InputError> {
    let mut topics: Vec<Topic> = Vec::new();
    let mut index: HashMap<String, (usize, u64)> = HashMap::new();
    log.for_each(&mut |topic, tp, t, _, _| {
        let (i, last) = match index.get_mut(topic) {
            Some((i, last)) => (*i, Some(std::mem::replace(last, t))),
            None => {
                topics.push(Topic {
                    name: topic.to_owned(),
                    msg_type: tp.to_owned(),
                    count: 0,
                    span: None,
                    max_gap: 0.0,
                });
                index.insert(topic.to_owned(), (topics.len() - 1, t));
                (topics.len() - 1, None)
            }
        };
        let x = &mut topics[i];
        let ts = Stamp(i64::try_from(t).unwrap_or(i64::MAX));
        x.count += 1;
        x.span = Some(x.span.map_or((ts, ts), |(a, b)| (a.min(ts), b.max(ts))));
        if let Some(prev) = last {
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
    pub events: Vec<(Stamp, Wheel, i64)>,
    /// Wheel commands (t, left, right) duty cycles.
    pub commands: Vec<(Stamp, f64, f64)>,
    /// Ground truth (t, x, y, θ).
    pub truth: Vec<(Stamp, f64, f64, f64)>,
    /// The topics used: left, right, commands, truth.
    pub topics: [Option<String>; 4],
    /// Why no ground-truth topic was taken, when none was.
    pub truth_note: Option<String>,
    /// Why there are no encoder events for both wheels, when there are not.
    pub encoder_note: Option<String>,
    /// What the user should know (times taken from the recorder, …).
    pub warnings: Vec<String>,
}

impl Extract {
    /// Refuses a log without both wheels' encoder messages.
    pub fn require_encoders(&self, path: &Path) -> Result<(), InputError> {
        match &self.encoder_note {
            Some(note) => Err(InputError::at(path, None, None, note.clone())),
            None => Ok(()),
        }
    }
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
    /// geometry_msgs/Pose → (x, y, yaw); the yaw is NaN for a zero
    /// quaternion (refused by the extraction, naming the message).
    fn pose(&mut self) -> Option<(f64, f64, f64)> {
        let (x, y, _z) = (self.f64()?, self.f64()?, self.f64()?);
        let (qx, qy, qz, qw) = (self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Some((x, y, yaw_or_nan(qx, qy, qz, qw)))
    }
}

/// The yaw of a quaternion (normalised), NaN for a zero one.
pub(crate) fn yaw_or_nan(x: f64, y: f64, z: f64, w: f64) -> f64 {
    duckiebot::yaw_of_quaternion(x, y, z, w).unwrap_or(f64::NAN)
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

/// The named topic, checked against `types`.
fn named(
    path: &Path,
    topics: &[Topic],
    name: &str,
    types: &[&str],
    what: &str,
) -> Result<String, InputError> {
    let t = topics
        .iter()
        .find(|t| t.name == name)
        .ok_or_else(|| InputError::at(path, None, None, format!("no topic '{name}' in the log")))?;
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
    Ok(name.to_owned())
}

/// Topics of one of `types`.
fn of_type<'a>(topics: &'a [Topic], types: &[&str]) -> Vec<&'a Topic> {
    topics
        .iter()
        .filter(|t| types.contains(&t.msg_type.as_str()))
        .collect()
}

/// One wheel's encoder topic: named, or the one of an encoder type whose
/// name says the wheel (`left_wheel_encoder`, or failing that the word
/// `left`). Never the only encoder topic taken for both wheels.
fn encoder_topic(
    path: &Path,
    topics: &[Topic],
    named_topic: &Option<String>,
    wheel: &str,
) -> Result<Option<String>, InputError> {
    let types = [ENCODER, ENCODER_OLD];
    if let Some(name) = named_topic {
        return named(path, topics, name, &types, &format!("the {wheel} encoder")).map(Some);
    }
    let candidates = of_type(topics, &types);
    let by = |hint: &str| -> Vec<&Topic> {
        candidates
            .iter()
            .copied()
            .filter(|t| t.name.contains(hint))
            .collect()
    };
    let exact = by(&format!("{wheel}_wheel_encoder"));
    let picked = if exact.is_empty() { by(wheel) } else { exact };
    Ok(match picked.as_slice() {
        [one] => Some(one.name.clone()),
        _ => None,
    })
}

/// Topic names a Duckiebot publishes about itself (dead reckoning,
/// velocity integration, odometry estimates, this tool's own output):
/// never ground truth unless named.
const SELF_ESTIMATES: [&str; 5] = [
    "velocity_to_pose",
    "deadreckoning",
    "dead_reckoning",
    "odom",
    "encoder_localization",
];

/// Names that say motion capture.
const TRUTH_HINTS: [&str; 7] = [
    "truth",
    "mocap",
    "vrpn",
    "optitrack",
    "vicon",
    "qualisys",
    "motion_capture",
];

/// The ground-truth topic: named, or the one pose topic that is not the
/// robot's own estimate (preferring names that say motion capture);
/// otherwise none, with the reason.
fn truth_topic(
    path: &Path,
    topics: &[Topic],
    named_topic: &Option<String>,
) -> Result<(Option<String>, Option<String>), InputError> {
    let types = [POSE_STAMPED, ODOMETRY, POSE2D];
    if let Some(name) = named_topic {
        return Ok((
            Some(named(path, topics, name, &types, "the ground truth")?),
            None,
        ));
    }
    let all = of_type(topics, &types);
    let (own, others): (Vec<&Topic>, Vec<&Topic>) = all
        .iter()
        .partition(|t| SELF_ESTIMATES.iter().any(|s| t.name.contains(s)));
    let hinted: Vec<&Topic> = others
        .iter()
        .copied()
        .filter(|t| TRUTH_HINTS.iter().any(|h| t.name.contains(h)))
        .collect();
    let names = |v: &[&Topic]| {
        v.iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    Ok(match (others.as_slice(), hinted.as_slice()) {
        ([one], _) | (_, [one]) => (Some(one.name.clone()), None),
        ([], _) if own.is_empty() => (
            None,
            Some("no pose topic (geometry_msgs/PoseStamped, nav_msgs/Odometry or duckietown_msgs/Pose2DStamped)".into()),
        ),
        ([], _) => (
            None,
            Some(format!(
                "the only pose topics are the robot's own estimates ({}), not ground truth: name one with --truth-topic to use it anyway",
                names(&own)
            )),
        ),
        _ => (
            None,
            Some(format!(
                "several pose topics could be the ground truth ({}): name one with --truth-topic",
                names(&others)
            )),
        ),
    })
}

/// Reads the encoder, command and ground-truth topics of a bag.
pub fn extract(path: &Path, sel: &Selection) -> Result<Extract, InputError> {
    extract_of(path, &BagMessages(path), sel)
}

/// One selected topic's messages as read: header stamp, receive time,
/// content.
type Rows<T> = Vec<(u64, u64, T)>;

/// A topic's messages with the times used: the header stamps, or the
/// recorder's receive times when asked (`receive`) or when every header
/// stamp is zero (then with a warning).
fn stamped<'a, T: Copy>(
    rows: &'a [(u64, u64, T)],
    receive: bool,
    topic: &Option<String>,
    warnings: &mut Vec<String>,
) -> impl Iterator<Item = (Stamp, T)> + 'a {
    let unset = !receive && !rows.is_empty() && rows.iter().all(|r| r.0 == 0);
    if unset {
        warnings.push(format!(
            "topic '{}': every header stamp is zero; using the recorder's receive times",
            topic.as_deref().unwrap_or_default()
        ));
    }
    let receive = receive || unset;
    rows.iter().map(move |&(h, r, c)| {
        let ns = if receive { r } else { h };
        (Stamp(i64::try_from(ns).unwrap_or(i64::MAX)), c)
    })
}

/// Reads the encoder, command and ground-truth topics of a log.
pub(crate) fn extract_of(
    path: &Path,
    log: &impl LogMessages,
    sel: &Selection,
) -> Result<Extract, InputError> {
    if sel.left.is_some() && sel.left == sel.right {
        return Err(InputError::at(
            path,
            None,
            None,
            format!(
                "--left-topic and --right-topic both name '{}': each wheel has its own encoder topic",
                sel.left.as_deref().unwrap_or_default()
            ),
        ));
    }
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
    let left = encoder_topic(path, &topics, &sel.left, "left")?;
    let right = encoder_topic(path, &topics, &sel.right, "right")?;
    let cmd = match &sel.cmd {
        Some(name) => Some(named(
            path,
            &topics,
            name,
            &[WHEELS_CMD],
            "the wheel commands",
        )?),
        None => match of_type(&topics, &[WHEELS_CMD]).as_slice() {
            [one] => Some(one.name.clone()),
            many => many
                .iter()
                .find(|t| t.name.contains("wheels_cmd"))
                .map(|t| t.name.clone()),
        },
    };
    let (truth, truth_note) = truth_topic(path, &topics, &sel.truth)?;
    let mut out = Extract {
        topics: [left.clone(), right.clone(), cmd.clone(), truth.clone()],
        truth_note,
        ..Extract::default()
    };
    let mut wheels: [Rows<i64>; 2] = [Vec::new(), Vec::new()];
    let mut commands: Rows<(f64, f64)> = Vec::new();
    let mut poses: Rows<(f64, f64, f64)> = Vec::new();
    let mut counts: HashMap<String, u64> = HashMap::new();
    let is = |x: &Option<String>, topic: &str| x.as_deref() == Some(topic);
    log.for_each(&mut |topic, tp, t_recv, encoding, data| {
        if !(is(&left, topic) || is(&right, topic) || is(&cmd, topic) || is(&truth, topic)) {
            return Ok(());
        }
        let n = match counts.get_mut(topic) {
            Some(n) => {
                *n += 1;
                *n
            }
            None => {
                counts.insert(topic.to_owned(), 1);
                1
            }
        };
        let bad = |what: &str| {
            InputError::at(
                path,
                None,
                None,
                format!("topic '{topic}': message {n} {what}"),
            )
        };
        let decoded = match encoding {
            Encoding::Ros1 => decode(tp, data),
            #[cfg(feature = "mcap")]
            Encoding::Cdr => crate::mcapfile::decode_cdr(tp, data),
            #[cfg(feature = "mcap")]
            Encoding::Json => crate::mcapfile::decode_json(tp, data),
            #[cfg(not(feature = "mcap"))]
            Encoding::Cdr | Encoding::Json => None,
        };
        let (stamp, message) =
            decoded.ok_or_else(|| bad(&format!("is truncated or not a {tp}")))?;
        match message {
            Message::Encoder(count) => {
                let w = if is(&left, topic) { 0 } else { 1 };
                wheels[w].push((stamp, t_recv, count));
            }
            Message::WheelsCmd(l, r) => {
                if !(l.is_finite() && r.is_finite()) {
                    return Err(bad(&format!(
                        "has a duty cycle that is not a finite number ({l}, {r})"
                    )));
                }
                commands.push((stamp, t_recv, (l, r)));
            }
            Message::Pose(x, y, th) => {
                if !(x.abs() <= crate::csvlog::MAX_POSITION
                    && y.abs() <= crate::csvlog::MAX_POSITION)
                {
                    return Err(bad(&format!(
                        "has a position that is not finite or beyond 1e9 m ({x:e}, {y:e})"
                    )));
                }
                if !th.is_finite() {
                    return Err(bad("has a zero or non-finite orientation quaternion"));
                }
                poses.push((stamp, t_recv, (x, y, th)));
            }
            Message::Twist(..) => {}
        }
        Ok(())
    })?;
    if left.is_none() || right.is_none() || wheels.iter().any(Vec::is_empty) {
        let found: Vec<String> = of_type(&topics, &[ENCODER, ENCODER_OLD])
            .iter()
            .map(|t| t.name.clone())
            .collect();
        let which = match (
            left.is_some() && !wheels[0].is_empty(),
            right.is_some() && !wheels[1].is_empty(),
        ) {
            (false, false) => "no wheel-encoder messages".to_string(),
            (true, false) => "no right-wheel encoder messages".to_string(),
            _ => "no left-wheel encoder messages".to_string(),
        };
        out.encoder_note = Some(format!(
            "{which}: expected duckietown_msgs/WheelEncoderStamped on …/left_wheel_encoder_node/tick and …/right_wheel_encoder_node/tick, or name them with --left-topic/--right-topic (encoder topics here: {})",
            if found.is_empty() {
                "none".into()
            } else {
                found.join(", ")
            }
        ));
    }
    // Header stamps, or receive times when asked or when a topic never
    // set its header stamps.
    let mut w = Vec::new();
    let rx = sel.use_receive_time;
    for (rows, (wheel, topic)) in wheels
        .iter()
        .zip([(Wheel::Left, &left), (Wheel::Right, &right)])
    {
        out.events
            .extend(stamped(rows, rx, topic, &mut w).map(|(t, c)| (t, wheel, c)));
    }
    out.commands = stamped(&commands, rx, &cmd, &mut w)
        .map(|(t, (a, b))| (t, a, b))
        .collect();
    out.truth = stamped(&poses, rx, &truth, &mut w)
        .map(|(t, (x, y, th))| (t, x, y, th))
        .collect();
    out.warnings = w;
    // Messages are recorded as received; order them by the times used
    // (stable: messages of one stamp keep their order).
    out.events.sort_by_key(|e| e.0);
    out.commands.sort_by_key(|e| e.0);
    out.truth.sort_by_key(|e| e.0);
    Ok(out)
}
