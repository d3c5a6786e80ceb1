//! Ground truth and the error of an estimate against it: one trajectory
//! type and one comparison, shared by odometry against a truth, the
//! report, the demo, the simulator's tests and the calibrations.

use crate::Pose2;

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

    /// The pose a fraction `w` of the way from row `i` to row `j`: the
    /// positions linearly, the heading the short way round (0 without
    /// headings). The one interpolation of a truth (with stamps: io's
    /// `Truth::pose_at`).
    pub fn pose_between(&self, i: usize, j: usize, w: f64) -> Pose2 {
        let lerp = |v: &[f64]| v[i] + w * (v[j] - v[i]);
        let theta = self
            .theta
            .as_ref()
            .map_or(0.0, |th| th[i] + w * crate::wrap_angle(th[j] - th[i]));
        Pose2::new(lerp(&self.x), lerp(&self.y), theta)
    }

    /// Position at `t`, interpolated, or `None` outside the track.
    pub fn position(&self, t: f64) -> Option<(f64, f64)> {
        let (i, w) = self.bracket(t)?;
        let p = self.pose_between(i - 1, i, w);
        Some((p.x, p.y))
    }

    /// Heading at `t`: interpolated the short way round when given.
    pub fn heading(&self, t: f64) -> Option<f64> {
        self.theta.as_ref()?;
        let (i, w) = self.bracket(t)?;
        Some(self.pose_between(i - 1, i, w).theta)
    }

    /// Time span, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((*self.t.first()?, *self.t.last()?))
    }
}

/// One error, estimate by estimate: its last value, RMS and largest.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tally {
    n: u64,
    sum_sq: f64,
    max: f64,
    last: f64,
}

impl Default for Tally {
    fn default() -> Self {
        Self {
            n: 0,
            sum_sq: 0.0,
            max: 0.0,
            last: f64::NAN,
        }
    }
}

impl Tally {
    #[inline]
    fn push(&mut self, e: f64) {
        self.n += 1;
        self.sum_sq += e * e;
        self.max = self.max.max(e);
        self.last = e;
    }

    /// (final, RMS, max): with none, the final and RMS NaN, the largest 0.
    fn get(&self) -> (f64, f64, f64) {
        let rms = if self.n > 0 {
            (self.sum_sq / self.n as f64).sqrt()
        } else {
            f64::NAN
        };
        (self.last, rms, self.max)
    }
}

/// A truth whose travel disagrees with the wheels' by far more than any
/// slip or calibration error explains: in other units, or of another run
/// (MODEL.md §9.2).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{}", scale_verdict(*truth, *wheels))]
pub struct TruthScale {
    /// How far the truth travels, in its units.
    pub truth: f64,
    /// How far the wheels travel over the same time, m.
    pub wheels: f64,
}

/// The least the wheels must travel for a truth's units to be judged, m.
pub const SCALE_JUDGED_FROM: f64 = 0.5;

/// Refuses a truth that travels `truth` (its units) while the wheels travel
/// `wheels` m, unless the ratio lies within 0.2…5 (heavy slip, a
/// calibration far off); below [`SCALE_JUDGED_FROM`] m of the wheels' it
/// cannot be told.
pub fn check_scale(truth: f64, wheels: f64) -> Result<(), TruthScale> {
    let ratio = truth / wheels;
    // (NaN travel cannot be judged either.)
    if wheels.partial_cmp(&SCALE_JUDGED_FROM) != Some(std::cmp::Ordering::Greater)
        || (0.2..=5.0).contains(&ratio)
    {
        return Ok(());
    }
    Err(TruthScale { truth, wheels })
}

/// What a truth travelling `truth` while the wheels travel `wheels` m most
/// likely is: the unit whose metre it is within a factor 2.2 of.
fn scale_verdict(truth: f64, wheels: f64) -> String {
    use crate::Shown;
    // Four significant digits.
    let sig = |x: f64| {
        if x == 0.0 || !x.is_finite() {
            return x;
        }
        let p = 10f64.powi(3 - x.abs().log10().floor() as i32);
        (x * p).round() / p
    };
    let ratio = truth / wheels;
    let seen = format!(
        "the truth travels {} while the wheels travel {} m ({} times as far)",
        Shown(sig(truth)),
        Shown(sig(wheels)),
        Shown(sig(ratio))
    );
    // The nearest unit, within a factor 2.8 (slip and a truth that covers
    // part of the run move the ratio).
    let off = |per_m: f64| (ratio / per_m).log10().abs();
    let unit = [
        (1000.0, "millimetres"),
        (100.0, "centimetres"),
        (39.37, "inches"),
    ]
    .into_iter()
    .filter(|&(per_m, _)| off(per_m) < 0.45)
    .min_by(|a, b| off(a.0).total_cmp(&off(b.0)));
    match unit {
        Some((_, unit)) => {
            format!("{seen}: its positions are most likely in {unit}; give them in metres")
        }
        None if ratio < 1.0 => format!(
            "{seen}: the truth hardly moves — a truth of another run or clock, or a marker not on the robot"
        ),
        None => format!("{seen}: the truth's positions are not in metres, or of another run"),
    }
}

/// The error of estimates against a truth, estimate by estimate: position
/// and, where the truth has one, heading, and how far each travels. The
/// one comparison behind `odometry --truth`, the report and the demo.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Errors {
    position: Tally,
    heading: Option<Tally>,
    /// The estimate's and the truth's travel in chords of at least
    /// [`CHORD`] s (a truth's jitter would add up over every sample), and
    /// where the current chord starts: time, estimate, truth.
    travel: (f64, f64),
    last: Option<Chord>,
}

