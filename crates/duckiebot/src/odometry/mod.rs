//! Dead reckoning from wheel-encoder ticks, with its error covariance
//! (MODEL.md §3, §4, §5).
//!
//! Three layers: [`Odometry`] integrates wheel travel; [`PairedOdometry`]
//! reads cumulative counts of both wheels sampled together; [`EventOdometry`]
//! reads the two wheels' separate event streams, which never share a
//! timestamp on a Duckiebot, and pairs them by interpolation.

use crate::encoder::{CountOutOfRange, CounterUnwrapper, Wheel};
use crate::integrate::{
    HeadingIntegrator, PoseStep, StepMethod, arc_coefficients, arc_series, arc_trig, series_holds,
    with_method,
};
use crate::params::RobotParams;
use crate::pose::Pose2;

mod events;
mod gyro;
mod stream;
pub use events::{
    Drain, Drained, EventOdometry, MAX_PENDING, PAIRINGS, PairedCounts, Pairing, Refused,
};
pub use gyro::{
    CountsToTravel, FUSIONS, FusedSample, Fusion, FusionInput, GyroConfig, GyroOdometry,
    MergeInputs, SlipInterval, SlipIntervals, merge_inputs, wheel_inputs,
};
pub use stream::{TWIST_WINDOW, TwistWindow, compose, grow_unseen};

/// Why a sample was refused. Indices count from 0 in the order pushed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdometryError {
    /// A timestamp that is NaN or infinite.
    #[error("timestamp {t} is not a finite number")]
    NonFiniteTime {
        /// The value read.
        t: f64,
    },
    /// A measured value that is NaN or infinite.
    #[error("{what} {value} is not a finite number")]
    NonFiniteValue {
        /// What was read.
        what: &'static str,
        /// The value read.
        value: f64,
    },
    /// A timestamp earlier than the one before it.
    #[error("timestamp {t} is earlier than the previous one, {previous}")]
    TimeWentBackwards {
        /// The value read.
        t: f64,
        /// The previous timestamp.
        previous: f64,
    },
    /// A count outside the counter's width.
    #[error("{wheel} wheel: {source}")]
    Count {
        /// Which wheel.
        wheel: Wheel,
        /// What was wrong.
        source: CountOutOfRange,
    },
    /// A change of count that would need a wheel speed beyond the limit
    /// (a counter reset, a corrupt message, another robot's log).
    #[error(
        "{wheel} wheel: the count changes by {ticks} ticks in {seconds} s, a wheel speed of {speed:.0} rad/s, beyond the {} rad/s no Duckiebot wheel reaches (a counter reset or a corrupt message?)",
        crate::Shown(*limit)
    )]
    ImplausibleSpeed {
        /// Which wheel.
        wheel: Wheel,
        /// The change of count.
        ticks: i64,
        /// Over this time, s.
        seconds: f64,
        /// |ticks|·2π/N_tot / seconds, rad/s.
        speed: f64,
        /// The limit, rad/s.
        limit: f64,
    },
}

/// The fastest a wheel may turn, by default, before a change of count is
/// refused: 100 rad/s, five times a Duckiebot's top speed (about 19 rad/s:
/// 0.6 m/s on 0.0318 m wheels, MODEL.md §8, §10).
pub const MAX_WHEEL_SPEED: f64 = crate::options::limits::MAX_WHEEL_SPEED;

/// Refuses count changes faster than a wheel turns: |Δn|·α ≤ limit·Δt plus
/// two ticks (a tick can land just either side of a short interval).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpeedCheck {
    /// rad per tick.
    pub(crate) alpha: f64,
    /// rad/s; ∞ when off.
    pub(crate) limit: f64,
}

impl SpeedCheck {
    #[inline(always)]
    pub(crate) fn check(
        &self,
        wheel: Wheel,
        ticks: i64,
        seconds: f64,
    ) -> Result<(), OdometryError> {
        let turned = ticks.unsigned_abs() as f64 * self.alpha;
        // (An infinite limit is off, even over no time at all.)
        if self.limit == f64::INFINITY || turned <= self.limit * seconds + 2.0 * self.alpha {
            return Ok(());
        }
        Err(self.error(wheel, ticks, seconds))
    }

