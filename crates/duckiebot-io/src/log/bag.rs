//! ROS 1 bags (v2.0), streamed (feature `rosbag`): records are read one at
//! a time with plain file I/O and each chunk is decompressed on its own, so
//! memory stays at one chunk whatever the size of the bag (the `rosbag`
//! crate maps the whole file into memory instead). Messages are ROS 1
//! encoded; [`super::extract`] decodes them.
//!
//! Format (ROS wiki, "Bags/Format/2.0"): after the line `#ROSBAG V2.0\n`,
//! records of `header_len: u32, header, data_len: u32, data`; a header is a
//! run of `field_len: u32, name=value`, its `op` field one of [`op`].

use super::{Encoding, LogMessages, Visit};
use crate::error::{ErrorKind, InputError};
use crate::input::MAX_RECORD_BYTES;
use crate::time::Stamp;
use std::collections::HashMap;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

/// Record opcodes (the header's `op` field).
pub mod op {
    /// Message data: `conn`, `time` (sec u32, nsec u32); the data is the
    /// serialised message.
    pub const MESSAGE_DATA: u8 = 0x02;
    /// Bag header: `index_pos`, `conn_count`, `chunk_count`.
    pub const BAG_HEADER: u8 = 0x03;
    /// Index data of one connection in one chunk.
    pub const INDEX_DATA: u8 = 0x04;
    /// Chunk: `compression` (none, bz2, lz4), `size` uncompressed; the
    /// data holds connection and message-data records.
    pub const CHUNK: u8 = 0x05;
    /// Chunk info, in the index section.
    pub const CHUNK_INFO: u8 = 0x06;
    /// Connection: `conn`, `topic`; its data is the connection header
    /// (`type`, `md5sum`, `message_definition`).
    pub const CONNECTION: u8 = 0x07;
}

/// A ROS 1 bag's messages, chunk by chunk (one decompressed chunk in
/// memory at a time).
///
/// Opening it decides, once for every reader, whether its index (at the
/// end of the file) can be trusted: where it is missing, cut short or
/// disagrees with the counts in the bag's header, the connections are
/// recovered by reading the chunks instead, and [`LogMessages::warnings`]
/// says so. Chunks that are themselves cut short, or fewer than the header
/// announces, refuse the bag as truncated, naming the byte.
pub struct BagMessages<'a> {
    path: &'a Path,
    /// The connections: from the index when it is trusted, else from the
    /// chunks.
    conns: Connections,
    /// Whether the index is trusted (and the data end where it starts).
    indexed: bool,
    warning: Option<String>,
}

impl<'a> BagMessages<'a> {
    /// Opens the bag at `path` and checks its index (see the type).
    pub fn open(path: &'a Path) -> Result<Self, InputError> {
        let (conns, indexed, warning) = match index(path)? {
            Ok(conns) => (conns, true, None),
            Err(why) => {
                let conns = scan(path)?;
                (
                    conns,
                    false,
                    Some(format!(
                        "{}: the bag's index is damaged ({why}): its messages were recovered by reading its chunks ('rosbag reindex' repairs the file)",
                        path.display()
                    )),
                )
            }
        };
        Ok(Self {
            path,
            conns,
            indexed,
            warning,
        })
    }
}

impl LogMessages for BagMessages<'_> {
    fn topics(&self) -> Result<Vec<(String, String)>, InputError> {
        Ok(self.conns.values().cloned().collect())
    }

    fn warnings(&self) -> Vec<String> {
        self.warning.iter().cloned().collect()
    }

    fn for_each(&self, f: &mut Visit<'_>) -> Result<(), InputError> {
        let path = self.path;
        let mut conns: HashMap<u32, (String, String)> = HashMap::new();
        let conns = std::cell::RefCell::new(&mut conns);
        // The chunks' own copy of a connection must be the index's: a
        // topic or type damaged in one would have readers disagree.
        let mut disagree = None;
        stream(
            path,
            self.indexed,
            |id, topic, tp| {
                if let Some((t, y)) = self.conns.get(&id).filter(|(t, y)| t != topic || y != tp) {
                    disagree.get_or_insert_with(|| {
                        corrupt(
                            path,
                            &format!(
                                "two copies of connection {id} disagree ('{t}' of type '{y}' in the index or a first chunk, '{topic}' of type '{tp}' in a chunk): 'rosbag reindex' rebuilds the index"
                            ),
                        )
                    });
                }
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
        )?;
        disagree.map_or(Ok(()), Err)
    }
}

