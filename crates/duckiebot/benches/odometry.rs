//! Criterion benchmarks of the odometry hot paths (issue 2): 10⁶ samples in
//! memory per method.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use duckiebot::workload::{event_samples, paired_samples, run_events, run_paired};
use duckiebot::{POSE_STEPS, Pairing, RobotParams};
use std::hint::black_box;
use std::time::Duration;

const N: usize = 1_000_000;

fn odometry(c: &mut Criterion) {
    let params = RobotParams::db21m();
    let paired = paired_samples(N);
    let events = event_samples(N);
    let mut g = c.benchmark_group("odometry");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    for method in POSE_STEPS {
        g.bench_function(format!("paired/{method}"), |b| {
            b.iter(|| run_paired(&params, method, black_box(&paired)))
        });
    }
    for pairing in [Pairing::Interpolate, Pairing::Hold] {
        g.bench_function(format!("events/exact/{}", pairing.name()), |b| {
            b.iter(|| {
                run_events(
                    &params,
                    duckiebot::PoseStep::Exact,
                    pairing,
                    black_box(&events),
                )
            })
        });
    }
    // The pose step alone, on precomputed (d_A, Δθ).
    let (ml, mr) = params.metres_per_tick();
    let steps: Vec<(f64, f64)> = paired
        .windows(2)
        .map(|w| {
            let (dl, dr) = ((w[1].1 - w[0].1) as f64 * ml, (w[1].2 - w[0].2) as f64 * mr);
            (0.5 * (dl + dr), (dr - dl) / params.baseline())
        })
        .collect();
    // The covariance propagation (MODEL.md §5) on top of the exact step.
    let travel: Vec<(f64, f64)> = paired
        .windows(2)
        .map(|w| ((w[1].1 - w[0].1) as f64 * ml, (w[1].2 - w[0].2) as f64 * mr))
        .collect();
    g.bench_function("covariance/exact", |b| {
        b.iter(|| {
            let noise = duckiebot::WheelNoise {
                k_right: 1e-3,
                k_left: 1e-3,
            };
            let mut o =
                duckiebot::Odometry::new(&params, duckiebot::PoseStep::Exact).with_noise(noise);
            for &(dl, dr) in black_box(&travel) {
                o.step_travel(dl, dr);
            }
            o.covariance()
        })
    });
    for method in POSE_STEPS {
        g.bench_function(format!("step/{method}"), |b| {
            b.iter(|| {
                let mut h = duckiebot::HeadingIntegrator::new(method, Default::default());
                for &(d, dth) in black_box(&steps) {
                    h.step(d, dth);
                }
                h.pose()
            })
        });
    }
    g.finish();
}

/// Gyro-aided odometry (issue 11): 10⁶ gyro samples at 100 Hz with the
/// wheels' samples at 30 Hz between them, per gyro sample.
fn gyro(c: &mut Criterion) {
    use duckiebot::{FusionInput, GyroConfig, GyroOdometry, ImuSample};
    let params = RobotParams::db21m();
    let (ml, mr) = params.metres_per_tick();
    let mut inputs = Vec::with_capacity(N + N / 3 + 1);
    for k in 0..N {
        let t = k as f64 * 0.01;
        inputs.push(FusionInput::Gyro(ImuSample {
            t,
            gyro_z: 0.3 * (0.05 * t).sin(),
            accel: None,
        }));
        if k % 10 == 0 || k % 10 == 3 || k % 10 == 7 {
            inputs.push(FusionInput::Wheels {
                t: t + 0.001,
                d_left: 3.0 * ml,
                d_right: 4.0 * mr,
            });
        }
    }
    let mut g = c.benchmark_group("gyro");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(2));
    for fusion in duckiebot::FUSIONS {
        g.bench_function(format!("fused/{fusion}"), |b| {
            b.iter(|| {
                let mut o = GyroOdometry::new(&params, fusion, GyroConfig::default());
                let mut last = None;
                for &i in black_box(&inputs) {
                    o.push(i, &mut |s| last = Some(s)).unwrap();
                }
                last
            })
        });
    }
    g.finish();
}

criterion_group!(benches, odometry, gyro);
criterion_main!(benches);
