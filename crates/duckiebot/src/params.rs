//! Robot parameters, the Duckiebot presets and their validation (MODEL.md §8, §10).

pub use crate::check::ParamError;

use crate::check::{finite, in_range};
use crate::dynamics::Physics;
use crate::encoder::Wheel;
use crate::imu::ImuParams;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Lengths (wheel radii, half axle, the calibration's radius and
/// baseline): 1 mm to 10 m, any wheeled robot.
const LENGTH: (f64, f64) = (1e-3, 10.0);
/// Other positive quantities (gains, masses, motor constants): within
/// twelve orders of magnitude of 1, so that products and quotients stay
/// finite and normal.
const MAGNITUDE: (f64, f64) = (1e-12, 1e12);

/// Duckietown's kinematics calibration: the file
/// `/data/config/calibrations/kinematics/<robot>.yaml` read by the kinematics
/// node (MODEL.md §8). `radius` and `baseline` here are what the node *believes*;
/// the physical wheels are in [`RobotParams`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DutyCycleMap {
    /// Overall gain, dimensionless (default 1.0).
    pub gain: f64,
    /// Trim, dimensionless; positive makes the robot curve left (default 0.0).
    pub trim: f64,
    /// Motor constant k, rad/s per unit duty (default 27.0).
    pub k: f64,
    /// Duty-cycle limit, in (0, 1] (default 1.0).
    pub limit: f64,
    /// Wheel radius the node assumes, m (default 0.0318).
    pub radius: f64,
    /// Distance between the wheels the node assumes, m (default 0.1).
    pub baseline: f64,
    /// Forward speed clamp, m/s (default 1.0).
    pub v_max: f64,
    /// Yaw-rate clamp, rad/s (default 8.0).
    pub omega_max: f64,
    /// The wheels' steady speed just above the motor driver's dead band,
    /// rad/s: the PWM floor makes the speed affine in |u|, about
    /// 14.5·|u| + 4.4 for the DB21M motor (MODEL.md §8.3). 0 (the default,
    /// Duckietown's node) is the proportional law; `calibrate motor` fills
    /// it in. Duckietown's YAML cannot hold it.
    #[serde(default)]
    pub offset: f64,
}

impl DutyCycleMap {
    /// The kinematics node's defaults with the slope and offset of
    /// `physics`' steady law ([`Physics::steady_duty_law`]), to six
    /// significant digits: the map of a robot whose models agree.
    pub fn agreeing_with(physics: &Physics) -> Self {
        let (k, offset) = physics.steady_duty_law();
        let six = |x: f64| format!("{x:.5e}").parse::<f64>().unwrap_or(x);
        Self {
            k: six(k),
            // (What the six digits of a dead zone leave of a floor it takes
            // whole is no offset.)
            offset: if offset.abs() < 1e-5 * k {
                0.0
            } else {
                six(offset)
            },
            ..Self::default()
        }
    }
}

impl Default for DutyCycleMap {
    /// The kinematics node's defaults (MODEL.md §8).
    fn default() -> Self {
        Self {
            gain: 1.0,
            trim: 0.0,
            k: 27.0,
            limit: 1.0,
            radius: 0.0318,
            baseline: 0.1,
            v_max: 1.0,
            omega_max: 8.0,
            offset: 0.0,
        }
    }
}

impl DutyCycleMap {
    /// Checks every field; see [`ParamError`].
    pub fn validate(&self) -> Result<(), ParamError> {
        for (field, value) in [
            ("gain", self.gain),
            ("trim", self.trim),
            ("k", self.k),
            ("limit", self.limit),
            ("radius", self.radius),
            ("baseline", self.baseline),
            ("v_max", self.v_max),
            ("omega_max", self.omega_max),
            ("offset", self.offset),
        ] {
            finite(field, value)?;
        }
        for (field, value) in [
            ("gain", self.gain),
            ("k", self.k),
            ("radius", self.radius),
            ("baseline", self.baseline),
            ("v_max", self.v_max),
            ("omega_max", self.omega_max),
        ] {
            positive(field, value)?;
        }
        in_range("radius", self.radius, LENGTH)?;
        in_range("baseline", self.baseline, LENGTH)?;
        for (field, value) in [
            ("gain", self.gain),
            ("k", self.k),
            ("v_max", self.v_max),
            ("omega_max", self.omega_max),
        ] {
            in_range(field, value, MAGNITUDE)?;
        }
        if self.trim.abs() > MAGNITUDE.1 {
            return Err(ParamError::OutOfRange {
                field: "trim",
                value: self.trim,
                low: -MAGNITUDE.1,
                high: MAGNITUDE.1,
            });
        }
        if !(self.limit > 0.0 && self.limit <= 1.0) {
            return Err(ParamError::LimitOutOfRange(self.limit));
        }
        if self.gain + self.trim <= 0.0 {
            return Err(ParamError::TrimTooLarge {
                wheel: Wheel::Right,
                gain: self.gain,
                trim: self.trim,
            });
        }
        if self.gain - self.trim <= 0.0 {
            return Err(ParamError::TrimTooLarge {
                wheel: Wheel::Left,
                gain: self.gain,
                trim: self.trim,
            });
        }
        // At most the full-duty speed: an offset beyond it leaves no command
        // that gives a speed below it.
        if !(0.0..=self.k * self.limit).contains(&self.offset) {
            return Err(ParamError::OutOfRange {
                field: "offset",
                value: self.offset,
                low: 0.0,
                high: self.k * self.limit,
            });
        }
        Ok(())
    }
}