    #[cold]
    fn error(&self, wheel: Wheel, ticks: i64, seconds: f64) -> OdometryError {
        OdometryError::ImplausibleSpeed {
            wheel,
            ticks,
            seconds,
            speed: ticks.unsigned_abs() as f64 * self.alpha / seconds.max(1e-9),
            limit: self.limit,
        }
    }
}

/// 3×3 pose covariance over (x, y, θ): m², m², rad² on the diagonal.
pub type Covariance3 = nalgebra::Matrix3<f64>;

/// Siegwart & Nourbakhsh's error model (MODEL.md §5): each interval's wheel
/// travel has variance Σ_Δ = diag(k_r |d_r|, k_l |d_l|), with k_r, k_l in m²
/// per metre travelled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelNoise {
    /// k_r, m (variance per metre of right-wheel travel).
    pub k_right: f64,
    /// k_l, m.
    pub k_left: f64,
}

impl WheelNoise {
    /// The noise a real floor shows (MODEL.md §5): k = 10⁻⁵ m for both
    /// wheels, what the ROS node assumes unless told.
    pub const FLOOR: WheelNoise = WheelNoise {
        k_right: 1e-5,
        k_left: 1e-5,
    };

    /// Both k within [`Opt::Covariance`](crate::Opt::Covariance)'s range.
    pub fn validate(&self) -> Result<(), crate::OptionError> {
        let r = crate::Opt::Covariance.range().expect("a range");
        if r.contains(self.k_right) && r.contains(self.k_left) {
            Ok(())
        } else {
            Err(self.refused(format!(
                "({}, {})",
                crate::Shown(self.k_right),
                crate::Shown(self.k_left)
            )))
        }
    }

    /// `k_r,k_l` as text (the command line's and the node's form),
    /// validated.
    pub fn parse(text: &str) -> Result<Self, crate::OptionError> {
        let quoted = || format!("'{}'", text.escape_debug());
        let (a, b) = text
            .split_once(',')
            .ok_or_else(|| Self::FLOOR.refused(quoted()))?;
        let number = |s: &str| s.trim().parse::<f64>().ok();
        let (Some(k_right), Some(k_left)) = (number(a), number(b)) else {
            return Err(Self::FLOOR.refused(quoted()));
        };
        let n = WheelNoise { k_right, k_left };
        n.validate().map_err(|_| Self::FLOOR.refused(quoted()))?;
        Ok(n)
    }

    fn refused(&self, value: String) -> crate::OptionError {
        crate::OptionError::new(
            crate::Opt::Covariance,
            value,
            crate::Allowed::Words(
                "two numbers k_r,k_l from 0 to 1 (m² of variance per metre travelled; 1e-4 is typical)",
            ),
        )
    }
}

/// One pose estimate. Its covariance, where propagated, is
/// [`Odometry::covariance`] right after the estimate is returned.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometrySample {
    /// Time, s.
    pub t: f64,
    /// The estimated pose (θ unwrapped).
    pub pose: Pose2,
}

/// Integrates wheel travel into a pose (MODEL.md §3) and, optionally, propagates
/// its covariance (MODEL.md §5).
#[derive(Debug, Clone)]
pub struct Odometry {
    integrator: HeadingIntegrator,
    metres_per_tick: (f64, f64),
    inv_baseline: f64,
    speed: SpeedCheck,
    /// Boxed so that the pose state stays in registers in the common case
    /// without covariance.
    noise: Option<Box<(WheelNoise, Covariance3)>>,
}

impl Odometry {
    /// Starts at (0, 0, 0) with the robot's wheel radii, half axle and
    /// encoder resolution.
    pub fn new(params: &RobotParams, method: PoseStep) -> Self {
        Self::starting_at(params, method, Pose2::default())
    }

    /// Starts at `pose`.
    pub fn starting_at(params: &RobotParams, method: PoseStep, pose: Pose2) -> Self {
        Self {
            integrator: HeadingIntegrator::new(method, pose),
            metres_per_tick: params.metres_per_tick(),
            inv_baseline: 1.0 / params.baseline(),
            speed: SpeedCheck {
                alpha: std::f64::consts::TAU / f64::from(params.ticks_per_revolution),
                limit: f64::INFINITY,
            },
            noise: None,
        }
    }

