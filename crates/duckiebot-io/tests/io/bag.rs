//! ROS 1 bags (and MCAP files) written by an independent writer (the Python
//! `rosbags` package, scripts/make_fixtures.py) read back against the values
//! that script computed.
#![cfg(feature = "rosbag")]

use approx::{abs_diff_eq, assert_abs_diff_eq};
use duckiebot::Wheel;
use duckiebot_io::log::{Encoding, Selection, decode, extract, info};
use duckiebot_io::time::{Stamp, TimeUnit, parse_stamp};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

fn csv_rows(name: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

fn num(s: &str) -> f64 {
    s.parse().unwrap()
}

/// A CSV time, exactly.
fn stamp(s: &str) -> Stamp {
    parse_stamp(s.as_bytes(), TimeUnit::S).unwrap()
}

#[test]
fn bag_info_gives_topics_types_and_rates() {
    let (topics, warnings) = info(&fixture("duckie.bag")).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    let find = |n: &str| topics.iter().find(|t| t.name == n).unwrap();
    let left = find("/duckie/left_wheel_encoder_node/tick");
    assert_eq!(
        (left.msg_type.as_str(), left.count),
        ("duckietown_msgs/WheelEncoderStamped", 150)
    );
    let (a, b) = left.span.unwrap();
    assert_abs_diff_eq!(
        (left.count as f64 - 1.0) / b.seconds_since(a),
        30.0,
        epsilon = 0.01
    );
    assert_eq!(find("/mocap/duckie/pose").count, 500);
    assert_eq!(
        find("/duckie/wheels_driver_node/wheels_cmd").msg_type,
        "duckietown_msgs/WheelsCmdStamped"
    );
}

#[test]
fn bag_messages_equal_the_writer_s_values() {
    let expected_events = csv_rows("duckie-encoders.csv");
    let expected_cmds = csv_rows("duckie-commands.csv");
    let expected_truth = csv_rows("duckie-truth.csv");
    // Uncompressed, bz2 and lz4 chunks, and MCAP in the ROS 1, ROS 2 (CDR)
    // and JSON encodings, give the same messages.
    let mut names = vec!["duckie.bag", "duckie-bz2.bag", "duckie-lz4.bag"];
    if cfg!(feature = "mcap") {
        names.extend(["duckie-ros1.mcap", "duckie-cdr.mcap", "duckie-json.mcap"]);
    }
    for name in names {
        let x = extract(&fixture(name), &Selection::default()).unwrap();
        assert_eq!(x.events.len(), expected_events.len(), "{name}");
        for (x, e) in x.events.iter().zip(&expected_events) {
            let (t, w, c) = (x.t, x.wheel, x.count);
            assert_eq!(t, stamp(&e[0]));
            assert_eq!(
                w,
                if e[1] == "left" {
                    Wheel::Left
                } else {
                    Wheel::Right
                }
            );
            assert_eq!(c, e[2].parse::<i64>().unwrap());
        }
        assert_eq!(x.commands.len(), expected_cmds.len(), "{name}");
        for (c, e) in x.commands.iter().zip(&expected_cmds) {
            let (t, l, r) = (c.t, c.duty.left, c.duty.right);
            assert_eq!((t, l, r), (stamp(&e[0]), num(&e[1]), num(&e[2])));
        }
        assert_eq!(x.truth.len(), expected_truth.len());
        for (p, e) in x.truth.iter().zip(&expected_truth) {
            let (t, px, py, th) = (p.t, p.pose.x, p.pose.y, p.pose.theta);
            assert_eq!((t, px, py), (stamp(&e[0]), num(&e[1]), num(&e[2])));
            // Quaternions are normalised first: equal to the last bit or two.
            assert!(
                abs_diff_eq!(th, num(&e[3]), epsilon = 1e-15),
                "{name}: {th}"
            );
        }
    }
}

#[test]
fn receive_times_are_the_recorder_s_stamps_when_asked_for() {
    let expected_events = csv_rows("duckie-encoders.csv");
    // Receive times: the recorder stamped every message 1.5 ms late.
    let x = extract(
        &fixture("duckie.bag"),
        &Selection {
            use_receive_time: true,
            ..Selection::default()
        },
    )
    .unwrap();
    assert_eq!(
        x.events[0].t.nanos() - stamp(&expected_events[0][0]).nanos(),
        1_500_000
    );
}

fn temp_copy(bytes: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.bag");
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

#[test]
fn broken_bags_are_errors_not_panics() {
    let bytes = std::fs::read(fixture("duckie.bag")).unwrap();
    // Truncated anywhere: an error naming the file.
    for cut in [5, 13, 100, 4000, bytes.len() / 2] {
        let (_d, path) = temp_copy(&bytes[..cut]);
        let e = extract(&path, &Selection::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.bag"), "cut {cut}: {e}");
    }
    // Cut inside the index after the chunks: every message is still
    // there, read from the chunks, with a warning.
    let whole = extract(&fixture("duckie.bag"), &Selection::default()).unwrap();
    let (_d, path) = temp_copy(&bytes[..bytes.len() - 10]);
    let x = extract(&path, &Selection::default()).unwrap();
    assert_eq!((x.events.len(), x.truth.len()), (300, 500));
    assert_eq!(
        (&x.events, &x.truth, &x.imu),
        (&whole.events, &whole.truth, &whole.imu)
    );
    assert!(
        x.warnings[0].contains("the bag's index is damaged"),
        "{:?}",
        x.warnings
    );
    // A corrupt chunk record: its header length points past the end.
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let header_len = u32_at(13);
    let chunk = 17 + header_len + 4 + u32_at(17 + header_len);
    let mut corrupt = bytes.clone();
    corrupt[chunk..chunk + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let (_d, path) = temp_copy(&corrupt);
    let e = extract(&path, &Selection::default())
        .map(|_| ())
        .expect_err("a corrupt chunk is an error")
        .to_string();
    assert!(e.contains("broken.bag"), "{e}");
    // Corrupt compressed data.
    let bz = std::fs::read(fixture("duckie-bz2.bag")).unwrap();
    let mut corrupt = bz.clone();
    for b in &mut corrupt[chunk + 200..chunk + 260] {
        *b ^= 0x5a;
    }
    let (_d, path) = temp_copy(&corrupt);
    assert!(
        extract(&path, &Selection::default()).is_err(),
        "corrupt bz2 data"
    );
    // An unknown chunk compression.
    let at = bytes
        .windows(16)
        .position(|w| w == b"compression=none")
        .unwrap();
    let mut unknown = bytes.clone();
    unknown[at + 12..at + 16].copy_from_slice(b"zzzz");
    let (_d, path) = temp_copy(&unknown);
    let e = extract(&path, &Selection::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("broken.bag"), "{e}");
    assert!(e.contains("unknown chunk compression 'zzzz'"), "{e}");
    // Not a bag at all.
    let (_d, path) = temp_copy(b"t,left,right\n0,0,0\n");
    let e = extract(&path, &Selection::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("not a ROS 1 bag"), "{e}");
}

#[test]
fn a_selected_topic_of_the_wrong_type_or_not_there_is_an_error() {
    // A topic of the wrong type.
    let sel = Selection {
        left: Some("/mocap/duckie/pose".into()),
        ..Selection::default()
    };
    let e = extract(&fixture("duckie.bag"), &sel)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("topic '/mocap/duckie/pose' has type geometry_msgs/PoseStamped"),
        "{e}"
    );
    let sel = Selection {
        right: Some("/nope".into()),
        ..Selection::default()
    };
    let e = extract(&fixture("duckie.bag"), &sel)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no topic '/nope'"), "{e}");
}

/// An MCAP record: opcode, u64 LE length, content.
#[cfg(feature = "mcap")]
fn mcap_record(opcode: u8, content: &[u8]) -> Vec<u8> {
    let mut r = vec![opcode];
    r.extend((content.len() as u64).to_le_bytes());
    r.extend(content);
    r
}

/// An MCAP string: u32 LE length, UTF-8 bytes.
#[cfg(feature = "mcap")]
fn mcap_string(s: &str) -> Vec<u8> {
    let mut r = (s.len() as u32).to_le_bytes().to_vec();
    r.extend(s.as_bytes());
    r
}

/// The magic and a header record (profile "ros1").
#[cfg(feature = "mcap")]
fn mcap_start() -> Vec<u8> {
    let mut header = mcap_string("ros1");
    header.extend(mcap_string("test"));
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.extend(mcap_record(0x01, &header));
    bytes
}

#[cfg(feature = "mcap")]
#[test]
fn mcap_without_encoder_messages_is_an_error() {
    let mut bytes = mcap_start();
    // An attachment without its CRC: mcap 0.26's parse_record panicked on
    // it (fuzz target `mcap_file`); it is skipped, not needed here.
    let mut attachment = vec![0u8; 16]; // log and create times
    attachment.extend(mcap_string("a"));
    attachment.extend(mcap_string("b"));
    attachment.extend(0u64.to_le_bytes()); // data length
    bytes.extend(mcap_record(0x09, &attachment));
    bytes.extend(mcap_record(0x0f, &0u32.to_le_bytes())); // data end
    bytes.extend(mcap_record(0x02, &[0u8; 20])); // footer, no summary
    bytes.extend(b"\x89MCAP0\r\n");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mcap");
    std::fs::write(&path, &bytes).unwrap();
    let x = extract(&path, &Selection::default()).unwrap();
    let e = x.require_encoders(&path).unwrap_err().to_string();
    assert!(e.contains("empty.mcap"), "{e}");
    assert!(e.contains("no wheel-encoder messages"), "{e}");
}

/// An MCAP file holding one chunk of `records`, compressed as named, its
/// header claiming `size` bytes uncompressed and CRC `crc`, then `tail`.
#[cfg(feature = "mcap")]
fn mcap_with_chunk(compression: &str, records: &[u8], size: u64, crc: u32, tail: &[u8]) -> Vec<u8> {
    let data = match compression {
        "zstd" => zstd::encode_all(records, 3).unwrap(),
        _ => records.to_vec(),
    };
    let mut chunk = Vec::new();
    chunk.extend(0u64.to_le_bytes()); // message start time
    chunk.extend(0u64.to_le_bytes()); // message end time
    chunk.extend(size.to_le_bytes());
    chunk.extend(crc.to_le_bytes());
    chunk.extend(mcap_string(compression));
    chunk.extend((data.len() as u64).to_le_bytes());
    chunk.extend(&data);
    let mut bytes = mcap_start();
    bytes.extend(mcap_record(0x06, &chunk));
    bytes.extend(tail);
    bytes
}

/// Regressions (fuzz target `mcap_file`): a record inside a zstd chunk
/// claiming 2^61 bytes made the `mcap` crate's reader allocate that much and
/// abort; a record overrunning an uncompressed chunk underflowed a counter
/// in it (a panic in debug builds). Both are now errors naming the file, as
/// are a chunk claiming 2^61 bytes uncompressed and one with a wrong CRC.
#[cfg(feature = "mcap")]
#[test]
fn mcap_chunk_lengths_that_lie_are_errors() {
    let huge = 1u64 << 61;
    let mut claims_huge = vec![0x05];
    claims_huge.extend(huge.to_le_bytes());
    claims_huge.extend([0u8; 32]);
    let mut overruns = vec![0x05];
    overruns.extend(1000u64.to_le_bytes());
    overruns.extend([0u8; 10]);
    let n = |r: &[u8]| r.len() as u64;
    let crc = crc32fast::hash(&overruns);
    for (bytes, expected) in [
        (
            mcap_with_chunk("zstd", &claims_huge, n(&claims_huge), 0, &[]),
            "a record runs past its end",
        ),
        (
            mcap_with_chunk("", &overruns, n(&overruns), 0, &[0u8; 2000]),
            "a record runs past its end",
        ),
        (
            mcap_with_chunk("zstd", &overruns, huge, 0, &[]),
            "a chunk of 2305843009213693952 bytes uncompressed, over the 268435456-byte limit",
        ),
        (
            mcap_with_chunk("zstd", &overruns, n(&overruns) + 1, 0, &[]),
            "a chunk of 19 bytes where its header says 20",
        ),
        (
            mcap_with_chunk("zstd", &overruns, n(&overruns), crc ^ 1, &[]),
            "a chunk whose CRC does not match",
        ),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("lies.mcap");
        std::fs::write(&path, &bytes).unwrap();
        let e = extract(&path, &Selection::default())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("lies.mcap"), "{e}");
        assert!(e.contains(expected), "{expected}: {e}");
    }
}

#[cfg(feature = "mcap")]
#[test]
fn broken_mcap_files_are_errors_not_panics() {
    let bytes = std::fs::read(fixture("duckie-cdr.mcap")).unwrap();
    for cut in [0, 8, 100, bytes.len() / 2, bytes.len() - 8] {
        let (_d, path) = temp_copy(&bytes[..cut]);
        let path = path.with_extension("mcap");
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let e = extract(&path, &Selection::default())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.mcap"), "cut {cut}: {e}");
    }
    let mut unknown = bytes.clone();
    while let Some(at) = unknown.windows(4).position(|w| w == b"zstd") {
        unknown[at..at + 4].copy_from_slice(b"lzma");
    }
    let (_d, path) = temp_copy(&unknown);
    let path = path.with_extension("mcap");
    std::fs::write(&path, &unknown).unwrap();
    let e = extract(&path, &Selection::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("broken.mcap"), "{e}");
    assert!(e.contains("unsupported chunk compression 'lzma'"), "{e}");
    let mut corrupt = bytes.clone();
    for b in &mut corrupt[300..400] {
        *b ^= 0xa5;
    }
    let (_d, path) = temp_copy(&corrupt);
    let path = path.with_extension("mcap");
    std::fs::write(&path, &corrupt).unwrap();
    assert!(extract(&path, &Selection::default()).is_err());
}

#[cfg(feature = "mcap")]
#[test]
fn message_decoders_on_arbitrary_bytes_give_none() {
    // The message decoders on arbitrary bytes: None, never a panic.
    for tp in [
        duckiebot_io::log::ENCODER,
        duckiebot_io::log::POSE_STAMPED,
        duckiebot_io::log::ODOMETRY,
    ] {
        for data in [
            &b""[..],
            b"\x00\x01\x00\x00",
            b"\x00\x01\x00\x00\xff\xff\xff\xff",
            b"{\"header\":1}",
        ] {
            for encoding in [Encoding::Cdr, Encoding::Json, Encoding::Ros1] {
                assert!(decode(encoding, tp, data).is_none());
            }
        }
    }
}

#[test]
fn the_older_encoder_message_decodes() {
    // duckietown_msgs/EncoderStamped: Header (seq, stamp, frame_id ""),
    // float32 vel_encoder, int64 count — assembled by hand.
    let mut m = Vec::new();
    m.extend_from_slice(&7u32.to_le_bytes());
    m.extend_from_slice(&1_700_000_000u32.to_le_bytes());
    m.extend_from_slice(&250_000_000u32.to_le_bytes());
    m.extend_from_slice(&0u32.to_le_bytes());
    m.extend_from_slice(&1.5f32.to_le_bytes());
    m.extend_from_slice(&(-40_000_000_000i64).to_le_bytes());
    use duckiebot_io::log::{ENCODER_OLD, EncoderReading, Message};
    let (stamp, msg) = decode(Encoding::Ros1, ENCODER_OLD, &m).unwrap();
    assert_eq!(stamp, 1_700_000_000_250_000_000);
    assert_eq!(
        msg,
        Message::Encoder(EncoderReading::count(-40_000_000_000))
    );
    assert!(decode(Encoding::Ros1, ENCODER_OLD, &m[..m.len() - 1]).is_none());
}

/// A JSON-encoded MCAP file: `channels` (topic, schema name) and messages
/// (channel index, log time ns, JSON text), without chunks.
#[cfg(feature = "mcap")]
fn mcap_json(channels: &[(&str, &str)], messages: &[(u16, u64, String)]) -> Vec<u8> {
    let mut bytes = mcap_start();
    for (i, (topic, schema)) in channels.iter().enumerate() {
        let id = (i + 1) as u16;
        let mut s = id.to_le_bytes().to_vec();
        s.extend(mcap_string(schema));
        s.extend(mcap_string("jsonschema"));
        s.extend(0u32.to_le_bytes()); // empty schema data
        bytes.extend(mcap_record(0x03, &s));
        let mut c = id.to_le_bytes().to_vec();
        c.extend(id.to_le_bytes()); // schema id
        c.extend(mcap_string(topic));
        c.extend(mcap_string("json"));
        c.extend(0u32.to_le_bytes()); // no metadata
        bytes.extend(mcap_record(0x04, &c));
    }
    for (seq, (channel, t, json)) in messages.iter().enumerate() {
        let mut m = (channel + 1).to_le_bytes().to_vec();
        m.extend((seq as u32).to_le_bytes());
        m.extend(t.to_le_bytes());
        m.extend(t.to_le_bytes());
        m.extend(json.as_bytes());
        bytes.extend(mcap_record(0x05, &m));
    }
    bytes.extend(mcap_record(0x0f, &0u32.to_le_bytes())); // data end
    bytes.extend(mcap_record(0x02, &[0u8; 20])); // footer, no summary
    bytes.extend(b"\x89MCAP0\r\n");
    bytes
}

#[cfg(feature = "mcap")]
const RIGHT_TICKS: &str = "/bot/right_wheel_encoder_node/tick";
#[cfg(feature = "mcap")]
const OWN_POSE: &str = "/bot/velocity_to_pose_node/pose";

/// An MCAP file in `dir` of one second of the right wheel's ticks (their
/// header stamps never set) and the robot's own pose estimates.
#[cfg(feature = "mcap")]
fn right_wheel_and_own_pose_mcap(dir: &Path) -> PathBuf {
    let (right, pose) = (RIGHT_TICKS, OWN_POSE);
    let mut messages = Vec::new();
    for k in 0..30u64 {
        let t = 1_700_000_000_000_000_000 + k * 33_333_333;
        // Header stamps never set: zero.
        messages.push((
            0,
            t,
            format!(r#"{{"header":{{"stamp":{{"sec":0,"nanosec":0}}}},"data":{},"resolution":135,"type":1}}"#, 5 * k),
        ));
        messages.push((
            1,
            t,
            format!(r#"{{"header":{{"stamp":{{"sec":1700000000,"nanosec":{}}}}},"x":{},"y":0.0,"theta":0.0}}"#, k * 33_333_333, 0.01 * k as f64),
        ));
    }
    let bytes = mcap_json(
        &[
            (right, "duckietown_msgs/WheelEncoderStamped"),
            (pose, "duckietown_msgs/Pose2DStamped"),
        ],
        &messages,
    );
    let path = dir.join("right-only.mcap");
    std::fs::write(&path, &bytes).unwrap();
    path
}

#[cfg(feature = "mcap")]
#[test]
fn one_encoder_topic_is_never_both_wheels() {
    let dir = tempfile::tempdir().unwrap();
    let path = right_wheel_and_own_pose_mcap(dir.path());
    let right = RIGHT_TICKS;
    let x = extract(&path, &Selection::default()).unwrap();
    // The right wheel's ticks are the right wheel's: the left has none.
    assert_eq!(x.topics.left, None);
    assert_eq!(x.topics.right.as_deref(), Some(right));
    assert!(x.events.iter().all(|e| e.wheel == Wheel::Right));
    let e = x.require_encoders(&path).unwrap_err().to_string();
    assert!(
        e.contains("no left-wheel encoder messages") && e.contains(right),
        "{e}"
    );
}

#[cfg(feature = "mcap")]
#[test]
fn zero_header_stamps_give_the_recorder_s_times_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let path = right_wheel_and_own_pose_mcap(dir.path());
    let x = extract(&path, &Selection::default()).unwrap();
    // Zero header stamps: the recorder's times, with a warning.
    assert_eq!(x.events[1].t, Stamp::from_nanos(1_700_000_000_033_333_333));
    assert!(
        x.warnings
            .iter()
            .any(|w| w.contains("every header stamp is zero")),
        "{:?}",
        x.warnings
    );
}

#[cfg(feature = "mcap")]
#[test]
fn the_robot_s_own_estimates_are_not_truth_unless_named() {
    let dir = tempfile::tempdir().unwrap();
    let path = right_wheel_and_own_pose_mcap(dir.path());
    let pose = OWN_POSE;
    let x = extract(&path, &Selection::default()).unwrap();
    // The robot's own velocity integration is not ground truth…
    assert!(x.truth.is_empty());
    let note = x.truth_note.unwrap();
    assert!(
        note.facts.contains("the robot's own estimates") && note.facts.contains(pose),
        "{note}"
    );
    // The remedy is typed: each front-end names the option its own way.
    assert_eq!(
        note.remedies,
        [duckiebot::Remedy::Give(duckiebot::Opt::TruthTopic)]
    );
    // …unless named.
    let named = Selection {
        truth: Some(pose.into()),
        ..Selection::default()
    };
    let x = extract(&path, &named).unwrap();
    assert_eq!(x.truth.len(), 30);
    assert_eq!(x.truth[3].t, Stamp::from_nanos(1_700_000_000_099_999_999));
}

/// A bag record: header fields and data.
fn bag_record(fields: &[(&[u8], &[u8])], data: &[u8]) -> Vec<u8> {
    let mut h = Vec::new();
    for (k, v) in fields {
        h.extend(((k.len() + 1 + v.len()) as u32).to_le_bytes());
        h.extend(*k);
        h.push(b'=');
        h.extend(*v);
    }
    let mut r = (h.len() as u32).to_le_bytes().to_vec();
    r.extend(h);
    r.extend((data.len() as u32).to_le_bytes());
    r.extend(data);
    r
}

#[test]
fn a_bag_of_many_topics_is_read_in_linear_time() {
    // 100 000 topics of one message each: a linear search per message made
    // `logs info` quadratic (160 000 topics took 64 s; this would take
    // minutes in a debug build).
    let n = 100_000u32;
    let (mut conns, mut msgs) = (Vec::new(), Vec::new());
    for i in 0..n {
        let topic = format!("/t{i}");
        let mut inner = Vec::new();
        for (k, v) in [("topic", topic.as_str()), ("type", "std_msgs/String")] {
            inner.extend(((k.len() + 1 + v.len()) as u32).to_le_bytes());
            inner.extend(format!("{k}={v}").as_bytes());
        }
        conns.extend(bag_record(
            &[
                (b"op", b"\x07"),
                (b"conn", &i.to_le_bytes()),
                (b"topic", topic.as_bytes()),
            ],
            &inner,
        ));
        let mut time = 1_700_000_000u32.to_le_bytes().to_vec();
        time.extend((i * 1000).to_le_bytes());
        msgs.extend(bag_record(
            &[
                (b"op", b"\x02"),
                (b"conn", &i.to_le_bytes()),
                (b"time", &time),
            ],
            b"\x01\0\0\0x",
        ));
    }
    let chunk = [conns.clone(), msgs].concat();
    let chunk = bag_record(
        &[
            (b"op", b"\x05"),
            (b"compression", b"none"),
            (b"size", &(chunk.len() as u32).to_le_bytes()),
        ],
        &chunk,
    );
    let header = |index_pos: u64| {
        let mut r = bag_record(
            &[(b"op", b"\x03"), (b"index_pos", &index_pos.to_le_bytes())],
            &[],
        );
        let pad = 4096 - r.len();
        r.truncate(r.len() - 4);
        r.extend((pad as u32).to_le_bytes());
        r.extend(vec![b' '; pad]);
        r
    };
    let index_pos = (13 + 4096 + chunk.len()) as u64;
    let bytes = [b"#ROSBAG V2.0\n".to_vec(), header(index_pos), chunk, conns].concat();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("topics.bag");
    std::fs::write(&path, bytes).unwrap();
    let (topics, _) = info(&path).unwrap();
    assert_eq!(topics.len(), n as usize);
    assert!(
        topics
            .iter()
            .all(|t| t.count == 1 && t.msg_type == "std_msgs/String")
    );
    let x = extract(&path, &Selection::default()).unwrap();
    assert!(x.encoder_note.is_some() && x.truth_note.is_some());
    // Nothing to export: refused, never an empty export.
    let e = x.require_any(&path).unwrap_err().to_string();
    assert!(
        e.contains("topics.bag: no encoder, wheel-command, truth or IMU messages"),
        "{e}"
    );
}

#[test]
fn errors_have_kinds_not_only_messages() {
    use duckiebot_io::error::ErrorKind;
    let bytes = std::fs::read(fixture("duckie.bag")).unwrap();
    // Cut inside a record: truncated.
    let (_d, path) = temp_copy(&bytes[..bytes.len() / 2]);
    let e = extract(&path, &Selection::default()).unwrap_err();
    assert_eq!(e.kind(), Some(&ErrorKind::Truncated), "{e}");
    // A chunk record whose data length is over the limit: too large,
    // with the length and the limit.
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    let header_len = u32_at(13);
    let chunk = 17 + header_len + 4 + u32_at(17 + header_len);
    let chunk_data = chunk + 4 + u32_at(chunk);
    let mut big = bytes.clone();
    big[chunk_data..chunk_data + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let (_d, path) = temp_copy(&big);
    let e = extract(&path, &Selection::default()).unwrap_err();
    assert_eq!(
        e.kind(),
        Some(&ErrorKind::TooLarge {
            len: u64::from(u32::MAX),
            limit: 1 << 28
        }),
        "{e}"
    );
    // A named topic of the wrong type.
    let sel = Selection {
        truth: Some("/duckie/left_wheel_encoder_node/tick".into()),
        ..Selection::default()
    };
    let e = extract(&fixture("duckie.bag"), &sel).unwrap_err();
    match e.kind() {
        Some(ErrorKind::WrongType { expected, found }) => {
            assert_eq!(found, "duckietown_msgs/WheelEncoderStamped");
            assert!(expected.contains("geometry_msgs/PoseStamped"), "{expected}");
        }
        other => panic!("{other:?}: {e}"),
    }
    // A topic that is not there; a file that is no log.
    let sel = Selection {
        cmd: Some("/nowhere".into()),
        ..Selection::default()
    };
    let e = extract(&fixture("duckie.bag"), &sel).unwrap_err();
    assert_eq!(e.kind(), Some(&ErrorKind::Missing), "{e}");
    let e = extract(&fixture("duckie-truth.csv"), &Selection::default()).unwrap_err();
    assert_eq!(e.kind(), Some(&ErrorKind::UnknownFormat), "{e}");
}

/// The IMU topic of every fixture (bags plain and compressed; MCAP in
/// ROS 1, CDR and JSON) reads as the writer's values: yaw rate,
/// accelerations, no orientation (its covariance says absent).
#[test]
fn imu_messages_equal_the_writer_s_values() {
    let want = csv_rows("duckie-imu.csv");
    assert_eq!(want.len(), 150); // 5 s at 30 Hz
    let files = ["duckie.bag", "duckie-bz2.bag", "duckie-lz4.bag"];
    #[cfg(feature = "mcap")]
    let files = [
        &files[..],
        &["duckie-ros1.mcap", "duckie-cdr.mcap", "duckie-json.mcap"],
    ]
    .concat();
    for f in files {
        let x = extract(&fixture(f), &Selection::default()).unwrap();
        assert_eq!(
            x.topics.imu.as_deref(),
            Some("/duckie/imu_node/data"),
            "{f}"
        );
        assert_eq!(x.imu.len(), want.len(), "{f}");
        for (got, row) in x.imu.iter().zip(&want) {
            assert_eq!(got.t, stamp(&row[0]), "{f}");
            assert_eq!(got.gyro_z, num(&row[1]), "{f}");
            let a = got.accel.unwrap();
            assert_eq!(a, [num(&row[2]), num(&row[3]), num(&row[4])], "{f}");
            assert_eq!(got.yaw, None, "{f}: orientation covariance −1 means none");
        }
    }
}

/// Read as a CSV, the exported `imu.csv` gives the bag's samples.
#[test]
fn the_imu_csv_gives_the_bag_s_samples() {
    use duckiebot_io::imulog::{ImuCsv, ImuSource};
    let mut csv = ImuCsv::open(&fixture("duckie-imu.csv"), TimeUnit::Auto).unwrap();
    let x = extract(&fixture("duckie.bag"), &Selection::default()).unwrap();
    for bag in &x.imu {
        assert_eq!(csv.next_sample().unwrap().as_ref(), Some(bag));
    }
    assert_eq!(csv.next_sample().unwrap(), None);
}

#[cfg(feature = "mcap")]
#[test]
fn an_mcap_file_of_zeros_after_its_magic_is_refused_at_its_first_record() {
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.resize(8 + (10 << 20), 0);
    let (_d, path) = temp_copy(&bytes);
    let e = info(&path).unwrap_err().to_string();
    assert!(
        e.contains("broken.bag: not a readable MCAP file: a record of the reserved opcode 0x00"),
        "{e}"
    );
    // Empty records of an unknown opcode, 10 MiB of them, are skipped to
    // the end, where the missing footer is the file's fault.
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    for _ in 0..(10 << 20) / 9 {
        bytes.extend([0x7f, 0, 0, 0, 0, 0, 0, 0, 0]);
    }
    let (_d, path) = temp_copy(&bytes);
    let e = info(&path).unwrap_err().to_string();
    assert!(e.contains("broken.bag: not a readable MCAP file"), "{e}");
}

/// A bag of one chunk: `topics` (name, type) as connections 0, 1, …, and
/// `messages` (connection, receive time ns, data) in it; the index after.
fn small_bag(topics: &[(&str, &str)], messages: &[(u32, u64, Vec<u8>)]) -> Vec<u8> {
    let mut conns = Vec::new();
    for (i, (topic, tp)) in topics.iter().enumerate() {
        let mut inner = Vec::new();
        for (k, v) in [("topic", *topic), ("type", *tp)] {
            inner.extend(((k.len() + 1 + v.len()) as u32).to_le_bytes());
            inner.extend(format!("{k}={v}").as_bytes());
        }
        conns.extend(bag_record(
            &[
                (b"op", b"\x07"),
                (b"conn", &(i as u32).to_le_bytes()),
                (b"topic", topic.as_bytes()),
            ],
            &inner,
        ));
    }
    let mut msgs = Vec::new();
    for (conn, t, data) in messages {
        let mut time = ((t / 1_000_000_000) as u32).to_le_bytes().to_vec();
        time.extend(((t % 1_000_000_000) as u32).to_le_bytes());
        msgs.extend(bag_record(
            &[
                (b"op", b"\x02"),
                (b"conn", &conn.to_le_bytes()),
                (b"time", &time),
            ],
            data,
        ));
    }
    let chunk = [conns.clone(), msgs].concat();
    let chunk = bag_record(
        &[
            (b"op", b"\x05"),
            (b"compression", b"none"),
            (b"size", &(chunk.len() as u32).to_le_bytes()),
        ],
        &chunk,
    );
    let head_len = bag_record(
        &[(b"op", b"\x03"), (b"index_pos", &0u64.to_le_bytes())],
        &[],
    )
    .len();
    let index_pos = (13 + head_len + chunk.len()) as u64;
    let head = bag_record(
        &[(b"op", b"\x03"), (b"index_pos", &index_pos.to_le_bytes())],
        &[],
    );
    [b"#ROSBAG V2.0\n".to_vec(), head, chunk, conns].concat()
}

/// Both wheels' WheelEncoderStamped at 30 Hz for 2 s, driving straight
/// at 4 ticks a message: `data` of the count, with `resolution` and
/// `type` as given.
fn encoder_bag(data: impl Fn(i32) -> i32, resolution: u16, kind: u8) -> Vec<u8> {
    encoder_bag_stamped(data, resolution, kind, |_, _, t| t, 60)
}

/// [`encoder_bag`] with each message's header stamp `stamp(k, wheel, t)`
/// (t: the true one; the recorder receives it 1 ms after t).
fn encoder_bag_stamped(
    data: impl Fn(i32) -> i32,
    resolution: u16,
    kind: u8,
    stamp: impl Fn(u32, u32, u64) -> u64,
    steps: u32,
) -> Vec<u8> {
    let topics = [
        (
            "/db/left_wheel_encoder_node/tick",
            "duckietown_msgs/WheelEncoderStamped",
        ),
        (
            "/db/right_wheel_encoder_node/tick",
            "duckietown_msgs/WheelEncoderStamped",
        ),
    ];
    let mut messages = Vec::new();
    for k in 0..steps {
        for wheel in 0..2u32 {
            let t = 1_700_000_000_000_000_000u64
                + u64::from(k) * 33_333_333
                + u64::from(wheel) * 3_000_000;
            let mut m = Vec::new();
            m.extend(k.to_le_bytes()); // seq
            let h = stamp(k, wheel, t);
            m.extend(((h / 1_000_000_000) as u32).to_le_bytes());
            m.extend(((h % 1_000_000_000) as u32).to_le_bytes());
            m.extend(0u32.to_le_bytes()); // frame_id ""
            m.extend(data(4 * k as i32).to_le_bytes());
            m.extend(resolution.to_le_bytes());
            m.push(kind);
            messages.push((wheel, t + 1_000_000, m));
        }
    }
    small_bag(&topics, &messages)
}

#[test]
fn an_encoder_s_resolution_and_type_are_read_from_its_messages() {
    use duckiebot_io::logfile::open_encoders;
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, bytes: Vec<u8>| {
        let p = dir.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    };
    let sel = Selection::default();
    let unit = duckiebot_io::TimeUnit::Auto;
    let counts = |p: &std::path::Path| -> Vec<i64> {
        extract(p, &sel)
            .unwrap()
            .events
            .iter()
            .map(|e| e.count)
            .collect()
    };
    let incremental = write("incremental.bag", encoder_bag(|c| c, 135, 1));
    let (_, w) = open_encoders(std::slice::from_ref(&incremental), &sel, unit, 135).unwrap();
    assert!(w.is_empty(), "{w:?}");
    // Another resolution than the robot file's: said, naming both.
    let (_, w) = open_encoders(std::slice::from_ref(&incremental), &sel, unit, 270).unwrap();
    assert!(
        w.iter()
            .any(|w| w.contains("say 135 ticks per revolution, the robot file 270")),
        "{w:?}"
    );
    let unset = write("unset.bag", encoder_bag(|c| c, 0, 1));
    let (_, w) = open_encoders(&[unset], &sel, unit, 135).unwrap();
    assert!(
        w.iter().any(|w| w.contains("say 0 ticks per revolution")),
        "{w:?}"
    );
    // An absolute encoder (positions modulo 135) unwrapped to the counts
    // an incremental one gives: 0, 4, … 236, through two wraps.
    let absolute = write("absolute.bag", encoder_bag(|c| c % 135, 135, 0));
    assert_eq!(counts(&absolute), counts(&incremental));
    let x = extract(&absolute, &sel).unwrap();
    assert!(
        x.warnings
            .iter()
            .any(|w| w.contains("absolute (positions modulo 135 ticks)")),
        "{:?}",
        x.warnings
    );
    // Type 0 and resolution 0: a driver that set neither, read as counts.
    let unset = write("no-res.bag", encoder_bag(|c| c, 0, 0));
    let x = extract(&unset, &sel).unwrap();
    assert_eq!(
        x.events.iter().map(|e| e.count).collect::<Vec<_>>(),
        counts(&incremental)
    );
    assert!(
        x.warnings
            .iter()
            .any(|w| w.contains("leave type and resolution at 0 (unset)")),
        "{:?}",
        x.warnings
    );
    // Beyond its resolution, no absolute position.
    let beyond = write("beyond.bag", encoder_bag(|c| c, 135, 0));
    let e = extract(&beyond, &sel).unwrap_err().to_string();
    assert!(
        e.contains("is an absolute position of 136 outside 0…134"),
        "{e}"
    );
}

#[test]
fn a_lone_message_stamped_far_from_the_rest_is_left_out_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let sel = Selection::default();
    let whole = dir.path().join("whole.bag");
    std::fs::write(&whole, encoder_bag(|c| c, 135, 1)).unwrap();
    let good = extract(&whole, &sel).unwrap();
    for (name, far) in [
        ("zero", 0u64),
        ("end of ROS time", u64::from(u32::MAX) * 1_000_000_000),
    ] {
        // The first left message alone stamped far off.
        let bytes = encoder_bag_stamped(
            |c| c,
            135,
            1,
            |k, w, t| if k == 0 && w == 0 { far } else { t },
            60,
        );
        let path = dir.path().join("far.bag");
        std::fs::write(&path, bytes).unwrap();
        let x = extract(&path, &sel).unwrap();
        assert_eq!(x.events.len(), 119, "{name}");
        assert_eq!(x.events[..], good.events[1..], "{name}");
        assert!(
            x.warnings
                .iter()
                .any(|w| w.contains("1 message stamped far from the others (message 1 stamped")),
            "{name}: {:?}",
            x.warnings
        );
    }
    // In a short log, one of four off is no lone stamp to leave out.
    let bytes = encoder_bag_stamped(
        |c| c,
        135,
        1,
        |k, w, t| if k == 0 && w == 0 { 0 } else { t },
        2,
    );
    let path = dir.path().join("short.bag");
    std::fs::write(&path, bytes).unwrap();
    let x = extract(&path, &sel).unwrap();
    assert_eq!(x.events.len(), 4, "{:?}", x.warnings);
    // Half the messages an hour off (a clock that stepped): kept as they are.
    let bytes = encoder_bag_stamped(
        |c| c,
        135,
        1,
        |k, _, t| if k >= 30 { t + 3_600_000_000_000 } else { t },
        60,
    );
    let path = dir.path().join("stepped.bag");
    std::fs::write(&path, bytes).unwrap();
    assert_eq!(extract(&path, &sel).unwrap().events.len(), 120);
}

#[test]
fn a_bag_of_two_robots_asks_which_one_rather_than_finding_none() {
    let tp = "duckietown_msgs/WheelEncoderStamped";
    let topics = [
        ("/alpha/left_wheel_encoder_node/tick", tp),
        ("/alpha/right_wheel_encoder_node/tick", tp),
        ("/bravo/left_wheel_encoder_node/tick", tp),
        ("/bravo/right_wheel_encoder_node/tick", tp),
        ("/alpha/imu_node/data", "sensor_msgs/Imu"),
        ("/bravo/imu_node/data", "sensor_msgs/Imu"),
    ];
    let mut messages = Vec::new();
    for k in 0..30u32 {
        for conn in 0..4u32 {
            let t = 1_700_000_000_000_000_000u64
                + u64::from(k) * 33_333_333
                + u64::from(conn) * 1_000_000;
            let mut m = Vec::new();
            m.extend(k.to_le_bytes());
            m.extend(((t / 1_000_000_000) as u32).to_le_bytes());
            m.extend(((t % 1_000_000_000) as u32).to_le_bytes());
            m.extend(0u32.to_le_bytes());
            m.extend((k as i32 * (1 + conn as i32)).to_le_bytes());
            m.extend(135u16.to_le_bytes());
            m.push(1);
            messages.push((conn, t, m));
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.bag");
    std::fs::write(&path, small_bag(&topics, &messages)).unwrap();
    let e = extract(&path, &Selection::default()).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("2 topics could be the left wheel's encoder (/alpha/left_wheel_encoder_node/tick, /bravo/left_wheel_encoder_node/tick): several robots' in one log?"),
        "{text}"
    );
    use duckiebot::Explain;
    assert_eq!(
        e.remedies(),
        [duckiebot::Remedy::Give(duckiebot::Opt::LeftTopic)]
    );
    // Named, each robot reads on its own.
    let bravo = Selection {
        left: Some("/bravo/left_wheel_encoder_node/tick".into()),
        right: Some("/bravo/right_wheel_encoder_node/tick".into()),
        ..Selection::default()
    };
    let x = extract(&path, &bravo).unwrap();
    assert_eq!(x.events.len(), 60);
    // Its IMU, not the other robot's (first by name).
    assert_eq!(x.topics.imu.as_deref(), Some("/bravo/imu_node/data"));
    assert_eq!(x.events.last().unwrap().count, 29 * 4);
}
