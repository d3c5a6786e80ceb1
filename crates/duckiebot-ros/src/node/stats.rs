//! The node's statistics and standard error: latency quantiles of the
//! published estimates, the estimator's warnings summarised, and the logger
//! of roslibrust's own warnings.

use duckiebot_ros::live::{Published, Report};
use std::collections::HashMap;
use std::time::Duration;
use tokio::sync::mpsc;

/// The estimator's report: estimates to the publisher, warnings to
/// standard error (each kind the first three times, then at powers of ten).
pub(super) struct ToNode {
    pub(super) out: mpsc::UnboundedSender<Published>,
    pub(super) warned: HashMap<&'static str, u64>,
}

impl Report for ToNode {
    fn estimate(&mut self, p: Published) {
        let _ = self.out.send(p);
    }
    fn warn(&mut self, kind: &'static str, text: String) {
        let n = self.warned.entry(kind).or_default();
        *n += 1;
        let n = *n;
        if n <= 3 || [10, 100, 1000, 10_000, 100_000, 1_000_000].contains(&n) {
            eprintln!(
                "duckiebot-node: warning: {text}{}",
                if n > 3 {
                    format!(" ({n} such)")
                } else {
                    String::new()
                }
            );
        }
    }
}

/// Latencies of the published estimates (heartbeats and the estimates a
/// silence released aside).
#[derive(Default)]
pub(super) struct Stats {
    pub(super) latency: Latency,
    pub(super) age: Latency,
}

/// Times from an arrival to a publication: a histogram in 1 µs bins to
/// 100 ms.
#[derive(Default)]
pub(super) struct Latency {
    bins: Vec<u32>,
    over: u64,
    pub(super) n: u64,
    max: Duration,
}

impl Latency {
    const BINS: usize = 100_000;
    pub(super) fn add(&mut self, d: Duration) {
        if self.bins.is_empty() {
            self.bins = vec![0; Self::BINS];
        }
        self.n += 1;
        self.max = self.max.max(d);
        match self.bins.get_mut(d.as_micros() as usize) {
            Some(b) => *b += 1,
            None => self.over += 1,
        }
    }
    fn quantile(&self, q: f64) -> String {
        let want = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (us, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen >= want {
                return format!("{us} µs");
            }
        }
        "> 100 ms".into()
    }
    pub(super) fn summary(&self) -> String {
        format!(
            "median {}, 95th percentile {}, 99th {}, max {} µs",
            self.quantile(0.5),
            self.quantile(0.95),
            self.quantile(0.99),
            self.max.as_micros()
        )
    }
}

/// roslibrust's own warnings to standard error.
pub(crate) struct Logger;
pub(crate) static LOGGER: Logger = Logger;
impl log::Log for Logger {
    fn enabled(&self, m: &log::Metadata<'_>) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record<'_>) {
        if self.enabled(r.metadata()) {
            eprintln!(
                "duckiebot-node: {}: {}",
                r.level().as_str().to_lowercase(),
                r.args()
            );
        }
    }
    fn flush(&self) {}
}