    /// Refuses a change of count that needs a wheel speed above `limit`
    /// rad/s ([`MAX_WHEEL_SPEED`] is a Duckiebot's): off by default.
    pub fn with_max_wheel_speed(mut self, limit: f64) -> Self {
        self.speed.limit = limit;
        self
    }

    /// Whether `ticks` of `wheel` in `seconds` pass the wheel-speed check
    /// of [`Odometry::with_max_wheel_speed`] (the one every push applies):
    /// for a reader that would rather drop or rebase a sample than have it
    /// refused (the ROS node at a counter reset, MODEL.md §13).
    pub fn check_speed(&self, wheel: Wheel, ticks: i64, seconds: f64) -> Result<(), OdometryError> {
        self.speed.check(wheel, ticks, seconds)
    }

    /// Also propagates the pose covariance, from zero.
    pub fn with_noise(mut self, noise: WheelNoise) -> Self {
        self.noise = Some(Box::new((noise, Covariance3::zeros())));
        self
    }

    /// The current pose.
    #[inline]
    pub fn pose(&self) -> Pose2 {
        self.integrator.pose()
    }

    /// The current covariance, if propagated.
    pub fn covariance(&self) -> Option<Covariance3> {
        self.noise.as_ref().map(|n| n.1)
    }

    /// Advances by wheel travel d_l, d_r (m): d_A = (d_r + d_l)/2,
    /// Δθ = (d_r − d_l)/(2L).
    #[inline]
    pub fn step_travel(&mut self, d_left: f64, d_right: f64) {
        with_method!(self.integrator.method(), M => self.step_travel_as::<M>(d_left, d_right))
    }

    #[inline(always)]
    fn step_travel_as<M: StepMethod>(&mut self, d_left: f64, d_right: f64) {
        self.apply_as::<M>(&self.prepare(d_left, d_right));
    }

    /// Steps by the wheel travels `d_left[i]`, `d_right[i]` (m, at most
    /// [`BLOCK`] of them), calling `each` with the estimate at `t[i]`: the
    /// same results as [`Odometry::step_travel`] one by one, in three
    /// passes — the step coefficients, a branch-free loop that vectorises;
    /// `sin_cos` for the rare large turns; then the pose steps, the only
    /// serial part.
    #[inline(always)]
    fn step_block_as<M: StepMethod>(
        &mut self,
        t: &[f64],
        d_left: &[f64],
        d_right: &[f64],
        each: &mut impl FnMut(OdometrySample),
    ) {
        let n = t.len().min(BLOCK);
        let (dl, dr) = (&d_left[..n], &d_right[..n]);
        let (mut dc, mut dth) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        let (mut a, mut b) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        let inv_b = self.inv_baseline;
        for i in 0..n {
            dc[i] = 0.5 * (dr[i] + dl[i]);
            dth[i] = (dr[i] - dl[i]) * inv_b;
            (a[i], b[i]) = arc_series(dth[i]);
        }
        for i in 0..n {
            if !series_holds(dth[i]) {
                (a[i], b[i]) = arc_trig(dth[i]);
            }
        }
        for i in 0..n {
            let step = Travel {
                d_left: dl[i],
                d_right: dr[i],
                d_center: dc[i],
                d_theta: dth[i],
                a: a[i],
                b: b[i],
            };
            self.apply_as::<M>(&step);
            each(self.sample(t[i]));
        }
    }

    /// The part of a step that does not depend on the pose.
    #[inline(always)]
    fn prepare(&self, d_left: f64, d_right: f64) -> Travel {
        let d_center = 0.5 * (d_right + d_left);
        let d_theta = (d_right - d_left) * self.inv_baseline;
        let (a, b) = arc_coefficients(d_theta);
        Travel {
            d_left,
            d_right,
            d_center,
            d_theta,
            a,
            b,
        }
    }

