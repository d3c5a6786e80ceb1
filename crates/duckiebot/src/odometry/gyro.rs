//! Gyro-aided odometry (MODEL.md §12): the heading from the gyro, corrected
//! by the wheels where they agree with it, the gyro's bias in the state;
//! the position from the wheels' travel along that heading.
//!
//! A Kalman filter over s = (x, y, θ, b, δ, θ_c, ε_d, ε_t): δ the offset of
//! the wheels' own heading Θ_w (their whole turn, (D_r − D_l)/2L) from the
//! true one, a random walk driven by the wheels' travel noise (MODEL.md §5)
//! and a little skid per metre, and moved by the wheels' scale errors ε_d
//! (turn per metre of travel: unequal radii) and ε_t (turn per radian
//! turned: a wrong baseline), which tell a wheel error that follows the
//! speed from the gyro's bias, which follows time; θ_c the heading when the
//! current window opened (a clone, for the zero-velocity update):
//! - each gyro sample is the mean rate since the one before (ω = (ω_m −
//!   b)/g, g = (1 + s)σ): θ += ω·Δt over that interval; until the next
//!   sample comes the heading runs on it, and what it ran is run again on
//!   the next (so the heading's integral is exact); P grows by (N/g)²Δt in
//!   θ, K²Δt in b;
//! - each wheel sample moves (x, y) by the chord of its travel d_A along the
//!   heading's mean over the interval, P by the travel's noise;
//! - a window (at least [`GyroConfig::window`] long) closes on a wheel
//!   sample: Θ_w is measured as θ + δ with the ticks' quantisation as its
//!   noise R (it does not accumulate: a count is off by at most half a
//!   tick, however far the wheel has turned). An innovation beyond
//!   [`GyroConfig::gate`]·√S is slip: θ is not corrected, δ is re-anchored
//!   (the wheels measure from the gyro's heading on) and the window is
//!   reported. While both wheels stand still, θ − θ_c = 0 holds instead (a
//!   zero-velocity update), which observes b.
//!
//! Two ways to use the wheels, [`Fusion`]: the filter's update, or
//! Borenstein & Feng's gyrodometry (the wheels' turn wherever it agrees
//! with the gyro, the gyro's where it does not; the bias from standstill
//! only).

use super::{Covariance3, OdometryError, WheelNoise, check_time};
use crate::imu::ImuSample;
use crate::params::RobotParams;
use crate::pose::{Pose2, sinc};

/// How the wheels' turn enters the heading.
/// (The default is `options::defaults::FUSION`.)
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fusion {
    /// The Kalman update (bias estimated while driving and at rest).
    Ekf,
    /// Borenstein & Feng (1996): the wheels' turn where it agrees with the
    /// gyro's within the gate, else the gyro's; the bias at rest only.
    Gyrodometry,
}

/// Every [`Fusion`], in the order lists show them.
pub const FUSIONS: [Fusion; 2] = [Fusion::Ekf, Fusion::Gyrodometry];

crate::choice!(Fusion, "fusion", FUSIONS, [
    Ekf => "ekf",
    Gyrodometry => "gyrodometry",
]);

/// The filter's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroConfig {
    /// Shortest window over which the wheels' turn is compared, s (0.1).
    pub window: f64,
    /// Disagreement, in σ, beyond which a window is slip (4).
    pub gate: f64,
    /// How long both wheels must stand still for a window to be a
    /// zero-velocity update, s (0.3: a slowly turning wheel ticks less
    /// often than a window).
    pub standstill: f64,
    /// A gyro sample older than this no longer gives the rate, s (`None`:
    /// 2.5 of the IMU's sample periods, 25 ms at 100 Hz): the wheels carry
    /// the heading until the next, and a sample after such a silence is
    /// the rate of its own period only.
    pub gyro_timeout: Option<f64>,
    /// The wheels' travel noise (MODEL.md §5).
    pub wheel_noise: WheelNoise,
    /// The wheels' heading's drift beyond the travel noise, rad² per metre
    /// (1e-5: the small skids of a real floor).
    pub skid: f64,
    /// How far the wheels' scales may be from the robot file's, relative,
    /// 1σ (0.05): the prior of the two scale errors in the state (ε_d, the
    /// wheels' turn per metre of travel from unequal radii, and ε_t, their
    /// turn per radian turned from a wrong baseline or mean radius).
    pub scale_sigma: f64,
    /// How fast those scale errors may change (a new floor, a tyre picking
    /// up dust), relative per √m of travel and per √rad of turn (0.002).
    pub scale_walk: f64,
}

