//! The streams' timing: each stream's messages counted, per second, and its
//! gaps, duplicates and back-steps.

use crate::plot::Series;
use duckiebot_io::Stamp;

/// One stream's timing (MODEL.md §4, §11).
pub(super) struct Stream {
    pub(super) name: String,
    pub(super) count: u64,
    first: Option<Stamp>,
    last: Option<Stamp>,
    /// Messages per one-second bin, from the first.
    bins: std::collections::BTreeMap<i64, u64>,
    pub(super) gaps: u64,
    pub(super) longest_gap: f64,
    pub(super) duplicates: u64,
    pub(super) back_steps: u64,
    previous: Option<(Stamp, i64)>,
}

/// A gap: longer than this between two messages of one stream, s.
const GAP: f64 = 0.25;

impl Stream {
    pub(super) fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            count: 0,
            first: None,
            last: None,
            bins: Default::default(),
            gaps: 0,
            longest_gap: 0.0,
            duplicates: 0,
            back_steps: 0,
            previous: None,
        }
    }

    /// One message at `t` carrying `value` (a count; 0 where none).
    pub(super) fn push(&mut self, t: Stamp, value: i64, origin: Stamp) {
        self.count += 1;
        self.first.get_or_insert(t);
        self.last = Some(self.last.map_or(t, |l| l.max(t)));
        *self
            .bins
            .entry(t.seconds_since(origin).floor() as i64)
            .or_default() += 1;
        if let Some((pt, pv)) = self.previous {
            let dt = t.seconds_since(pt);
            if dt < 0.0 {
                self.back_steps += 1;
            } else if dt == 0.0 && value == pv {
                self.duplicates += 1;
            } else if dt > GAP {
                self.gaps += 1;
                self.longest_gap = self.longest_gap.max(dt);
            }
        }
        self.previous = Some((t, value));
    }

    pub(super) fn rate(&self) -> f64 {
        match (self.first, self.last) {
            (Some(a), Some(b)) if b > a => (self.count - 1) as f64 / b.seconds_since(a),
            _ => 0.0,
        }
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