    #[inline(always)]
    fn apply_as<M: StepMethod>(&mut self, travel: &Travel) {
        let &Travel {
            d_left,
            d_right,
            d_center,
            d_theta,
            a,
            b,
        } = travel;
        if let Some(n) = &mut self.noise {
            let theta = self.integrator.pose().theta;
            let (noise, p) = &mut **n;
            *p = propagate(
                p,
                noise,
                theta,
                d_left,
                d_right,
                d_center,
                d_theta,
                self.inv_baseline,
            );
        }
        self.integrator.step_with::<M>(d_center, d_theta, a, b);
    }

    /// Advances by tick increments (may be fractional after interpolation):
    /// d = 2πR N/N_tot per wheel (MODEL.md §4).
    #[inline]
    pub fn step_ticks(&mut self, left: f64, right: f64) {
        self.step_travel(
            left * self.metres_per_tick.0,
            right * self.metres_per_tick.1,
        );
    }

    fn sample(&self, t: f64) -> OdometrySample {
        OdometrySample {
            t,
            pose: self.pose(),
        }
    }
}

/// One interval's wheel travel (m), d_A (m), Δθ (rad) and arc coefficients.
#[derive(Debug, Clone, Copy, Default)]
struct Travel {
    d_left: f64,
    d_right: f64,
    d_center: f64,
    d_theta: f64,
    a: f64,
    b: f64,
}

/// P' = F_q P F_qᵀ + F_d Σ_Δ F_dᵀ with Siegwart's Jacobians, taken at the
/// mid-interval heading a = θ + Δθ/2 (MODEL.md §5).
#[allow(clippy::too_many_arguments)]
fn propagate(
    p: &Covariance3,
    noise: &WheelNoise,
    theta: f64,
    d_left: f64,
    d_right: f64,
    d_center: f64,
    d_theta: f64,
    inv_b: f64,
) -> Covariance3 {
    use nalgebra::{Matrix2, Matrix3x2};
    let (s, c) = (theta + 0.5 * d_theta).sin_cos();
    // ∂q'/∂q and ∂q'/∂(d_r, d_l) at the mid-interval heading (MODEL.md §5).
    #[rustfmt::skip]
    let f_q = Covariance3::new(
        1.0, 0.0, -d_center * s,
        0.0, 1.0, d_center * c,
        0.0, 0.0, 1.0,
    );
    let h = 0.5 * d_center * inv_b;
    #[rustfmt::skip]
    let f_d = Matrix3x2::new(
        0.5 * c - h * s, 0.5 * c + h * s,
        0.5 * s + h * c, 0.5 * s - h * c,
        inv_b, -inv_b,
    );
    let sigma_d = Matrix2::new(
        noise.k_right * d_right.abs(),
        0.0,
        0.0,
        noise.k_left * d_left.abs(),
    );
    // P' = F_q P F_qᵀ + F_d Σ_Δ F_dᵀ
    f_q * p * f_q.transpose() + f_d * sigma_d * f_d.transpose()
}

/// Refuses a non-finite `t` or one earlier than `previous` (−∞ for none).
#[inline(always)]
fn check_time(t: f64, previous: f64) -> Result<(), OdometryError> {
    if t.is_finite() && t >= previous {
        Ok(())
    } else {
        Err(time_error(t, previous))
    }
}

#[cold]
fn time_error(t: f64, previous: f64) -> OdometryError {
    if t.is_finite() {
        OdometryError::TimeWentBackwards { t, previous }
    } else {
        OdometryError::NonFiniteTime { t }
    }
}

#[cold]
fn count_error(wheel: Wheel, source: CountOutOfRange) -> OdometryError {
    OdometryError::Count { wheel, source }
}

/// Odometry from cumulative counts of both wheels sampled at the same
/// instants (`t,left,right`). The first sample is the zero of both counters
/// and gives the initial pose; counters are unwrapped at the robot's
/// `counter_bits`.
#[derive(Debug, Clone)]
pub struct PairedOdometry {
    odometry: Odometry,
    unwrap: [CounterUnwrapper; 2],
    /// Time and unwrapped counts of the last sample; t = −∞ before the first.
    last: (f64, i64, i64),
    /// Samples checked and not yet stepped (times, left and right travel),
    /// from index `stepped` on.
    staged: Staged,
}

