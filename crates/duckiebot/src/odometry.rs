//! Dead reckoning from wheel-encoder ticks, with its error covariance
//! (MODEL.md §3, §4, §5).
//!
//! Three layers: [`Odometry`] integrates wheel travel; [`PairedOdometry`]
//! reads cumulative counts of both wheels sampled together; [`EventOdometry`]
//! reads the two wheels' separate event streams, which never share a
//! timestamp on a Duckiebot, and pairs them by interpolation.

use crate::encoder::{CountOutOfRange, CounterUnwrapper, PerWheel, Wheel};
use crate::integrate::{
    HeadingIntegrator, PoseStep, StepMethod, arc_coefficients, arc_series, arc_trig, series_holds,
    with_method,
};
use crate::params::RobotParams;
use crate::pose::Pose2;

/// Why a sample was refused. Indices count from 0 in the order pushed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdometryError {
    /// A timestamp that is NaN or infinite.
    #[error("timestamp {t} is not a finite number")]
    NonFiniteTime {
        /// The value read.
        t: f64,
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
        wheel: &'static str,
        /// What was wrong.
        source: CountOutOfRange,
    },
    /// A change of count that would need a wheel speed beyond the limit
    /// (a counter reset, a corrupt message, another robot's log).
    #[error(
        "{wheel} wheel: the count changes by {ticks} ticks in {seconds} s, a wheel speed of {speed:.0} rad/s, beyond the {limit} rad/s no Duckiebot wheel reaches (a counter reset or a corrupt message?)"
    )]
    ImplausibleSpeed {
        /// Which wheel.
        wheel: &'static str,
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
pub const MAX_WHEEL_SPEED: f64 = 100.0;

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
            wheel: wheel.name(),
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
    OdometryError::Count {
        wheel: wheel.name(),
        source,
    }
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
        }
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

    /// Checks and unwraps one sample; returns the wheel travel (m) since the
    /// last one. The first sample's counts are the zero, so it travels 0.
    #[inline(always)]
    fn accept(&mut self, t: f64, left: i64, right: i64) -> Result<(f64, f64), OdometryError> {
        check_time(t, self.last.0)?;
        let [ul, ur] = &mut self.unwrap;
        ul.check(left)
            .map_err(|source| count_error(Wheel::Left, source))?;
        ur.check(right)
            .map_err(|source| count_error(Wheel::Right, source))?;
        if self.odometry.speed.limit.is_finite() && self.last.0.is_finite() {
            let dt = t - self.last.0;
            let speed = self.odometry.speed;
            speed.check(Wheel::Left, ul.peek(left) - self.last.1, dt)?;
            speed.check(Wheel::Right, ur.peek(right) - self.last.2, dt)?;
        }
        let (l, r) = (ul.push_checked(left), ur.push_checked(right));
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

/// How [`EventOdometry`] finds the other wheel's count at an event's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pairing {
    /// Linear interpolation between the other wheel's events before and
    /// after (waits for the next one, at most `max_gap`).
    #[default]
    Interpolate,
    /// The plain method: the other wheel's last count, held.
    Hold,
}

/// Both [`Pairing`]s.
pub const PAIRINGS: [Pairing; 2] = [Pairing::Interpolate, Pairing::Hold];

crate::choice!(Pairing, "pairing", PAIRINGS, [
    Interpolate => "interpolate",
    Hold => "hold",
]);

/// The most events [`EventOdometry`] holds back waiting for the other
/// wheel: 65 536, half an hour of one wheel at 30 Hz. Beyond it the oldest
/// is released with the other wheel held, as after `max_gap`, so memory is
/// bounded whatever `max_gap` says (a wheel silent that long is stopped or
/// absent).
pub const MAX_PENDING: usize = 1 << 16;