impl Default for GyroConfig {
    fn default() -> Self {
        Self {
            window: 0.1,
            gate: 4.0,
            standstill: 0.3,
            gyro_timeout: None,
            wheel_noise: WheelNoise {
                k_right: 1e-5,
                k_left: 1e-5,
            },
            skid: 1e-5,
            scale_sigma: 0.05,
            scale_walk: 0.002,
        }
    }
}

/// The variance of a zero-velocity update, rad² per window (vibration).
const STANDSTILL_VAR: f64 = 1e-10;
/// Most samples held in one open window (each is released when its window
/// closes, flagged).
const MAX_HELD: usize = 256;
/// While the wheels slip, each metre of their travel is this uncertain
/// (relative), m/m.
const SLIP_TRAVEL: f64 = 0.2;

/// One fused estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedSample {
    /// s.
    pub t: f64,
    /// The pose (θ unwrapped).
    pub pose: Pose2,
    /// Covariance of (x, y, θ).
    pub covariance: Covariance3,
    /// The gyro's bias as estimated, rad/s, and its standard deviation.
    pub bias: (f64, f64),
    /// Whether the window this sample lies in disagreed beyond the gate.
    pub slip: bool,
    /// On the last sample of a window set aside: the turn the gyro saw and
    /// the wheels did not, rad (0 elsewhere).
    pub slip_turn: f64,
}

/// One stretch of slip: consecutive samples whose windows were set aside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipInterval {
    /// First and last sample's time, s.
    pub t0: f64,
    /// s.
    pub t1: f64,
    /// The turn the wheels missed over it, rad.
    pub turn: f64,
}

/// Turns fused samples into [`SlipInterval`]s as they stream by.
#[derive(Debug, Clone, Default)]
pub struct SlipIntervals {
    open: Option<SlipInterval>,
}

impl SlipIntervals {
    /// Reads one sample; returns the interval it closes, if any.
    pub fn push(&mut self, s: &FusedSample) -> Option<SlipInterval> {
        match (&mut self.open, s.slip) {
            (Some(i), true) => {
                i.t1 = s.t;
                i.turn += s.slip_turn;
                None
            }
            (None, true) => {
                self.open = Some(SlipInterval {
                    t0: s.t,
                    t1: s.t,
                    turn: s.slip_turn,
                });
                None
            }
            (open, false) => open.take(),
        }
    }

    /// The interval still open at the end, if any.
    pub fn finish(&mut self) -> Option<SlipInterval> {
        self.open.take()
    }
}

/// What the filter reads, in time order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FusionInput {
    /// Wheel travel (m) since the previous wheel sample, at `t`.
    Wheels {
        /// s.
        t: f64,
        /// m.
        d_left: f64,
        /// m.
        d_right: f64,
    },
    /// One gyro sample.
    Gyro(ImuSample),
}

impl FusionInput {
    /// The input's time, s.
    pub fn t(&self) -> f64 {
        match self {
            FusionInput::Wheels { t, .. } => *t,
            FusionInput::Gyro(s) => s.t,
        }
    }
}

/// Index of each state in s.
const X: usize = 0;
const Y: usize = 1;
const TH: usize = 2;
const B: usize = 3;
const D: usize = 4;
const C: usize = 5;
const ED: usize = 6;
const ET: usize = 7;
const N: usize = 8;

type State = [f64; N];
type Cov = [[f64; N]; N];