/// [`PairedOdometry`]'s samples staged: three columns the pose steps read
/// as slices, and how many of them are stepped.
#[derive(Debug, Clone, Default)]
struct Staged {
    t: Vec<f64>,
    d_left: Vec<f64>,
    d_right: Vec<f64>,
    stepped: usize,
}

impl Staged {
    fn clear_if_stepped(&mut self) {
        if self.stepped == self.t.len() {
            self.t.clear();
            self.d_left.clear();
            self.d_right.clear();
            self.stepped = 0;
        }
    }
}

impl PairedOdometry {
    /// Exact steps for `params`, its counter width.
    pub fn for_robot(params: &RobotParams) -> Self {
        Self::new(Odometry::new(params, PoseStep::Exact), params.counter_bits)
    }

    /// Over `odometry`, for counters `counter_bits` wide.
    pub fn new(odometry: Odometry, counter_bits: u32) -> Self {
        Self {
            odometry,
            unwrap: [
                CounterUnwrapper::new(counter_bits),
                CounterUnwrapper::new(counter_bits),
            ],
            last: (f64::NEG_INFINITY, 0, 0),
            staged: Staged::default(),
        }
    }

    /// Checks one sample as [`PairedOdometry::push`] does (a refused sample
    /// changes nothing) and keeps it for [`PairedOdometry::pop_ready`] or
    /// [`PairedOdometry::drain_ready`]: a stream's samples refused as they
    /// come, their pose steps taken together.
    #[inline]
    pub fn stage(&mut self, t: f64, left: i64, right: i64) -> Result<(), OdometryError> {
        let (d_left, d_right) = self.accept(t, left, right)?;
        let s = &mut self.staged;
        s.t.push(t);
        s.d_left.push(d_left);
        s.d_right.push(d_right);
        Ok(())
    }

    /// Samples staged and not yet stepped.
    pub fn ready(&self) -> usize {
        self.staged.t.len() - self.staged.stepped
    }

    /// The estimate of the next sample staged (with the covariance, when
    /// propagated, of [`Odometry::covariance`] after it).
    pub fn pop_ready(&mut self) -> Option<OdometrySample> {
        let s = &mut self.staged;
        let k = s.stepped;
        let t = *s.t.get(k)?;
        self.odometry.step_travel(s.d_left[k], s.d_right[k]);
        s.stepped += 1;
        s.clear_if_stepped();
        Some(self.odometry.sample(t))
    }

    /// Every staged sample's estimate, in order, to `each`: the same as
    /// draining [`PairedOdometry::pop_ready`], faster (the pose steps taken
    /// in blocks; not for a covariance, which is of the last step only).
    pub fn drain_ready(&mut self, mut each: impl FnMut(OdometrySample)) {
        with_method!(self.odometry.integrator.method(), M => self.drain_ready_as::<M>(&mut each))
    }

    fn drain_ready_as<M: StepMethod>(&mut self, each: &mut impl FnMut(OdometrySample)) {
        let s = &mut self.staged;
        while s.stepped < s.t.len() {
            let (a, b) = (s.stepped, s.t.len().min(s.stepped + BLOCK));
            self.odometry
                .step_block_as::<M>(&s.t[a..b], &s.d_left[a..b], &s.d_right[a..b], each);
            s.stepped = b;
        }
        s.clear_if_stepped();
    }

    /// Reads one sample (t in s, raw cumulative counts) and returns the pose
    /// at `t`. A refused sample changes nothing.
    ///
    /// ```
    /// use duckiebot::{Odometry, PairedOdometry, PoseStep, RobotParams};
    /// let p = RobotParams::db21m();
    /// let mut odo = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 32);
    /// odo.push(0.0, 100, 100).unwrap();
    /// let s = odo.push(1.0, 235, 235).unwrap(); // one revolution of each wheel
    /// assert!((s.pose.x - 2.0 * std::f64::consts::PI * 0.0318).abs() < 1e-12);
    /// assert!(odo.push(0.5, 240, 240).is_err()); // time went backwards
    /// ```
    #[inline]
    pub fn push(&mut self, t: f64, left: i64, right: i64) -> Result<OdometrySample, OdometryError> {
        with_method!(self.odometry.integrator.method(), M => self.push_as::<M>(t, left, right))
    }

