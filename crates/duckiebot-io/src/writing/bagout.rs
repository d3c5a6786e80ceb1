//! Writing estimates as a ROS 1 bag (feature `rosbag`), for ROS users'
//! own tools (`rosbag play`, rviz, rqt, rosbags): each estimate as a
//! `nav_msgs/Odometry` (pose with orientation, twist, covariance) on the
//! robot's odometry topic ([`Names::odometry`], as the node publishes it)
//! and as the `<veh>/odom → <veh>/footprint` transform on `/tf`; and a
//! simulated run as a robot's bag ([`SimBag`]).
//!
//! The bag is v2.0 (ROS wiki, "Bags/Format/2.0"), uncompressed, in chunks
//! of about [`CHUNK_BYTES`], each followed by its index; the connections
//! and chunk infos close the file, and the header at its start is then
//! rewritten to point at them. That is why the output must be a file that
//! can seek ([`crate::Output::create_seekable`]).
//!
//! What each message holds:
//! - the pose of the axle centre in `<veh>/odom`, heading as a quaternion
//!   about z;
//! - the pose covariance (row-major 6×6 over x, y, z, roll, pitch, yaw)
//!   from the 3×3 one over (x, y, θ) when it was propagated (made exactly
//!   symmetric); z, roll and
//!   pitch are held at zero by the planar model, and without propagation
//!   the whole matrix is zero;
//! - the twist in `<veh>/footprint` over the last [`TWIST_WINDOW`] (from the
//!   latest pose at least that old, or the first): the arc length through
//!   the two poses over the time between them (forward speed) and the
//!   heading change over it (yaw rate); zero at the first pose. Its
//!   covariance is the ticks' rounding over that time: each wheel's travel
//!   is off by the difference of two roundings (variance m²/6, m the
//!   metres per tick), so var v = (m_l² + m_r²)/(24 T²) and var ω =
//!   (m_l² + m_r²)/(24 L² T²); the rest is zero (planar).
//!
//! A bag holds about 900 bytes per estimate, 30 times a CSV log's row: it
//! is refused beyond a size given to [`BagPoses::create`].

use crate::names::Names;
use crate::pipeline::PoseSink;
use crate::time::Stamp;
use crate::{Output, OutputError};
use duckiebot::{Covariance3, FusedSample, OdometrySample, Pose2};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::Path;

/// The twist is taken over this long, s: over one message's step the
/// ticks' rounding makes it flip sign.
pub use duckiebot::odometry::TWIST_WINDOW;
/// A chunk is written once it holds this much (ROS's own default).
pub const CHUNK_BYTES: usize = 768 * 1024;

/// The bag's magic line.
const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// The header record takes this many bytes, padding included (as ROS
/// writes it), so that it can be rewritten in place.
const HEADER_RECORD: usize = 4096;

/// Opcodes, as the reader names them.
use crate::log::bag::op;

/// One connection: topic, type, MD5 and full definition (as `gendeps`
/// writes it; the MD5s are ROS's, checked against an independent library
/// in the tests).
pub struct Connection {
    /// The topic.
    pub topic: String,
    /// The message type, `pkg/Name`.
    pub tp: &'static str,
    /// ROS's MD5 of the definition.
    pub md5: &'static str,
    /// The full definition.
    pub definition: String,
}

const SEPARATOR: &str =
    "================================================================================\n";

const HEADER_DEF: &str = "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";
const VECTOR3_DEF: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION_DEF: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";
const POSE_DEF: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";
const POINT_DEF: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";

impl Connection {
    fn of(topic: String, tp: &'static str, md5: &'static str, parts: &[&str]) -> Self {
        Self {
            topic,
            tp,
            md5,
            definition: parts.join(SEPARATOR),
        }
    }

