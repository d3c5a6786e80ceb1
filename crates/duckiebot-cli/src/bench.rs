//! `duckiebot bench`: the criterion benchmarks' hot paths, timed here.

use crate::{CliError, outln};
use clap::Args;
use duckiebot::workload::{
    batch_robots, batch_spec, event_samples, paired_samples, run_events, run_paired, step_simulator,
};
use duckiebot::{
    Integrator, ModelKind, POSE_STEPS, Pairing, PoseStep, RobotParams, simulate_batch,
};
use std::hint::black_box;
use std::time::Instant;

#[derive(Args)]
pub struct BenchArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Samples per odometry run (simulator runs take a tenth as many steps).
    #[arg(long, default_value_t = 1_000_000)]
    samples: usize,
    /// Runs per hot path; the fastest counts.
    #[arg(long, default_value_t = 5)]
    runs: usize,
}

/// The most samples `--samples` takes (paired and event samples: 40 bytes
/// each).
const MAX_SAMPLES: usize = 10_000_000;

/// Fastest of `runs` runs of `f`, in ns per sample.
fn time(runs: usize, n: usize, mut f: impl FnMut()) -> f64 {
    (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
        * 1e9
        / n as f64
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    // Bounded before any allocation: 10⁷ samples hold about 400 MB.
    if !(1000..=MAX_SAMPLES).contains(&args.samples) {
        return Err(CliError::input(anyhow::anyhow!(
            "--samples must lie in 1000..={MAX_SAMPLES}, got {}",
            args.samples
        )));
    }
    if !(1..=100).contains(&args.runs) {
        return Err(CliError::input(anyhow::anyhow!(
            "--runs must lie in 1..=100, got {}",
            args.runs
        )));
    }
    // About 0.4 µs per sample over every path: at most a minute or so.
    if args.samples.saturating_mul(args.runs) > MAX_SAMPLES * 10 {
        return Err(CliError::input(anyhow::anyhow!(
            "--samples × --runs must be at most {}, got {}: fewer runs or samples",
            MAX_SAMPLES * 10,
            args.samples.saturating_mul(args.runs)
        )));
    }
    let params = RobotParams::db21m();
    let n = args.samples;
    let paired = paired_samples(n);
    let events = event_samples(n);
    let mut results: Vec<(String, f64)> = Vec::new();
    for method in POSE_STEPS {
        let ns = time(args.runs, n, || {
            black_box(run_paired(&params, method, black_box(&paired)));
        });
        results.push((format!("odometry/paired/{method}"), ns));
    }
    for pairing in [Pairing::Interpolate, Pairing::Hold] {
        let ns = time(args.runs, n, || {
            black_box(run_events(
                &params,
                PoseStep::Exact,
                pairing,
                black_box(&events),
            ));
        });
        results.push((format!("odometry/events/exact/{}", pairing.name()), ns));
    }
    let sim_steps = (n as u64 / 10).max(1000);
    for (model, integrator) in [
        (ModelKind::Kinematic, Integrator::Euler),
        (ModelKind::Pwm, Integrator::Euler),
        (ModelKind::Dynamic, Integrator::Rk4),
    ] {
        let ns = time(args.runs, sim_steps as usize, || {
            black_box(step_simulator(model, integrator, black_box(sim_steps)));
        });
        results.push((format!("sim/step/{model}/{}", integrator.name()), ns));
    }
    let (robots, steps) = (10_000usize, (n / 1000).clamp(10, 1000) as u64);
    let fleet = batch_robots(robots);
    let spec = batch_spec(steps);
    let ns = time(args.runs, robots * steps as usize, || {
        black_box(simulate_batch(black_box(&fleet), &spec).ok());
    });
    results.push((format!("sim/batch/kinematic/{robots}x{steps}"), ns));
    if args.json {
        let obj: serde_json::Map<String, serde_json::Value> = results
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::json!(v)))
            .collect();
        outln!(
            "{}",
            serde_json::json!({ "samples": n, "ns_per_sample": obj })
        )?;
    } else {
        outln!(
            "{n} samples, fastest of {} runs (ns per sample, step or robot-step):",
            args.runs
        )?;
        for (name, ns) in &results {
            outln!("  {name:<36} {ns:>8.2} ns")?;
        }
    }
    Ok(())
}
