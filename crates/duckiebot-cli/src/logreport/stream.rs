//! The streams' timing: each stream's messages counted, per second, and its
//! gaps, duplicates and back-steps.

use crate::plot::Series;
use duckiebot_io::Stamp;
use duckiebot_io::log::StreamStats;

/// One stream's timing (MODEL.md §4, §11): the library's statistics, and
/// its messages per one-second bin for the picture.
pub(super) struct Stream {
    pub(super) name: String,
    pub(super) stats: StreamStats,
    /// Messages per one-second bin, from the origin.
    bins: std::collections::BTreeMap<i64, u64>,
}

impl Stream {
    pub(super) fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            stats: StreamStats::default(),
            bins: Default::default(),
        }
    }

    /// One message at `t` carrying `value` (a count; 0 where none).
    pub(super) fn push(&mut self, t: Stamp, value: i64, origin: Stamp) {
        self.stats.push(t, Some(value));
        *self
            .bins
            .entry(t.seconds_since(origin).floor() as i64)
            .or_default() += 1;
    }

    pub(super) fn series(&self, k: usize) -> Series<'_> {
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
