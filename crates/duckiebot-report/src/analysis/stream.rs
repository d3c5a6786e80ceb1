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
    /// The first and last message's time, s from the origin, and the count.
    span: Option<(f64, f64)>,
    count: u64,
}

impl Stream {
    /// A stream named `name`, nothing yet.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            stats: StreamStats::default(),
            bins: Default::default(),
            span: None,
            count: 0,
        }
    }

    /// One message at `t` carrying `value` (a count; 0 where none).
    pub fn push(&mut self, t: Stamp, value: i64, origin: Stamp) {
        self.stats.push(t, Some(value));
        let secs = t.seconds_since(origin);
        *self.bins.entry(secs.floor() as i64).or_default() += 1;
        self.count += 1;
        self.span = Some(match self.span {
            Some((a, b)) => (a.min(secs), b.max(secs)),
            None => (secs, secs),
        });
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
        // A bin's mean rate over the time of it the stream spans: its
        // messages each stand for one mean interval, so a stream that starts
        // or ends within a bin is not drawn as slowing there.
        let (t0, t1) = self.span.unwrap_or((first as f64, last as f64 + 1.0));
        let half = if self.count > 1 {
            0.5 * (t1 - t0) / (self.count - 1) as f64
        } else {
            0.5
        };
        let point = |b: i64, count: u64| {
            let (lo, hi) = ((b as f64).max(t0 - half), ((b + w) as f64).min(t1 + half));
            let covered = (hi - lo).max(1e-9);
            (0.5 * (lo + hi), count as f64 / covered)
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

    /// A 30 Hz stream that starts and ends inside a second is drawn at
    /// 30/s to its ends (it was drawn falling to a few per second there).
    #[test]
    fn a_stream_s_rate_holds_to_its_ends() {
        let origin = Stamp::default();
        let mut s = Stream::new("IMU");
        for k in 0..150 {
            s.push(origin.plus_seconds(0.71 + k as f64 / 30.0), 0, origin);
        }
        let line = s.series(0).points;
        assert_eq!(line.len(), 6);
        // (The end bins within a message's worth of their stretch: 3 %.)
        assert!(
            line.iter().all(|&(_, r)| (r - 30.0).abs() < 1.0),
            "{line:?}"
        );
    }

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
        // Whole bins exact; the last one within half a message of its span.
        let (inner, end) = line.split_at(line.len() - 1);
        assert!(
            inner.iter().all(|&(_, r)| (r - 30.0).abs() < 1e-9),
            "{:?}",
            &line[..3]
        );
        assert!((end[0].1 - 30.0).abs() < 0.01, "{end:?}");
        // A short one keeps its one-second bins.
        let mut short = Stream::new("right");
        for k in 0..90 {
            short.push(origin.plus_seconds(k as f64 / 30.0), 0, origin);
        }
        let points = short.series(0).points;
        assert_eq!(points.len(), 3);
        assert!(
            points.iter().all(|&(_, r)| (r - 30.0).abs() < 0.6),
            "{points:?}"
        );
    }
}
