//! Forward and inverse kinematics, the instantaneous centre of curvature and
//! Duckietown's duty-cycle mapping (MODEL.md §2, §8).

use crate::params::{DutyCycleMap, RobotParams};
use crate::pose::{Pose2, Twist2, WheelSpeeds};

/// Forward kinematics (MODEL.md §2): wheel speeds (rad/s) → body twist.
///
/// v = (R_r φ̇_r + R_l φ̇_l)/2 (m/s), ω = (R_r φ̇_r − R_l φ̇_l)/(2L) (rad/s).
///
/// ```
/// use duckiebot::{forward, RobotParams, WheelSpeeds};
/// let p = RobotParams::db21m();
/// let t = forward(&p, WheelSpeeds::new(10.0, 10.0));
/// assert!((t.v - 0.318).abs() < 1e-12 && t.omega == 0.0);
/// ```
pub fn forward(params: &RobotParams, wheels: WheelSpeeds) -> Twist2 {
    let (vl, vr) = rim_speeds(params, wheels);
    Twist2 {
        v: 0.5 * (vr + vl),
        omega: (vr - vl) / (2.0 * params.half_axle),
    }
}

/// Inverse kinematics (MODEL.md §2): body twist → wheel speeds (rad/s).
///
/// v_r = v + ωL, v_l = v − ωL, φ̇ = v_wheel / R_wheel.
pub fn inverse(params: &RobotParams, twist: Twist2) -> WheelSpeeds {
    let l = params.half_axle;
    WheelSpeeds {
        left: (twist.v - twist.omega * l) / params.wheel_radius_left,
        right: (twist.v + twist.omega * l) / params.wheel_radius_right,
    }
}

/// Rim speeds (v_l, v_r) = (R_l φ̇_l, R_r φ̇_r), m/s.
pub fn rim_speeds(params: &RobotParams, wheels: WheelSpeeds) -> (f64, f64) {
    (
        params.wheel_radius_left * wheels.left,
        params.wheel_radius_right * wheels.right,
    )
}

/// Pose rate (ẋ, ẏ, θ̇) = (v cos θ, v sin θ, ω) (MODEL.md §2), in m/s, m/s, rad/s.
pub fn pose_rate(pose: &Pose2, twist: Twist2) -> Pose2 {
    let (s, c) = pose.theta.sin_cos();
    Pose2::new(twist.v * c, twist.v * s, twist.omega)
}

/// Where the robot turns about (MODEL.md §2).
///
/// `d` is the signed distance from A along y^r (left positive), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Icc {
    /// Both wheels stopped: no motion, no centre.
    AtRest,
    /// v_r = v_l ≠ 0: a straight line, the centre at infinity.
    Straight,
    /// v_r = −v_l ≠ 0: a spin in place about A (d = 0).
    SpinAboutAxle,
    /// v_l = 0 ≠ v_r: pivot on the left wheel (d = +L).
    PivotLeftWheel,
    /// v_r = 0 ≠ v_l: pivot on the right wheel (d = −L).
    PivotRightWheel,
    /// Any other motion: a circle of signed radius `d` about the point
    /// (0, d) of the body frame.
    Radius {
        /// d = L (v_r + v_l)/(v_r − v_l), m.
        d: f64,
    },
}

impl Icc {
    /// The signed distance d from A along y^r, m, where it is finite.
    pub fn distance(&self, half_axle: f64) -> Option<f64> {
        match *self {
            Icc::AtRest | Icc::Straight => None,
            Icc::SpinAboutAxle => Some(0.0),
            Icc::PivotLeftWheel => Some(half_axle),
            Icc::PivotRightWheel => Some(-half_axle),
            Icc::Radius { d } => Some(d),
        }
    }

    /// The centre in the world frame for a robot at `pose`, m.
    pub fn world_position(&self, pose: &Pose2, half_axle: f64) -> Option<(f64, f64)> {
        let d = self.distance(half_axle)?;
        let (s, c) = pose.theta.sin_cos();
        Some((pose.x - d * s, pose.y + d * c))
    }

    /// A short lowercase name: `at-rest`, `straight`, `spin`, `pivot-left`,
    /// `pivot-right`, `radius`.
    pub fn kind(&self) -> &'static str {
        match self {
            Icc::AtRest => "at-rest",
            Icc::Straight => "straight",
            Icc::SpinAboutAxle => "spin",
            Icc::PivotLeftWheel => "pivot-left",
            Icc::PivotRightWheel => "pivot-right",
            Icc::Radius { .. } => "radius",
        }
    }
}

/// The instantaneous centre of curvature for wheel speeds `wheels` (MODEL.md §2).
///
/// Rim speeds that agree to 1e-12 of the larger are taken as equal, so that a
/// rounding error does not turn a straight line into a 10¹³ m circle.
///
/// ```
/// use duckiebot::{icc, Icc, RobotParams, WheelSpeeds};
/// let p = RobotParams::db21m();
/// assert_eq!(icc(&p, WheelSpeeds::new(0.0, 0.0)), Icc::AtRest);
/// assert_eq!(icc(&p, WheelSpeeds::new(-3.0, 3.0)), Icc::SpinAboutAxle);
/// assert_eq!(icc(&p, WheelSpeeds::new(3.0, 0.0)), Icc::PivotRightWheel);
/// // v_r = 3 v_l: d = L (3 + 1)/(3 − 1) = 2L = 0.1 m to the left.
/// let Icc::Radius { d } = icc(&p, WheelSpeeds::new(1.0, 3.0)) else { panic!() };
/// assert!((d - 0.1).abs() < 1e-12);
/// ```
pub fn icc(params: &RobotParams, wheels: WheelSpeeds) -> Icc {
    let (vl, vr) = rim_speeds(params, wheels);
    let tol = 1e-12 * vl.abs().max(vr.abs());
    let zero_l = vl.abs() <= tol;
    let zero_r = vr.abs() <= tol;
    match (zero_l, zero_r) {
        (true, true) => Icc::AtRest,
        (true, false) => Icc::PivotLeftWheel,
        (false, true) => Icc::PivotRightWheel,
        (false, false) if (vr - vl).abs() <= tol => Icc::Straight,
        (false, false) if (vr + vl).abs() <= tol => Icc::SpinAboutAxle,
        (false, false) => Icc::Radius {
            d: params.half_axle * (vr + vl) / (vr - vl),
        },
    }
}

