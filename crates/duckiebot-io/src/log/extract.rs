//! Topic selection and extraction over any [`LogMessages`]: which topics
//! are the encoders, the commands and the truth, and their messages in
//! time order with the times asked for.

use super::{
    ENCODER, ENCODER_OLD, Extract, IMU, LogMessages, Message, ODOMETRY, POSE_IN_FRAME,
    POSE_STAMPED, POSE2D, Selection, StampedDuty, StampedPose, Tick, Topic, Topics, WHEELS_CMD,
    decode,
};
use crate::error::{ErrorKind, InputError, Note};
use crate::input::MAX_POSITION;
use crate::time::Stamp;
use duckiebot::{DutyCycles, Opt, Pose2, Remedy, Wheel};
use std::collections::HashMap;
use std::path::Path;

/// The topics of a log with their counts, time spans and longest gaps
/// (one pass; a topic is found by hash, so a log of many topics takes
/// linear time).
pub fn info_of(log: &dyn LogMessages) -> Result<Vec<Topic>, InputError> {
    let mut streams: Vec<(String, String, super::StreamStats)> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    log.for_each(&mut |topic, tp, t, _, _| {
        let i = *index.entry(topic.to_owned()).or_insert_with(|| {
            streams.push((topic.to_owned(), tp.to_owned(), Default::default()));
            streams.len() - 1
        });
        let ts = Stamp::from_nanos(i64::try_from(t).unwrap_or(i64::MAX));
        streams[i].2.push(ts, None);
        Ok(())
    })?;
    let mut topics: Vec<Topic> = streams
        .into_iter()
        .map(|(name, msg_type, s)| Topic {
            name,
            msg_type,
            count: s.count,
            span: s.span,
            max_gap: s.longest_step,
        })
        .collect();
    topics.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(topics)
}

/// The named topic, checked against `types`.
fn named(
    path: &Path,
    topics: &[Topic],
    name: &str,
    types: &[&str],
    what: &str,
) -> Result<String, InputError> {
    let t = topics.iter().find(|t| t.name == name).ok_or_else(|| {
        InputError::of(
            ErrorKind::Missing,
            path,
            format!("no topic '{name}' in the log"),
        )
    })?;
    if !types.contains(&t.msg_type.as_str()) {
        return Err(InputError::of(
            ErrorKind::WrongType {
                expected: types.join(" or "),
                found: t.msg_type.clone(),
            },
            path,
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
    wheel: Wheel,
) -> Result<Option<String>, InputError> {
    let wheel = wheel.name();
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
    match picked.as_slice() {
        [] => Ok(None),
        [one] => Ok(Some(one.name.clone())),
        // Two robots in one log (or a robot and a replay): which is not
        // the tool's to guess.
        many => {
            let names: Vec<&str> = many.iter().map(|t| t.name.as_str()).collect();
            let opt = if wheel == "left" {
                Opt::LeftTopic
            } else {
                Opt::RightTopic
            };
            Err(InputError::of(
                ErrorKind::Missing,
                path,
                format!(
                    "{} topics could be the {wheel} wheel's encoder ({}): several robots' in one log?",
                    many.len(),
                    names.join(", ")
                ),
            )
            .with_remedies(&[Remedy::Give(opt)]))
        }
    }
}

/// Of `candidates`, those in the namespace of the encoder topic `encoder`
/// (its first name: `/alpha` of `/alpha/left_wheel_encoder_node/tick`),
/// when any is: the commands and the IMU of the robot whose wheels are
/// read, in a log of two robots.
fn same_robot<'a>(candidates: Vec<&'a Topic>, encoder: &Option<String>) -> Vec<&'a Topic> {
    let ns = |name: &str| {
        name.trim_start_matches('/')
            .split('/')
            .next()
            .map(str::to_owned)
    };
    let Some(want) = encoder.as_deref().and_then(ns) else {
        return candidates;
    };
    let mine: Vec<&Topic> = candidates
        .iter()
        .copied()
        .filter(|t| ns(&t.name).as_deref() == Some(want.as_str()))
        .collect();
    if mine.is_empty() { candidates } else { mine }
}

/// A log's topics by name and type alone (no pass over its messages), in
/// name order, each once: what the choice of topics reads.
pub(super) fn listed_topics(log: &dyn LogMessages) -> Result<Vec<Topic>, InputError> {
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
    Ok(topics)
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
pub(super) fn truth_topic(
    path: &Path,
    topics: &[Topic],
    named_topic: &Option<String>,
) -> Result<(Option<String>, Option<Note>), InputError> {
    let types = [POSE_STAMPED, ODOMETRY, POSE2D, POSE_IN_FRAME];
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
            Some(Note::new(
                "no pose topic (geometry_msgs/PoseStamped, nav_msgs/Odometry, duckietown_msgs/Pose2DStamped or foxglove.PoseInFrame)",
                &[],
            )),
        ),
        ([], _) => (
            None,
            Some(Note::new(
                format!(
                    "the only pose topics are the robot's own estimates ({}), not ground truth (to use one anyway, name it)",
                    names(&own)
                ),
                &[Remedy::Give(Opt::TruthTopic)],
            )),
        ),
        _ => (
            None,
            Some(Note::new(
                format!(
                    "several pose topics could be the ground truth ({})",
                    names(&others)
                ),
                &[Remedy::Give(Opt::TruthTopic)],
            )),
        ),
    })
}

