//! Recorded logs (ROS 1 bags, MCAP files): the format-neutral part —
//! messages, topics, topic selection, extraction — that the container
//! readers feed.
//!
//! ```text
//! bag::BagMessages ─┐                      ┌─ info    (logs info)
//!                   ├─ LogMessages ─ decode ┤
//! mcap::McapMessages┘   (topic, type,      └─ extract (encoders, commands,
//!                        time, bytes)                  truth, by Selection)
//! ```
//!
//! [`open`] picks the container by content; [`decode`] reads the
//! Duckietown messages in the ROS 1, CDR and JSON encodings. Topics are
//! found by message type and name: `…/left_wheel_encoder_node/tick` and
//! `…/right_wheel_encoder_node/tick` (`duckietown_msgs/WheelEncoderStamped`),
//! `…/wheels_driver_node/wheels_cmd` (`duckietown_msgs/WheelsCmdStamped`),
//! and ground truth (`geometry_msgs/PoseStamped`, `nav_msgs/Odometry`,
//! `duckietown_msgs/Pose2DStamped`), and the IMU (`sensor_msgs/Imu`, e.g.
//! `…/imu_node/data`, or its older name `…/imu_node/imu_data`; see
//! [`crate::names`]); each can be named instead. Times are
//! the header stamps, or the recorder's receive times when asked.

#[cfg(feature = "rosbag")]
pub mod bag;
mod decode;
mod extract;
#[cfg(feature = "mcap")]
pub mod mcap;
mod stats;

pub use decode::{
    ENCODER, ENCODER_OLD, ENCODER_TYPE_ABSOLUTE, IMU, ODOMETRY, POSE_IN_FRAME, POSE_STAMPED,
    POSE2D, TWIST, WHEELS_CMD, decode,
};
pub use extract::{EncoderStream, LoneStamps, OUTLIER, extract_from, info_of};
pub use stats::{GAP, StreamStats};

use crate::error::{ErrorKind, InputError, Note};
use crate::input::{Format, sniff};
use crate::time::Stamp;
use duckiebot::{DutyCycles, Pose2, Twist2, Wheel};
use std::path::Path;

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

/// A decoded message of the types this tool reads.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// WheelEncoderStamped or EncoderStamped.
    Encoder(EncoderReading),
    /// WheelsCmdStamped: duty cycles.
    WheelsCmd(DutyCycles),
    /// Twist2DStamped.
    Twist(Twist2),
    /// A pose from Pose2DStamped, PoseStamped or Odometry.
    Pose(Pose2),
    /// sensor_msgs/Imu.
    Imu(ImuReading),
}

/// What an encoder message says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderReading {
    /// The cumulative count (an incremental encoder's), or the position
    /// modulo `resolution` (an absolute one's).
    pub count: i64,
    /// Ticks per revolution, where the message says (WheelEncoderStamped).
    pub resolution: Option<u16>,
    /// Whether it is an absolute encoder's.
    pub absolute: bool,
}

impl EncoderReading {
    /// An incremental count, no resolution said.
    pub fn count(count: i64) -> Self {
        Self {
            count,
            resolution: None,
            absolute: false,
        }
    }
}

/// What an IMU message says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Angular velocity (x, y, z), rad/s.
    pub gyro: [f64; 3],
    /// Linear acceleration (x, y, z), m/s².
    pub accel: [f64; 3],
    /// The orientation's yaw, where the message has one.
    pub yaw: Option<f64>,
}

/// `f(topic, type, receive time ns, encoding, data)` for one message.
pub type Visit<'a> = dyn FnMut(&str, &str, u64, Encoding, &[u8]) -> Result<(), InputError> + 'a;

/// A recorded log: its topics (name, type) and its messages in file order.
/// Types are written `package/Type` (ROS 2's `package/msg/Type` too).
pub trait LogMessages {
    /// Topic names and types, without a pass over the messages where the
    /// format allows.
    fn topics(&self) -> Result<Vec<(String, String)>, InputError>;
    /// Visits every message.
    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError>;
    /// What the reader had to do to read the file (a damaged index it
    /// read around), for the user to know.
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }
}

