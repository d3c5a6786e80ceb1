//! The streams' timing: each stream's messages counted, per second, and its
//! gaps, duplicates and back-steps.

use crate::plot::Series;
use duckiebot_io::Stamp;
use duckiebot_io::log::StreamStats;

/// One stream's timing (MODEL.md §4, §11): the library's statistics, and
/// its messages per one-second bin for the picture.
#[derive(Debug, Clone)]
pub struct Stream {
    /// The stream's name.
    pub name: String,
    /// Its timing.
    pub stats: StreamStats,
    /// Messages per one-second bin, from the origin.
    bins: std::collections::BTreeMap<i64, u64>,
}

impl Stream {
    /// A stream named `name`, nothing yet.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            stats: StreamStats::default(),
            bins: Default::default(),
        }
    }

    /// One message at `t` carrying `value` (a count; 0 where none).
    pub fn push(&mut self, t: Stamp, value: i64, origin: Stamp) {
        self.stats.push(t, Some(value));
        *self
            .bins
            .entry(t.seconds_since(origin).floor() as i64)
            .or_default() += 1;
    }

    /// Its messages per second, as the `k`-th line of a picture.
    pub fn series(&self, k: usize) -> Series<'_> {
        Series::nth(
            k,
            &self.name,
            self.bins
                .iter()
                .map(|(&s, &n)| (s as f64 + 0.5, n as f64))
                .collect(),
        )
    }
}
