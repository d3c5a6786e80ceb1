//! The encoder-log CSV reader and the odometry job behind it, with times
//! judged (`TimeUnit::Auto`) and read as nanoseconds (`TimeUnit::Ns`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    // The CLI's default wheel-speed bound with judged times; none with ns.
    for (unit, max_wheel_speed) in [
        (TimeUnit::Auto, duckiebot::MAX_WHEEL_SPEED),
        (TimeUnit::Ns, f64::INFINITY),
    ] {
        let Ok(mut log) = EncoderCsv::with_unit(data, std::path::Path::new("fuzz.csv"), unit)
        else {
            continue;
        };
        let config = OdometryConfig {
            params: duckiebot::RobotParams::db21m(),
            method: duckiebot::PoseStep::Exact,
            pairing: duckiebot::Pairing::Interpolate,
            max_gap: 0.5,
            noise: Some(duckiebot::WheelNoise { k_right: 1e-4, k_left: 1e-4 }),
            max_wheel_speed,
        };
        let mut out = CsvOut::new(std::io::sink(), pose_header(true)).expect("sink");
        let _ = run_odometry(&mut log, &mut out, &config, None);
    }
});
