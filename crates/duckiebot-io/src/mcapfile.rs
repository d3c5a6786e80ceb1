//! MCAP files (feature `mcap`): the `mcap` crate reads the records, this
//! module the Duckietown messages in ROS 1, ROS 2 (CDR) and JSON encodings.
//! Topics, selection and output are those of [`crate::bag`].

use crate::bag::{
    Encoding, Extract, LogMessages, Message, Selection, Topic, Visit, extract_of, info_of,
};
use crate::error::InputError;
use crate::time::Stamp;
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

fn mcap_error(path: &Path, e: mcap::McapError) -> InputError {
    InputError::at(path, None, None, format!("not a readable MCAP file: {e}"))
}

use crate::input::MAX_RECORD_BYTES;

/// Channels and schemas seen so far, and the caller's message visitor.
struct Records<F> {
    schemas: std::collections::HashMap<u16, String>,
    channels: std::collections::HashMap<u16, (String, u16, String)>,
    f: F,
}

impl<F> Records<F>
where
    F: FnMut(&str, &str, &str, u64, &[u8]) -> Result<(), InputError>,
{
    /// One record; a chunk's records one by one, after [`unpack`]. Only
    /// the four kinds read here are parsed: in mcap 0.26 `parse_record`
    /// panics on a short attachment (found by fuzzing), and the others are
    /// not needed.
    fn visit(&mut self, path: &Path, opcode: u8, data: &[u8]) -> Result<(), InputError> {
        use mcap::records::{Record, op};
        if ![op::SCHEMA, op::CHANNEL, op::MESSAGE, op::CHUNK].contains(&opcode) {
            return Ok(());
        }
        match mcap::parse_record(opcode, data).map_err(|e| mcap_error(path, e))? {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, normalise(&header.name));
            }
            Record::Channel(c) => {
                self.channels
                    .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => {
                let (topic, schema, enc) =
                    self.channels.get(&header.channel_id).ok_or_else(|| {
                        InputError::at(
                            path,
                            None,
                            None,
                            format!("a message on unknown channel {}", header.channel_id),
                        )
                    })?;
                let tp = self.schemas.get(schema).map_or("", String::as_str);
                (self.f)(topic, tp, enc, header.log_time, &data)?;
            }
            Record::Chunk { header, data } => {
                let records = unpack(path, &header, &data)?;
                let mut rest = &records[..];
                while !rest.is_empty() {
                    let (opcode, body, next) = split_record(rest)
                        .ok_or_else(|| corrupt_chunk(path, "a record runs past its end"))?;
                    if opcode == mcap::records::op::CHUNK {
                        return Err(corrupt_chunk(path, "a chunk inside a chunk"));
                    }
                    self.visit(path, opcode, body)?;
                    rest = next;
                }
            }
            _ => {}
        }
        Ok(())
    }
}

fn corrupt_chunk(path: &Path, what: &str) -> InputError {
    InputError::at(
        path,
        None,
        None,
        format!("not a readable MCAP file: {what}"),
    )
}

/// Opcode, body and the rest, of the record at the start of `bytes`
/// (opcode u8, length u64 LE, body); `None` if it runs past the end.
fn split_record(bytes: &[u8]) -> Option<(u8, &[u8], &[u8])> {
    let (&opcode, rest) = bytes.split_first()?;
    let (len, rest) = rest.split_first_chunk::<8>()?;
    let len = usize::try_from(u64::from_le_bytes(*len)).ok()?;
    (len <= rest.len()).then(|| (opcode, &rest[..len], &rest[len..]))
}

/// A chunk's records, decompressed and checked against its size and CRC.
/// Done here, not by the `mcap` crate's reader: in 0.26 an uncompressed
/// chunk whose record overruns it underflows a counter there (found by
/// fuzzing), and its decompression buffer follows the claimed sizes.
fn unpack<'a>(
    path: &Path,
    header: &mcap::records::ChunkHeader,
    data: &'a [u8],
) -> Result<std::borrow::Cow<'a, [u8]>, InputError> {
    use std::borrow::Cow;
    use std::io::Read;
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|&n| n <= MAX_RECORD_BYTES)
        .ok_or_else(|| {
            corrupt_chunk(
                path,
                &format!(
                    "a chunk of {} bytes uncompressed, over the {MAX_RECORD_BYTES}-byte limit",
                    header.uncompressed_size
                ),
            )
        })?;
    let records: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => {
            let mut out = Vec::with_capacity(size);
            zstd::stream::read::Decoder::new(data)
                .and_then(|d| d.take(size as u64 + 1).read_to_end(&mut out))
                .map_err(|e| corrupt_chunk(path, &format!("zstd chunk: {e}")))?;
            Cow::Owned(out)
        }
        other => {
            return Err(corrupt_chunk(
                path,
                &format!("unsupported chunk compression '{other}' (zstd or none)"),
            ));
        }
    };
    if records.len() != size {
        return Err(corrupt_chunk(
            path,
            &format!(
                "a chunk of {} bytes where its header says {size}",
                records.len()
            ),
        ));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&records) != header.uncompressed_crc {
        return Err(corrupt_chunk(path, "a chunk whose CRC does not match"));
    }
    Ok(records)
}