/// Odometry from the two wheels' separate event streams (`t,wheel,ticks`),
/// the Duckiebot's case (MODEL.md §4): one pose per event, in input order.
///
/// At each event the other wheel's count is interpolated linearly between
/// its events before and after, so both wheels are read at the same instant
/// and the heading does not jitter by a tick period's worth of turning. This
/// needs the other wheel's *next* event, so an estimate is released once that
/// event has arrived; a wheel silent for longer than `max_gap` seconds is
/// taken to hold its count, so the estimate never freezes and memory stays
/// bounded ([`MAX_PENDING`] events at most). Counts are cumulative, so whatever the pairing no tick is lost or
/// counted twice: a wheel that resumes after a long gap has its ticks applied
/// from then on. Before a wheel's first event its travel is zero; the first
/// event of each wheel is that counter's zero.
///
/// Use: over a whole stream, [`EventOdometry::estimates`]:
///
/// ```
/// use duckiebot::{EventOdometry, RobotParams, Wheel};
/// let robot = RobotParams::db21m();
/// // One revolution of each wheel (135 ticks) in a second.
/// let ticks = [(0.0, Wheel::Left, 0), (0.0, Wheel::Right, 0), (1.0, Wheel::Left, 135), (1.0, Wheel::Right, 135)];
/// let poses: Vec<_> = EventOdometry::for_robot(&robot).estimates(ticks).collect::<Result<_, _>>().unwrap();
/// assert_eq!(poses.len(), 4);
/// assert!((poses[3].pose.x - 2.0 * std::f64::consts::PI * 0.0318).abs() < 1e-12);
/// ```
///
/// Event by event (a stream read as it comes): [`EventOdometry::push`]
/// each event, then drain [`EventOdometry::pop_ready`]; at the end call
/// [`EventOdometry::finish`] and drain again.
#[derive(Debug, Clone)]
pub struct EventOdometry {
    odometry: Odometry,
    pairing: Pairing,
    max_gap: f64,
    unwrap: PerWheel<CounterUnwrapper>,
    /// Each wheel's last event: time and unwrapped count.
    last: PerWheel<Option<(f64, i64)>>,
    /// Events waiting for the other wheel's next one, in input order: all
    /// of one wheel (`waiting_wheel`), since an event of the other releases
    /// them; time and own count.
    waiting: Queue<(f64, i64)>,
    waiting_wheel: Wheel,
    /// Pairs found, not yet taken.
    ready: Queue<PairedCounts>,
    /// Counts (ticks, fractional) used at the last released estimate.
    used: PerWheel<f64>,
    latest: Option<f64>,
}

impl EventOdometry {
    /// Over `odometry`; `max_gap` in seconds (0.5 s bridges the 0.3 s gaps
    /// seen in real Duckiebot logs).
    pub fn new(odometry: Odometry, pairing: Pairing, counter_bits: u32, max_gap: f64) -> Self {
        Self {
            odometry,
            pairing,
            max_gap,
            unwrap: PerWheel::both(CounterUnwrapper::new(counter_bits)),
            last: PerWheel::default(),
            waiting: Queue::default(),
            waiting_wheel: Wheel::Left,
            ready: Queue::default(),
            used: PerWheel::default(),
            latest: None,
        }
    }

    /// The Duckiebot's defaults for `params`: exact steps, interpolated
    /// pairing, silences up to 0.5 s bridged, the robot's counter width.
    pub fn for_robot(params: &RobotParams) -> Self {
        Self::new(
            Odometry::new(params, PoseStep::Exact),
            Pairing::Interpolate,
            params.counter_bits,
            0.5,
        )
    }

    /// Odometry over a whole stream of events `(t, wheel, raw count)`: one
    /// estimate per accepted event, in input order (the last ones once the
    /// stream ends). A refused event comes out as [`Refused`], in its place,
    /// and changes nothing; the stream goes on after it.
    pub fn estimates<I>(self, events: I) -> Drain<I::IntoIter, OdometrySample>
    where
        I: IntoIterator<Item = (f64, Wheel, i64)>,
    {
        Drain::new(self, events.into_iter(), |odo, out| {
            odo.drain_ready(|s| out.push(s))
        })
    }

    /// Both wheels' counts at each accepted event's instant (see
    /// [`EventOdometry::pop_paired`]), over a whole stream, refused events
    /// in their place.
    pub fn paired_counts<I>(self, events: I) -> Drain<I::IntoIter, PairedCounts>
    where
        I: IntoIterator<Item = (f64, Wheel, i64)>,
    {
        Drain::new(self, events.into_iter(), |odo, out| {
            out.extend(std::iter::from_fn(|| odo.pop_paired()))
        })
    }