/// Where a chord of travel starts: time, the estimate's position, the
/// truth's.
type Chord = (f64, (f64, f64), (f64, f64));

/// The shortest time a chord of travel spans, s.
const CHORD: f64 = 0.25;

impl Errors {
    /// Counts one estimate `d` m from the truth.
    #[inline]
    pub fn push(&mut self, d: f64) {
        self.position.push(d);
    }

    /// Counts one estimate `d` m from the truth and `dtheta` rad off its
    /// heading (either way round: its absolute value, wrapped to ±π).
    #[inline]
    pub fn push_pose(&mut self, d: f64, dtheta: f64) {
        self.position.push(d);
        self.heading
            .get_or_insert_with(Tally::default)
            .push(crate::wrap_angle(dtheta).abs());
    }

    /// Counts how far the estimate (at `estimate`) and the truth (at
    /// `truth`) have moved by time `t` s, in chords of at least 0.25 s.
    #[inline]
    pub fn travel(&mut self, t: f64, estimate: (f64, f64), truth: (f64, f64)) {
        match self.last {
            Some((t0, e, r)) if t - t0 >= CHORD => {
                self.travel.0 += (estimate.0 - e.0).hypot(estimate.1 - e.1);
                self.travel.1 += (truth.0 - r.0).hypot(truth.1 - r.1);
                self.last = Some((t, estimate, truth));
            }
            Some(_) => {}
            None => self.last = Some((t, estimate, truth)),
        }
    }

    /// Refuses a truth whose travel over the compared instants is far from
    /// the estimate's ([`check_scale`]).
    pub fn check_scale(&self) -> Result<(), TruthScale> {
        check_scale(self.travel.1, self.travel.0)
    }

    /// What they add up to (with none compared: the final and RMS errors
    /// NaN, the largest 0).
    pub fn summary(&self) -> ErrorSummary {
        let (final_error, rms_error, max_error) = self.position.get();
        ErrorSummary {
            compared: self.position.n,
            final_error,
            rms_error,
            max_error,
            heading: self.heading.map(|h| {
                let (final_error, rms_error, max_error) = h.get();
                HeadingError {
                    final_error,
                    rms_error,
                    max_error,
                }
            }),
        }
    }
}

/// The heading error of estimates against a truth with headings, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingError {
    /// Of the last compared estimate.
    pub final_error: f64,
    /// RMS.
    pub rms_error: f64,
    /// Largest.
    pub max_error: f64,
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
    /// The heading error, where the truth has headings.
    pub heading: Option<HeadingError>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_truth_in_millimetres_centimetres_or_inches_is_told_from_its_travel() {
        assert!(check_scale(1.9, 2.0).is_ok() && check_scale(0.5, 2.0).is_ok());
        // Too little travel to judge.
        assert!(check_scale(400.0, 0.4).is_ok());
        for (truth, unit) in [
            (2000.0, "millimetres"),
            (1100.0, "millimetres"),
            (200.0, "centimetres"),
            (78.7, "inches"),
            (820.0, "millimetres"),
            (0.01, "hardly moves"),
            (20.0, "not in metres"),
        ] {
            let e = check_scale(truth, 2.0).unwrap_err().to_string();
            assert!(e.contains(unit), "{truth}: {e}");
        }
        let e = check_scale(2000.0, 2.0).unwrap_err().to_string();
        assert!(
            e.starts_with("the truth travels 2000 while the wheels travel 2 m (1000 times as far)"),
            "{e}"
        );
        // Travel between compared instants: 3-4-5 steps.
        let mut errs = Errors::default();
        errs.travel(0.0, (0.0, 0.0), (0.0, 0.0));
        // (Within a chord: not counted on its own.)
        errs.travel(0.1, (9.0, 9.0), (9.0, 9.0));
        errs.travel(0.3, (0.3, 0.4), (300.0, 400.0));
        errs.travel(0.6, (0.6, 0.8), (600.0, 800.0));
        let e = errs.check_scale().unwrap_err();
        assert_eq!((e.truth, e.wheels), (1000.0, 1.0));
    }

    #[test]
    fn errors_add_up_to_the_final_rms_and_largest_position_and_heading() {
        let mut e = Errors::default();
        assert!(e.summary().final_error.is_nan() && e.summary().heading.is_none());
        // 3 and 4 m off: RMS √12.5; headings 0.1 and −0.3 rad off (−0.3 is
        // 0.3 the other way), and 2π + 0.1 is 0.1.
        e.push_pose(3.0, 0.1);
        e.push_pose(4.0, -0.3);
        let s = e.summary();
        assert_eq!((s.compared, s.final_error, s.max_error), (2, 4.0, 4.0));
        assert!((s.rms_error - 12.5f64.sqrt()).abs() < 1e-15);
        let h = s.heading.unwrap();
        assert!((h.final_error - 0.3).abs() < 1e-15 && (h.max_error - 0.3).abs() < 1e-15);
        assert!((h.rms_error - 0.05f64.sqrt()).abs() < 1e-15);
        let mut w = Errors::default();
        w.push_pose(0.0, std::f64::consts::TAU + 0.1);
        assert!((w.summary().heading.unwrap().final_error - 0.1).abs() < 1e-12);
        // Positions alone: no heading error.
        let mut p = Errors::default();
        p.push(1.0);
        assert!(p.summary().heading.is_none());
    }
}