/// The filter (see the module's documentation).
#[derive(Debug, Clone)]
pub struct GyroOdometry {
    fusion: Fusion,
    cfg: GyroConfig,
    /// 1/g, and the rate noise's and the bias walk's variances per second
    /// ((N/g)², K²): the gyro's constants as the hot path uses them.
    inv_gain: f64,
    rate_var: f64,
    walk_var: f64,
    /// The gyro's timeout, s (see [`GyroConfig::gyro_timeout`]).
    timeout: f64,
    /// The last wheel sample's time, s.
    last_wheel: f64,
    /// Over the moving windows: Σ z·Δθ_g, Σ z², Σ |z| (z the wheels' turn,
    /// Δθ_g the gyro's), for [`GyroOdometry::agreement`].
    agree: (f64, f64, f64),
    inv_baseline: f64,
    /// The ticks' quantisation in the wheels' heading, rad².
    quantisation: f64,
    /// Θ_w, the wheels' whole turn so far, rad.
    wheel_heading: f64,
    t: f64,
    s: State,
    p: Cov,
    /// The last gyro sample: time and measured rate.
    rate: Option<(f64, f64)>,
    /// How long the heading has run on that rate since it came, s.
    held_for: f64,
    /// How long the gyro has carried the heading since the last wheel
    /// sample, s.
    covered: f64,
    /// Heading at the previous wheel sample.
    theta_wheels: f64,
    window: Window,
    /// Since when neither wheel has moved (None: moving).
    still_since: Option<f64>,
    /// The previous window was set aside: travel is less trusted.
    slipping: bool,
    /// Over the open window: the travel over which the gyro carried the
    /// heading and the gyro's turn (for δ), and the wheels' whole distance
    /// and turn (for the scale errors' walk).
    scale_pending: [f64; 4],
    held: Vec<FusedSample>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Window {
    start: f64,
    d_left: f64,
    d_right: f64,
    /// The gyro gave the rate throughout.
    gyro: bool,
}

impl GyroOdometry {
    /// At (0, 0, 0) at the first input's time, for `params` (its radii,
    /// baseline, encoder and `imu`), with the bias's prior from
    /// `params.imu`.
    pub fn new(params: &RobotParams, fusion: Fusion, cfg: GyroConfig) -> Self {
        let t0 = f64::NEG_INFINITY;
        let imu = params.imu;
        let (ml, mr) = params.metres_per_tick();
        let inv_baseline = 1.0 / params.baseline();
        let mut p = [[0.0; N]; N];
        p[B][B] = imu.bias_sigma * imu.bias_sigma;
        // Unequal radii turn the wheels' heading by Δε/2L per metre.
        p[ED][ED] = (cfg.scale_sigma * inv_baseline).powi(2);
        p[ET][ET] = cfg.scale_sigma.powi(2);
        let mut s = [0.0; N];
        s[B] = imu.bias;
        let inv_gain = 1.0 / imu.gain();
        Self {
            fusion,
            cfg,
            inv_gain,
            rate_var: (imu.noise_density * inv_gain).powi(2),
            walk_var: imu.bias_walk * imu.bias_walk,
            timeout: cfg.gyro_timeout.unwrap_or(2.5 / imu.rate_hz),
            last_wheel: f64::NEG_INFINITY,
            agree: (0.0, 0.0, 0.0),
            inv_baseline,
            // Each wheel's count is off by up to half a tick, uniformly:
            // (m/tick)²/12 each.
            quantisation: (ml * ml + mr * mr) / 12.0 * inv_baseline * inv_baseline,
            wheel_heading: 0.0,
            t: t0,
            s,
            p,
            rate: None,
            held_for: 0.0,
            covered: 0.0,
            theta_wheels: 0.0,
            window: Window {
                start: t0,
                ..Window::default()
            },
            still_since: Some(t0),
            slipping: false,
            scale_pending: [0.0; 4],
            held: Vec::new(),
        }
    }

    /// The pose now.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(self.s[X], self.s[Y], self.s[TH])
    }

    /// The heading's variance now, rad².
    pub fn heading_variance(&self) -> f64 {
        self.p[TH][TH]
    }