/// One topic of a log.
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
    /// IMU topic.
    pub imu: Option<String>,
    /// Use the recorder's receive times instead of the header stamps.
    pub use_receive_time: bool,
    /// Read only the encoders, or only the IMU (what a streaming job
    /// takes from the log): the other topics are neither found nor kept
    /// (a long log's truth and IMU held 10 times the encoders' memory).
    pub only: Only,
}

/// What to say when encoder messages (from `source`: a file, a topic) give
/// a resolution `said` other than the robot file's `ticks` per revolution:
/// the robot file's is used (what the user calibrates and can correct). The
/// one wording, offline and in the node.
pub fn resolution_note(source: &str, said: u16, ticks: u32) -> Option<String> {
    if u32::from(said) == ticks {
        return None;
    }
    Some(if said == 0 {
        format!(
            "{source}: the encoder messages say 0 ticks per revolution (the driver did not set it): the robot file's {ticks} is used"
        )
    } else {
        format!(
            "{source}: the encoder messages say {said} ticks per revolution, the robot file {ticks}: the robot file's is used (give a robot file with ticks_per_revolution = {said} if the messages are right)"
        )
    })
}

/// Which of a log's roles [`extract`] reads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Only {
    /// All of them.
    #[default]
    All,
    /// The two encoder topics.
    Encoders,
    /// The IMU topic.
    Imu,
}

impl Selection {
    /// The topics to read from the encoder log `log`: the truth's and the
    /// IMU's only where that log is also the truth's or the IMU's (they
    /// name topics of the file they are read from).
    pub fn for_log(
        &self,
        log: &std::path::Path,
        truth: Option<&std::path::Path>,
        imu: Option<&std::path::Path>,
    ) -> Selection {
        let mut sel = self.clone();
        if truth != Some(log) {
            sel.truth = None;
        }
        if imu != Some(log) {
            sel.imu = None;
        }
        sel
    }
}

/// One encoder message: a wheel's cumulative count at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// When.
    pub t: Stamp,
    /// Which wheel.
    pub wheel: Wheel,
    /// Cumulative count, ticks.
    pub count: i64,
}

/// A wheel command at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedDuty {
    /// When.
    pub t: Stamp,
    /// The duty cycles.
    pub duty: DutyCycles,
}

/// A pose at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// When.
    pub t: Stamp,
    /// The pose.
    pub pose: Pose2,
}

/// The topics an extraction used.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Topics {
    /// Left encoder.
    pub left: Option<String>,
    /// Right encoder.
    pub right: Option<String>,
    /// Wheel commands.
    pub commands: Option<String>,
    /// Ground truth.
    pub truth: Option<String>,
    /// IMU.
    pub imu: Option<String>,
}

impl Topics {
    /// Each role with its topic: left encoder, right encoder, commands,
    /// truth, IMU.
    pub fn roles(&self) -> [(&'static str, Option<&str>); 5] {
        [
            ("left encoder", self.left.as_deref()),
            ("right encoder", self.right.as_deref()),
            ("commands", self.commands.as_deref()),
            ("truth", self.truth.as_deref()),
            ("IMU", self.imu.as_deref()),
        ]
    }
}

/// What a log holds for this tool, each in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extract {
    /// Encoder messages of both wheels.
    pub events: Vec<Tick>,
    /// Wheel commands.
    pub commands: Vec<StampedDuty>,
    /// Ground truth.
    pub truth: Vec<StampedPose>,
    /// IMU samples.
    pub imu: Vec<crate::imulog::ImuRow>,
    /// The topics used.
    pub topics: Topics,
    /// Why no ground-truth topic was taken, when none was.
    pub truth_note: Option<Note>,
    /// Why there are no encoder events for both wheels, when there are not.
    pub encoder_note: Option<Note>,
    /// Each wheel's (left, right) resolution as its first message says, in
    /// ticks per revolution (WheelEncoderStamped's `resolution`).
    pub resolution: [Option<u16>; 2],
    /// What the user should know (times taken from the recorder, …).
    pub warnings: Vec<String>,
}