    /// `nav_msgs/Odometry` on `topic`.
    pub fn odometry(topic: String) -> Self {
        Self::of(
            topic,
            "nav_msgs/Odometry",
            "cd5e73d190d741a2f92e81eda573aca7",
            &[
                "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
                HEADER_DEF,
                "MSG: geometry_msgs/PoseWithCovariance\ngeometry_msgs/Pose pose\nfloat64[36] covariance\n",
                POSE_DEF,
                POINT_DEF,
                QUATERNION_DEF,
                "MSG: geometry_msgs/TwistWithCovariance\ngeometry_msgs/Twist twist\nfloat64[36] covariance\n",
                "MSG: geometry_msgs/Twist\ngeometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
                VECTOR3_DEF,
            ],
        )
    }

    /// `tf2_msgs/TFMessage` on `/tf`.
    pub fn tf() -> Self {
        Self::of(
            "/tf".into(),
            "tf2_msgs/TFMessage",
            "94810edda583a504dfda3829e70d7eec",
            &[
                "geometry_msgs/TransformStamped[] transforms\n",
                "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
                HEADER_DEF,
                "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
                VECTOR3_DEF,
                QUATERNION_DEF,
            ],
        )
    }

    /// Duckietown's `duckietown_msgs/WheelEncoderStamped` on `topic`, its
    /// full definition (with its two constants, as the robots' images
    /// have it).
    pub fn wheel_encoder(topic: String) -> Self {
        Self::of(
            topic,
            "duckietown_msgs/WheelEncoderStamped",
            "141b74ec2cc3bde8c38b5e3bdb694d12",
            &[
                "uint8 ENCODER_TYPE_ABSOLUTE=0\nuint8 ENCODER_TYPE_INCREMENTAL=1\nstd_msgs/Header header\nint32 data\nuint16 resolution\nuint8 type\n",
                HEADER_DEF,
            ],
        )
    }

    /// Duckietown's `duckietown_msgs/WheelsCmdStamped` (duty cycles) on
    /// `topic`.
    pub fn wheels_cmd(topic: String) -> Self {
        Self::of(
            topic,
            "duckietown_msgs/WheelsCmdStamped",
            "edbf8d24194d839b1982a6a991b552c6",
            &[
                "std_msgs/Header header\nfloat32 vel_left\nfloat32 vel_right\n",
                HEADER_DEF,
            ],
        )
    }

    /// `sensor_msgs/Imu` on `topic`.
    pub fn imu(topic: String) -> Self {
        Self::of(
            topic,
            "sensor_msgs/Imu",
            "6a62c6daae103f4ff57a132d6f95cec2",
            &[
                "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\nfloat64[9] linear_acceleration_covariance\n",
                HEADER_DEF,
                QUATERNION_DEF,
                VECTOR3_DEF,
            ],
        )
    }

    /// `geometry_msgs/PoseStamped` on `topic`.
    pub fn pose_stamped(topic: String) -> Self {
        Self::of(
            topic,
            "geometry_msgs/PoseStamped",
            "d3812c3cbc69362b77dc0b19b345f8f5",
            &[
                "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
                HEADER_DEF,
                POSE_DEF,
                POINT_DEF,
                QUATERNION_DEF,
            ],
        )
    }
}

/// A ROS time: seconds and nanoseconds since 1970, both u32.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct RosTime {
    sec: u32,
    nsec: u32,
}

impl RosTime {
    /// `t`, or an error saying that ROS 1 cannot hold it.
    fn of(t: Stamp) -> io::Result<Self> {
        let (sec, nsec) = t.to_ros1()?;
        Ok(Self { sec, nsec })
    }

    fn bytes(self) -> [u8; 8] {
        let mut b = [0; 8];
        b[..4].copy_from_slice(&self.sec.to_le_bytes());
        b[4..].copy_from_slice(&self.nsec.to_le_bytes());
        b
    }
}

/// Appends header fields `name=value`, each after its u32 length (a
/// record's header, and a connection record's data).
fn fields(buf: &mut Vec<u8>, fields: &[(&str, &[u8])]) {
    for (name, value) in fields {
        buf.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
        buf.extend_from_slice(name.as_bytes());
        buf.push(b'=');
        buf.extend_from_slice(value);
    }
}