    /// The bias as estimated now and its standard deviation, rad/s.
    pub fn bias(&self) -> (f64, f64) {
        (self.s[B], self.p[B][B].max(0.0).sqrt())
    }

    /// Reads one input (inputs in time order), handing each sample to `out`
    /// once its window has closed. A refused input changes nothing.
    pub fn push(
        &mut self,
        input: FusionInput,
        out: &mut impl FnMut(FusedSample),
    ) -> Result<(), OdometryError> {
        let t = input.t();
        check_time(t, self.t)?;
        if self.t == f64::NEG_INFINITY {
            self.t = t;
            self.window.start = t;
            self.still_since = Some(t);
        }
        match input {
            FusionInput::Gyro(g) => {
                if !g.gyro_z.is_finite() {
                    return Err(OdometryError::NonFiniteValue {
                        what: "gyro rate",
                        value: g.gyro_z,
                    });
                }
                self.propagate(t);
                // The sample is the mean rate since the one before: the
                // time already run on the held rate is run again on it
                // (unless the gyro was silent: then it is its own period's).
                if let Some((tg, held)) = self.rate
                    && t - tg <= self.timeout
                {
                    let again = (g.gyro_z - held) * self.inv_gain * self.held_for;
                    self.s[TH] += again;
                    self.scale_pending[1] += again;
                }
                self.rate = Some((t, g.gyro_z));
                self.held_for = 0.0;
            }
            FusionInput::Wheels {
                d_left, d_right, ..
            } => {
                if !(d_left.is_finite() && d_right.is_finite()) {
                    return Err(OdometryError::NonFiniteValue {
                        what: "wheel travel",
                        value: if d_left.is_finite() { d_right } else { d_left },
                    });
                }
                self.propagate(t);
                self.wheels(t, d_left, d_right, out);
            }
        }
        Ok(())
    }

    /// Closes the open window and releases what it holds. Gyro samples read
    /// after the last wheel sample change nothing released: the window is
    /// then released as its samples were, without its measurement.
    pub fn finish(&mut self, out: &mut impl FnMut(FusedSample)) {
        if self.held.is_empty() {
            return;
        }
        if self.t == self.last_wheel {
            self.close(self.t, out);
        } else {
            self.held.drain(..).for_each(&mut *out);
        }
    }

    /// How the gyro's turn compares with the wheels' over the windows where
    /// both were read: the slope of the gyro's turn on the wheels' (1 for a
    /// gyro that agrees; −1 mounted the other way up than `[imu]` says; 57
    /// with rates in °/s), once the wheels have turned at least 1 rad in
    /// all; `None` before.
    pub fn agreement(&self) -> Option<f64> {
        let (zg, zz, turned) = self.agree;
        (turned >= 1.0 && zz > 0.0).then(|| zg / zz)
    }

    /// The gyro's timeout in force, s (see [`GyroConfig::gyro_timeout`]).
    pub fn gyro_timeout(&self) -> f64 {
        self.timeout
    }

    fn gyro_rate(&self, t: f64) -> Option<f64> {
        self.rate
            .filter(|(tg, _)| t - tg <= self.timeout)
            .map(|(_, m)| (m - self.s[B]) * self.inv_gain)
    }

    /// Advances the heading to `t` with the gyro's rate (held), the
    /// covariance with the gyro's noise and the bias's walk.
    fn propagate(&mut self, t: f64) {
        let dt = t - self.t;
        if dt <= 0.0 {
            return;
        }
        match self.gyro_rate(t) {
            Some(omega) => {
                self.s[TH] += omega * dt;
                self.scale_pending[1] += omega * dt;
                self.held_for += dt;
                self.covered += dt;
                shear(&mut self.p, [(TH, -dt * self.inv_gain)], B);
                self.p[TH][TH] += self.rate_var * dt;
            }
            None => self.window.gyro = false,
        }
        self.p[B][B] += self.walk_var * dt;
        self.t = t;
    }