/// The physical robot as the model sees it: wheel radii, half axle length,
/// encoder resolution, and the kinematics calibration loaded on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotParams {
    /// Preset or file name, for reports (at most 200 characters, no
    /// control characters).
    pub name: String,
    /// R_l, m.
    pub wheel_radius_left: f64,
    /// R_r, m.
    pub wheel_radius_right: f64,
    /// L, half the distance between the wheels' contact points, m (baseline 2L).
    pub half_axle: f64,
    /// N_tot, encoder pulses per wheel revolution (MODEL.md §4).
    pub ticks_per_revolution: u32,
    /// Width of the encoder counter in bits, for unwrapping (the Duckiebot
    /// message carries an `int32`, so 32).
    #[serde(default = "default_counter_bits")]
    pub counter_bits: u32,
    /// Duckietown's kinematics calibration (MODEL.md §8).
    pub kinematics: DutyCycleMap,
    /// Chassis, motors, driver, identified model (MODEL.md §6–8). Estimates:
    /// see [`Physics::db21m_estimate`]. Absent from a TOML file: the DB21M
    /// estimate.
    #[serde(default = "default_physics")]
    pub physics: Physics,
    /// The IMU's gyro (MODEL.md §12). Absent from a TOML file: an
    /// uncalibrated MEMS part.
    #[serde(default)]
    pub imu: ImuParams,
}

fn default_counter_bits() -> u32 {
    32
}

fn default_physics() -> Physics {
    Physics::db21m_estimate(0.0318)
}

/// The names [`RobotParams::preset`] accepts.
pub const PRESET_NAMES: [&str; 4] = ["DB21M", "DB21J", "DB19", "DB18"];

impl RobotParams {
    /// DB21M, the default robot. Wheel radius 0.0318 m, baseline 0.100 m and
    /// gain 1, trim 0, limit 1, v_max 1 m/s, omega_max 8 rad/s are the
    /// Duckietown kinematics node's defaults; 135 ticks per revolution is the
    /// wheel-encoder driver's resolution; its IMU is polled at 30 Hz, as
    /// dt-duckiebot-interface's `imu_node` does (MODEL.md §4, §8, §10, §12).
    ///
    /// One robot: its duty map is its motors' steady law
    /// ([`crate::Physics::steady_duty_law`]: k = 18.87 rad/s per unit duty,
    /// 0.6 m/s at full duty, the motors' dead zone taking the driver's PWM
    /// floor), not the node's default k = 27, which no DB21M motor reaches
    /// (MODEL.md §8.3).
    ///
    /// ```
    /// let p = duckiebot::RobotParams::db21m();
    /// let (k, offset) = p.physics.steady_duty_law();
    /// assert!((p.kinematics.k - k).abs() < 1e-4 && (p.kinematics.offset - offset).abs() < 1e-4);
    /// assert!((p.kinematics.k - 0.6 / 0.0318).abs() < 1e-3 && p.kinematics.offset.abs() < 1e-9);
    /// ```
    pub fn db21m() -> Self {
        let physics = default_physics();
        Self {
            name: "DB21M".into(),
            wheel_radius_left: 0.0318,
            wheel_radius_right: 0.0318,
            half_axle: 0.05,
            ticks_per_revolution: 135,
            counter_bits: 32,
            kinematics: DutyCycleMap::agreeing_with(&physics),
            physics,
            imu: ImuParams {
                rate_hz: 30.0,
                ..ImuParams::default()
            },
        }
    }