/// Bytes [`fields`] appends.
fn fields_len(fields: &[(&str, &[u8])]) -> usize {
    fields.iter().map(|(n, v)| 4 + n.len() + 1 + v.len()).sum()
}

/// Appends a record: its header fields, then its data, each after its
/// u32 length.
fn record(buf: &mut Vec<u8>, header: &[(&str, &[u8])], data: &[u8]) {
    buf.extend_from_slice(&(fields_len(header) as u32).to_le_bytes());
    fields(buf, header);
    buf.extend_from_slice(&(data.len() as u32).to_le_bytes());
    buf.extend_from_slice(data);
}

/// The bag header record, padded to [`HEADER_RECORD`] bytes.
fn header_record(index_pos: u64, conn_count: u32, chunk_count: u32) -> Vec<u8> {
    let header: [(&str, &[u8]); 4] = [
        ("op", &[op::BAG_HEADER]),
        ("index_pos", &index_pos.to_le_bytes()),
        ("conn_count", &conn_count.to_le_bytes()),
        ("chunk_count", &chunk_count.to_le_bytes()),
    ];
    let padding = vec![b' '; HEADER_RECORD - fields_len(&header) - 8];
    let mut buf = Vec::with_capacity(HEADER_RECORD);
    record(&mut buf, &header, &padding);
    buf
}

/// The connection record (the same inside a chunk and in the index): its
/// data is the connection header, fields too.
fn connection_record(buf: &mut Vec<u8>, id: u32, c: &Connection) {
    let mut data = Vec::new();
    fields(
        &mut data,
        &[
            ("topic", c.topic.as_bytes()),
            ("type", c.tp.as_bytes()),
            ("md5sum", c.md5.as_bytes()),
            ("message_definition", c.definition.as_bytes()),
        ],
    );
    record(
        buf,
        &[
            ("op", &[op::CONNECTION]),
            ("conn", &id.to_le_bytes()),
            ("topic", c.topic.as_bytes()),
        ],
        &data,
    );
}

/// One chunk's place and contents, for the index at the end.
struct ChunkInfo {
    pos: u64,
    start: RosTime,
    end: RosTime,
    /// Messages per connection.
    counts: Vec<u32>,
}

/// ROS 1 serialisation of the few types written here.
#[derive(Default)]
pub struct Message(Vec<u8>);