    fn wheels(&mut self, t: f64, d_left: f64, d_right: f64, out: &mut impl FnMut(FusedSample)) {
        let turn = (d_right - d_left) * self.inv_baseline;
        let wn = &self.cfg.wheel_noise;
        let turn_var = (wn.k_right * d_right.abs() + wn.k_left * d_left.abs())
            * self.inv_baseline
            * self.inv_baseline
            + self.cfg.skid * 0.5 * (d_left.abs() + d_right.abs());
        self.wheel_heading += turn;
        // The wheels carry the heading over the part of their interval the
        // gyro did not cover (all of it without a gyro; δ moves with it).
        let span = t - self.last_wheel;
        let uncovered = if span > 0.0 && span.is_finite() {
            (1.0 - self.covered / span).clamp(0.0, 1.0)
        } else {
            f64::from(u8::from(self.gyro_rate(t).is_none()))
        };
        self.covered = 0.0;
        // The wheels' turn is off by ε_d·d + ε_t·turn (their scales): the
        // heading takes the rest where the wheels carry it, δ the error
        // where the gyro does. (There ε_t multiplies the gyro's turn, not
        // the wheels': theirs holds the ticks' rounding, which the wheels'
        // heading measures too, and would bias ε_t.)
        // (δ's part waits for the window's close: the scale errors do not
        // change within a window, so one step there is the same.)
        let d = 0.5 * (d_left + d_right);
        if uncovered > 0.0 {
            self.s[TH] += uncovered * (turn - self.s[ED] * d - self.s[ET] * turn);
            shear(&mut self.p, [(TH, -uncovered * d)], ED);
            shear(&mut self.p, [(TH, -uncovered * turn)], ET);
        }
        let pending = &mut self.scale_pending;
        pending[0] += (1.0 - uncovered) * d;
        pending[2] += d.abs();
        pending[3] += turn.abs();
        self.p[TH][TH] += uncovered * turn_var;
        self.p[D][D] += (1.0 - uncovered) * turn_var;
        // The chord of the travel along the mean heading.
        let h = 0.5 * (self.s[TH] - self.theta_wheels);
        let chord = d * sinc(h);
        let (sn, cs) = (self.s[TH] - h).sin_cos();
        self.s[X] += chord * cs;
        self.s[Y] += chord * sn;
        shear(&mut self.p, [(X, -chord * sn), (Y, chord * cs)], TH);
        let mut var = 0.25 * (wn.k_right * d_right.abs() + wn.k_left * d_left.abs());
        if self.slipping {
            var += (SLIP_TRAVEL * d).powi(2);
        }
        self.p[X][X] += var * cs * cs;
        self.p[Y][Y] += var * sn * sn;
        self.p[X][Y] += var * cs * sn;
        self.p[Y][X] += var * cs * sn;
        self.theta_wheels = self.s[TH];
        self.window.d_left += d_left;
        self.window.d_right += d_right;
        if d_left != 0.0 || d_right != 0.0 {
            self.still_since = None;
        } else if self.still_since.is_none() {
            self.still_since = Some(t);
        }
        let sample = sample_of(&self.s, &self.p, t);
        self.held.push(sample);
        self.last_wheel = t;
        if t - self.window.start >= self.cfg.window || self.held.len() >= MAX_HELD {
            self.close(t, out);
        }
    }

    /// δ moves by the scale errors over the window's travel and turn
    /// (ε_d·Σd + ε_t·Σθ̇Δt, where the gyro carried the heading), and the
    /// errors walk by the window's distance and turn.
    fn settle_scale(&mut self) {
        let [d, turn, distance, turned] = std::mem::take(&mut self.scale_pending);
        self.s[D] += self.s[ED] * d + self.s[ET] * turn;
        shear(&mut self.p, [(D, d)], ED);
        shear(&mut self.p, [(D, turn)], ET);
        let walk = self.cfg.scale_walk.powi(2);
        self.p[ED][ED] += walk * distance * self.inv_baseline * self.inv_baseline;
        self.p[ET][ET] += walk * turned;
    }