/// One selected topic's messages as read: header stamp, receive time,
/// content.
type Rows<T> = Vec<(u64, u64, T)>;

/// How far a header stamp may lie from the topic's usual distance to the
/// recorder's receive times before it is a lone outlier, s.
pub const OUTLIER: f64 = 60.0;

/// A topic's messages with the times used: the header stamps, or the
/// recorder's receive times when asked (`receive`) or when every header
/// stamp is zero (then with a warning). A few header stamps far from the
/// rest (more than [`OUTLIER`] s off the topic's median distance to the
/// receive times: a message stamped 0, or 2³²−1 s, by a driver not yet
/// synchronised) are left out, with a warning; many are a clock that
/// stepped, and kept.
fn stamped<'a, T: Copy>(
    rows: &'a [(u64, u64, T)],
    receive: bool,
    topic: &Option<String>,
    warnings: &mut Vec<String>,
) -> impl Iterator<Item = (Stamp, T)> + 'a {
    let name = topic.as_deref().unwrap_or_default();
    let unset = !receive && !rows.is_empty() && rows.iter().all(|r| r.0 == 0);
    if unset {
        warnings.push(format!(
            "topic '{name}': every header stamp is zero; using the recorder's receive times"
        ));
    }
    let receive = receive || unset;
    let outliers = if receive {
        Vec::new()
    } else {
        lone_stamps(rows)
    };
    if let Some(&first) = outliers.first() {
        let (h, r, _) = rows[first];
        warnings.push(format!(
            "topic '{name}': {} message{} stamped far from the others (message {} stamped {} s, received at {} s): left out",
            outliers.len(),
            if outliers.len() == 1 { "" } else { "s" },
            first + 1,
            Stamp::from_nanos(i64::try_from(h).unwrap_or(i64::MAX)),
            Stamp::from_nanos(i64::try_from(r).unwrap_or(i64::MAX)),
        ));
    }
    rows.iter()
        .enumerate()
        .filter(move |(i, _)| outliers.binary_search(i).is_err())
        .map(move |(_, &(h, r, c))| {
            let ns = if receive { r } else { h };
            (Stamp::from_nanos(i64::try_from(ns).unwrap_or(i64::MAX)), c)
        })
}