/// The longest record header read: 1 MiB (real ones are under 200 bytes;
/// a connection's header is in its data).
const MAX_HEADER_BYTES: usize = 1 << 20;

/// A record's header fields.
struct Fields<'a>(Vec<(&'a [u8], &'a [u8])>);

impl<'a> Fields<'a> {
    fn parse(mut h: &'a [u8]) -> Option<Self> {
        let mut out = Vec::new();
        while !h.is_empty() {
            let n = u32::from_le_bytes(h.get(..4)?.try_into().ok()?) as usize;
            let field = h.get(4..4 + n)?;
            let eq = field.iter().position(|&b| b == b'=')?;
            out.push((&field[..eq], &field[eq + 1..]));
            h = &h[4 + n..];
        }
        Some(Self(out))
    }
    fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.0
            .iter()
            .find(|(k, _)| *k == name.as_bytes())
            .map(|(_, v)| *v)
    }
    fn u32(&self, name: &str) -> Option<u32> {
        Some(u32::from_le_bytes(self.get(name)?.try_into().ok()?))
    }
    fn op(&self) -> Option<u8> {
        self.get("op")?.first().copied()
    }
}

/// Splits `buf` into records (header, data).
fn records(mut buf: &[u8]) -> impl Iterator<Item = Option<(&[u8], &[u8])>> {
    std::iter::from_fn(move || {
        if buf.is_empty() {
            return None;
        }
        let rec = (|| {
            let hl = u32::from_le_bytes(buf.get(..4)?.try_into().ok()?) as usize;
            let header = buf.get(4..4 + hl)?;
            let dl = u32::from_le_bytes(buf.get(4 + hl..8 + hl)?.try_into().ok()?) as usize;
            let data = buf.get(8 + hl..8 + hl + dl)?;
            Some((header, data, 8 + hl + dl))
        })();
        match rec {
            Some((h, d, n)) => {
                buf = &buf[n..];
                Some(Some((h, d)))
            }
            None => {
                buf = &[];
                Some(None)
            }
        }
    })
}

fn corrupt(path: &Path, what: &str) -> InputError {
    InputError::of(ErrorKind::Corrupt, path, format!("corrupt: {what}"))
}

/// The record at byte `at` runs past the end of the file.
fn truncated(path: &Path, at: u64) -> InputError {
    InputError::of(
        ErrorKind::Truncated,
        path,
        format!("truncated: the record at byte {at} runs past the end of the file"),
    )
}

/// A size from the file over `limit`.
fn too_large(path: &Path, len: usize, limit: usize, what: String) -> InputError {
    corrupt(path, &what).with_kind(ErrorKind::TooLarge {
        len: len as u64,
        limit: limit as u64,
    })
}

/// A record's header and data bytes.
type Record = (Vec<u8>, Vec<u8>);

/// What receives each message: connection id, receive time (ns), data.
type OnMessage<'a> = dyn FnMut(u32, u64, &[u8]) -> Result<(), InputError> + 'a;

/// A bag's top-level records, read one at a time, with where each starts.
struct Reader<'p> {
    r: BufReader<std::fs::File>,
    path: &'p Path,
    /// The byte the next record starts at.
    pos: u64,
    /// Whether the last read stopped at a record not wanted.
    stopped: bool,
}

