//! Criterion benchmark of calibration (issue 4): least squares with the
//! clock offset estimated, on a 10-minute log (30 Hz per wheel, 100 Hz truth).

use criterion::{Criterion, criterion_group, criterion_main};
use duckiebot::calibration::least_squares::{Options, calibrate};
use duckiebot::workload::calibration_log;
use std::hint::black_box;
use std::time::Duration;

fn least_squares(c: &mut Criterion) {
    let (nominal, angles, truth) = calibration_log();
    let mut g = c.benchmark_group("calibration");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(5));
    let opt = Options::default();
    g.bench_function("least_squares/10min_with_offset", |b| {
        b.iter(|| calibrate(&nominal, black_box(&angles), &truth, &opt).unwrap())
    });
    g.bench_function("least_squares/10min_known_offset", |b| {
        let opt = Options {
            offset: Some(0.9),
            ..Options::default()
        };
        b.iter(|| calibrate(&nominal, black_box(&angles), &truth, &opt).unwrap())
    });
    g.finish();
}

criterion_group!(benches, least_squares);
criterion_main!(benches);
