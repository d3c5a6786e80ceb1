//! Criterion benchmark of the streaming odometry job (issue 2): a 10⁶-row
//! `t,left,right` CSV file in, a pose CSV file out, end to end.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use duckiebot::workload::paired_samples;
use duckiebot::{Pairing, PoseStep, RobotParams};
use duckiebot_io::poseout::PoseWriter;
use duckiebot_io::{CsvOut, EncoderCsv, OdometryConfig, Output, pose_header, run_odometry};
use std::time::Duration;

const N: usize = 1_000_000;

fn pipeline(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let log = dir.path().join("log.csv");
    let mut out = CsvOut::new(Output::create(&log).unwrap(), "t,left,right").unwrap();
    for (t, l, r) in paired_samples(N) {
        out.float(t).int(l.into()).int(r.into()).end().unwrap();
    }
    out.finish().unwrap().commit().unwrap();
    let config = OdometryConfig {
        params: RobotParams::db21m(),
        method: PoseStep::Exact,
        pairing: Pairing::Interpolate,
        max_gap: 0.5,
        max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
        noise: None,
    };
    let target = dir.path().join("poses.csv");
    let mut g = c.benchmark_group("pipeline");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(3));
    // A new output file each time (removing the last one is not timed).
    g.bench_function("odometry_csv_file_to_new_file/exact", |b| {
        b.iter_batched(
            || {
                let _ = std::fs::remove_file(&target);
            },
            |()| {
                let mut input = EncoderCsv::open(&log).unwrap();
                // As `duckiebot odometry` does: formatting on a thread.
                let file = Output::create(&target).unwrap();
                let mut out = PoseWriter::new(file, pose_header(false));
                let summary = run_odometry(&mut input, &mut out, &config, None).unwrap();
                out.finish().unwrap().commit().unwrap();
                summary.rows
            },
            criterion::BatchSize::PerIteration,
        )
    });
    g.bench_function("odometry_csv_file_to_sink/exact", |b| {
        b.iter(|| {
            let mut input = EncoderCsv::open(&log).unwrap();
            let mut out = CsvOut::new(std::io::sink(), pose_header(false)).unwrap();
            run_odometry(&mut input, &mut out, &config, None)
                .unwrap()
                .rows
        })
    });
    g.finish();
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
