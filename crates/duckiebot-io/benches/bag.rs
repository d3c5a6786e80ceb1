//! Criterion benchmark of ROS 1 bag decoding (issue 5): every message of the
//! fixture bags (encoders, commands, poses), per chunk compression.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use duckiebot_io::log::{Selection, extract, info};
use std::path::Path;
use std::time::Duration;

fn bags(c: &mut Criterion) {
    let mut g = c.benchmark_group("bag");
    g.sample_size(20);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(2));
    for name in ["duckie.bag", "duckie-lz4.bag", "duckie-bz2.bag"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../fixtures")
            .join(name);
        let messages: u64 = info(&path).unwrap().0.iter().map(|t| t.count).sum();
        g.throughput(Throughput::Elements(messages));
        g.bench_function(format!("extract/{name}"), |b| {
            b.iter(|| extract(&path, &Selection::default()).unwrap())
        });
    }
    // The whole path of `odometry BAG --gyro` (issue 11): decode, extract,
    // gyro-aided odometry, rows formatted (into nothing).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/duckie-lz4.bag");
    let messages: u64 = info(&path).unwrap().0.iter().map(|t| t.count).sum();
    g.throughput(Throughput::Elements(messages));
    let config = duckiebot_io::OdometryConfig {
        params: duckiebot::RobotParams::db21m(),
        method: duckiebot::PoseStep::Exact,
        pairing: duckiebot::Pairing::Interpolate,
        max_gap: 0.5,
        noise: None,
        max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
    };
    g.bench_function("gyro-odometry/duckie-lz4.bag", |b| {
        b.iter(|| {
            let x = extract(&path, &Selection::default()).unwrap();
            let mut log = duckiebot_io::EventList::new(x.events, &path);
            let mut imu = duckiebot_io::imulog::ImuList::new(x.imu, &path);
            let mut out = duckiebot_io::CsvOut::new(std::io::sink(), "").unwrap();
            duckiebot_io::pipeline::run_gyro_odometry(
                &mut log,
                &mut imu,
                &mut out,
                &config,
                duckiebot::Fusion::Ekf,
                None,
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bags);
criterion_main!(benches);
