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

    /// Its messages per second, as the `k`-th line of a picture: over
    /// one-second bins, or over bins of `w` whole seconds, each the mean
    /// rate there, when the log spans more than [`super::MAX_POINTS`] s (a
    /// picture of a few thousand points whatever the log's length).
    pub fn series(&self, k: usize) -> Series<'_> {
        let (Some((&first, _)), Some((&last, _))) =
            (self.bins.first_key_value(), self.bins.last_key_value())
        else {
            return Series::nth(k, &self.name, Vec::new());
        };
        let w = ((last - first + 1) as u64)
            .div_ceil(super::MAX_POINTS as u64)
            .max(1) as i64;
        // A bin's mean rate over the seconds of the log it covers (the last
        // may cover fewer than w).
        let point = |b: i64, count: u64| {
            let covered = w.min(last + 1 - b) as f64;
            (b as f64 + 0.5 * covered, count as f64 / covered)
        };
        let mut merged: Vec<(f64, f64)> = Vec::new();
        let mut open: Option<(i64, u64)> = None;
        for (&s, &n) in &self.bins {
            let bin = first + (s - first).div_euclid(w) * w;
            match &mut open {
                Some((b, count)) if *b == bin => *count += n,
                _ => {
                    if let Some((b, count)) = open.take() {
                        merged.push(point(b, count));
                    }
                    open = Some((bin, n));
                }
            }
        }
        if let Some((b, count)) = open {
            merged.push(point(b, count));
        }
        Series::nth(k, &self.name, merged)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_stream_s_rate_is_drawn_in_a_few_thousand_points() {
        let origin = Stamp::default();
        let mut s = Stream::new("left");
        // 30 messages a second for 300 000 s (10⁷ messages in ~3.5 days).
        for sec in 0..300_000i64 {
            for k in 0..30 {
                s.push(origin.plus_seconds(sec as f64 + k as f64 / 30.0), 0, origin);
            }
        }
        let line = s.series(0).points;
        assert!(line.len() <= super::super::MAX_POINTS, "{}", line.len());
        assert!(line.len() >= super::super::MAX_POINTS / 2, "{}", line.len());
        assert!(
            line.iter().all(|&(_, r)| (r - 30.0).abs() < 1e-9),
            "{:?}",
            &line[..3]
        );
        // A short one keeps its one-second bins.
        let mut short = Stream::new("right");
        for k in 0..90 {
            short.push(origin.plus_seconds(k as f64 / 30.0), 0, origin);
        }
        assert_eq!(
            short.series(0).points,
            [(0.5, 30.0), (1.5, 30.0), (2.5, 30.0)]
        );
    }
}