    /// DB21J: the DB21 chassis, wheels, motors and encoders with a Jetson Nano
    /// computer; the same kinematics defaults as [`RobotParams::db21m`], its
    /// IMU mounted rotated by π about its y axis (the yaw rate it reads is
    /// the robot's negated: mounting sign −1) (MODEL.md §10, §12).
    pub fn db21j() -> Self {
        let base = Self::db21m();
        Self {
            name: "DB21J".into(),
            imu: ImuParams {
                mounting_sign: -1.0,
                ..base.imu
            },
            ..base
        }
    }

    /// DB19: the same wheels (R = 0.0318 m), baseline 0.100 m and kinematics
    /// defaults; 135-tick encoders as on the DB21 (MODEL.md §4, §10).
    pub fn db19() -> Self {
        Self {
            name: "DB19".into(),
            ..Self::db21m()
        }
    }

    /// DB18, the robot Duckietown's gym simulator models: R = 0.0318 m and a
    /// 0.102 m baseline (the simulator's wheel distance, MODEL.md §10), and the
    /// identified velocity model with the simulator's 0.15 s actuation
    /// delay (MODEL.md §8). The DB18 had no wheel encoders; the 135-tick
    /// resolution of later models is kept so that the sensor model can still
    /// be run on it.
    pub fn db18() -> Self {
        let mut physics = default_physics();
        physics.identified.delay = 0.15;
        Self {
            name: "DB18".into(),
            half_axle: 0.051,
            kinematics: DutyCycleMap {
                baseline: 0.102,
                ..DutyCycleMap::agreeing_with(&physics)
            },
            physics,
            ..Self::db21m()
        }
    }

    /// A preset by name (case-insensitive), or `None`; see [`PRESET_NAMES`].
    ///
    /// ```
    /// let p = duckiebot::RobotParams::preset("db21m").unwrap();
    /// assert_eq!(p.ticks_per_revolution, 135);
    /// assert!((p.baseline() - 0.1).abs() < 1e-15);
    /// ```
    pub fn preset(name: &str) -> Option<Self> {
        match name.to_ascii_uppercase().as_str() {
            "DB21M" => Some(Self::db21m()),
            "DB21J" => Some(Self::db21j()),
            "DB19" => Some(Self::db19()),
            "DB18" => Some(Self::db18()),
            _ => None,
        }
    }

    /// Baseline 2L, m.
    pub fn baseline(&self) -> f64 {
        2.0 * self.half_axle
    }

    /// The duty mapping of this robot's geometry (MODEL.md §8), after a
    /// calibration that moved it away from `before`: the radius the wheels'
    /// mean, the baseline 2L, and the trim that drives the unequal wheels
    /// straight while keeping the motors' share of `before`'s trim —
    /// (g + t)/(g − t) = m·R_l/R_r with m = [(g + t₀)/(g − t₀)]/(R_l₀/R_r₀)
    /// (so t = g(R_l − R_r)/(R_l + R_r) from a robot with equal wheels and
    /// no trim, and a map made whole once stays as it is).
    pub fn whole_kinematics(&self, before: &RobotParams) -> DutyCycleMap {
        let mut m = self.kinematics;
        let b = &before.kinematics;
        let motors = (b.gain + b.trim)
            / (b.gain - b.trim)
            / (before.wheel_radius_left / before.wheel_radius_right);
        let ratio = motors * self.wheel_radius_left / self.wheel_radius_right;
        m.radius = 0.5 * (self.wheel_radius_left + self.wheel_radius_right);
        m.baseline = self.baseline();
        m.trim = m.gain * (ratio - 1.0) / (ratio + 1.0);
        m
    }

    /// Where the duty mapping assumes another robot than odometry does (its
    /// radius not the wheels' mean, its baseline not 2L, by more than
    /// 0.1 %), in words: a robot file's geometry should be one.
    pub fn inconsistencies(&self) -> Vec<String> {
        let mean = 0.5 * (self.wheel_radius_left + self.wheel_radius_right);
        let mut out = Vec::new();
        let k = &self.kinematics;
        if (k.radius / mean - 1.0).abs() > 1e-3 {
            out.push(format!(
                "kinematics.radius {} m is not the wheels' mean radius {mean} m: the duty mapping assumes other wheels than odometry",
                k.radius
            ));
        }
        if (k.baseline / self.baseline() - 1.0).abs() > 1e-3 {
            out.push(format!(
                "kinematics.baseline {} m is not 2·half_axle = {} m: the duty mapping assumes another baseline than odometry",
                k.baseline,
                self.baseline()
            ));
        }
        out
    }

    /// Sets both wheel radii and the half axle from the kinematics
    /// calibration's `radius` and `baseline`, which is what a Duckietown
    /// calibration file says about the robot's geometry.
    pub fn with_geometry_from_calibration(mut self) -> Self {
        self.wheel_radius_left = self.kinematics.radius;
        self.wheel_radius_right = self.kinematics.radius;
        self.half_axle = self.kinematics.baseline / 2.0;
        self
    }