/// Streams an MCAP file through the `mcap` crate's sans-io reader (64 KiB
/// reads, one chunk in memory at a time: memory does not grow with the
/// file), calling `f(topic, schema name, message encoding, log time, data)`
/// for every message.
fn stream(
    path: &Path,
    f: impl FnMut(&str, &str, &str, u64, &[u8]) -> Result<(), InputError>,
) -> Result<(), InputError> {
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;
    let mut file = crate::input::open(path)?;
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_emit_chunks(true),
    );
    let mut records = Records {
        schemas: Default::default(),
        channels: Default::default(),
        f,
    };
    loop {
        let want = match reader.next_event() {
            None => break,
            Some(Err(e)) => return Err(mcap_error(path, e)),
            Some(Ok(LinearReadEvent::ReadRequest(n))) => n,
            Some(Ok(LinearReadEvent::Record { data, opcode })) => {
                records.visit(path, opcode, data)?;
                continue;
            }
        };
        let buf = reader.insert(want.clamp(1, 1 << 16));
        let read = file.read(buf).map_err(|e| InputError::io(path, e))?;
        reader.notify_read(read);
    }
    Ok(())
}

/// An MCAP file's messages, in file order.
pub(crate) struct McapMessages<'a>(pub &'a Path);

impl LogMessages for McapMessages<'_> {
    fn topics(&self) -> Result<Vec<(String, String)>, InputError> {
        // A set, not a search of the list: files with many topics stay linear.
        let mut out: std::collections::HashMap<String, String> = Default::default();
        stream(self.0, |topic, tp, _, _, _| {
            if !out.contains_key(topic) {
                out.insert(topic.to_owned(), tp.to_owned());
            }
            Ok(())
        })?;
        Ok(out.into_iter().collect())
    }

    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError> {
        stream(self.0, |topic, tp, enc, t, data| match encoding(enc) {
            Some(e) => f(topic, tp, t, e, data),
            // Other encodings (protobuf, …) carry nothing this tool reads.
            None => Ok(()),
        })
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
        Some((x, y, crate::bag::yaw_or_nan(qx, qy, qz, qw)))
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
        crate::bag::ENCODER => Message::Encoder(i64::from(r.i32()?)),
        crate::bag::ENCODER_OLD => {
            r.f32()?;
            Message::Encoder(i64::from_le_bytes(r.take(8)?.try_into().ok()?))
        }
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
        Some(Message::Pose(x, y, crate::bag::yaw_or_nan(qx, qy, qz, qw)))
    };
    let m = match tp {
        crate::bag::ENCODER => {
            Message::Encoder(i64::from(i32::try_from(v["data"].as_i64()?).ok()?))
        }
        crate::bag::ENCODER_OLD => Message::Encoder(v["count"].as_i64()?),
        crate::bag::WHEELS_CMD => Message::WheelsCmd(num(&v["vel_left"])?, num(&v["vel_right"])?),
        crate::bag::TWIST => Message::Twist(num(&v["v"])?, num(&v["omega"])?),
        crate::bag::POSE2D => Message::Pose(num(&v["x"])?, num(&v["y"])?, num(&v["theta"])?),
        crate::bag::POSE_STAMPED => pose(&v["pose"])?,
        crate::bag::ODOMETRY => pose(&v["pose"]["pose"])?,
        _ => return None,
    };
    Some((t, m))
}

/// JSON Schema of Foxglove's `foxglove.PoseInFrame`, which Foxglove draws
/// in its 3D panel (and, as a series, as a path).
const POSE_IN_FRAME_SCHEMA: &str = r#"{"title":"foxglove.PoseInFrame","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#;

/// JSON Schema of the encoder messages written beside the poses.
const TICKS_SCHEMA: &str = r#"{"title":"duckietown_msgs/WheelEncoderStamped","type":"object","properties":{"header":{"type":"object"},"data":{"type":"integer"},"resolution":{"type":"integer"},"type":{"type":"integer"}}}"#;