/// The live form of [`lone_stamps`], for a stream read as it comes (the
/// node): a message whose stamp's distance to its arrival time lies more
/// than [`OUTLIER`] s off the stream's is held until the next. Left out if
/// that one agrees with the stream before it (a lone stamp); kept if it
/// agrees with the held one (a clock that stepped). At the start the first
/// message waits for the second, and two that disagree for a third.
#[derive(Debug)]
pub struct LoneStamps<T> {
    /// The stream's distance, ns, once known.
    reference: Option<i128>,
    /// Messages waiting for a verdict, with their distances.
    held: Vec<(i128, T)>,
    /// Messages left out so far.
    pub dropped: u64,
}

impl<T> Default for LoneStamps<T> {
    fn default() -> Self {
        Self {
            reference: None,
            held: Vec::new(),
            dropped: 0,
        }
    }
}

impl<T> LoneStamps<T> {
    /// One message, `offset` ns its stamp less its arrival time; `out` the
    /// messages released, in order. Whether one was left out.
    pub fn push(&mut self, offset: i128, item: T, out: &mut impl FnMut(T)) -> bool {
        let limit = (OUTLIER * 1e9) as i128;
        let near = |a: i128, b: i128| (a - b).abs() <= limit;
        let before = self.dropped;
        match self.reference {
            Some(r) if self.held.is_empty() && near(offset, r) => {
                self.reference = Some(offset);
                out(item);
            }
            Some(r) if near(offset, r) => {
                // The held one was alone: left out.
                self.dropped += self.held.len() as u64;
                self.held.clear();
                self.reference = Some(offset);
                out(item);
            }
            _ => {
                self.held.push((offset, item));
                self.settle(out);
            }
        }
        self.dropped > before
    }

    /// Decides what the held messages allow.
    fn settle(&mut self, out: &mut impl FnMut(T)) {
        let limit = (OUTLIER * 1e9) as i128;
        let near = |a: i128, b: i128| (a - b).abs() <= limit;
        let n = self.held.len();
        let last = self.held[n - 1].0;
        // The last agrees with the one before it: those two stand (the
        // older held ones, if any, are lone), the stream is at them now.
        if n >= 2 && near(self.held[n - 2].0, last) {
            self.dropped += (n - 2) as u64;
            let keep: Vec<(i128, T)> = self.held.drain(..).skip(n - 2).collect();
            for (_, item) in keep {
                out(item);
            }
            self.reference = Some(last);
        } else if n >= 3 {
            // Three that all disagree: nothing tells; released as they are.
            for (_, item) in self.held.drain(..) {
                out(item);
            }
            self.reference = Some(last);
        }
    }

    /// The stream ended: what is held is released (nothing came to say it
    /// was alone).
    pub fn finish(&mut self, out: &mut impl FnMut(T)) {
        for (_, item) in self.held.drain(..) {
            out(item);
        }
    }
}

/// The indices (ascending) of the few rows whose header stamp lies more
/// than [`OUTLIER`] s off the median distance to the receive times: at
/// most 3 and under a tenth of the rows, or at most 0.1 % of them (more is
/// a clock that stepped, none left out).
fn lone_stamps<T>(rows: &[(u64, u64, T)]) -> Vec<usize> {
    if rows.len() < 3 {
        return Vec::new();
    }
    let offset = |&(h, r, _): &(u64, u64, T)| i128::from(h) - i128::from(r);
    let mut offsets: Vec<i128> = rows.iter().map(offset).collect();
    let mid = offsets.len() / 2;
    let median = *offsets.select_nth_unstable(mid).1;
    let limit = (OUTLIER * 1e9) as i128;
    let far: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|(_, row)| (offset(row) - median).abs() > limit)
        .map(|(i, _)| i)
        .collect();
    // Few, and a small share: at most 3 (and a tenth of the rows), or
    // 0.1 % of them.
    let few = far.len() <= 3 && far.len() * 10 < rows.len();
    if !(few || far.len() * 1000 <= rows.len()) {
        return Vec::new();
    }
    far
}