impl Message {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i32(&mut self, v: i32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32s(&mut self, v: &[f32]) -> &mut Self {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    fn f64s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    fn header(&mut self, seq: u32, t: RosTime, frame: &str) -> &mut Self {
        self.u32(seq).u32(t.sec).u32(t.nsec).string(frame)
    }
    /// Empties it for the next message.
    fn clear(&mut self) -> &mut Self {
        self.0.clear();
        self
    }
}

/// The row-major 6×6 pose covariance of an odometry message from the 3×3
/// one over (x, y, θ), at rows and columns 0, 1 and 5, made exactly
/// symmetric (the propagation's rounding leaves it a little off); zero
/// without one.
pub fn pose_covariance(c: Option<&Covariance3>) -> [f64; 36] {
    let mut out = [0.0; 36];
    if let Some(c) = c {
        for (i, a) in [0, 1, 5].into_iter().enumerate() {
            for (j, b) in [0, 1, 5].into_iter().enumerate() {
                out[6 * a + b] = 0.5 * (c[(i, j)] + c[(j, i)]);
            }
        }
    }
    out
}

/// A ROS 1 bag being written: messages of its connections gathered into
/// chunks of about [`CHUNK_BYTES`], each written out with its index; the
/// connections and chunk infos close the file at [`BagWriter::commit`],
/// and the header at its start is rewritten to point at them. A regular
/// file appears whole, or not at all.
pub struct BagWriter {
    out: Output,
    /// Bytes written to `out` so far.
    written: u64,
    /// The chunk being gathered: its records, uncompressed.
    chunk: Vec<u8>,
    connections: Vec<Connection>,
    /// Per connection: the chunk's index entries (time, offset), their
    /// count, and whether its record has been written into a chunk yet.
    index: Vec<Vec<u8>>,
    counts: Vec<u32>,
    announced: Vec<bool>,
    span: Option<(RosTime, RosTime)>,
    chunks: Vec<ChunkInfo>,
    /// The most the file may hold, bytes, and what a message costs (for
    /// the refusal).
    max_bytes: u64,
    cost: &'static str,
}

impl BagWriter {
    /// Starts writing `target` (a regular file or a device that can seek;
    /// refused otherwise, before anything is written) with `connections`
    /// (their ids: their places); a bag that would grow past `max_bytes`
    /// is an error saying `cost` (what a message takes).
    pub fn create(
        target: &Path,
        connections: Vec<Connection>,
        max_bytes: u64,
        cost: &'static str,
    ) -> Result<Self, OutputError> {
        let mut out = Output::create_seekable(target, "a ROS 1 bag")?;
        let mut start = MAGIC.to_vec();
        start.extend(header_record(0, 0, 0));
        out.write_all(&start)
            .map_err(|e| OutputError::io(target, e))?;
        let n = connections.len();
        Ok(Self {
            out,
            written: start.len() as u64,
            chunk: Vec::with_capacity(CHUNK_BYTES + 4096),
            connections,
            index: vec![Vec::new(); n],
            counts: vec![0; n],
            announced: vec![false; n],
            span: None,
            chunks: Vec::new(),
            max_bytes,
            cost,
        })
    }

    /// Adds one message of connection `conn`, recorded at `t`, to the
    /// chunk.
    fn write(&mut self, conn: usize, t: RosTime, data: &Message) -> io::Result<()> {
        if !self.announced[conn] {
            connection_record(&mut self.chunk, conn as u32, &self.connections[conn]);
            self.announced[conn] = true;
        }
        let offset = self.chunk.len() as u32;
        record(
            &mut self.chunk,
            &[
                ("op", &[op::MESSAGE_DATA]),
                ("conn", &(conn as u32).to_le_bytes()),
                ("time", &t.bytes()),
            ],
            &data.0,
        );
        let index = &mut self.index[conn];
        index.extend_from_slice(&t.bytes());
        index.extend_from_slice(&offset.to_le_bytes());
        self.counts[conn] += 1;
        self.span = Some(match self.span {
            Some((a, b)) => (a.min(t), b.max(t)),
            None => (t, t),
        });
        if self.written + self.chunk.len() as u64 > self.max_bytes {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                crate::error::Note::new(
                    format!(
                        "the bag would be larger than {} bytes ({})",
                        self.max_bytes, self.cost
                    ),
                    &[duckiebot::Remedy::Raise(duckiebot::Opt::MaxOutput)],
                ),
            ));
        }
        if self.chunk.len() >= CHUNK_BYTES {
            self.flush_chunk()?;
        }
        Ok(())
    }

    /// Writes the gathered chunk and its index records.
    fn flush_chunk(&mut self) -> io::Result<()> {
        let Some((start, end)) = self.span.take() else {
            return Ok(());
        };
        let mut buf = Vec::with_capacity(self.chunk.len() + 256);
        record(
            &mut buf,
            &[
                ("op", &[op::CHUNK]),
                ("compression", b"none"),
                ("size", &(self.chunk.len() as u32).to_le_bytes()),
            ],
            &self.chunk,
        );
        for (conn, index) in self.index.iter_mut().enumerate() {
            if self.counts[conn] == 0 {
                continue;
            }
            record(
                &mut buf,
                &[
                    ("op", &[op::INDEX_DATA]),
                    ("ver", &1u32.to_le_bytes()),
                    ("conn", &(conn as u32).to_le_bytes()),
                    ("count", &self.counts[conn].to_le_bytes()),
                ],
                index,
            );
            index.clear();
        }
        self.out.write_all(&buf)?;
        self.chunks.push(ChunkInfo {
            pos: self.written,
            start,
            end,
            counts: std::mem::replace(&mut self.counts, vec![0; self.connections.len()]),
        });
        self.written += buf.len() as u64;
        self.chunk.clear();
        Ok(())
    }

