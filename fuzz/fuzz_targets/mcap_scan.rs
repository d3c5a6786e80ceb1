//! MCAP files past the magic: any bytes after `\x89MCAP0\r\n` (so that
//! the fuzzer spends its time on the records, not on finding the magic),
//! read as `logs info` and `odometry` do: no panic, no abort.
//!
//! `MCAP_SCAN_SKIP_LONG_STRINGS=1` skips inputs where a schema, channel or
//! chunk record (at the top level or in an uncompressed chunk) has a
//! length-prefixed field longer than the record: the `mcap` crate (0.26)
//! reserves such a length before reading it (up to 4 GiB), a finding of
//! this target; the switch looks past it.
#![no_main]
use libfuzzer_sys::fuzz_target;

/// The records of `bytes` (opcode u8, length u64, body) up to the first
/// that runs past the end.
fn records(mut bytes: &[u8]) -> impl Iterator<Item = (u8, &[u8])> {
    std::iter::from_fn(move || {
        let (&op, rest) = bytes.split_first()?;
        let (len, rest) = rest.split_first_chunk::<8>()?;
        let len = usize::try_from(u64::from_le_bytes(*len)).ok()?;
        if len > rest.len() {
            return None;
        }
        let (body, next) = rest.split_at(len);
        bytes = next;
        Some((op, body))
    })
}

/// Whether the u32-length-prefixed fields of a record body (after `skip`
/// fixed bytes, `fields` of them, the last possibly a u64 length) fit in
/// it; the rest of the body after them, if they do.
fn fits(body: &[u8], skip: usize, fields: usize) -> Option<&[u8]> {
    let mut rest = body.get(skip..)?;
    for _ in 0..fields {
        let (len, r) = rest.split_first_chunk::<4>()?;
        rest = r.get(u32::from_le_bytes(*len) as usize..)?;
    }
    Some(rest)
}

/// Whether some schema, channel or chunk record claims a field longer
/// than itself.
fn long_strings(bytes: &[u8]) -> bool {
    records(bytes).any(|(op, body)| match op {
        // Schema: id u16, name, encoding, data.
        0x03 => fits(body, 2, 3).is_none(),
        // Channel: id u16, schema u16, topic, encoding, metadata.
        0x04 => fits(body, 4, 3).is_none(),
        // Chunk: times, size, crc, compression, then records (u64 length).
        0x06 => match fits(body, 28, 1) {
            None => true,
            Some(rest) => {
                let compression_empty = body.get(28..32) == Some(&[0, 0, 0, 0][..]);
                compression_empty && rest.len() >= 8 && long_strings(&rest[8..])
            }
        },
        _ => false,
    })
}

fuzz_target!(|data: &[u8]| {
    if std::env::var_os("MCAP_SCAN_SKIP_LONG_STRINGS").is_some() && long_strings(data) {
        return;
    }
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("fuzz.mcap");
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.extend_from_slice(data);
    std::fs::write(&path, &bytes).expect("write");
    assert!(duckiebot_io::log::is_log(&path), "an MCAP file by its magic");
    let _ = duckiebot_io::log::info(&path);
    let _ = duckiebot_io::log::extract(&path, &duckiebot_io::log::Selection::default());
});