    /// Reads one event: time `t` (s, never earlier than the previous event of
    /// either wheel) and `wheel`'s raw cumulative count. A refused event
    /// changes nothing. The pairs it completes are found now, as if
    /// [`EventOdometry::pop_ready`] were drained after every push (as it
    /// should be).
    pub fn push(&mut self, t: f64, wheel: Wheel, raw: i64) -> Result<(), OdometryError> {
        check_time(t, self.latest.unwrap_or(f64::NEG_INFINITY))?;
        let u = &mut self.unwrap[wheel];
        u.check(raw).map_err(|source| count_error(wheel, source))?;
        if let Some((t0, c0)) = self.last[wheel] {
            self.odometry.speed.check(wheel, u.peek(raw) - c0, t - t0)?;
        }
        let count = u.push_checked(raw);
        let before = self.last[wheel].replace((t, count));
        self.latest = Some(t);
        if self.waiting.len() > 0 && wheel == self.waiting_wheel {
            // Events of one instant all take its last count (the wheel's
            // count at that instant): set once the instant is over, and
            // read from the newest while it lasts (see `own_count`).
            if let Some(&(tb, cb)) = self.waiting.back()
                && tb < t
            {
                for e in self.waiting.as_mut_slice().iter_mut().rev() {
                    if e.0 != tb {
                        break;
                    }
                    e.1 = cb;
                }
            }
        } else {
            // The other wheel's next event: every waiting event is read at
            // its instant between that wheel's last event and this one.
            while let Some(tp) = self.waiting.front().map(|e| e.0) {
                let own = self.pop_waiting();
                let other = if t == tp {
                    count as f64
                } else {
                    match before {
                        None => 0.0, // before this wheel's first event
                        Some((t0, c0)) if t0 == tp => c0 as f64,
                        Some((t0, c0)) => {
                            let w = (tp - t0) / (t - t0);
                            c0 as f64 + w * (count - c0) as f64
                        }
                    }
                };
                self.release(tp, self.waiting_wheel, own as f64, other);
            }
        }
        // This event: its other wheel's count now if known (reported at
        // this instant, or held), else it waits for that wheel's next.
        let other = self.last[wheel.other()];
        match other {
            Some((t0, c0)) if t0 == t || self.pairing == Pairing::Hold => {
                self.release(t, wheel, count as f64, c0 as f64);
            }
            None if self.pairing == Pairing::Hold => self.release(t, wheel, count as f64, 0.0),
            _ => {
                self.waiting.push_back((t, count));
                self.waiting_wheel = wheel;
            }
        }
        // A wheel silent for longer than max_gap, or too many waiting: the
        // oldest are taken with the other wheel's count held.
        while let Some(&(tp, _)) = self.waiting.front() {
            if t - tp > self.max_gap || self.waiting.len() > MAX_PENDING {
                self.release_held();
            } else {
                break;
            }
        }
        Ok(())
    }

    /// Queues the pair of an event of `wheel` at `t`: its own count and the
    /// other wheel's.
    #[inline]
    fn release(&mut self, t: f64, wheel: Wheel, own: f64, other: f64) {
        let (left, right) = match wheel {
            Wheel::Left => (own, other),
            Wheel::Right => (other, own),
        };
        self.ready.push_back(PairedCounts { t, left, right });
    }

    /// Takes the first waiting event's own count: the newest waiting
    /// event's if it is of the same instant (still going on), else its own.
    fn pop_waiting(&mut self) -> i64 {
        let newest = self.waiting.back().copied();
        match (self.waiting.pop_front(), newest) {
            (Some((tp, _)), Some((tb, cb))) if tp == tb => cb,
            (Some((_, own)), _) => own,
            (None, _) => 0,
        }
    }

    /// Releases the first waiting event with the other wheel's last count
    /// held (0 before that wheel's first event).
    fn release_held(&mut self) {
        if let Some(&(tp, _)) = self.waiting.front() {
            let own = self.pop_waiting();
            let w = self.waiting_wheel;
            let held = self.last[w.other()].map_or(0.0, |e| e.1 as f64);
            self.release(tp, w, own as f64, held);
        }
    }

    /// Declares the end of the input: every waiting event is released,
    /// the other wheel held.
    pub fn finish(&mut self) {
        while self.waiting.len() > 0 {
            self.release_held();
        }
    }

    /// Events read but not yet taken.
    pub fn pending(&self) -> usize {
        self.waiting.len() + self.ready.len()
    }

    /// The next estimate, in input order, once it can be computed.
    pub fn pop_ready(&mut self) -> Option<OdometrySample> {
        let PairedCounts { t, left, right } = self.pop_paired()?;
        self.odometry
            .step_ticks(left - self.used.left, right - self.used.right);
        self.used = PerWheel::new(left, right);
        Some(self.odometry.sample(t))
    }

    /// Every estimate that can be computed now, in input order, to `each`:
    /// the same as draining [`EventOdometry::pop_ready`], faster (the pose
    /// steps taken in blocks).
    pub fn drain_ready(&mut self, mut each: impl FnMut(OdometrySample)) {
        with_method!(self.odometry.integrator.method(), M => self.drain_ready_as::<M>(&mut each))
    }

    fn drain_ready_as<M: StepMethod>(&mut self, each: &mut impl FnMut(OdometrySample)) {
        let (ml, mr) = self.odometry.metres_per_tick;
        let mut t = [0.0f64; BLOCK];
        let (mut dl, mut dr) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        loop {
            let mut n = 0;
            while n < BLOCK {
                let Some(c) = self.ready.pop_front() else {
                    break;
                };
                t[n] = c.t;
                dl[n] = (c.left - self.used.left) * ml;
                dr[n] = (c.right - self.used.right) * mr;
                self.used = PerWheel::new(c.left, c.right);
                n += 1;
            }
            if n == 0 {
                return;
            }
            self.odometry
                .step_block_as::<M>(&t[..n], &dl[..n], &dr[..n], each);
        }
    }