    /// Writes the last chunk and the index, points the header at it, and
    /// renames the file over the target.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let path = self.out.path().to_owned();
        let failed = |e| OutputError::io(&path, e);
        self.flush_chunk().map_err(failed)?;
        let index_pos = self.written;
        let mut buf = Vec::new();
        for (id, c) in self.connections.iter().enumerate() {
            connection_record(&mut buf, id as u32, c);
        }
        for info in &self.chunks {
            let mut data = Vec::new();
            let present: Vec<usize> = (0..info.counts.len())
                .filter(|&c| info.counts[c] > 0)
                .collect();
            for &c in &present {
                data.extend_from_slice(&(c as u32).to_le_bytes());
                data.extend_from_slice(&info.counts[c].to_le_bytes());
            }
            record(
                &mut buf,
                &[
                    ("op", &[op::CHUNK_INFO]),
                    ("ver", &1u32.to_le_bytes()),
                    ("chunk_pos", &info.pos.to_le_bytes()),
                    ("start_time", &info.start.bytes()),
                    ("end_time", &info.end.bytes()),
                    ("count", &(present.len() as u32).to_le_bytes()),
                ],
                &data,
            );
        }
        self.out.write_all(&buf).map_err(failed)?;
        let header = header_record(
            index_pos,
            self.connections.len() as u32,
            self.chunks.len() as u32,
        );
        self.out
            .seek(SeekFrom::Start(MAGIC.len() as u64))
            .and_then(|_| self.out.write_all(&header))
            .and_then(|_| self.out.seek(SeekFrom::End(0)))
            .map_err(failed)?;
        self.out.commit()
    }
}

/// Writes estimates into what becomes a ROS 1 bag at
/// [`BagPoses::commit`]; see the module. A regular file appears whole, or
/// not at all.
pub struct BagPoses {
    bag: BagWriter,
    /// The poses' frame and the robot's.
    frames: (String, String),
    seq: u32,
    twist: duckiebot::TwistWindow,
    scratch: Message,
}

impl BagPoses {
    /// Starts writing `target` (a regular file or a device that can seek;
    /// refused otherwise, before anything is written) with the estimates
    /// of `params`' robot, on `names`' odometry topic and frames; a bag
    /// that would grow past `max_bytes` is an error.
    pub fn create(
        target: &Path,
        params: &duckiebot::RobotParams,
        names: &Names,
        max_bytes: u64,
    ) -> Result<Self, OutputError> {
        let connections = vec![Connection::odometry(names.odometry()), Connection::tf()];
        Ok(Self {
            bag: BagWriter::create(
                target,
                connections,
                max_bytes,
                "about 900 per estimate; a CSV file holds a thirtieth of that",
            )?,
            frames: (names.odom_frame(), names.base_frame()),
            seq: 0,
            twist: duckiebot::TwistWindow::new(params),
            scratch: Message(Vec::with_capacity(1024)),
        })
    }

    /// Writes one estimate: its odometry message and its transform.
    fn estimate(
        &mut self,
        t: Stamp,
        pose: Pose2,
        covariance: Option<&Covariance3>,
    ) -> io::Result<()> {
        let time = RosTime::of(t)?;
        let ((v, omega), twist_cov) = self.twist.next(t.nanos(), pose);
        let pose_cov = pose_covariance(covariance);
        let (qz, qw) = (0.5 * pose.theta).sin_cos();
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let (frame, child) = &self.frames;
        self.scratch
            .clear()
            .header(seq, time, frame)
            .string(child)
            .f64s(&[pose.x, pose.y, 0.0, 0.0, 0.0, qz, qw])
            .f64s(&pose_cov)
            .f64s(&[v, 0.0, 0.0, 0.0, 0.0, omega])
            .f64s(&twist_cov);
        self.bag.write(0, time, &self.scratch)?;
        self.scratch
            .clear()
            .u32(1)
            .header(seq, time, frame)
            .string(child)
            .f64s(&[pose.x, pose.y, 0.0, 0.0, 0.0, qz, qw]);
        self.bag.write(1, time, &self.scratch)
    }

