//! Calibration: the robot's real wheel radii, baseline, gain and trim from
//! experiments and logs (MODEL.md §9), each with an honest uncertainty.
//!
//! One module per method, one result type ([`Calibration`]):
//! - [`two_step`]: a straight run of measured length and a spin of measured
//!   angle → R (or R_l, R_r) and L;
//! - [`least_squares`]: encoder log + ground truth → R_l, R_r, L (and the
//!   clock offset between the logs), window by window (Antonelli et al.);
//! - [`umbmark`]: UMBmark return errors → E_d, E_b and corrected R_l, R_r, L;
//! - [`gain_trim`]: Duckietown's straight-run procedure → gain and trim;
//! - [`gyro`]: wheels + gyro → the gyro's bias, scale and sign, or the
//!   baseline from the gyro's turn.

pub mod gain_trim;
pub mod gyro;
pub mod least_squares;
pub mod motor;
pub mod two_step;
pub mod umbmark;

use crate::encoder::Wheel;
use crate::integrate::PoseStep;
use crate::odometry::{EventOdometry, Odometry, OdometryError, Pairing};
use crate::options::{Explain, OptionError, Remedy};
use crate::params::RobotParams;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::TAU;

/// A quantity a calibration estimates; its name (`wheel_radius_left`,
/// `baseline`, `time_offset`, …) is its key in reports and JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Param {
    /// R_l, m.
    WheelRadiusLeft,
    /// R_r, m.
    WheelRadiusRight,
    /// 2L, m.
    Baseline,
    /// R_r/R_l.
    WheelRatio,
    /// The tracked point's offset from the axle midpoint, forward, m.
    MarkerX,
    /// The tracked point's offset from the axle midpoint, left, m.
    MarkerY,
    /// Truth clock − encoder clock, s.
    TimeOffset,
    /// UMBmark's wheel-diameter ratio error E_d.
    Ed,
    /// UMBmark's baseline error E_b.
    Eb,
    /// Duckietown's gain.
    Gain,
    /// Duckietown's trim.
    Trim,
    /// Steady wheel speed per unit of command (rad/s per duty or per V).
    Slope,
    /// Steady wheel speed at zero command, rad/s.
    Intercept,
    /// The motor's time constant, s.
    TimeConstant,
    /// The smallest command that turns the wheel.
    DeadBand,
    /// R_a, Ω.
    ArmatureResistance,
    /// K_b, V·s/rad.
    BackEmf,
    /// The motor's dead zone V₀, V.
    DeadZone,
    /// b, N·m·s/rad.
    Friction,
    /// J, kg·m².
    ShaftInertia,
    /// The gyro's bias b, rad/s.
    GyroBias,
    /// The gyro's scale error s.
    GyroScaleError,
}

/// Every [`Param`].
pub const PARAMS: [Param; 22] = [
    Param::WheelRadiusLeft,
    Param::WheelRadiusRight,
    Param::Baseline,
    Param::WheelRatio,
    Param::MarkerX,
    Param::MarkerY,
    Param::TimeOffset,
    Param::Ed,
    Param::Eb,
    Param::Gain,
    Param::Trim,
    Param::Slope,
    Param::Intercept,
    Param::TimeConstant,
    Param::DeadBand,
    Param::ArmatureResistance,
    Param::BackEmf,
    Param::DeadZone,
    Param::Friction,
    Param::ShaftInertia,
    Param::GyroBias,
    Param::GyroScaleError,
];

crate::choice!(Param, "parameter", PARAMS, [
    WheelRadiusLeft => "wheel_radius_left",
    WheelRadiusRight => "wheel_radius_right",
    Baseline => "baseline",
    WheelRatio => "wheel_ratio",
    MarkerX => "marker_x",
    MarkerY => "marker_y",
    TimeOffset => "time_offset",
    Ed => "e_d",
    Eb => "e_b",
    Gain => "gain",
    Trim => "trim",
    Slope => "slope",
    Intercept => "intercept",
    TimeConstant => "time_constant",
    DeadBand => "dead_band",
    ArmatureResistance => "armature_resistance",
    BackEmf => "back_emf",
    DeadZone => "dead_zone",
    Friction => "friction",
    ShaftInertia => "shaft_inertia",
    GyroBias => "gyro_bias",
    GyroScaleError => "gyro_scale_error",
]);