    /// Pairs found and not yet taken.
    pub fn ready(&self) -> usize {
        self.ready.len()
    }

    /// The next event's time with both wheels' cumulative counts at that
    /// instant (ticks since each wheel's first event; the other wheel's
    /// interpolated), without stepping the pose: the pairing alone, for
    /// calibration. Use either this or [`EventOdometry::pop_ready`].
    pub fn pop_paired(&mut self) -> Option<PairedCounts> {
        self.ready.pop_front()
    }

    /// The integrator underneath.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }
}

/// Both wheels' cumulative counts at one instant (ticks since each wheel's
/// first event; the one that did not report then interpolated or held).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedCounts {
    /// s.
    pub t: f64,
    /// Left count, ticks (fractional when interpolated).
    pub left: f64,
    /// Right count, ticks.
    pub right: f64,
}

/// An event [`EventOdometry`] refused, and why: nothing of it was used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("event {index} ({wheel} wheel, t = {t} s): {reason}", wheel = wheel.name())]
pub struct Refused {
    /// Its place in the stream, from 0.
    pub index: usize,
    /// Its time, s.
    pub t: f64,
    /// Its wheel.
    pub wheel: Wheel,
    /// Why.
    #[source]
    pub reason: OdometryError,
}

/// [`EventOdometry`] over a stream of events: see
/// [`EventOdometry::estimates`] and [`EventOdometry::paired_counts`].
/// Events are read ahead until a block of estimates is ready (the pose
/// steps are taken in blocks); what comes out is in input order, a refused
/// event in its place.
pub struct Drain<I, T> {
    odometry: EventOdometry,
    events: I,
    /// Moves every ready estimate into the buffer.
    fill: fn(&mut EventOdometry, &mut Vec<T>),
    out: Vec<T>,
    next_out: usize,
    /// An event refused after those in `out`.
    refused: Option<Refused>,
    index: usize,
    ended: bool,
}

impl<I, T> Drain<I, T> {
    fn new(odometry: EventOdometry, events: I, fill: fn(&mut EventOdometry, &mut Vec<T>)) -> Self {
        Self {
            odometry,
            events,
            fill,
            out: Vec::new(),
            next_out: 0,
            refused: None,
            index: 0,
            ended: false,
        }
    }
}

impl<I: Iterator<Item = (f64, Wheel, i64)>, T: Copy> Iterator for Drain<I, T> {
    type Item = Result<T, Refused>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(&x) = self.out.get(self.next_out) {
                self.next_out += 1;
                return Some(Ok(x));
            }
            self.out.clear();
            self.next_out = 0;
            if let Some(r) = self.refused.take() {
                return Some(Err(r));
            }
            if self.ended {
                return None;
            }
            // Read until a block is ready, an event is refused or the
            // stream ends.
            while self.odometry.ready() < BLOCK {
                let Some((t, wheel, raw)) = self.events.next() else {
                    self.odometry.finish();
                    self.ended = true;
                    break;
                };
                let index = self.index;
                self.index += 1;
                if let Err(reason) = self.odometry.push(t, wheel, raw) {
                    self.refused = Some(Refused {
                        index,
                        t,
                        wheel,
                        reason,
                    });
                    break;
                }
            }
            (self.fill)(&mut self.odometry, &mut self.out);
        }
    }
}

/// A first-in first-out queue over one `Vec` and the index of its front:
/// its items are one slice (cheap to search and index, unlike a ring
/// buffer's two), and the consumed front is dropped once it is at least
/// half of the vector, so memory stays within twice the items held.
#[derive(Debug, Clone)]
struct Queue<T> {
    items: Vec<T>,
    head: usize,
}

impl<T> Default for Queue<T> {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            head: 0,
        }
    }
}

impl<T> Queue<T> {
    #[inline]
    fn len(&self) -> usize {
        self.items.len() - self.head
    }

    #[inline]
    fn front(&self) -> Option<&T> {
        self.items.get(self.head)
    }

    #[inline]
    fn back(&self) -> Option<&T> {
        if self.head < self.items.len() {
            self.items.last()
        } else {
            None
        }
    }

    #[inline]
    fn push_back(&mut self, item: T) {
        self.items.push(item);
    }

    #[inline]
    fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.items[self.head..]
    }

    #[inline]
    fn pop_front(&mut self) -> Option<T>
    where
        T: Copy,
    {
        let item = *self.items.get(self.head)?;
        self.head += 1;
        if self.head == self.items.len() {
            // Empty: start over at the front of the same allocation.
            self.items.clear();
            self.head = 0;
        } else if self.head >= 64 && 2 * self.head >= self.items.len() {
            self.items.drain(..self.head);
            self.head = 0;
        }
        Some(item)
    }
}
