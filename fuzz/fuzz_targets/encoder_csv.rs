//! The encoder-log CSV reader and the odometry job behind it.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let Ok(mut log) = EncoderCsv::from_reader(data, std::path::Path::new("fuzz.csv")) else { return };
    let config = OdometryConfig {
        params: duckiebot::RobotParams::db21m(),
        method: duckiebot::PoseStep::Exact,
        pairing: duckiebot::Pairing::Interpolate,
        max_gap: 0.5,
        noise: Some(duckiebot::WheelNoise { k_right: 1e-4, k_left: 1e-4 }),
    };
    let mut out = CsvOut::new(std::io::sink(), pose_header(true)).expect("sink");
    let _ = run_odometry(&mut log, &mut out, &config, None);
});
