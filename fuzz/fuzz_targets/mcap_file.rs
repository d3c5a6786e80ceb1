//! Whole MCAP files, read as `logs info` and `odometry` do.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("fuzz.mcap");
    std::fs::write(&path, data).expect("write");
    let _ = duckiebot_io::log::info(&path);
    let _ = duckiebot_io::log::extract(&path, &duckiebot_io::log::Selection::default());
});