/// Duty cycles for the two motors, each in [−limit, limit].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DutyCycles {
    /// u_l, dimensionless.
    pub left: f64,
    /// u_r, dimensionless.
    pub right: f64,
}

impl DutyCycles {
    /// Each duty cycle clamped to [−limit, limit].
    pub fn clamped(self, limit: f64) -> Self {
        Self {
            left: clamp_sym(self.left, limit),
            right: clamp_sym(self.right, limit),
        }
    }
}

/// What Duckietown's kinematics node makes of a twist command (MODEL.md §8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DutyCommand {
    /// The twist after clamping to ±v_max, ±omega_max.
    pub twist_clamped: Twist2,
    /// The wheel speeds the node asks for (rad/s), before the duty mapping
    /// (a speed below the mapping's offset gets no duty: MODEL.md §8.3).
    pub wheel_speeds: WheelSpeeds,
    /// Duty cycles before the ±limit clamp.
    pub duty_unclamped: DutyCycles,
    /// Duty cycles sent to the driver.
    pub duty: DutyCycles,
    /// True when either duty cycle hit the limit (the curvature then changes).
    pub saturated: bool,
}

impl DutyCycleMap {
    /// Twist → duty cycles, as the kinematics node does (MODEL.md §8):
    ///
    /// clamp v to ±v_max and ω to ±omega_max; φ̇_r = (v + ½ω·baseline)/radius,
    /// φ̇_l = (v − ½ω·baseline)/radius (rad/s); u_r = (gain + trim)/k · φ̇_r,
    /// u_l = (gain − trim)/k · φ̇_l; clamp each u to ±limit.
    ///
    /// ```
    /// use duckiebot::{DutyCycleMap, Twist2};
    /// let u = DutyCycleMap::default().duty_from_twist(Twist2::new(0.41, 0.0)).duty;
    /// assert!((u.left - 0.47752).abs() < 5e-6 && (u.right - 0.47752).abs() < 5e-6);
    /// ```
    pub fn duty_from_twist(&self, twist: Twist2) -> DutyCommand {
        let v = clamp_sym(twist.v, self.v_max);
        let omega = clamp_sym(twist.omega, self.omega_max);
        let half = 0.5 * omega * self.baseline;
        let wheel_speeds = WheelSpeeds::new((v - half) / self.radius, (v + half) / self.radius);
        let raw = self.duty_from_wheel_speeds(wheel_speeds);
        let duty = raw.clamped(self.limit);
        DutyCommand {
            wheel_speeds,
            twist_clamped: Twist2::new(v, omega),
            duty_unclamped: raw,
            saturated: duty != raw,
            duty,
        }
    }

    /// Duty cycles → the wheel speeds the node assumes they give (MODEL.md §8
    /// inverted): each u clamped to ±limit, then φ̇_r = u_r k/(gain + trim),
    /// φ̇_l = u_l k/(gain − trim), rad/s, and a moving wheel `offset` faster
    /// (§8.3).
    ///
    /// ```
    /// use duckiebot::{DutyCycleMap, DutyCycles};
    /// let w = DutyCycleMap::default().wheel_speeds_from_duty(DutyCycles { left: 0.5, right: 2.0 });
    /// assert_eq!((w.left, w.right), (13.5, 27.0));
    /// ```
    pub fn wheel_speeds_from_duty(&self, duty: DutyCycles) -> WheelSpeeds {
        let speed = |u: f64, g: f64| {
            let u = clamp_sym(u, self.limit);
            if u == 0.0 {
                0.0
            } else {
                u * self.k / g + u.signum() * self.offset
            }
        };
        WheelSpeeds {
            left: speed(duty.left, self.gain - self.trim),
            right: speed(duty.right, self.gain + self.trim),
        }
    }

    /// Wheel speeds (rad/s) → the duty cycles that give them, *before* the
    /// ±limit clamp: u = (gain ± trim)/k · sign(φ̇)·(|φ̇| − offset), none
    /// for a speed the motor cannot hold steadily below its offset (see
    /// [`DutyCycles::clamped`]).
    ///
    /// ```
    /// use duckiebot::{DutyCycleMap, WheelSpeeds};
    /// let map = DutyCycleMap { k: 14.5, offset: 4.4, ..DutyCycleMap::default() };
    /// let u = map.duty_from_wheel_speeds(WheelSpeeds::new(-8.75, 2.0));
    /// assert!((u.left + 0.3).abs() < 1e-12 && u.right == 0.0);
    /// ```
    pub fn duty_from_wheel_speeds(&self, wheels: WheelSpeeds) -> DutyCycles {
        let duty = |w: f64, g: f64| g / self.k * w.signum() * (w.abs() - self.offset).max(0.0);
        DutyCycles {
            left: duty(wheels.left, self.gain - self.trim),
            right: duty(wheels.right, self.gain + self.trim),
        }
    }
}

/// Clamps `x` to [−limit, limit]; NaN stays NaN.
fn clamp_sym(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}
