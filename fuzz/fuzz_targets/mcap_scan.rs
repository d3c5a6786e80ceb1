//! MCAP files past the magic: any bytes after `\x89MCAP0\r\n` (so that
//! the fuzzer spends its time on the records, not on finding the magic),
//! read as `logs info` and `odometry` do: no panic, no abort.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("fuzz.mcap");
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.extend_from_slice(data);
    std::fs::write(&path, &bytes).expect("write");
    assert!(duckiebot_io::log::is_log(&path), "an MCAP file by its magic");
    let _ = duckiebot_io::log::info(&path);
    let _ = duckiebot_io::log::extract(&path, &duckiebot_io::log::Selection::default());
});
