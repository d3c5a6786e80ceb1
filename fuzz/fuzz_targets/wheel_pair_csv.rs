//! Two one-wheel encoder files (left, then right, split at the first 0x00
//! byte) merged by `WheelPair` and run through the odometry job.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot_io::*;
    let Some(nul) = data.iter().position(|&b| b == 0) else { return };
    let (left, right) = (&data[..nul], &data[nul + 1..]);
    // The CLI's default wheel-speed bound with judged times; none with ns.
    for (unit, max_wheel_speed) in [
        (TimeUnit::Auto, duckiebot::MAX_WHEEL_SPEED),
        (TimeUnit::Ns, f64::INFINITY),
    ] {
        let Ok(l) = EncoderCsv::with_unit(left, std::path::Path::new("left.csv"), unit) else {
            continue;
        };
        let Ok(r) = EncoderCsv::with_unit(right, std::path::Path::new("right.csv"), unit) else {
            continue;
        };
        let Ok(mut log) = WheelPair::new(l, r) else { continue };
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