/// What one wheel's encoder messages said so far: their resolution, and
/// for an absolute encoder its unwrapping. The one rule of an encoder
/// topic, offline (a log's extraction) and live (the node).
#[derive(Debug, Default)]
pub struct EncoderStream {
    /// The first message's resolution.
    resolution: Option<u16>,
    /// A later one's that differs: from, to, at message n.
    changed: Option<(u16, u16, u64)>,
    messages: u64,
    /// An absolute encoder's resolution, last position and count so far.
    absolute: Option<u16>,
    /// Messages whose type and resolution were both left at 0.
    unset: bool,
    last: Option<(i64, i64)>,
}

impl EncoderStream {
    /// The cumulative count of the next message: an incremental encoder's
    /// as it is, an absolute one's unwrapped (modulo its resolution, each
    /// step taken the short way round); why not, for a message that cannot
    /// be one (an absolute position without a resolution or beyond it, a
    /// change of kind).
    pub fn count(&mut self, m: &super::EncoderReading) -> Result<i64, String> {
        self.messages += 1;
        match (self.resolution, m.resolution) {
            (None, r) if self.messages == 1 => self.resolution = r,
            (Some(a), Some(b)) if a != b && self.changed.is_none() => {
                self.changed = Some((a, b, self.messages));
            }
            _ => {}
        }
        // Type 0 with resolution 0: a driver that set neither field (both
        // default to 0), not an absolute encoder: read as counts, and said.
        let unset = m.absolute && m.resolution == Some(0);
        self.unset |= unset;
        if !m.absolute || unset {
            if self.absolute.is_some() {
                return Err("is incremental where the messages before were absolute".into());
            }
            return Ok(m.count);
        }
        let res = match m.resolution {
            Some(r) if r > 0 => r,
            _ => {
                return Err(
                    "is an absolute encoder's without a resolution: its positions cannot be unwrapped"
                        .into(),
                );
            }
        };
        if self.absolute.is_some_and(|r| r != res) || (self.absolute.is_none() && self.messages > 1)
        {
            return Err(format!(
                "is an absolute encoder's of {res} ticks among messages of another kind or resolution"
            ));
        }
        self.absolute = Some(res);
        let n = i64::from(res);
        if !(0..n).contains(&m.count) {
            return Err(format!(
                "is an absolute position of {} outside 0…{} (its resolution)",
                m.count,
                n - 1
            ));
        }
        let count = match self.last {
            None => m.count,
            Some((raw, count)) => count + (m.count - raw + n / 2).rem_euclid(n) - n / 2,
        };
        self.last = Some((m.count, count));
        Ok(count)
    }

    /// The first message's resolution, ticks per revolution.
    pub fn resolution(&self) -> Option<u16> {
        self.resolution
    }

    /// An absolute encoder's resolution, once its messages are read.
    pub fn absolute(&self) -> Option<u16> {
        self.absolute
    }
}

