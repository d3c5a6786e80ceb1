//! Duckietown's kinematics calibration YAML, applied onto the DB21M; what
//! it gives, written back as a calibration file, must read back.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let Ok(text) = std::str::from_utf8(data) else { return };
    let path = std::path::Path::new("fuzz.yaml");
    let base = duckiebot::RobotParams::db21m();
    let Ok(p) = apply_calibration(&base, text, path) else { return };
    let written = calibration_yaml(&p.kinematics);
    if let Err(e) = apply_calibration(&base, &written, path) {
        panic!("calibration written back does not read: {e}\n{written}");
    }
});
