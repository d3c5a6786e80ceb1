//! Writing estimates as MCAP (feature `mcap`) for Foxglove: poses as
//! `foxglove.PoseInFrame`, encoder ticks as `WheelEncoderStamped`, JSON.

use crate::time::Stamp;
use std::path::Path;

/// JSON Schema of Foxglove's `foxglove.PoseInFrame`, which Foxglove draws
/// in its 3D panel (and, as a series, as a path).
const POSE_IN_FRAME_SCHEMA: &str = r#"{"title":"foxglove.PoseInFrame","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame_id":{"type":"string"},"pose":{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}"#;

/// JSON Schema of the encoder messages written beside the poses.
const TICKS_SCHEMA: &str = r#"{"title":"duckietown_msgs/WheelEncoderStamped","type":"object","properties":{"header":{"type":"object"},"data":{"type":"integer"},"resolution":{"type":"integer"},"type":{"type":"integer"}}}"#;

/// JSON Schema of the IMU messages (sensor_msgs/Imu's fields that matter
/// here; no orientation: its covariance says so).
const IMU_SCHEMA: &str = r#"{"title":"sensor_msgs/Imu","type":"object","properties":{"header":{"type":"object"},"orientation":{"type":"object"},"orientation_covariance":{"type":"array"},"angular_velocity":{"type":"object"},"linear_acceleration":{"type":"object"}}}"#;

/// Writes estimates (and, optionally, the encoder ticks they came from) to
/// an MCAP file that Foxglove opens beside a camera log: poses as
/// `foxglove.PoseInFrame` (JSON) on the topic given, in frame `odom`,
/// ticks on the Duckiebot's encoder topics. The file appears at
/// [`McapPoses::commit`], whole, or not at all.
pub struct McapPoses {
    writer: mcap::Writer<mcap::write::NoSeek<crate::Output>>,
    pose_channel: u16,
    /// The poses' frame.
    frame: String,
    tick_channels: duckiebot::PerWheel<u16>,
    imu_channel: u16,
    /// The encoders' ticks per revolution, written in each tick message.
    resolution: u32,
    seq: u32,
}

fn io_err(e: mcap::McapError) -> std::io::Error {
    std::io::Error::other(e.to_string())
}

impl McapPoses {
    /// Starts writing what will become `target` (by the rule of
    /// [`crate::output`]: a regular file appears whole at the commit; a
    /// FIFO or device is written into, so the writer never seeks), poses
    /// on `pose_topic` in `frame`, ticks (of encoders of `resolution`
    /// ticks per revolution) and the IMU on `names`' topics.
    pub fn create(
        target: &Path,
        names: &crate::names::Names,
        (pose_topic, frame): (&str, &str),
        resolution: u32,
    ) -> Result<Self, crate::OutputError> {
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
        let mut tick_channels = duckiebot::PerWheel::both(0);
        for wheel in duckiebot::Wheel::BOTH {
            tick_channels[wheel] = writer
                .add_channel(tick_schema, &names.ticks(wheel), "json", &no_meta)
                .map_err(failed)?;
        }
        let imu_schema = writer
            .add_schema("sensor_msgs/Imu", "jsonschema", IMU_SCHEMA.as_bytes())
            .map_err(failed)?;
        let imu_channel = writer
            .add_channel(imu_schema, &names.imu(), "json", &no_meta)
            .map_err(failed)?;
        Ok(Self {
            writer,
            pose_channel,
            frame: frame.into(),
            tick_channels,
            imu_channel,
            resolution,
            seq: 0,
        })
    }

    fn write(&mut self, channel: u16, t: Stamp, json: &str) -> std::io::Result<()> {
        // (Checked by `split`, which every message's stamp goes through:
        // MCAP's log times are unsigned, a message's stamp ROS's.)
        debug_assert!(t.nanos() >= 0, "split refuses it first");
        let ns = t.nanos() as u64;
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
    pub fn tick(&mut self, tick: crate::log::Tick) -> std::io::Result<()> {
        let (t, count, resolution) = (tick.t, tick.count, self.resolution);
        let (sec, nsec) = split(t)?;
        let json = format!(
            r#"{{"header":{{"stamp":{{"sec":{sec},"nanosec":{nsec}}},"frame_id":""}},"data":{count},"resolution":{resolution},"type":1}}"#
        );
        self.write(self.tick_channels[tick.wheel], t, &json)
    }

    /// Writes one IMU message beside the poses.
    pub fn imu(&mut self, t: Stamp, gyro_z: f64) -> std::io::Result<()> {
        let (sec, nsec) = split(t)?;
        let json = format!(
            r#"{{"header":{{"stamp":{{"sec":{sec},"nanosec":{nsec}}},"frame_id":"imu"}},"orientation":{{"x":0,"y":0,"z":0,"w":1}},"orientation_covariance":[-1,0,0,0,0,0,0,0,0],"angular_velocity":{{"x":0,"y":0,"z":{gyro_z}}},"linear_acceleration":{{"x":0,"y":0,"z":9.81}}}}"#
        );
        self.write(self.imu_channel, t, &json)
    }

    /// Finishes the file and renames it over the target.
    pub fn commit(mut self) -> Result<(), crate::OutputError> {
        let finished = self.writer.finish();
        let out = self.writer.into_inner().into_inner();
        finished.map_err(|e| crate::OutputError::io(out.path(), io_err(e)))?;
        out.commit()
    }
}

/// (sec, nsec) of a stamp, or the refusal of a time ROS cannot hold
/// (before 1970 or after 2106), as a bag refuses it: never written as 0.
fn split(t: Stamp) -> std::io::Result<(u32, u32)> {
    Ok(t.to_ros1()?)
}

impl crate::pipeline::PoseSink for McapPoses {
    fn pose(
        &mut self,
        t: Stamp,
        s: &duckiebot::OdometrySample,
        _covariance: Option<duckiebot::Covariance3>,
    ) -> std::io::Result<()> {
        let (sec, nsec) = split(t)?;
        let (qz, qw) = (0.5 * s.pose.theta).sin_cos();
        let json = format!(
            r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":{},"pose":{{"position":{{"x":{},"y":{},"z":0}},"orientation":{{"x":0,"y":0,"z":{},"w":{}}}}}}}"#,
            serde_json::to_string(&self.frame).expect("a string"),
            s.pose.x,
            s.pose.y,
            qz,
            qw
        );
        self.write(self.pose_channel, t, &json)
    }
}