    /// Measures the window (the wheels' heading, or standstill), updates,
    /// re-clones and releases.
    fn close(&mut self, t: f64, out: &mut impl FnMut(FusedSample)) {
        self.settle_scale();
        let w = self.window;
        let still = self
            .still_since
            .is_some_and(|s| s <= w.start && t - s >= self.cfg.standstill);
        let p = &self.p;
        let mut slip_turn = 0.0;
        if !w.gyro {
            self.anchor_wheels();
        } else if still {
            // Unless the gyro says the robot turns (slowly, between ticks).
            let innovation = -(self.s[TH] - self.s[C]);
            let s = p[TH][TH] + p[C][C] - 2.0 * p[TH][C] + STANDSTILL_VAR;
            if innovation * innovation <= self.cfg.gate.powi(2) * s {
                self.update(&[(TH, 1.0), (C, -1.0)], innovation, s);
            }
        } else {
            let z = (w.d_right - w.d_left) * self.inv_baseline;
            let g = self.s[TH] - self.s[C];
            self.agree.0 += z * g;
            self.agree.1 += z * z;
            self.agree.2 += z.abs();
            let (innovation, s, h): (f64, f64, &[(usize, f64)]) = match self.fusion {
                Fusion::Ekf => (
                    self.wheel_heading - (self.s[TH] + self.s[D]),
                    p[TH][TH] + p[D][D] + 2.0 * p[TH][D] + self.quantisation,
                    &[(TH, 1.0), (D, 1.0)],
                ),
                // The window's turns compared.
                Fusion::Gyrodometry => (
                    (w.d_right - w.d_left) * self.inv_baseline - (self.s[TH] - self.s[C]),
                    p[TH][TH] + p[C][C] - 2.0 * p[TH][C] + 2.0 * self.quantisation,
                    &[(TH, 1.0), (C, -1.0)],
                ),
            };
            if innovation * innovation > self.cfg.gate.powi(2) * s {
                slip_turn = -innovation;
                self.anchor_wheels();
            } else if self.fusion == Fusion::Ekf {
                self.update(h, innovation, s);
            } else {
                // Gyrodometry: the wheels' turn, as certain as the start's
                // heading and the quantisation allow.
                self.s[TH] += innovation;
                for j in 0..N {
                    self.p[TH][j] = self.p[C][j];
                    self.p[j][TH] = self.p[j][C];
                }
                self.p[TH][TH] = self.p[C][C] + 2.0 * self.quantisation;
                self.anchor_wheels();
            }
        }
        let slip = slip_turn != 0.0;
        // The clone: θ_c = θ.
        for j in 0..N {
            self.p[C][j] = self.p[TH][j];
            self.p[j][C] = self.p[j][TH];
        }
        self.p[C][C] = self.p[TH][TH];
        self.s[C] = self.s[TH];
        self.slipping = slip;
        self.window = Window {
            start: t,
            gyro: self.gyro_rate(t).is_some(),
            ..Window::default()
        };
        let n = self.held.len();
        for (k, mut sample) in self.held.drain(..).enumerate() {
            sample.slip = slip;
            if k + 1 == n {
                // The last carries the update and the window's verdict.
                sample = FusedSample {
                    slip,
                    slip_turn,
                    ..sample_of(&self.s, &self.p, t)
                };
            }
            out(sample);
        }
    }

    /// δ = Θ_w − θ from now on: the wheels measure from the heading as it
    /// stands (after slip, or where the gyro was not there).
    fn anchor_wheels(&mut self) {
        self.s[D] = self.wheel_heading - self.s[TH];
        for j in 0..N {
            self.p[D][j] = -self.p[TH][j];
            self.p[j][D] = -self.p[j][TH];
        }
        self.p[D][D] = self.p[TH][TH];
    }

    /// The Kalman update for the measurement h·s (h sparse): K = P hᵀ/S,
    /// s += K·y, P −= (P hᵀ)(P hᵀ)ᵀ/S.
    fn update(&mut self, h: &[(usize, f64)], innovation: f64, s: f64) {
        let ph: [f64; N] = std::array::from_fn(|i| h.iter().map(|&(k, c)| c * self.p[i][k]).sum());
        for i in 0..N {
            self.s[i] += ph[i] / s * innovation;
            for j in 0..N {
                self.p[i][j] -= ph[i] * ph[j] / s;
            }
        }
    }
}