/// One estimated quantity, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// What is estimated.
    pub param: Param,
    /// The value.
    pub value: f64,
    /// Its standard error, where the method gives one.
    pub stderr: Option<f64>,
    /// Unit, for reports.
    pub unit: &'static str,
}

/// What a calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The method's name.
    pub method: &'static str,
    /// The estimates, in the order reports list them.
    pub estimates: Vec<Estimate>,
    /// The robot with the estimates applied (loadable as `--robot`).
    pub params: RobotParams,
    /// The method's residual error with the parameters before and after
    /// (`residual_unit` says what it measures).
    pub residual: Option<(f64, f64)>,
    /// What the residual is.
    pub residual_unit: &'static str,
    /// Remarks: data set aside and why, weak observability.
    pub notes: Vec<String>,
    /// The stretches of the log the fit set aside (slip), where the method
    /// sets any aside.
    pub set_aside: Vec<least_squares::SetAside>,
}

/// A calibration as one document (docs/RESULTS.md): what `duckiebot
/// calibrate --json` prints and the Python package's calibrations return.
/// `method`; `estimates` {key: {value, stderr, unit}}; `residual`
/// {before, after, unit} or null; `notes`; `set_aside` [{start, end,
/// windows, extra_turn, slip}]; `robot`, the calibrated robot's
/// parameters.
impl serde::Serialize for Calibration {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        #[derive(serde::Serialize)]
        struct One {
            value: f64,
            stderr: Option<f64>,
            unit: &'static str,
        }
        #[derive(serde::Serialize)]
        struct Residual {
            before: f64,
            after: f64,
            unit: &'static str,
        }
        #[derive(serde::Serialize)]
        struct Aside {
            start: f64,
            end: f64,
            windows: usize,
            extra_turn: f64,
            slip: bool,
        }
        struct Estimates<'a>(&'a [Estimate]);
        impl serde::Serialize for Estimates<'_> {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                let mut m = s.serialize_map(Some(self.0.len()))?;
                for e in self.0 {
                    m.serialize_entry(
                        e.key(),
                        &One {
                            value: e.value,
                            stderr: e.stderr,
                            unit: e.unit,
                        },
                    )?;
                }
                m.end()
            }
        }
        let mut m = s.serialize_map(Some(6))?;
        m.serialize_entry("method", self.method)?;
        m.serialize_entry("estimates", &Estimates(&self.estimates))?;
        m.serialize_entry(
            "residual",
            &self.residual.map(|(before, after)| Residual {
                before,
                after,
                unit: self.residual_unit,
            }),
        )?;
        m.serialize_entry("notes", &self.notes)?;
        let aside: Vec<Aside> = self
            .set_aside
            .iter()
            .map(|a| Aside {
                start: a.t0,
                end: a.t1,
                windows: a.windows,
                extra_turn: a.turn,
                slip: a.is_slip(),
            })
            .collect();
        m.serialize_entry("set_aside", &aside)?;
        m.serialize_entry("robot", &self.params)?;
        m.end()
    }
}

impl Estimate {
    /// The estimate's key in reports and JSON (`wheel_radius_left`, …).
    pub fn key(&self) -> &'static str {
        self.param.name()
    }
}

impl Calibration {
    /// The estimate of `param`, if the method gives one.
    pub fn get(&self, param: Param) -> Option<&Estimate> {
        self.estimates.iter().find(|e| e.param == param)
    }

    /// Duckietown's kinematics calibration for the result (MODEL.md §8):
    /// the calibrated robot's duty mapping, which every method that
    /// estimates the geometry makes whole ([`RobotParams::whole_kinematics`]).
    pub fn duckietown_map(&self) -> crate::DutyCycleMap {
        self.params.kinematics
    }
}

/// A likely cause of an implausible estimate: the ratio that brings it back,
/// what it says, and what to check.
pub(crate) type Cause = (f64, &'static str, &'static [Remedy]);

