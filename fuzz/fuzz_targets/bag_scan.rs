//! ROS bags with damaged indexes, read as `logs info` and `odometry` do.
//!
//! Input: a mode byte. With its top bit set, the rest is any bytes after
//! `#ROSBAG V2.0\n` (as `bag_file`). Otherwise the rest is a recipe for a
//! well-formed bag (connections, chunks of messages, none/bz2/lz4, the
//! index), then one damage:
//!
//! | damage | what                                   | expected of `info`          |
//! |--------|----------------------------------------|-----------------------------|
//! | 0      | none                                   | the messages, no warning    |
//! | 1      | `index_pos` 0 (never closed)           | the messages, a warning     |
//! | 2      | `index_pos` past the end               | the messages, a warning     |
//! | 3      | `conn_count` off by one                | the messages, a warning     |
//! | 4      | `chunk_count` one more                 | the messages, a warning (an |
//! |        |                                        | error if no index record)   |
//! | 5      | no index, header as a bag not closed   | the messages, a warning     |
//! | 6      | the file cut inside its index          | the messages, a warning     |
//! | 7      | bytes flipped or the file cut anywhere | no panic                    |
//!
//! "The messages": `info` lists each topic with as many messages as were
//! written (the bag reader recovers from a damaged index by scanning the
//! chunks). `extract` must not panic in any case.
//!
//! `BAG_SCAN_DUMP=FILE` writes the bag a recipe made to FILE.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::collections::BTreeMap;
use std::io::Write;

const TOPICS: &[&str] = &[
    "/duckie/left_wheel_encoder_node/tick",
    "/duckie/right_wheel_encoder_node/tick",
    "/duckie/wheels_driver_node/wheels_cmd",
    "/mocap/duckie/pose",
    "/x",
];
const TYPES: &[&str] = &[
    "duckietown_msgs/WheelEncoderStamped",
    "duckietown_msgs/WheelsCmdStamped",
    "geometry_msgs/PoseStamped",
    "sensor_msgs/Imu",
    "std_msgs/String",
];

/// Bytes read off the input, zeros past its end.
struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }
    fn bytes(&mut self, max: usize) -> Vec<u8> {
        let n = (usize::from(self.u8()) % (max + 1)).min(self.0.len());
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        a.to_vec()
    }
}

/// A record header: `len: u32, name=value` for each field.
fn fields(f: &[(&str, &[u8])]) -> Vec<u8> {
    let mut out = Vec::new();
    for (name, value) in f {
        out.extend(((name.len() + 1 + value.len()) as u32).to_le_bytes());
        out.extend(name.as_bytes());
        out.push(b'=');
        out.extend(*value);
    }
    out
}

fn record(header: &[u8], data: &[u8]) -> Vec<u8> {
    let mut out = (header.len() as u32).to_le_bytes().to_vec();
    out.extend(header);
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
    out
}

fn connection(id: u32, topic: &str, tp: &str) -> Vec<u8> {
    let header = fields(&[("op", &[0x07]), ("conn", &id.to_le_bytes()), ("topic", topic.as_bytes())]);
    let data = fields(&[
        ("topic", topic.as_bytes()),
        ("type", tp.as_bytes()),
        ("md5sum", b"*"),
        ("message_definition", b""),
    ]);
    record(&header, &data)
}

/// The bag header record, padded to 4096 bytes as rosbag writes it.
fn bag_header(index_pos: u64, conn_count: Option<u32>, chunk_count: Option<u32>) -> Vec<u8> {
    let (conns, chunks) = (conn_count.map(u32::to_le_bytes), chunk_count.map(u32::to_le_bytes));
    let mut f: Vec<(&str, &[u8])> = Vec::new();
    let pos = index_pos.to_le_bytes();
    f.push(("op", &[0x03]));
    f.push(("index_pos", &pos));
    if let Some(c) = &conns {
        f.push(("conn_count", c));
    }
    if let Some(c) = &chunks {
        f.push(("chunk_count", c));
    }
    let header = fields(&f);
    let pad = vec![b' '; 4096 - 8 - header.len()];
    record(&header, &pad)
}

const HEADER_END: u64 = 13 + 4096;