/// Reads the encoder, command and ground-truth topics of `log` (read
/// from `path`, which errors name).
pub fn extract_from(
    path: &Path,
    log: &dyn LogMessages,
    sel: &Selection,
) -> Result<Extract, InputError> {
    if sel.left.is_some() && sel.left == sel.right {
        return Err(InputError::at(
            path,
            None,
            None,
            format!(
                "the left and the right wheel's topics are both '{}': each wheel has its own encoder topic",
                sel.left.as_deref().unwrap_or_default()
            ),
        )
        .with_remedies(&[Remedy::Check(Opt::LeftTopic), Remedy::Check(Opt::RightTopic)]));
    }
    // Topic choice needs names and types only, not a pass over every message.
    let topics = listed_topics(log)?;
    use super::Only;
    let (encoders, others) = (sel.only != Only::Imu, sel.only == Only::All);
    let (left, right) = if encoders {
        (
            encoder_topic(path, &topics, &sel.left, Wheel::Left)?,
            encoder_topic(path, &topics, &sel.right, Wheel::Right)?,
        )
    } else {
        (None, None)
    };
    let cmd = match &sel.cmd {
        _ if !others => None,
        Some(name) => Some(named(
            path,
            &topics,
            name,
            &[WHEELS_CMD],
            "the wheel commands",
        )?),
        None => match same_robot(of_type(&topics, &[WHEELS_CMD]), &left).as_slice() {
            [one] => Some(one.name.clone()),
            many => many
                .iter()
                .find(|t| t.name.contains("wheels_cmd"))
                .map(|t| t.name.clone()),
        },
    };
    let (truth, truth_note) = if others {
        truth_topic(path, &topics, &sel.truth)?
    } else {
        (None, None)
    };
    let imu = match &sel.imu {
        _ if sel.only == Only::Encoders => None,
        Some(name) => Some(named(path, &topics, name, &[IMU], "the IMU")?),
        None => match same_robot(of_type(&topics, &[IMU]), &left).as_slice() {
            [one] => Some(one.name.clone()),
            many => many
                .iter()
                .find(|t| t.name.contains("imu_node"))
                .map(|t| t.name.clone()),
        },
    };
    let mut out = Extract {
        topics: Topics {
            left: left.clone(),
            right: right.clone(),
            commands: cmd.clone(),
            truth: truth.clone(),
            imu: imu.clone(),
        },
        truth_note,
        ..Extract::default()
    };
    let mut wheels: [Rows<i64>; 2] = [Vec::new(), Vec::new()];
    let mut encoders = [EncoderStream::default(), EncoderStream::default()];
    let mut commands: Rows<DutyCycles> = Vec::new();
    let mut poses: Rows<Pose2> = Vec::new();
    let mut imus: Rows<super::ImuReading> = Vec::new();
    let mut counts: HashMap<String, u64> = HashMap::new();
    let is = |x: &Option<String>, topic: &str| x.as_deref() == Some(topic);
    log.for_each(&mut |topic, tp, t_recv, encoding, data| {
        if ![&left, &right, &cmd, &truth, &imu]
            .iter()
            .any(|x| is(x, topic))
        {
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
        let decoded = decode(encoding, tp, data);
        let (stamp, message) = decoded.ok_or_else(|| {
            bad(&format!("is truncated or not a {tp}")).with_kind(ErrorKind::Corrupt)
        })?;
        match message {
            Message::Encoder(reading) => {
                let w = if is(&left, topic) { 0 } else { 1 };
                let count = encoders[w].count(&reading).map_err(|why| bad(&why))?;
                wheels[w].push((stamp, t_recv, count));
            }
            Message::WheelsCmd(d) => {
                let (l, r) = (d.left, d.right);
                if !(l.is_finite() && r.is_finite()) {
                    return Err(bad(&format!(
                        "has a duty cycle that is not a finite number ({l}, {r})"
                    )));
                }
                commands.push((stamp, t_recv, d));
            }
            Message::Pose(p) => {
                let (x, y) = (p.x, p.y);
                if !(x.abs() <= MAX_POSITION && y.abs() <= MAX_POSITION) {
                    return Err(bad(&format!(
                        "has a position that is not finite or beyond 1e9 m ({x:e}, {y:e})"
                    )));
                }
                if !p.theta.is_finite() {
                    return Err(bad("has a zero or non-finite orientation quaternion"));
                }
                poses.push((stamp, t_recv, p));
            }
            Message::Imu(m) => {
                if !is(&imu, topic) {
                    return Ok(());
                }
                if let Err(e) = duckiebot::ImuSample::check(m.gyro[2], Some(&m.accel)) {
                    return Err(bad(&format!("has an unusable sample: {e}")));
                }
                imus.push((stamp, t_recv, m));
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
        out.encoder_note = Some(Note::new(
            format!(
                "{which}: expected duckietown_msgs/WheelEncoderStamped on …/left_wheel_encoder_node/tick and …/right_wheel_encoder_node/tick, or topics named (encoder topics here: {})",
                if found.is_empty() {
                    "none".into()
                } else {
                    found.join(", ")
                }
            ),
            &[Remedy::Give(Opt::LeftTopic), Remedy::Give(Opt::RightTopic)],
        ));
    }
    // Header stamps, or receive times when asked or when a topic never
    // set its header stamps.
    let mut w = Vec::new();
    for (e, (wheel, topic)) in encoders
        .iter()
        .zip([(Wheel::Left, &left), (Wheel::Right, &right)])
    {
        let topic = topic.as_deref().unwrap_or_default();
        if let Some(res) = e.absolute {
            w.push(format!(
                "topic '{topic}': the {} encoder is absolute (positions modulo {res} ticks): its counts were unwrapped, taking each step between two messages as under half a revolution",
                wheel.name()
            ));
        }
        if e.unset {
            w.push(format!(
                "topic '{topic}': the messages leave type and resolution at 0 (unset): read as an incremental encoder's counts"
            ));
        }
        if let Some((from, to, n)) = e.changed {
            w.push(format!(
                "topic '{topic}': the encoder's resolution changes from {from} to {to} ticks per revolution at message {n}"
            ));
        }
    }
    out.resolution = [encoders[0].resolution, encoders[1].resolution];
    let rx = sel.use_receive_time;
    out.events.reserve_exact(wheels[0].len() + wheels[1].len());
    for (rows, (wheel, topic)) in wheels
        .into_iter()
        .zip([(Wheel::Left, &left), (Wheel::Right, &right)])
    {
        // (Each wheel's raw rows freed once converted.)
        out.events
            .extend(stamped(&rows, rx, topic, &mut w).map(|(t, count)| Tick { t, wheel, count }));
    }
    out.commands = stamped(&commands, rx, &cmd, &mut w)
        .map(|(t, duty)| StampedDuty { t, duty })
        .collect();
    out.truth = stamped(&poses, rx, &truth, &mut w)
        .map(|(t, pose)| StampedPose { t, pose })
        .collect();
    out.imu = stamped(&imus, rx, &imu, &mut w)
        .map(|(t, m)| crate::imulog::ImuRow {
            t,
            gyro_z: m.gyro[2],
            accel: Some(m.accel),
            yaw: m.yaw,
        })
        .collect();
    out.warnings = log.warnings();
    out.warnings.extend(w);
    // Messages are recorded as received; order them by the times used
    // (stable: messages of one stamp keep their order).
    out.events.sort_by_key(|e| e.t);
    out.commands.sort_by_key(|e| e.t);
    out.truth.sort_by_key(|e| e.t);
    out.imu.sort_by_key(|e| e.t);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(offsets: &[i128]) -> (Vec<usize>, u64) {
        let mut f = LoneStamps::default();
        let mut out = Vec::new();
        for (k, &o) in offsets.iter().enumerate() {
            f.push(o * 1_000_000_000, k, &mut |i| out.push(i));
        }
        f.finish(&mut |i| out.push(i));
        (out, f.dropped)
    }

    #[test]
    fn a_lone_live_stamp_is_left_out_and_a_stepped_clock_kept() {
        // The first message stamped 0 s, the rest ~1.7e9 s off their
        // arrival (a replayed bag): the first is left out.
        let far = -1_700_000_000;
        assert_eq!(run(&[0, far, far, far]), (vec![1, 2, 3], 1));
        // One in the middle, stamped 2^32 - 1 s.
        assert_eq!(run(&[0, 0, 4_294_967_295, 0, 0]), (vec![0, 1, 3, 4], 1));
        // A clock that steps by an hour and stays: all kept, in order.
        assert_eq!(run(&[0, 0, 3600, 3600, 3600]), (vec![0, 1, 2, 3, 4], 0));
        // Jitter within the limit: all kept.
        assert_eq!(run(&[0, 1, -1, 30, 2]), (vec![0, 1, 2, 3, 4], 0));
        // A suspect at the very end: released (nothing says it was alone).
        assert_eq!(run(&[0, 0, 999]), (vec![0, 1, 2], 0));
    }
}