    /// Rim travel of one tick of each wheel, (left, right), m:
    /// d = 2πR/N_tot (MODEL.md §4).
    pub fn metres_per_tick(&self) -> (f64, f64) {
        let n = f64::from(self.ticks_per_revolution);
        (
            TAU * self.wheel_radius_left / n,
            TAU * self.wheel_radius_right / n,
        )
    }

    /// Checks every field; see [`ParamError`].
    ///
    /// ```
    /// let mut p = duckiebot::RobotParams::db21m();
    /// p.wheel_radius_left = -0.03;
    /// assert!(p.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.name.chars().count() > 200 || self.name.chars().any(char::is_control) {
            return Err(ParamError::BadName);
        }
        for (field, value) in [
            ("wheel_radius_left", self.wheel_radius_left),
            ("wheel_radius_right", self.wheel_radius_right),
            ("half_axle", self.half_axle),
        ] {
            finite(field, value)?;
            positive(field, value)?;
            in_range(field, value, LENGTH)?;
        }
        if self.ticks_per_revolution == 0 {
            return Err(ParamError::NoTicks(0));
        }
        if !(2..=63).contains(&self.counter_bits) {
            return Err(ParamError::CounterBits(self.counter_bits));
        }
        self.kinematics.validate()?;
        self.imu.validate()?;
        self.validate_physics()
    }

    fn validate_physics(&self) -> Result<(), ParamError> {
        let ph = &self.physics;
        let (c, m, d, id) = (&ph.chassis, &ph.motor, &ph.driver, &ph.identified);
        for (field, value) in [
            ("physics.chassis.com_offset", c.com_offset),
            ("physics.identified.u2", id.u2),
            ("physics.identified.u3", id.u3),
            ("physics.identified.w2", id.w2),
            ("physics.identified.w3", id.w3),
            ("physics.identified.alpha_u", id.alpha_u),
            ("physics.identified.alpha_w", id.alpha_w),
        ] {
            finite(field, value)?;
            if value.abs() > MAGNITUDE.1 {
                return Err(ParamError::OutOfRange {
                    field,
                    value,
                    low: -MAGNITUDE.1,
                    high: MAGNITUDE.1,
                });
            }
        }
        for (field, value) in [
            ("physics.chassis.mass", c.mass),
            ("physics.chassis.yaw_inertia", c.yaw_inertia),
            ("physics.motor.resistance", m.resistance),
            ("physics.motor.back_emf", m.back_emf),
            ("physics.motor.torque_constant", m.torque_constant),
            ("physics.motor.gear_ratio", m.gear_ratio),
            ("physics.driver.supply_voltage", d.supply_voltage),
        ] {
            finite(field, value)?;
            positive(field, value)?;
            in_range(field, value, MAGNITUDE)?;
        }
        for (field, value) in [
            ("physics.chassis.wheel_inertia", c.wheel_inertia),
            ("physics.motor.inductance", m.inductance),
            ("physics.motor.friction", m.friction),
            ("physics.motor.rotor_inertia", m.rotor_inertia),
            ("physics.motor.dead_zone", m.dead_zone),
            ("physics.driver.dead_band", d.dead_band),
            ("physics.identified.u1", id.u1),
            ("physics.identified.w1", id.w1),
            ("physics.identified.delay", id.delay),
        ] {
            finite(field, value)?;
            if value < 0.0 {
                return Err(ParamError::Negative { field, value });
            }
            if value > MAGNITUDE.1 || (value > 0.0 && value < MAGNITUDE.0) {
                return Err(ParamError::OutOfRange {
                    field,
                    value,
                    low: MAGNITUDE.0,
                    high: MAGNITUDE.1,
                });
            }
        }
        // A motor that the full supply cannot turn drives nothing.
        if m.dead_zone >= d.supply_voltage {
            return Err(ParamError::OutOfRange {
                field: "physics.motor.dead_zone",
                value: m.dead_zone,
                low: 0.0,
                high: d.supply_voltage,
            });
        }
        if m.inductance > 0.0 && m.rotor_inertia <= 0.0 {
            return Err(ParamError::NonPositive {
                field: "physics.motor.rotor_inertia",
                value: m.rotor_inertia,
            });
        }
        Ok(())
    }
}

impl Default for RobotParams {
    /// [`RobotParams::db21m`].
    fn default() -> Self {
        Self::db21m()
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value > 0.0 {
        Ok(())
    } else {
        Err(ParamError::NonPositive { field, value })
    }
}
