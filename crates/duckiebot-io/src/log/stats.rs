//! One stream's timing, message by message: the one type behind `logs
//! info` (each topic's count, span and longest step) and the report's
//! table (rate, gaps, duplicates, back-steps), MODEL.md §4, §11.

use crate::time::Stamp;

/// A gap: longer than this between two messages of one stream, s.
pub const GAP: f64 = 0.25;

/// A stream's messages counted as they come.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StreamStats {
    /// Messages.
    pub count: u64,
    /// The earliest and latest stamps.
    pub span: Option<(Stamp, Stamp)>,
    /// The longest step forward between two messages in their order, s:
    /// the stream's longest gap, one figure for `logs info` and the report.
    pub longest_step: f64,
    /// Steps longer than [`GAP`].
    pub gaps: u64,
    /// Messages stamped as the one before with its value (sent twice).
    pub duplicates: u64,
    /// Messages stamped earlier than the one before.
    pub back_steps: u64,
    previous: Option<(Stamp, Option<i64>)>,
}

impl StreamStats {
    /// One message at `t`, carrying `value` when it has one that tells a
    /// duplicate from a new message at the same stamp (an encoder's count).
    #[inline]
    pub fn push(&mut self, t: Stamp, value: Option<i64>) {
        self.count += 1;
        self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        if let Some((pt, pv)) = self.previous {
            let dt = t.seconds_since(pt);
            if dt < 0.0 {
                self.back_steps += 1;
            } else {
                self.longest_step = self.longest_step.max(dt);
                if dt == 0.0 && value.is_some() && value == pv {
                    self.duplicates += 1;
                } else if dt > GAP {
                    self.gaps += 1;
                }
            }
        }
        self.previous = Some((t, value));
    }

    /// Messages per second over the span (0 for fewer than two).
    pub fn rate(&self) -> f64 {
        match self.span {
            Some((a, b)) if b > a => (self.count - 1) as f64 / b.seconds_since(a),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(s: f64) -> Stamp {
        Stamp::from_secs_f64(s).unwrap()
    }

    #[test]
    fn a_stream_counts_its_steps_gaps_duplicates_and_back_steps() {
        let mut s = StreamStats::default();
        for (t, v) in [
            (0.0, 1),
            (0.1, 2),
            (0.1, 2),
            (0.1, 3),
            (0.6, 4),
            (0.5, 5),
            (1.0, 6),
        ] {
            s.push(at(t), Some(v));
        }
        assert_eq!(s.count, 7);
        assert_eq!(s.span, Some((at(0.0), at(1.0))));
        // (0.6 → 0.5 steps back; 0.5 → 1.0 is a gap from the message before.)
        assert_eq!((s.duplicates, s.back_steps, s.gaps), (1, 1, 2));
        assert_eq!(s.longest_step, 0.5);
        assert_eq!(s.rate(), 6.0);
        // Without values no message is a duplicate.
        let mut s = StreamStats::default();
        s.push(at(0.0), None);
        s.push(at(0.0), None);
        assert_eq!((s.duplicates, s.longest_step, s.rate()), (0, 0.0, 0.0));
    }
}