impl<'p> Reader<'p> {
    /// The bag at `path`, its magic checked, at its first record.
    fn open(path: &'p Path) -> Result<Self, InputError> {
        let file = crate::input::open(path)?;
        let mut r = BufReader::with_capacity(1 << 16, file);
        check_magic(path, &mut r)?;
        Ok(Self {
            r,
            path,
            pos: 13,
            stopped: false,
        })
    }

    /// Moves to byte `pos`.
    fn seek(&mut self, pos: u64) -> Result<(), InputError> {
        self.r
            .seek(SeekFrom::Start(pos))
            .map_err(|e| InputError::io(self.path, e))?;
        self.pos = pos;
        Ok(())
    }

    /// The next record: (header bytes, data bytes), `None` at the end. A
    /// record that runs past the end is "truncated", naming its byte.
    fn next(&mut self) -> Result<Option<Record>, InputError> {
        self.next_unless(|_| false)
    }

    /// [`Reader::next`], but a record whose header `stop` says is not
    /// wanted ends the reading (`None`) before its data is read.
    fn next_unless(&mut self, stop: impl Fn(&[u8]) -> bool) -> Result<Option<Record>, InputError> {
        let (r, path, at) = (&mut self.r, self.path, self.pos);
        crate::cancel::check().map_err(|e| InputError::at(path, None, None, e.to_string()))?;
        let mut len = [0u8; 4];
        match r.read(&mut len[..1]) {
            Ok(0) => return Ok(None),
            Ok(_) => {}
            Err(e) => return Err(InputError::io(path, e)),
        }
        // (The end of the file inside a record; any other failure is the
        // disk's.)
        let past_end = |e: std::io::Error| match e.kind() {
            std::io::ErrorKind::UnexpectedEof => truncated(path, at),
            _ => InputError::io(path, e),
        };
        r.read_exact(&mut len[1..]).map_err(past_end)?;
        // Sizes come from the file: cap what one record may ask for.
        let header_len = u32::from_le_bytes(len) as usize;
        if header_len > MAX_HEADER_BYTES {
            return Err(too_large(
                path,
                header_len,
                MAX_HEADER_BYTES,
                format!(
                    "a record header of {header_len} bytes at byte {at} (at most {MAX_HEADER_BYTES})"
                ),
            ));
        }
        let mut header = vec![0u8; header_len];
        r.read_exact(&mut header).map_err(past_end)?;
        if stop(&header) {
            self.stopped = true;
            return Ok(None);
        }
        r.read_exact(&mut len).map_err(past_end)?;
        let n = u32::from_le_bytes(len) as usize;
        if n > MAX_RECORD_BYTES {
            return Err(too_large(
                path,
                n,
                MAX_RECORD_BYTES,
                format!(
                    "a record of {n} bytes at byte {at}, over the {MAX_RECORD_BYTES}-byte limit"
                ),
            ));
        }
        let mut data = Vec::new();
        r.by_ref()
            .take(n as u64)
            .read_to_end(&mut data)
            .map_err(|e| InputError::io(path, e))?;
        if data.len() != n {
            return Err(truncated(path, at));
        }
        self.pos = at + 8 + header_len as u64 + n as u64;
        Ok(Some((header, data)))
    }
}

/// The bag's first 13 bytes must be the v2.0 magic.
fn check_magic(path: &Path, r: &mut impl Read) -> Result<(), InputError> {
    let mut magic = [0u8; 13];
    if r.read_exact(&mut magic).is_err() || &magic != b"#ROSBAG V2.0\n" {
        return Err(InputError::of(
            ErrorKind::UnknownFormat,
            path,
            "not a ROS bag v2.0 (the file does not start with '#ROSBAG V2.0')",
        ));
    }
    Ok(())
}

/// What the bag header says.
struct BagHeader {
    /// Where the index starts (0: the bag was never closed).
    index_pos: u64,
    /// The connections and chunks the index should list.
    conn_count: Option<u32>,
    chunk_count: Option<u32>,
}

