//! A run sized before it starts, and the truth rows it keeps.

/// How big a run is, computed before it starts (as reals: a run of 10³⁰⁰
/// steps is refused by its caller, not wrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunPlan {
    /// Time steps.
    pub steps: f64,
    /// Truth samples kept (see [`TruthRate`]), at most one per step, plus
    /// the first and the last.
    pub truth_rows: f64,
    /// Encoder messages of both wheels, one more per wheel for the start.
    pub events: f64,
    /// IMU samples (see [`RunPlan::with_imu`]).
    pub imu_rows: f64,
    duration: f64,
}

impl RunPlan {
    /// A run of `duration` s in steps of `dt` s, keeping `truth_rate` truth
    /// samples per second, each encoder publishing `encoder_rate` times a
    /// second.
    pub fn new(duration: f64, dt: f64, truth_rate: f64, encoder_rate: f64) -> Self {
        let steps = (duration / dt).round();
        Self {
            steps,
            truth_rows: (duration * truth_rate).min(steps) + 2.0,
            events: 2.0 * (duration * encoder_rate + 1.0),
            imu_rows: 0.0,
            duration,
        }
    }

    /// With an IMU sampling `rate` times a second.
    pub fn with_imu(mut self, rate: f64) -> Self {
        self.imu_rows = (self.duration * rate).floor() + 1.0;
        self
    }
}

/// Keeps one truth sample per period: the first step at or past each mark
/// k/rate (within 10⁻⁹ of a period, so that steps that land on a mark by
/// their sum of `dt`s are not a period late), and the last step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRate {
    period: f64,
    next: f64,
}

impl TruthRate {
    /// `rate` samples per second (positive).
    pub fn new(rate: f64) -> Self {
        Self {
            period: 1.0 / rate,
            next: 0.0,
        }
    }

    /// Whether the sample at `t` s is kept; `last` keeps the run's end.
    pub fn keep(&mut self, t: f64, last: bool) -> bool {
        let p = self.period;
        if t >= self.next - 1e-9 * p || last {
            self.next = ((t / p + 1e-6).floor() + 1.0) * p;
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hundred_hertz_of_five_millisecond_steps_keeps_every_other_step() {
        // Steps at 0, 5, 10, … ms summed as floats: marks every 10 ms.
        let mut rate = TruthRate::new(100.0);
        let (mut t, mut kept) = (0.0, Vec::new());
        for i in 0..=200 {
            if rate.keep(t, i == 200) {
                kept.push(i);
            }
            t += 0.005;
        }
        assert_eq!(kept.len(), 101);
        assert!(kept.iter().enumerate().all(|(k, &i)| i == 2 * k));
        // The last step is kept whatever the rate.
        let mut slow = TruthRate::new(0.1);
        assert!(slow.keep(0.0, false) && !slow.keep(1.0, false) && slow.keep(2.0, true));
    }

    #[test]
    fn a_plan_counts_steps_rows_and_events() {
        let p = RunPlan::new(10.0, 0.005, 100.0, 30.0);
        assert_eq!((p.steps, p.truth_rows, p.events), (2000.0, 1002.0, 602.0));
        // More truth rows than steps are not asked for: one per step.
        assert_eq!(RunPlan::new(1.0, 0.1, 1e6, 1.0).truth_rows, 12.0);
    }
}
