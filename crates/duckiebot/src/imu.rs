//! The IMU's gyro about the yaw axis: its model, its parameters in the
//! robot file (`[imu]`) and a seeded simulation of it (MODEL.md §12).
//!
//! ω_m = (1 + s)·σ·ω + b + n: s the scale error, σ = ±1 the mounting sign,
//! n white noise of density N (rad/s/√Hz), b a bias that walks, ḃ = w with
//! w of density K (rad/s²/√Hz).

use crate::check::{ParamError, finite, in_range};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// One IMU message: the yaw rate and, when logged, the accelerations.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// s.
    pub t: f64,
    /// Measured angular velocity about the IMU's z axis, rad/s.
    pub gyro_z: f64,
    /// Linear acceleration (x, y, z), m/s², when logged.
    pub accel: Option<[f64; 3]>,
}

/// Why an IMU sample cannot be used: the one rule of every reader (CSV,
/// bag, MCAP, arrays) and of the live node.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum BadSample {
    /// A yaw rate that is NaN or infinite.
    #[error("the yaw rate {} is not a finite number", crate::Shown(*.0))]
    NonFiniteRate(f64),
    /// A yaw rate beyond any gyro's range.
    #[error(
        "the yaw rate {} rad/s is beyond any gyro's range ({} rad/s): are the rates in °/s?",
        crate::Shown(*.0),
        crate::options::limits::MAX_GYRO_RATE
    )]
    RateTooLarge(f64),
    /// An acceleration that is NaN or infinite.
    #[error("an acceleration is not a finite number")]
    NonFiniteAccel,
}

impl ImuSample {
    /// Whether a yaw rate (rad/s) and accelerations can be used.
    pub fn check(gyro_z: f64, accel: Option<&[f64; 3]>) -> Result<(), BadSample> {
        if !gyro_z.is_finite() {
            return Err(BadSample::NonFiniteRate(gyro_z));
        }
        if gyro_z.abs() > crate::options::limits::MAX_GYRO_RATE {
            return Err(BadSample::RateTooLarge(gyro_z));
        }
        if accel.is_some_and(|a| a.iter().any(|v| !v.is_finite())) {
            return Err(BadSample::NonFiniteAccel);
        }
        Ok(())
    }
}

/// The gyro as the robot file describes it (`[imu]`, MODEL.md §12). For
/// the simulator these are the part's true properties (the turn-on bias is
/// drawn around `bias` with `bias_sigma`); for the filter and calibration
/// they are what is known of it (`bias` and `scale_error` after
/// calibration, `bias_sigma` the prior uncertainty of the bias).
///
/// Defaults: an MPU-6050-class part at 100 Hz, uncalibrated.
///
/// ```
/// let imu = duckiebot::ImuParams::default();
/// assert_eq!(imu.rate_hz, 100.0);
/// // 0.005 °/s/√Hz
/// assert!((imu.noise_density - 0.005_f64.to_radians()).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuParams {
    /// Samples per second.
    pub rate_hz: f64,
    /// White-noise density N of the rate, rad/s/√Hz.
    pub noise_density: f64,
    /// The bias b at turn-on, rad/s (the calibrated value once known).
    pub bias: f64,
    /// Standard deviation of the turn-on bias about `bias`, rad/s (a few
    /// °/s before calibration: 0.035 rad/s, 2 °/s).
    pub bias_sigma: f64,
    /// Density K of the bias's random walk, rad/s²/√Hz.
    pub bias_walk: f64,
    /// Scale error s (0.01 reads 1 % high; from −0.99 to 100, so that a
    /// gyro in °/s, 56.2958, can be said so).
    pub scale_error: f64,
    /// σ: +1 with z up, −1 mounted upside down.
    pub mounting_sign: f64,
}

impl Default for ImuParams {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            noise_density: 8.7e-5,
            bias: 0.0,
            bias_sigma: 0.035,
            bias_walk: 1e-5,
            scale_error: 0.0,
            mounting_sign: 1.0,
        }
    }
}

impl ImuParams {
    /// (1 + s)·σ: the measured rate per true rate.
    pub fn gain(&self) -> f64 {
        (1.0 + self.scale_error) * self.mounting_sign
    }

    /// The true yaw rate a measured one means: (ω_m − b)/((1 + s)·σ).
    pub fn rate(&self, measured: f64, bias: f64) -> f64 {
        (measured - bias) / self.gain()
    }