fn sample_of(s: &State, p: &Cov, t: f64) -> FusedSample {
    FusedSample {
        t,
        pose: Pose2::new(s[X], s[Y], s[TH]),
        covariance: Covariance3::from_fn(|i, j| p[i][j]),
        bias: (s[B], p[B][B].max(0.0).sqrt()),
        slip: false,
        slip_turn: 0.0,
    }
}

/// P ← F P Fᵀ for F = I + a·e_srcᵀ (state `src` moves the states in `a`
/// by their coefficients): P + a·cᵀ + c·aᵀ + P_ss·a·aᵀ, c = P e_src.
#[inline(always)]
fn shear<const K: usize>(p: &mut Cov, a: [(usize, f64); K], src: usize) {
    let c: [f64; N] = std::array::from_fn(|i| p[i][src]);
    let pss = p[src][src];
    for (i, ai) in a {
        for j in 0..N {
            p[i][j] += ai * c[j];
            p[j][i] += c[j] * ai;
        }
        for (k, ak) in a {
            p[i][k] += pss * ai * ak;
        }
    }
}

/// Paired counts (ticks since each wheel's first event, as
/// [`EventOdometry::paired_counts`](super::EventOdometry::paired_counts)
/// gives them) as wheel inputs: each one's travel since the one before, m.
#[derive(Debug, Clone, Copy)]
pub struct CountsToTravel {
    metres_per_tick: (f64, f64),
    last: Option<(f64, f64)>,
}

impl CountsToTravel {
    /// For `params`' wheels and encoders.
    pub fn new(params: &RobotParams) -> Self {
        Self {
            metres_per_tick: params.metres_per_tick(),
            last: None,
        }
    }

    /// The input of `c` (the first travels 0).
    pub fn input(&mut self, c: super::PairedCounts) -> FusionInput {
        let (ml, mr) = self.metres_per_tick;
        let (l0, r0) = self.last.unwrap_or((c.left, c.right));
        self.last = Some((c.left, c.right));
        FusionInput::Wheels {
            t: c.t,
            d_left: (c.left - l0) * ml,
            d_right: (c.right - r0) * mr,
        }
    }
}

/// The wheel inputs of paired counts (see [`CountsToTravel`]).
pub fn wheel_inputs<I>(params: &RobotParams, counts: I) -> impl Iterator<Item = FusionInput>
where
    I: IntoIterator<Item = super::PairedCounts>,
{
    let mut travel = CountsToTravel::new(params);
    counts.into_iter().map(move |c| travel.input(c))
}

/// Two time-ordered streams as one, in time order (a gyro sample first at
/// equal times).
pub fn merge_inputs<W, G>(wheels: W, gyro: G) -> MergeInputs<W::IntoIter, G::IntoIter>
where
    W: IntoIterator<Item = FusionInput>,
    G: IntoIterator<Item = ImuSample>,
{
    MergeInputs {
        wheels: wheels.into_iter().peekable(),
        gyro: gyro.into_iter().peekable(),
    }
}

/// See [`merge_inputs`].
pub struct MergeInputs<W: Iterator, G: Iterator> {
    wheels: std::iter::Peekable<W>,
    gyro: std::iter::Peekable<G>,
}

impl<W, G> Iterator for MergeInputs<W, G>
where
    W: Iterator<Item = FusionInput>,
    G: Iterator<Item = ImuSample>,
{
    type Item = FusionInput;

    fn next(&mut self) -> Option<FusionInput> {
        let gyro_first = match (self.wheels.peek(), self.gyro.peek()) {
            (Some(w), Some(g)) => g.t <= w.t(),
            (None, Some(_)) => true,
            (_, None) => false,
        };
        if gyro_first {
            self.gyro.next().map(FusionInput::Gyro)
        } else {
            self.wheels.next()
        }
    }
}
