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
        let messages: u64 = info(&path).unwrap().iter().map(|t| t.count).sum();
        g.throughput(Throughput::Elements(messages));
        g.bench_function(format!("extract/{name}"), |b| {
            b.iter(|| extract(&path, &Selection::default()).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bags);
criterion_main!(benches);
