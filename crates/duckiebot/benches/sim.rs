//! Criterion benchmarks of the simulator (issue 3): one step of each model,
//! and a batch of 10⁴ kinematic robots × 10³ steps (on all cores with
//! `--features parallel`).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use duckiebot::workload::{batch_robots, batch_spec, step_simulator};
use duckiebot::{Integrator, ModelKind, simulate_batch};
use std::hint::black_box;
use std::time::Duration;

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    g.sample_size(20);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(1));
    const STEPS: u64 = 10_000;
    g.throughput(Throughput::Elements(STEPS));
    for (model, integrator) in [
        (ModelKind::Kinematic, Integrator::Euler),
        (ModelKind::Pwm, Integrator::Euler),
        (ModelKind::Dynamic, Integrator::Euler),
        (ModelKind::Dynamic, Integrator::Rk4),
        (ModelKind::DcMotor, Integrator::Rk4),
    ] {
        g.bench_function(format!("step/{model}/{}", integrator.name()), |b| {
            b.iter(|| step_simulator(model, integrator, black_box(STEPS)))
        });
    }
    let robots = batch_robots(10_000);
    let spec = batch_spec(1_000);
    g.throughput(Throughput::Elements(10_000 * 1_000));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(2));
    g.bench_function("batch/kinematic/10000x1000", |b| {
        b.iter(|| simulate_batch(black_box(&robots), &spec).unwrap())
    });
    g.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