/// Refuses an estimate outside `nominal`·[1/`factor`, `factor`] (or
/// with the wrong sign), naming the likely cause: the first of `causes`
/// whose ratio brings the estimate back into that range (a distance given
/// in centimetres makes a radius 100 times too large, an angle in degrees
/// a baseline 57 times too small, …).
pub(crate) fn plausible(
    what: &'static str,
    value: f64,
    nominal: f64,
    factor: f64,
    causes: &[Cause],
) -> Result<(), CalibrationError> {
    let (low, high) = (nominal.min(nominal / factor), nominal.max(nominal * factor));
    if value.is_finite() && (low..=high).contains(&value) {
        return Ok(());
    }
    let (why, remedies) = causes
        .iter()
        .find(|(r, ..)| (low..=high).contains(&(value / r)))
        .map(|(_, why, remedies)| (*why, *remedies))
        .unwrap_or(if value / nominal < 0.0 {
            (
                "it has the wrong sign: check the signs of the measurements and of the log's columns",
                &[],
            )
        } else {
            (
                "far from the nominal robot: check the measurements, their units, and that the logs are of this run",
                &[],
            )
        });
    Err(CalibrationError::Implausible {
        what,
        value,
        low,
        high,
        why,
        remedies,
    })
}

/// The result must be a robot `--robot` accepts.
pub(crate) fn loadable(params: &RobotParams) -> Result<(), CalibrationError> {
    params.validate().map_err(CalibrationError::NotARobot)
}

/// Why a calibration could not give an answer. Its `Display` is
/// [`Explain::explain`] with the options' plain names; a front-end words
/// the remedies with its own.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum CalibrationError {
    /// The data cannot pin this parameter down.
    Unobservable {
        /// The parameter.
        what: &'static str,
        /// What is missing.
        why: String,
        /// What to do.
        remedies: Vec<Remedy>,
    },
    /// Not enough data.
    TooFew {
        /// What was counted.
        what: &'static str,
        /// How many there were.
        got: usize,
        /// How many are needed.
        needed: usize,
    },
    /// The two logs do not overlap in time. Times are seconds from the
    /// encoder log's first stamp: one time base for both.
    NoOverlap {
        /// The clock offset applied (truth − encoders), s.
        offset: f64,
        /// Truth span, s.
        truth_start: f64,
        /// s.
        truth_end: f64,
        /// Encoder span, s.
        log_start: f64,
        /// s.
        log_end: f64,
        /// A suggestion.
        hint: &'static str,
        /// What to do.
        remedies: &'static [Remedy],
    },
    /// An estimate outside what a Duckiebot can be.
    Implausible {
        /// The parameter.
        what: &'static str,
        /// The estimate.
        value: f64,
        /// Plausible range.
        low: f64,
        /// Plausible range.
        high: f64,
        /// Likely cause.
        why: &'static str,
        /// What to check.
        remedies: &'static [Remedy],
    },
    /// An option given a value it does not take.
    Option(OptionError),
    /// Measurements that contradict each other or the method (a drift
    /// wider than the run, a length that looks like centimetres).
    Inconsistent {
        /// What is wrong.
        why: String,
        /// What to do.
        remedies: Vec<Remedy>,
    },
    /// More work than one calibration does.
    TooMuchWork {
        /// What would be done.
        why: String,
        /// What to do.
        remedies: Vec<Remedy>,
    },
    /// The truth travels far more or less than the wheels: in other units,
    /// or of another run.
    TruthScale {
        /// How far apart.
        scale: crate::truth::TruthScale,
        /// The truth's source as the user knows it (its file), when the
        /// caller knows it ([`CalibrationError::naming_truth`]).
        truth: String,
    },
    /// The result is not a valid robot.
    NotARobot(crate::ParamError),
    /// The encoder log itself was refused.
    Log(OdometryError),
}

impl CalibrationError {
    /// The error with the truth named `name` where it is the truth's fault.
    pub fn naming_truth(self, name: &str) -> Self {
        match self {
            CalibrationError::TruthScale { scale, .. } => CalibrationError::TruthScale {
                scale,
                truth: name.to_owned(),
            },
            other => other,
        }
    }

    /// [`CalibrationError::Inconsistent`] with these remedies.
    pub fn inconsistent(why: impl Into<String>, remedies: &[Remedy]) -> Self {
        Self::Inconsistent {
            why: why.into(),
            remedies: remedies.to_vec(),
        }
    }
}

