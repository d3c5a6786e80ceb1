//! MCAP files (feature `mcap`): the `mcap` crate's sans-io reader splits
//! the records; chunks are unpacked and bounds-checked here. Messages may
//! be ROS 1, CDR or JSON encoded; [`super::extract`] decodes them.

use super::{Encoding, LogMessages, Visit};
use crate::error::{ErrorKind, InputError};
use crate::input::MAX_RECORD_BYTES;
use std::path::Path;

/// `pkg/msg/Type` (ROS 2) → `pkg/Type` (ROS 1), the names decoding matches.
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
    let kind = match e {
        mcap::McapError::UnexpectedEof | mcap::McapError::UnexpectedEoc => ErrorKind::Truncated,
        _ => ErrorKind::Corrupt,
    };
    InputError::of(kind, path, format!("not a readable MCAP file: {e}"))
}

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
        if opcode == 0 {
            // Reserved: zeros where records should be (a file cut and
            // padded, a disk image), refused at once, not read 9 bytes at a
            // time to the end.
            return Err(corrupt_chunk(
                path,
                "a record of the reserved opcode 0x00 (zeros where records should be)",
            ));
        }
        if ![op::SCHEMA, op::CHANNEL, op::MESSAGE, op::CHUNK].contains(&opcode) {
            return Ok(());
        }
        // The mcap crate reserves a field's claimed length before reading
        // it (up to 4 GiB from a file of a few bytes; found by fuzzing):
        // claims beyond the record are refused first.
        if !lengths_fit(opcode, data) {
            return Err(corrupt_chunk(
                path,
                &format!(
                    "a record (opcode {opcode:#04x}) whose field claims more bytes than it holds"
                ),
            ));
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
    InputError::of(
        ErrorKind::Corrupt,
        path,
        format!("not a readable MCAP file: {what}"),
    )
}

/// Whether the length-prefixed fields of a schema, channel or chunk record
/// fit in its `body` (MCAP's layouts: a schema's id u16, then name,
/// encoding and data each u32-length-prefixed; a channel's id and schema
/// id u16, topic and encoding, then its metadata, a u32 byte length of
/// u32-prefixed keys and values; a chunk's times, size and CRC in 28
/// bytes, its compression, then its records' u64 length).
fn lengths_fit(opcode: u8, body: &[u8]) -> bool {
    use mcap::records::op;
    /// `n` u32-prefixed fields from the start of `rest`; what follows.
    fn fields(mut rest: &[u8], n: usize) -> Option<&[u8]> {
        for _ in 0..n {
            let (len, r) = rest.split_first_chunk::<4>()?;
            rest = r.get(u32::from_le_bytes(*len) as usize..)?;
        }
        Some(rest)
    }
    let ok = |r: Option<&[u8]>| r.is_some();
    match opcode {
        op::SCHEMA => ok(body.get(2..).and_then(|b| fields(b, 3))),
        op::CHANNEL => (|| {
            let rest = fields(body.get(4..)?, 2)?;
            let (len, rest) = rest.split_first_chunk::<4>()?;
            let mut map = rest.get(..u32::from_le_bytes(*len) as usize)?;
            while !map.is_empty() {
                map = fields(map, 2)?;
            }
            Some(())
        })()
        .is_some(),
        op::CHUNK => (|| {
            let rest = fields(body.get(28..)?, 1)?;
            let (len, rest) = rest.split_first_chunk::<8>()?;
            (u64::from_le_bytes(*len) <= rest.len() as u64).then_some(())
        })()
        .is_some(),
        _ => true,
    }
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
            .with_kind(ErrorKind::TooLarge {
                len: header.uncompressed_size,
                limit: MAX_RECORD_BYTES as u64,
            })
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
        // 64 KiB whatever the reader asks for: it asks for a record's
        // length at a time, 9 bytes for an empty one.
        let _ = want;
        crate::cancel::check().map_err(|e| InputError::at(path, None, None, e.to_string()))?;
        let buf = reader.insert(1 << 16);
        let read = file.read(buf).map_err(|e| InputError::io(path, e))?;
        reader.notify_read(read);
    }
    Ok(())
}

/// An MCAP file's messages, in file order.
pub struct McapMessages<'a>(pub &'a Path);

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_record_reads_opcode_length_body_and_refuses_an_overrun() {
        let mut b = vec![0x05];
        b.extend(3u64.to_le_bytes());
        b.extend(b"abcXY");
        assert_eq!(split_record(&b), Some((0x05, &b"abc"[..], &b"XY"[..])));
        // A length beyond the bytes there, or one that does not fit usize.
        assert_eq!(split_record(&b[..10]), None);
        let mut huge = vec![0x05];
        huge.extend(u64::MAX.to_le_bytes());
        assert_eq!(split_record(&huge), None);
        assert_eq!(split_record(&[0x05, 1, 0]), None);
    }

    #[test]
    fn a_field_claiming_more_than_its_record_holds_is_caught_before_parsing() {
        use mcap::records::op;
        // A schema: id 1, name "a", encoding "" and data of 2 bytes.
        let mut schema = vec![1, 0, 1, 0, 0, 0, b'a', 0, 0, 0, 0, 2, 0, 0, 0, 9, 9];
        assert!(lengths_fit(op::SCHEMA, &schema));
        // Its data claims 4 GiB.
        schema[11..15].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(!lengths_fit(op::SCHEMA, &schema));
        // A channel whose metadata map holds a key claiming more than it.
        let mut channel = vec![1, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        channel.extend(8u32.to_le_bytes());
        channel.extend(200u32.to_le_bytes());
        channel.extend(b"kk\0\0");
        assert!(!lengths_fit(op::CHANNEL, &channel));
        // A chunk whose records claim more bytes than follow.
        let mut chunk = vec![0u8; 28];
        chunk.extend(0u32.to_le_bytes());
        chunk.extend(100u64.to_le_bytes());
        chunk.extend([0u8; 10]);
        assert!(!lengths_fit(op::CHUNK, &chunk));
        chunk.truncate(chunk.len() - 10 - 8);
        chunk.extend(10u64.to_le_bytes());
        chunk.extend([0u8; 10]);
        assert!(lengths_fit(op::CHUNK, &chunk));
    }

    #[test]
    fn ros2_type_names_become_ros1_names() {
        assert_eq!(
            normalise("duckietown_msgs/msg/WheelEncoderStamped"),
            "duckietown_msgs/WheelEncoderStamped"
        );
        assert_eq!(normalise("nav_msgs/Odometry"), "nav_msgs/Odometry");
        assert_eq!(encoding("cdr"), Some(Encoding::Cdr));
        assert_eq!(encoding("protobuf"), None);
    }
}