impl BagHeader {
    /// The header, the first record after the magic.
    fn read(rd: &mut Reader<'_>) -> Result<Self, InputError> {
        let path = rd.path;
        let (header, _) = rd.next()?.ok_or_else(|| {
            InputError::of(ErrorKind::Truncated, path, "truncated: no bag header")
        })?;
        let fields = Fields::parse(&header).ok_or_else(|| corrupt(path, "the bag header"))?;
        let index_pos = fields
            .get("index_pos")
            .and_then(|v| v.try_into().ok())
            .map(u64::from_le_bytes)
            .ok_or_else(|| corrupt(path, "the bag header has no index_pos"))?;
        Ok(Self {
            index_pos,
            conn_count: fields.u32("conn_count"),
            chunk_count: fields.u32("chunk_count"),
        })
    }
}

/// `f(connection id, receive time ns, data)` for every message, and
/// `conn(id, topic, type)` for every connection record, in file order, of
/// the data before the index: up to where the header says it starts when
/// the index is trusted (`indexed`), else up to its first record (a
/// connection or chunk info outside a chunk) or the end. A bag that ends
/// before the chunks its header announces is truncated, naming the byte.
fn stream(
    path: &Path,
    indexed: bool,
    mut conn: impl FnMut(u32, &str, &str),
    mut f: impl FnMut(u32, u64, &[u8]) -> Result<(), InputError>,
) -> Result<(), InputError> {
    let mut rd = Reader::open(path)?;
    let head = BagHeader::read(&mut rd)?;
    let message = |fields: &Fields, data: &[u8], f: &mut OnMessage<'_>| {
        let id = fields
            .u32("conn")
            .ok_or_else(|| corrupt(path, "a message without a connection"))?;
        let time = fields
            .get("time")
            .filter(|t| t.len() == 8)
            .ok_or_else(|| corrupt(path, "a message without a time"))?;
        let (sec, nsec) = (
            u32::from_le_bytes(time[..4].try_into().expect("4")),
            u32::from_le_bytes(time[4..].try_into().expect("4")),
        );
        f(id, Stamp::from_ros1(sec, nsec).nanos() as u64, data)
    };
    let mut chunks = 0u32;
    // The index's records, outside chunks.
    let index_record = |h: &[u8]| {
        Fields::parse(h)
            .and_then(|f| f.op())
            .is_some_and(|op| op == op::CONNECTION || op == op::CHUNK_INFO)
    };
    loop {
        if indexed && rd.pos >= head.index_pos {
            break;
        }
        // Every chunk the header announces is read: what follows is the
        // index, however cut (its first record's header may be).
        if !indexed && head.chunk_count.is_some_and(|n| n > 0 && chunks >= n) {
            break;
        }
        let at = rd.pos;
        let Some((header, data)) = rd.next_unless(|h| !indexed && index_record(h))? else {
            if rd.stopped {
                // At the index: every chunk is before it.
                break;
            }
            return match head.chunk_count.filter(|&n| chunks < n) {
                Some(n) => Err(InputError::of(
                    ErrorKind::Truncated,
                    path,
                    format!(
                        "truncated: the file ends at byte {at}, after {chunks} of the {n} chunks its header announces"
                    ),
                )),
                None => Ok(()),
            };
        };
        let fields = Fields::parse(&header)
            .ok_or_else(|| corrupt(path, &format!("the record header at byte {at}")))?;
        match fields.op() {
            Some(op::CHUNK) => {
                chunks += 1;
                let size = fields
                    .u32("size")
                    .ok_or_else(|| corrupt(path, "a chunk without a size"))?
                    as usize;
                // One limit for bags and MCAP: a chunk claiming more is
                // corrupt, and decompressing it would allocate that much.
                if size > MAX_RECORD_BYTES {
                    return Err(too_large(
                        path,
                        size,
                        MAX_RECORD_BYTES,
                        format!(
                            "a chunk of {size} bytes uncompressed, over the {MAX_RECORD_BYTES}-byte limit"
                        ),
                    ));
                }
                let raw = match fields.get("compression") {
                    Some(b"none") => data,
                    Some(b"bz2") => {
                        decompress(bzip2::read::BzDecoder::new(&data[..]), size, path, "bz2")?
                    }
                    Some(b"lz4") => decompress(
                        lz4_flex::frame::FrameDecoder::new(&data[..]),
                        size,
                        path,
                        "lz4",
                    )?,
                    Some(other) => {
                        return Err(InputError::at(
                            path,
                            None,
                            None,
                            format!(
                                "unknown chunk compression '{}'",
                                String::from_utf8_lossy(other)
                            ),
                        ));
                    }
                    None => return Err(corrupt(path, "a chunk without a compression field")),
                };
                if raw.len() != size {
                    return Err(corrupt(
                        path,
                        &format!("the chunk at byte {at}, whose size does not match its header"),
                    ));
                }
                for rec in records(&raw) {
                    let (h, d) = rec.ok_or_else(|| {
                        corrupt(path, &format!("a record inside the chunk at byte {at}"))
                    })?;
                    let inner = Fields::parse(h).ok_or_else(|| {
                        corrupt(
                            path,
                            &format!("a record header inside the chunk at byte {at}"),
                        )
                    })?;
                    match inner.op() {
                        Some(op::CONNECTION) => {
                            let (id, topic, tp) = connection(path, &inner, d)?;
                            conn(id, &topic, &tp);
                        }
                        Some(op::MESSAGE_DATA) => message(&inner, d, &mut f)?,
                        _ => {}
                    }
                }
            }
            Some(op::CONNECTION) => {
                let (id, topic, tp) = connection(path, &fields, &data)?;
                conn(id, &topic, &tp);
            }
            Some(op::MESSAGE_DATA) => message(&fields, &data, &mut f)?,
            _ => {}
        }
    }
    Ok(())
}

