//! Whole bag files: any bytes after the version line (so that the fuzzer
//! spends its time on the records), read as `logs info` and `odometry` do.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("fuzz.bag");
    let mut bytes = b"#ROSBAG V2.0\n".to_vec();
    bytes.extend_from_slice(data);
    std::fs::write(&path, &bytes).expect("write");
    let _ = duckiebot_io::log::info(&path);
    let _ = duckiebot_io::log::extract(&path, &duckiebot_io::log::Selection::default());
});
