//! The IMU CSV reader, then gyro-aided odometry over what it accepts with
//! a wheel stream of the same span: no panic, and every pose finite.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    use duckiebot::{Fusion, FusionInput, GyroConfig, GyroOdometry, ImuSample, RobotParams};
    use duckiebot::options::limits::MAX_GYRO_RATE as MAX_GYRO;
    use duckiebot_io::imulog::{ImuCsv, ImuSource};
    let Ok(mut csv) = ImuCsv::new(data, std::path::Path::new("fuzz.csv"), duckiebot_io::TimeUnit::Auto)
    else {
        return;
    };
    let mut rows = Vec::new();
    while let Ok(Some(r)) = csv.next_sample() {
        assert!(r.gyro_z.is_finite() && r.gyro_z.abs() <= MAX_GYRO);
        if let Some(last) = rows.last().map(|r: &duckiebot_io::imulog::ImuRow| r.t) {
            assert!(r.t >= last, "{} after {last}", r.t);
        }
        rows.push(r);
        if rows.len() > 10_000 {
            break;
        }
    }
    let Some(first) = rows.first().map(|r| r.t) else {
        return;
    };
    let mut filter = GyroOdometry::new(&RobotParams::db21m(), Fusion::Ekf, GyroConfig::default());
    let mut check = |s: duckiebot::FusedSample| {
        assert!(s.pose.x.is_finite() && s.pose.y.is_finite() && s.pose.theta.is_finite());
    };
    for (k, r) in rows.iter().enumerate() {
        let t = r.t.seconds_since(first);
        if t > 1e6 {
            break;
        }
        let gyro = FusionInput::Gyro(ImuSample { t, gyro_z: r.gyro_z, accel: r.accel });
        filter.push(gyro, &mut check).unwrap();
        let wheels = FusionInput::Wheels { t, d_left: 0.001 * (k % 3) as f64, d_right: 0.001 };
        filter.push(wheels, &mut check).unwrap();
    }
    filter.finish(&mut check);
});