/// A connection record's id, topic and type.
fn connection(
    path: &Path,
    fields: &Fields,
    data: &[u8],
) -> Result<(u32, String, String), InputError> {
    let id = fields
        .u32("conn")
        .ok_or_else(|| corrupt(path, "a connection without an id"))?;
    let topic = String::from_utf8_lossy(fields.get("topic").unwrap_or_default()).into_owned();
    let inner = Fields::parse(data).ok_or_else(|| corrupt(path, "a connection header"))?;
    let tp = String::from_utf8_lossy(inner.get("type").unwrap_or_default()).into_owned();
    Ok((id, topic, tp))
}

fn decompress(
    mut d: impl Read,
    size: usize,
    path: &Path,
    what: &str,
) -> Result<Vec<u8>, InputError> {
    let mut out = Vec::with_capacity(size);
    d.by_ref()
        .take(size as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| corrupt(path, &format!("{what} chunk: {e}")))?;
    Ok(out)
}

/// Connection id → (topic, type).
type Connections = HashMap<u32, (String, String)>;

/// The connections from the index section at the end (its position is in
/// the bag header), without reading the chunks; `Ok(Err(why))` if the
/// index cannot be trusted: missing, past the end, cut short, corrupt, or
/// listing other counts of connections and chunks than the header.
fn index(path: &Path) -> Result<Result<Connections, String>, InputError> {
    let mut rd = Reader::open(path)?;
    let len =
        rd.r.get_ref()
            .metadata()
            .map_err(|e| InputError::io(path, e))?
            .len();
    let head = BagHeader::read(&mut rd)?;
    if head.index_pos == 0 {
        return Ok(Err("the bag was not closed: it has none".into()));
    }
    if head.index_pos > len {
        return Ok(Err(format!(
            "it should start at byte {}, but the file has {len} bytes",
            head.index_pos
        )));
    }
    rd.seek(head.index_pos)?;
    let mut out = HashMap::new();
    let mut chunks = 0u32;
    loop {
        let at = rd.pos;
        let record = match rd.next() {
            Ok(Some(r)) => r,
            Ok(None) => break,
            // Damage to the index is read around; a disk that fails, or a
            // reading cancelled, is no damage.
            Err(e)
                if matches!(
                    e.kind(),
                    Some(ErrorKind::Truncated | ErrorKind::Corrupt | ErrorKind::TooLarge { .. })
                ) =>
            {
                return Ok(Err(format!(
                    "its record at byte {at} is cut short or corrupt"
                )));
            }
            Err(e) => return Err(e),
        };
        let Some(fields) = Fields::parse(&record.0) else {
            return Ok(Err(format!("its record at byte {at} is corrupt")));
        };
        match fields.op() {
            Some(op::CONNECTION) => match connection(path, &fields, &record.1) {
                Ok((id, topic, tp)) => {
                    out.insert(id, (topic, tp));
                }
                Err(_) => return Ok(Err(format!("its connection at byte {at} is corrupt"))),
            },
            Some(op::CHUNK_INFO) => chunks += 1,
            _ => {}
        }
    }
    let conns = u32::try_from(out.len()).unwrap_or(u32::MAX);
    if head.conn_count.is_some_and(|n| n != conns) || head.chunk_count.is_some_and(|n| n != chunks)
    {
        return Ok(Err(format!(
            "it lists {conns} connections and {chunks} chunks, the header {} and {}",
            head.conn_count.map_or("?".into(), |n| n.to_string()),
            head.chunk_count.map_or("?".into(), |n| n.to_string()),
        )));
    }
    Ok(Ok(out))
}