/// Writes estimates (and, optionally, the encoder ticks they came from) to
/// an MCAP file that Foxglove opens beside a camera log: poses as
/// `foxglove.PoseInFrame` (JSON) on the topic given, in frame `odom`,
/// ticks on the Duckiebot's encoder topics. The file appears at
/// [`McapPoses::commit`], whole, or not at all.
pub struct McapPoses {
    writer: mcap::Writer<mcap::write::NoSeek<crate::Output>>,
    pose_channel: u16,
    tick_channels: [u16; 2],
    seq: u32,
}

fn io_err(e: mcap::McapError) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

impl McapPoses {
    /// Starts writing what will become `target` (by the rule of
    /// [`crate::output`]: a regular file appears whole at the commit; a
    /// FIFO or device is written into, so the writer never seeks), poses
    /// on `pose_topic`.
    pub fn create(target: &Path, pose_topic: &str) -> Result<Self, crate::OutputError> {
        let out = crate::Output::create(target)?;
        let failed = |e: mcap::McapError| crate::OutputError::io(target, io_err(e));
        let mut writer = mcap::WriteOptions::new()
            .disable_seeking(true)
            .create(mcap::write::NoSeek::new(out))
            .map_err(failed)?;
        let no_meta = std::collections::BTreeMap::new();
        let pose_schema = writer
            .add_schema(
                "foxglove.PoseInFrame",
                "jsonschema",
                POSE_IN_FRAME_SCHEMA.as_bytes(),
            )
            .map_err(failed)?;
        let pose_channel = writer
            .add_channel(pose_schema, pose_topic, "json", &no_meta)
            .map_err(failed)?;
        let tick_schema = writer
            .add_schema(
                "duckietown_msgs/WheelEncoderStamped",
                "jsonschema",
                TICKS_SCHEMA.as_bytes(),
            )
            .map_err(failed)?;
        let mut tick_channels = [0; 2];
        for (slot, wheel) in tick_channels.iter_mut().zip(["left", "right"]) {
            *slot = writer
                .add_channel(
                    tick_schema,
                    &format!("/duckiebot/{wheel}_wheel_encoder_node/tick"),
                    "json",
                    &no_meta,
                )
                .map_err(failed)?;
        }
        Ok(Self {
            writer,
            pose_channel,
            tick_channels,
            seq: 0,
        })
    }

    fn write(&mut self, channel: u16, t: Stamp, json: &str) -> std::io::Result<()> {
        // MCAP's log times are unsigned: a clock before 1970 starts at 0.
        let ns = t.0.max(0) as u64;
        self.seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        self.writer
            .write_to_known_channel(&header, json.as_bytes())
            .map_err(io_err)
    }

    /// Writes one encoder message beside the poses.
    pub fn tick(&mut self, t: Stamp, wheel: duckiebot::Wheel, count: i64) -> std::io::Result<()> {
        let (sec, nsec) = split(t);
        let json = format!(
            r#"{{"header":{{"stamp":{{"sec":{sec},"nanosec":{nsec}}},"frame_id":""}},"data":{count},"resolution":135,"type":1}}"#
        );
        self.write(self.tick_channels[wheel.index()], t, &json)
    }

    /// Finishes the file and renames it over the target.
    pub fn commit(mut self) -> Result<(), crate::OutputError> {
        let finished = self.writer.finish();
        let out = self.writer.into_inner().into_inner();
        finished.map_err(|e| crate::OutputError::io(out.path(), io_err(e)))?;
        out.commit()
    }
}

/// (sec, nsec) of a stamp, from 0.
fn split(t: Stamp) -> (u64, u64) {
    let ns = t.0.max(0) as u64;
    (ns / 1_000_000_000, ns % 1_000_000_000)
}

impl crate::pipeline::PoseSink for McapPoses {
    fn pose(
        &mut self,
        t: Stamp,
        s: &duckiebot::OdometrySample,
        _covariance: Option<duckiebot::Covariance3>,
    ) -> std::io::Result<()> {
        let (sec, nsec) = split(t);
        let (qz, qw) = (0.5 * s.pose.theta).sin_cos();
        let json = format!(
            r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"odom","pose":{{"position":{{"x":{},"y":{},"z":0}},"orientation":{{"x":0,"y":0,"z":{},"w":{}}}}}}}"#,
            s.pose.x, s.pose.y, qz, qw
        );
        self.write(self.pose_channel, t, &json)
    }
}