impl Explain for CalibrationError {
    fn facts(&self) -> String {
        use CalibrationError as E;
        match self {
            E::Unobservable { what, why, .. } => {
                format!("{what} cannot be estimated from this data: {why}")
            }
            E::TooFew { what, got, needed } => {
                format!("too few {what}: {got}, need at least {needed}")
            }
            E::NoOverlap {
                offset,
                truth_start,
                truth_end,
                log_start,
                log_end,
                hint,
                ..
            } => {
                let miss = if truth_start > log_end {
                    truth_start - log_end
                } else {
                    log_start - truth_end
                };
                let shift = if *offset == 0.0 {
                    String::new()
                } else {
                    format!(", after the clock offset of {} s", crate::Shown(*offset))
                };
                format!(
                    "the ground truth ({truth_start:.3} s to {truth_end:.3} s{shift}) does not overlap the encoder log ({log_start:.3} s to {log_end:.3} s), both counted from the log's first stamp: they miss by {miss:.3} s{hint}"
                )
            }
            E::Implausible {
                what,
                value,
                low,
                high,
                why,
                ..
            } => format!(
                "the estimate of {what} ({value:.5}) is not plausible (expected {low:.4}–{high:.4}): {why}"
            ),
            E::Option(e) => e.facts(),
            E::Inconsistent { why, .. } | E::TooMuchWork { why, .. } => why.clone(),
            E::TruthScale { scale, truth } if truth.is_empty() => scale.to_string(),
            E::TruthScale { scale, truth } => format!("{truth}: {scale}"),
            E::NotARobot(e) => format!("the result is not a valid robot: {e}"),
            E::Log(e) => e.to_string(),
        }
    }
    fn remedies(&self) -> &[Remedy] {
        match self {
            CalibrationError::Implausible { remedies, .. }
            | CalibrationError::NoOverlap { remedies, .. } => remedies,
            CalibrationError::Inconsistent { remedies, .. }
            | CalibrationError::TooMuchWork { remedies, .. }
            | CalibrationError::Unobservable { remedies, .. } => remedies,
            _ => &[],
        }
    }
    fn option(&self) -> Option<&OptionError> {
        match self {
            CalibrationError::Option(e) => Some(e),
            _ => None,
        }
    }
}

impl std::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.explain(&crate::Plain))
    }
}

impl std::error::Error for CalibrationError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            CalibrationError::Log(e) => Some(e),
            CalibrationError::Option(e) => Some(e),
            CalibrationError::NotARobot(e) => Some(e),
            _ => None,
        }
    }
}

impl From<OdometryError> for CalibrationError {
    fn from(e: OdometryError) -> Self {
        CalibrationError::Log(e)
    }
}

impl From<OptionError> for CalibrationError {
    fn from(e: OptionError) -> Self {
        CalibrationError::Option(e)
    }
}

/// Both wheels' cumulative angles at common instants, rad, from an encoder
/// log (events paired by interpolation as odometry does).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WheelAngles {
    /// s, non-decreasing.
    pub t: Vec<f64>,
    /// φ_l, rad, from 0.
    pub left: Vec<f64>,
    /// φ_r, rad, from 0.
    pub right: Vec<f64>,
}

impl WheelAngles {
    /// From separate wheel events `(t, wheel, raw count)`; a refused event
    /// comes back with its index.
    pub fn from_events(
        params: &RobotParams,
        events: impl IntoIterator<Item = (f64, Wheel, i64)>,
    ) -> Result<Self, (usize, OdometryError)> {
        let odo = EventOdometry::new(
            Odometry::new(params, PoseStep::Exact)
                .with_max_wheel_speed(crate::odometry::MAX_WHEEL_SPEED),
            Pairing::Interpolate,
            params.counter_bits,
            0.5,
        );
        let alpha = TAU / f64::from(params.ticks_per_revolution);
        let mut out = Self::default();
        for c in odo.paired_counts(events) {
            let c = c.map_err(|r| (r.index, r.reason))?;
            out.t.push(c.t);
            out.left.push(c.left * alpha);
            out.right.push(c.right * alpha);
        }
        Ok(out)
    }