impl Extract {
    /// A warning when the encoders' messages give a resolution other than
    /// the robot file's `ticks` per revolution. The robot file's is used
    /// (the one the user calibrates and can correct); the message's is the
    /// encoder driver's configuration, and says which to check.
    pub fn check_resolution(&self, path: &Path, ticks: u32) -> Option<String> {
        self.resolution
            .iter()
            .flatten()
            .find_map(|&r| resolution_note(&path.display().to_string(), r, ticks))
    }

    /// Refuses a log with nothing this tool reads: no encoder, command,
    /// truth or IMU message (an export of it would be empty).
    pub fn require_any(&self, path: &Path) -> Result<(), InputError> {
        if !(self.events.is_empty()
            && self.commands.is_empty()
            && self.truth.is_empty()
            && self.imu.is_empty())
        {
            return Ok(());
        }
        let mut facts = "no encoder, wheel-command, truth or IMU messages".to_string();
        if let Some(note) = &self.encoder_note {
            facts = format!("{facts} ({})", note.facts);
        }
        Err(InputError::of(ErrorKind::Missing, path, facts))
    }

    /// Refuses a log without both wheels' encoder messages.
    pub fn require_encoders(&self, path: &Path) -> Result<(), InputError> {
        match &self.encoder_note {
            Some(note) => {
                Err(InputError::at(path, None, None, &note.facts).with_remedies(&note.remedies))
            }
            None => Ok(()),
        }
    }
}

/// Whether `path` holds a recorded log this build reads (a bag with the
/// `rosbag` feature, an MCAP file with `mcap`), by its first bytes. A file
/// that cannot be opened is not one (reading it as CSV then says why).
pub fn is_log(path: &Path) -> bool {
    let format = sniff(path);
    (matches!(format, Ok(Format::Bag)) && cfg!(feature = "rosbag"))
        || (matches!(format, Ok(Format::Mcap)) && cfg!(feature = "mcap"))
}

/// The log at `path`, its container picked by content.
pub fn open(path: &Path) -> Result<Box<dyn LogMessages + '_>, InputError> {
    match sniff(path)? {
        #[cfg(feature = "mcap")]
        Format::Mcap => Ok(Box::new(mcap::McapMessages(path))),
        #[cfg(feature = "rosbag")]
        Format::Bag => Ok(Box::new(bag::BagMessages::open(path)?)),
        _ => Err(InputError::of(
            ErrorKind::UnknownFormat,
            path,
            format!(
                "not a ROS 1 bag{} (by its first bytes)",
                if cfg!(feature = "mcap") {
                    " or an MCAP file"
                } else {
                    ""
                }
            ),
        )),
    }
}

/// The ground-truth topic a log holds of itself, by the rule every reader
/// keeps (the one pose topic that is not the robot's own estimate, or the
/// one whose name says motion capture), from its topic list alone: what a
/// report compares with when it is given no `--truth`. `None` when there is
/// none, or several that could be.
pub fn own_truth_topic(path: &Path) -> Result<Option<String>, InputError> {
    let topics = extract::listed_topics(&*open(path)?)?;
    Ok(extract::truth_topic(path, &topics, &None)?.0)
}

/// The topics of a log with their counts, time spans and longest gaps,
/// and what reading it needed the user to know.
pub fn info(path: &Path) -> Result<(Vec<Topic>, Vec<String>), InputError> {
    let log = open(path)?;
    Ok((info_of(&*log)?, log.warnings()))
}

/// The encoder, command and ground-truth topics of a log.
pub fn extract(path: &Path, sel: &Selection) -> Result<Extract, InputError> {
    extract_from(path, &*open(path)?, sel)
}