    /// Writes the rest; see [`BagWriter::commit`].
    pub fn commit(self) -> Result<(), OutputError> {
        self.bag.commit()
    }
}

impl PoseSink for BagPoses {
    fn pose(
        &mut self,
        t: Stamp,
        s: &OdometrySample,
        covariance: Option<Covariance3>,
    ) -> io::Result<()> {
        self.estimate(t, s.pose, covariance.as_ref())
    }

    fn fused(&mut self, t: Stamp, s: &FusedSample) -> io::Result<()> {
        self.estimate(t, s.pose, Some(&s.covariance))
    }
}

/// A simulated run as a robot's bag (what `rosbag record` on a Duckiebot
/// with motion capture would hold), every message stamped, and recorded,
/// at its simulated time:
/// - each wheel's encoder as `WheelEncoderStamped` (incremental, the
///   robot's resolution) on its topic;
/// - the IMU as `sensor_msgs/Imu` on today's topic: the yaw rate, no
///   orientation (its covariance's first element −1, as the driver says),
///   and the acceleration of a level robot at rest (0, 0, 9.81 m/s²: the
///   simulator models no accelerometer);
/// - the wheel commands as `WheelsCmdStamped` (duty cycles), when they
///   change (at most 30 times a second) and every 0.1 s while held (none
///   for a run driven by voltages);
/// - the truth as `geometry_msgs/PoseStamped` in frame `world`.
pub struct SimBag {
    bag: BagWriter,
    /// Each wheel's frame and the IMU's, as dt-duckiebot-interface's
    /// drivers stamp them.
    wheel_frames: [String; 2],
    imu_frame: String,
    resolution: u16,
    /// Messages written per connection (their header's `seq`).
    seq: [u32; 5],
    /// Whether the commands are duty cycles (written), and the last
    /// written with its time.
    duty: bool,
    last_cmd: Option<([f64; 2], Stamp)>,
    scratch: Message,
}

/// [`SimBag`]'s connections, by id.
const TRUTH: usize = 0;
const LEFT: usize = 1;
const RIGHT: usize = 2;
const IMU: usize = 3;
const CMD: usize = 4;

impl SimBag {
    /// Starts writing `target` for robot `names` whose encoders have
    /// `resolution` ticks per revolution, its commands duty cycles when
    /// `duty`.
    pub fn create(
        target: &Path,
        names: &Names,
        resolution: u32,
        duty: bool,
        max_bytes: u64,
    ) -> Result<Self, OutputError> {
        let connections = vec![
            Connection::pose_stamped(names.truth()),
            Connection::wheel_encoder(names.ticks(duckiebot::Wheel::Left)),
            Connection::wheel_encoder(names.ticks(duckiebot::Wheel::Right)),
            Connection::imu(names.imu()),
            Connection::wheels_cmd(names.wheels_cmd()),
        ];
        Ok(Self {
            bag: BagWriter::create(
                target,
                connections,
                max_bytes,
                "about 130 per truth row, 110 per encoder message and 400 per IMU sample",
            )?,
            wheel_frames: duckiebot::Wheel::BOTH.map(|w| format!("{}/{w}_wheel_axis", names.veh())),
            imu_frame: format!("{}/imu", names.veh()),
            resolution: u16::try_from(resolution).unwrap_or(u16::MAX),
            seq: [0; 5],
            duty,
            last_cmd: None,
            scratch: Message(Vec::with_capacity(512)),
        })
    }

    fn seq(&mut self, conn: usize) -> u32 {
        let s = self.seq[conn];
        self.seq[conn] = s.wrapping_add(1);
        s
    }