    /// From paired cumulative counts `(t, left, right)`; a refused sample
    /// comes back with its index.
    pub fn from_paired(
        params: &RobotParams,
        samples: impl IntoIterator<Item = (f64, i64, i64)>,
    ) -> Result<Self, (usize, OdometryError)> {
        let alpha = TAU / f64::from(params.ticks_per_revolution);
        let speed = crate::odometry::SpeedCheck {
            alpha,
            limit: crate::odometry::MAX_WHEEL_SPEED,
        };
        let mut u = [crate::encoder::CounterUnwrapper::new(params.counter_bits); 2];
        let mut out = Self::default();
        // The previous sample: time and unwrapped counts.
        let mut previous: Option<(f64, [i64; 2])> = None;
        for (i, (t, l, r)) in samples.into_iter().enumerate() {
            if !t.is_finite() {
                return Err((i, OdometryError::NonFiniteTime { t }));
            }
            if let Some((p, _)) = previous.filter(|&(p, _)| t < p) {
                return Err((i, OdometryError::TimeWentBackwards { t, previous: p }));
            }
            let mut counts = [0i64; 2];
            for (k, (wheel, raw)) in [(Wheel::Left, l), (Wheel::Right, r)]
                .into_iter()
                .enumerate()
            {
                u[k].check(raw)
                    .map_err(|source| (i, OdometryError::Count { wheel, source }))?;
                counts[k] = u[k].peek(raw);
                if let Some((t0, before)) = previous {
                    speed
                        .check(wheel, counts[k] - before[k], t - t0)
                        .map_err(|e| (i, e))?;
                }
            }
            u[0].push_checked(l);
            u[1].push_checked(r);
            previous = Some((t, counts));
            out.t.push(t);
            out.left.push(counts[0] as f64 * alpha);
            out.right.push(counts[1] as f64 * alpha);
        }
        Ok(out)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Angles (left, right) at time `t`, interpolated, clamped to the ends.
    pub fn at(&self, t: f64) -> (f64, f64) {
        let n = self.t.len();
        if n == 0 {
            return (0.0, 0.0);
        }
        let i = self.t.partition_point(|&x| x <= t);
        if i == 0 {
            return (self.left[0], self.right[0]);
        }
        if i >= n {
            return (self.left[n - 1], self.right[n - 1]);
        }
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let w = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        (
            self.left[i - 1] + w * (self.left[i] - self.left[i - 1]),
            self.right[i - 1] + w * (self.right[i] - self.right[i - 1]),
        )
    }

    /// Total change of each wheel's angle, rad.
    pub fn span(&self) -> (f64, f64) {
        match (
            self.left.first(),
            self.left.last(),
            self.right.first(),
            self.right.last(),
        ) {
            (Some(l0), Some(l1), Some(r0), Some(r1)) => (l1 - l0, r1 - r0),
            _ => (0.0, 0.0),
        }
    }
}

/// Ordinary least squares A x ≈ b: the solution, its covariance
/// σ²(AᵀA)⁻¹ with σ² = RSS/(n − p), and the residuals. `None` when A is
/// rank-deficient (condition number above 1e10).
pub(crate) fn least_squares(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>, DVector<f64>)> {
    let (n, p) = a.shape();
    if n < p {
        return None;
    }
    let svd = a.clone().svd(true, true);
    let s = &svd.singular_values;
    let (smax, smin) = (s.max(), s.min());
    if smin.is_nan() || smin <= 0.0 || smax / smin > 1e10 {
        return None;
    }
    let x = svd.solve(b, 0.0).ok()?;
    let r = b - a * &x;
    let dof = (n - p).max(1) as f64;
    let sigma2 = r.norm_squared() / dof;
    let ata = a.transpose() * a;
    let cov = ata.try_inverse()? * sigma2;
    Some((x, cov, r))
}

/// Median absolute deviation scaled to a normal σ (×1.4826).
pub(crate) fn robust_sigma(r: &[f64]) -> f64 {
    let mut abs: Vec<f64> = r.iter().map(|v| v.abs()).collect();
    abs.sort_by(f64::total_cmp);
    if abs.is_empty() {
        return 0.0;
    }
    1.4826 * abs[abs.len() / 2]
}
