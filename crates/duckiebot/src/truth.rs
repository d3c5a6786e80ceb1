//! Ground truth and the error of an estimate against it: one trajectory
//! type and one comparison, shared by odometry against a truth, the
//! report, the demo, the simulator's tests and the calibrations.

/// A ground-truth trajectory in seconds from the run's origin: positions,
/// heading optional, interpolated between its rows (MODEL.md §9.2).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// s, increasing.
    pub t: Vec<f64>,
    /// m.
    pub x: Vec<f64>,
    /// m.
    pub y: Vec<f64>,
    /// rad (any wrapping), when the source gives it.
    pub theta: Option<Vec<f64>>,
}

impl Trajectory {
    /// The simulator's truth as a track (heading included if `heading`).
    pub fn from_samples(samples: &[crate::TruthSample], heading: bool) -> Self {
        Self {
            t: samples.iter().map(|x| x.t).collect(),
            x: samples.iter().map(|x| x.pose.x).collect(),
            y: samples.iter().map(|x| x.pose.y).collect(),
            theta: heading.then(|| {
                samples
                    .iter()
                    .map(|x| crate::wrap_angle(x.pose.theta))
                    .collect()
            }),
        }
    }

    /// The rows around `t` and the weight of the later one, or `None`
    /// outside the track.
    fn bracket(&self, t: f64) -> Option<(usize, f64)> {
        let n = self.t.len();
        if n < 2 || t < self.t[0] || t > self.t[n - 1] {
            return None;
        }
        let i = self.t.partition_point(|&x| x <= t).clamp(1, n - 1);
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        Some((i, if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 }))
    }

    /// Position at `t`, interpolated, or `None` outside the track.
    pub fn position(&self, t: f64) -> Option<(f64, f64)> {
        let (i, w) = self.bracket(t)?;
        let lerp = |v: &[f64]| v[i - 1] + w * (v[i] - v[i - 1]);
        Some((lerp(&self.x), lerp(&self.y)))
    }

    /// Heading at `t`: interpolated the short way round when given.
    pub fn heading(&self, t: f64) -> Option<f64> {
        let th = self.theta.as_ref()?;
        let (i, w) = self.bracket(t)?;
        Some(th[i - 1] + w * crate::wrap_angle(th[i] - th[i - 1]))
    }

    /// Time span, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((*self.t.first()?, *self.t.last()?))
    }
}

/// The position error of estimates against a truth, estimate by estimate:
/// the one comparison behind `odometry --truth`, the report and the demo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Errors {
    n: u64,
    sum_sq: f64,
    max: f64,
    last: f64,
}

impl Default for Errors {
    fn default() -> Self {
        Self {
            n: 0,
            sum_sq: 0.0,
            max: 0.0,
            last: f64::NAN,
        }
    }
}

impl Errors {
    /// Counts one estimate `d` m from the truth.
    #[inline]
    pub fn push(&mut self, d: f64) {
        self.n += 1;
        self.sum_sq += d * d;
        self.max = self.max.max(d);
        self.last = d;
    }

    /// What they add up to (with none compared: the final and RMS errors
    /// NaN, the largest 0).
    pub fn summary(&self) -> ErrorSummary {
        ErrorSummary {
            compared: self.n,
            final_error: self.last,
            rms_error: if self.n > 0 {
                (self.sum_sq / self.n as f64).sqrt()
            } else {
                f64::NAN
            },
            max_error: self.max,
        }
    }
}

/// Position error of an estimate against the truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    /// Estimates compared (those inside the truth's time span).
    pub compared: u64,
    /// Error of the last compared estimate, m.
    pub final_error: f64,
    /// RMS over the compared estimates, m.
    pub rms_error: f64,
    /// Largest, m.
    pub max_error: f64,
}