    #[inline(always)]
    fn push_as<M: StepMethod>(
        &mut self,
        t: f64,
        left: i64,
        right: i64,
    ) -> Result<OdometrySample, OdometryError> {
        let (d_left, d_right) = self.accept(t, left, right)?;
        self.odometry.step_travel_as::<M>(d_left, d_right);
        Ok(self.odometry.sample(t))
    }

    /// Checks and unwraps one sample and returns the wheel travel (m, left
    /// and right) since the last one, without a pose step (for a filter of
    /// its own, such as [`GyroOdometry`]). The first sample's counts are
    /// the zero, so it travels 0. A refused sample changes nothing.
    pub fn travel(&mut self, t: f64, left: i64, right: i64) -> Result<(f64, f64), OdometryError> {
        self.accept(t, left, right)
    }

    /// See [`PairedOdometry::travel`].
    #[inline(always)]
    fn accept(&mut self, t: f64, left: i64, right: i64) -> Result<(f64, f64), OdometryError> {
        check_time(t, self.last.0)?;
        let [ul, ur] = &mut self.unwrap;
        ul.check(left)
            .map_err(|source| count_error(Wheel::Left, source))?;
        ur.check(right)
            .map_err(|source| count_error(Wheel::Right, source))?;
        let (l, r) = (ul.peek(left), ur.peek(right));
        if self.odometry.speed.limit.is_finite() && self.last.0.is_finite() {
            let dt = t - self.last.0;
            let speed = self.odometry.speed;
            speed.check(Wheel::Left, l - self.last.1, dt)?;
            speed.check(Wheel::Right, r - self.last.2, dt)?;
        }
        ul.commit(left, l);
        ur.commit(right, r);
        let (ml, mr) = self.odometry.metres_per_tick;
        let travel = ((l - self.last.1) as f64 * ml, (r - self.last.2) as f64 * mr);
        self.last = (t, l, r);
        Ok(travel)
    }

    /// Reads many samples, calling `each` with every estimate in order: the
    /// same results as [`PairedOdometry::push`] one by one, faster, since
    /// the step method is fixed for the whole loop. Stops at the first
    /// refused sample and returns its index (counted in `samples`) with
    /// the reason; the samples before it have been used.
    pub fn push_all<I, F>(&mut self, samples: I, each: F) -> Result<(), (usize, OdometryError)>
    where
        I: IntoIterator<Item = (f64, i64, i64)>,
        F: FnMut(OdometrySample),
    {
        with_method!(self.odometry.integrator.method(), M => self.push_all_as::<M, I, F>(samples, each))
    }

    fn push_all_as<M: StepMethod, I, F>(
        &mut self,
        samples: I,
        mut each: F,
    ) -> Result<(), (usize, OdometryError)>
    where
        I: IntoIterator<Item = (f64, i64, i64)>,
        F: FnMut(OdometrySample),
    {
        // Blocks of up to BLOCK samples: the integer work (checks,
        // unwrapping), then the steps (Odometry::step_block_as).
        let mut t = [0.0f64; BLOCK];
        let (mut dl, mut dr) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        let mut samples = samples.into_iter().enumerate();
        loop {
            let (mut n, mut refused) = (0, None);
            while n < BLOCK {
                let Some((i, (ti, l, r))) = samples.next() else {
                    break;
                };
                match self.accept(ti, l, r) {
                    Ok((left, right)) => {
                        (t[n], dl[n], dr[n]) = (ti, left, right);
                        n += 1;
                    }
                    Err(e) => {
                        refused = Some((i, e));
                        break;
                    }
                }
            }
            self.odometry
                .step_block_as::<M>(&t[..n], &dl[..n], &dr[..n], &mut each);
            if let Some(refused) = refused {
                return Err(refused);
            }
            if n < BLOCK {
                return Ok(());
            }
        }
    }

    /// The integrator underneath.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }
}

/// Steps taken together by the block loops.
const BLOCK: usize = 128;