fn read(path: &std::path::Path) -> Result<(Vec<duckiebot_io::log::Topic>, Vec<String>), String> {
    let r = duckiebot_io::log::info(path).map_err(|e| e.to_string());
    let _ = duckiebot_io::log::extract(path, &duckiebot_io::log::Selection::default());
    r
}

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("fuzz.bag");
    let mut input = Input(data);
    let mode = input.u8();
    if mode & 0x80 != 0 {
        let mut bytes = b"#ROSBAG V2.0\n".to_vec();
        bytes.extend_from_slice(input.0);
        std::fs::write(&path, &bytes).expect("write");
        let _ = read(&path);
        return;
    }

    // Connections (ids, topics and types picked), chunks of messages.
    let conns: Vec<(u32, &str, &str)> = (0..1 + input.u8() % 3)
        .map(|k| {
            let id = u32::from(k) + 100 * u32::from(input.u8() % 2);
            (id, TOPICS[usize::from(input.u8()) % TOPICS.len()], TYPES[usize::from(input.u8()) % TYPES.len()])
        })
        .collect();
    let mut declared: Vec<usize> = Vec::new();
    let mut expected: BTreeMap<String, u64> = BTreeMap::new();
    let mut body = Vec::new();
    let mut chunk_pos = Vec::new();
    for _ in 0..input.u8() % 4 {
        let mut inner = Vec::new();
        for _ in 0..input.u8() % 5 {
            let k = usize::from(input.u8()) % conns.len();
            let (id, topic, tp) = conns[k];
            if !declared.contains(&k) {
                inner.extend(connection(id, topic, tp));
                declared.push(k);
            }
            let (sec, nsec) = (input.u32() % 2_000_000_000, input.u32() % 1_000_000_000);
            let message = if input.u8() % 2 == 0 {
                // A WheelEncoderStamped: header (seq, stamp, frame), data, resolution, type.
                let mut m = Vec::new();
                m.extend(0u32.to_le_bytes());
                m.extend(sec.to_le_bytes());
                m.extend(nsec.to_le_bytes());
                m.extend(0u32.to_le_bytes());
                m.extend(input.u32().to_le_bytes());
                m.extend(135u16.to_le_bytes());
                m.push(0);
                m
            } else {
                input.bytes(24)
            };
            let mut time = sec.to_le_bytes().to_vec();
            time.extend(nsec.to_le_bytes());
            let header = fields(&[("op", &[0x02]), ("conn", &id.to_le_bytes()), ("time", &time)]);
            inner.extend(record(&header, &message));
            *expected.entry(topic.to_owned()).or_default() += 1;
        }
        let (compression, packed): (&[u8], Vec<u8>) = match input.u8() % 3 {
            0 => (b"none", inner.clone()),
            1 => {
                let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
                e.write_all(&inner).unwrap();
                (b"bz2", e.finish().unwrap())
            }
            _ => {
                let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
                e.write_all(&inner).unwrap();
                (b"lz4", e.finish().unwrap())
            }
        };
        chunk_pos.push(HEADER_END + body.len() as u64);
        let size = (inner.len() as u32).to_le_bytes();
        let header = fields(&[("op", &[0x05]), ("compression", compression), ("size", &size)]);
        body.extend(record(&header, &packed));
    }
    let index_pos = HEADER_END + body.len() as u64;
    let mut index = Vec::new();
    for &k in &declared {
        let (id, topic, tp) = conns[k];
        index.extend(connection(id, topic, tp));
    }
    for &pos in &chunk_pos {
        let header = fields(&[
            ("op", &[0x06]),
            ("ver", &1u32.to_le_bytes()),
            ("chunk_pos", &pos.to_le_bytes()),
            ("start_time", &[0; 8]),
            ("end_time", &[0; 8]),
            ("count", &0u32.to_le_bytes()),
        ]);
        index.extend(record(&header, &[]));
    }
    let (n_conns, n_chunks) = (declared.len() as u32, chunk_pos.len() as u32);

    let damage = input.u8() % 8;
    let (head, with_index) = match damage {
        1 => (bag_header(0, Some(n_conns), Some(n_chunks)), true),
        2 => (
            bag_header(index_pos + index.len() as u64 + 1 + u64::from(input.u8()), Some(n_conns), Some(n_chunks)),
            true,
        ),
        3 => (bag_header(index_pos, Some(n_conns + 1), Some(n_chunks)), true),
        4 => (bag_header(index_pos, Some(n_conns), Some(n_chunks + 1)), true),
        5 => (bag_header(0, Some(0), Some(0)), false),
        _ => (bag_header(index_pos, Some(n_conns), Some(n_chunks)), true),
    };
    let mut bytes = b"#ROSBAG V2.0\n".to_vec();
    bytes.extend(head);
    bytes.extend(&body);
    if with_index {
        bytes.extend(&index);
    }
    let cut_index = damage == 6 && !index.is_empty();
    if cut_index {
        let into = usize::from(input.u8()) % index.len();
        bytes.truncate(index_pos as usize + into);
    }
    if damage == 7 {
        for _ in 0..1 + input.u8() % 3 {
            if bytes.is_empty() {
                break;
            }
            let at = input.u32() as usize % bytes.len();
            match input.u8() {
                0 => bytes.truncate(at),
                x => bytes[at] ^= x,
            }
        }
    }
    std::fs::write(&path, &bytes).expect("write");
    if let Some(out) = std::env::var_os("BAG_SCAN_DUMP") {
        // To look at what a recipe makes (`duckiebot logs info`).
        std::fs::write(out, &bytes).expect("dump");
    }
    let result = read(&path);
    if damage == 7 || (damage == 6 && !cut_index) {
        return;
    }
    // A header announcing a chunk, and no chunk nor index record after it:
    // nothing says the bag was not cut, and "truncated" is the answer.
    if damage == 4 && index.is_empty() {
        assert!(result.is_err(), "damage 4, no index: {result:?}");
        return;
    }
    let (topics, warnings) = result.unwrap_or_else(|e| {
        panic!("damage {damage}: the bag's chunks are whole, but it is refused: {e}")
    });
    let got: BTreeMap<String, u64> = topics.iter().map(|t| (t.name.clone(), t.count)).collect();
    assert_eq!(got, expected, "damage {damage}: other messages than were written");
    // Damage 4 with the index whole: the header announces more chunks
    // than the index lists, which is what a warning is for.
    let damaged = damage != 0;
    assert_eq!(
        !warnings.is_empty(),
        damaged,
        "damage {damage}: warnings {warnings:?}"
    );
});