/// The connections, from the chunks (for a bag whose index is damaged).
fn scan(path: &Path) -> Result<Connections, InputError> {
    let mut out = HashMap::new();
    stream(
        path,
        false,
        |id, topic, tp| {
            out.insert(id, (topic.to_owned(), tp.to_owned()));
        },
        |_, _, _| Ok(()),
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A header field `name=value` with its u32 length.
    fn field(name: &str, value: &[u8]) -> Vec<u8> {
        let mut f = ((name.len() + 1 + value.len()) as u32)
            .to_le_bytes()
            .to_vec();
        f.extend(name.as_bytes());
        f.push(b'=');
        f.extend(value);
        f
    }

    #[test]
    fn fields_parse_names_values_and_refuse_a_length_past_the_end() {
        let mut h = field("op", &[op::CONNECTION]);
        h.extend(field("conn", &7u32.to_le_bytes()));
        h.extend(field("topic", b"/a=b")); // a value may hold '='
        let f = Fields::parse(&h).unwrap();
        assert_eq!(f.op(), Some(op::CONNECTION));
        assert_eq!(f.u32("conn"), Some(7));
        assert_eq!(f.get("topic"), Some(&b"/a=b"[..]));
        assert_eq!(f.get("type"), None);
        // A field without '=', or one whose length runs past the header.
        assert!(Fields::parse(&[3, 0, 0, 0, b'a', b'b', b'c']).is_none());
        assert!(Fields::parse(&h[..h.len() - 1]).is_none());
    }

    #[test]
    fn records_split_a_chunk_and_flag_one_cut_short() {
        let mut buf = Vec::new();
        for (header, data) in [(&b"hh"[..], &b"ddd"[..]), (b"h", b"")] {
            buf.extend((header.len() as u32).to_le_bytes());
            buf.extend(header);
            buf.extend((data.len() as u32).to_le_bytes());
            buf.extend(data);
        }
        let all: Vec<_> = records(&buf).collect();
        assert_eq!(
            all,
            [Some((&b"hh"[..], &b"ddd"[..])), Some((&b"h"[..], &b""[..]))]
        );
        // Cut inside the second record: the first, then one None, then the end.
        let cut: Vec<_> = records(&buf[..buf.len() - 2]).collect();
        assert_eq!(cut, [Some((&b"hh"[..], &b"ddd"[..])), None]);
    }
}