    /// The truth at `t` (and the command then in force).
    pub fn truth(&mut self, t: Stamp, s: &duckiebot::TruthSample) -> io::Result<()> {
        let time = RosTime::of(t)?;
        let (qz, qw) = (0.5 * s.pose.theta).sin_cos();
        let seq = self.seq(TRUTH);
        self.scratch
            .clear()
            .header(seq, time, "world")
            .f64s(&[s.pose.x, s.pose.y, 0.0, 0.0, 0.0, qz, qw]);
        self.bag.write(TRUTH, time, &self.scratch)?;
        // On a change, or every 0.1 s held; at most 30 a second.
        let due = match self.last_cmd {
            None => true,
            Some((c, at)) => {
                let since = t.seconds_since(at) + 1e-9;
                since >= 1.0 / 30.0 && (c != s.command || since >= 0.1)
            }
        };
        if self.duty && due {
            self.last_cmd = Some((s.command, t));
            let seq = self.seq(CMD);
            self.scratch
                .clear()
                .header(seq, time, "")
                .f32s(&[s.command[0] as f32, s.command[1] as f32]);
            self.bag.write(CMD, time, &self.scratch)?;
        }
        Ok(())
    }

    /// One encoder message at `t`. A count beyond an `int32` (the
    /// message's) is an error.
    pub fn event(&mut self, t: Stamp, e: &duckiebot::EncoderEvent) -> io::Result<()> {
        let time = RosTime::of(t)?;
        let conn = match e.wheel {
            duckiebot::Wheel::Left => LEFT,
            duckiebot::Wheel::Right => RIGHT,
        };
        let data = i32::try_from(e.count).map_err(|_| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "the {} encoder's count {} does not fit a WheelEncoderStamped (int32)",
                    e.wheel, e.count
                ),
            )
        })?;
        let seq = self.seq(conn);
        self.scratch
            .clear()
            .header(seq, time, &self.wheel_frames[e.wheel.index()])
            .i32(data)
            .u16(self.resolution)
            .u8(1);
        self.bag.write(conn, time, &self.scratch)
    }

    /// One IMU sample at `t`.
    pub fn imu(&mut self, t: Stamp, s: &duckiebot::ImuSample) -> io::Result<()> {
        let time = RosTime::of(t)?;
        let seq = self.seq(IMU);
        let accel = s.accel.unwrap_or([0.0, 0.0, 9.81]);
        let mut orientation_cov = [0.0; 9];
        orientation_cov[0] = -1.0;
        self.scratch
            .clear()
            .header(seq, time, &self.imu_frame)
            .f64s(&[0.0; 4])
            .f64s(&orientation_cov)
            .f64s(&[0.0, 0.0, s.gyro_z])
            .f64s(&[0.0; 9])
            .f64s(&accel)
            .f64s(&[0.0; 9]);
        self.bag.write(IMU, time, &self.scratch)
    }

    /// Writes the rest; see [`BagWriter::commit`].
    pub fn commit(self) -> Result<(), OutputError> {
        self.bag.commit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_record_fills_its_4096_bytes_and_parses() {
        let h = header_record(123_456, 2, 7);
        assert_eq!(h.len(), HEADER_RECORD);
        let header_len = u32::from_le_bytes(h[..4].try_into().unwrap()) as usize;
        let data_len =
            u32::from_le_bytes(h[4 + header_len..8 + header_len].try_into().unwrap()) as usize;
        assert_eq!(8 + header_len + data_len, HEADER_RECORD);
    }

    #[test]
    fn ros_time_splits_a_stamp_and_refuses_what_ros_1_cannot_hold() {
        let t = RosTime::of(Stamp::from_nanos(1_700_000_000_123_456_789)).unwrap();
        assert_eq!((t.sec, t.nsec), (1_700_000_000, 123_456_789));
        let e = RosTime::of(Stamp::from_nanos(-1)).err().expect("refused");
        assert!(e.to_string().contains("cannot be a ROS 1 time"), "{e}");
        let last = RosTime::of(Stamp::from_ros1(u32::MAX, 999_999_999)).unwrap();
        assert_eq!((last.sec, last.nsec), (u32::MAX, 999_999_999));
    }
}