    /// Refuses non-finite or negative noise, a rate outside [1 Hz, 10 kHz], a
    /// scale error beyond ±50 % and a sign other than ±1.
    pub fn validate(&self) -> Result<(), ParamError> {
        for (field, value) in [
            ("imu.rate_hz", self.rate_hz),
            ("imu.noise_density", self.noise_density),
            ("imu.bias", self.bias),
            ("imu.bias_sigma", self.bias_sigma),
            ("imu.bias_walk", self.bias_walk),
            ("imu.scale_error", self.scale_error),
            ("imu.mounting_sign", self.mounting_sign),
        ] {
            finite(field, value)?;
        }
        // Slower than 1 Hz a gyro cannot follow a turn.
        in_range("imu.rate_hz", self.rate_hz, (1.0, 10_000.0))?;
        for (field, value, high) in [
            ("imu.noise_density", self.noise_density, 1.0),
            ("imu.bias_sigma", self.bias_sigma, 10.0),
            ("imu.bias_walk", self.bias_walk, 1.0),
        ] {
            if value < 0.0 {
                return Err(ParamError::Negative { field, value });
            }
            in_range(field, value, (0.0, high))?;
        }
        in_range("imu.bias", self.bias, (-10.0, 10.0))?;
        // From −0.99 to 100: a gyro a units mix-up scales is said so here
        // (56.2958 for rates in °/s, −0.982547 for rad/s converted again
        // by π/180), as the odometry's refusal of such a gyro suggests.
        in_range("imu.scale_error", self.scale_error, (-0.99, 100.0))?;
        if self.mounting_sign != 1.0 && self.mounting_sign != -1.0 {
            return Err(ParamError::MountingSign(self.mounting_sign));
        }
        Ok(())
    }
}

/// A simulated gyro (MODEL.md §12): samples the true yaw rate at its own
/// rate with white noise, a walking bias drawn at turn-on, the scale error
/// and the mounting sign; seeded.
#[derive(Debug, Clone)]
pub struct GyroSim {
    params: ImuParams,
    rng: Xoshiro256PlusPlus,
    /// The bias now, rad/s.
    bias: f64,
    /// The next sample's time, s.
    next: f64,
    /// How many samples so far (times are t0 + k/rate, no drift).
    k: u64,
    t0: f64,
    /// The last instant and heading [`GyroSim::feed`] was given.
    fed: Option<(f64, f64)>,
    /// The heading at the last sample fed.
    at_last: f64,
}

impl GyroSim {
    /// A gyro turned on at `t0`, its turn-on bias drawn from `seed`.
    pub fn new(params: &ImuParams, t0: f64, seed: u64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
        let z: f64 = StandardNormal.sample(&mut rng);
        Self {
            params: *params,
            rng,
            bias: params.bias + params.bias_sigma * z,
            next: t0,
            k: 0,
            t0,
            fed: None,
            at_last: 0.0,
        }
    }

    /// The true bias now, rad/s.
    pub fn bias(&self) -> f64 {
        self.bias
    }

    /// Feeds the true heading `heading` (rad, unwrapped) at `t` (s, after
    /// the last fed), handing `out` every sample due by then: the heading
    /// is taken as linear between the instants fed, as a simulator's steps
    /// give it. The first call only sets where the heading starts.
    pub fn feed(&mut self, t: f64, heading: f64, mut out: impl FnMut(ImuSample)) {
        let dt = 1.0 / self.params.rate_hz;
        match self.fed {
            None => {
                self.fed = Some((t, heading));
                self.at_last = heading;
                // Samples due before the first instant see no motion.
                while self.next <= t {
                    out(self.sample(0.0));
                }
            }
            Some((t0, h0)) => {
                while self.next <= t {
                    let w = if t > t0 {
                        (self.next - t0) / (t - t0)
                    } else {
                        1.0
                    };
                    let h = h0 + w.clamp(0.0, 1.0) * (heading - h0);
                    let rate = (h - self.at_last) / dt;
                    self.at_last = h;
                    out(self.sample(rate));
                }
                self.fed = Some((t, heading));
            }
        }
    }

    /// When the next sample is due, s.
    pub fn next_time(&self) -> f64 {
        self.next
    }

    /// The sample due now, given the true yaw rate ω (rad/s): its mean
    /// since the sample before (a MEMS part averages internally before it
    /// decimates). The bias then walks to the next sample.
    pub fn sample(&mut self, omega: f64) -> ImuSample {
        let p = &self.params;
        let dt = 1.0 / p.rate_hz;
        let n: f64 = StandardNormal.sample(&mut self.rng);
        let w: f64 = StandardNormal.sample(&mut self.rng);
        // White noise of density N sampled at rate f: σ = N·√f.
        let out = ImuSample {
            t: self.next,
            gyro_z: p.gain() * omega + self.bias + p.noise_density * p.rate_hz.sqrt() * n,
            accel: None,
        };
        self.bias += p.bias_walk * dt.sqrt() * w;
        self.k += 1;
        self.next = self.t0 + self.k as f64 * dt;
        out
    }

    /// Every sample due up to `until` (s), given the true heading (rad,
    /// unwrapped) at each instant.
    pub fn record(&mut self, until: f64, heading: impl Fn(f64) -> f64) -> Vec<ImuSample> {
        let dt = 1.0 / self.params.rate_hz;
        let mut out = Vec::new();
        while self.next <= until {
            let t = self.next;
            let omega = (heading(t) - heading(t - dt)) / dt;
            out.push(self.sample(omega));
        }
        out
    }
}
