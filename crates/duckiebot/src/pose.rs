//! Planar poses, twists, wheel speeds and the SE(2) helpers (MODEL.md §1, §3).

use serde::{Deserialize, Serialize};

/// Pose of A, the midpoint of the wheel axle, in the world frame (MODEL.md §1).
///
/// `x`, `y` in metres; `theta` in radians, counter-clockwise from x^w to x^r,
/// kept **unwrapped** (continuous).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// World x of A, m.
    pub x: f64,
    /// World y of A, m.
    pub y: f64,
    /// Heading, rad, unwrapped.
    pub theta: f64,
}

impl Pose2 {
    /// A pose from its three coordinates (m, m, rad).
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// The composition `self ⊕ local`: `local` is expressed in the frame of
    /// `self`.
    ///
    /// ```
    /// use duckiebot::Pose2;
    /// let a = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
    /// let b = a.compose(&Pose2::new(1.0, 0.0, 0.0));
    /// assert!((b.x - 1.0).abs() < 1e-12 && (b.y - 1.0).abs() < 1e-12);
    /// ```
    pub fn compose(&self, local: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: self.x + c * local.x - s * local.y,
            y: self.y + s * local.x + c * local.y,
            theta: self.theta + local.theta,
        }
    }

    /// `other` in the frame of `self`: the inverse of [`Pose2::compose`],
    /// `self.compose(&self.relative(other)) == other`.
    ///
    /// ```
    /// use duckiebot::Pose2;
    /// let a = Pose2::new(1.0, 0.0, std::f64::consts::FRAC_PI_2);
    /// let b = a.relative(&Pose2::new(1.0, 1.0, 0.0));
    /// assert!((b.x - 1.0).abs() < 1e-12 && b.y.abs() < 1e-12);
    /// ```
    pub fn relative(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        Pose2::new(c * dx + s * dy, -s * dx + c * dy, other.theta - self.theta)
    }

    /// Euclidean distance between the positions of two poses, m.
    #[inline]
    pub fn distance(&self, other: &Pose2) -> f64 {
        let (dx, dy) = (self.x - other.x, self.y - other.y);
        (dx * dx + dy * dy).sqrt()
    }

    /// True when all three coordinates are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

/// Body twist: forward speed of A and yaw rate (MODEL.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist2 {
    /// Forward speed of A along x^r, m/s.
    pub v: f64,
    /// Yaw rate θ̇, rad/s (counter-clockwise positive).
    pub omega: f64,
}

impl Twist2 {
    /// A twist from v (m/s) and ω (rad/s).
    pub const fn new(v: f64, omega: f64) -> Self {
        Self { v, omega }
    }
}

/// Angular speeds of the two wheels, rad/s; positive drives the robot forward
/// (MODEL.md §1).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelSpeeds {
    /// φ̇_l, rad/s.
    pub left: f64,
    /// φ̇_r, rad/s.
    pub right: f64,
}

impl WheelSpeeds {
    /// Wheel speeds from φ̇_l and φ̇_r (rad/s).
    pub const fn new(left: f64, right: f64) -> Self {
        Self { left, right }
    }
}

/// Wraps an angle to (−π, π] (MODEL.md §1: only for user-facing output).
///
/// ```
/// use duckiebot::wrap_angle;
/// assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
/// assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
/// ```
pub fn wrap_angle(theta: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut a = theta.rem_euclid(TAU);
    if a > PI {
        a -= TAU;
    }
    a
}

/// Yaw (rotation about z, rad) of the unit quaternion (x, y, z, w), as
/// motion capture and ROS poses give orientation:
/// atan2(2(wz + xy), 1 − 2(y² + z²)).
///
/// ```
/// let (s, c) = (0.6f64).sin_cos(); // a 1.2 rad turn about z
/// assert!((duckiebot::yaw_from_quaternion(0.0, 0.0, s, c) - 1.2).abs() < 1e-15);
/// ```
pub fn yaw_from_quaternion(x: f64, y: f64, z: f64, w: f64) -> f64 {
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// The yaw of a quaternion of any length, normalised first (files round
/// their quaternions); `None` for a zero or non-finite one, which is no
/// rotation at all.
///
/// ```
/// let (s, c) = (0.6f64).sin_cos();
/// let yaw = duckiebot::yaw_of_quaternion(0.0, 0.0, 3.0 * s, 3.0 * c).unwrap();
/// assert!((yaw - 1.2).abs() < 1e-15);
/// assert_eq!(duckiebot::yaw_of_quaternion(0.0, 0.0, 0.0, 0.0), None);
/// ```
pub fn yaw_of_quaternion(x: f64, y: f64, z: f64, w: f64) -> Option<f64> {
    // Scaled by the largest component first, so that neither 1e300 nor
    // 1e-170 over- or underflows the norm.
    let m = x.abs().max(y.abs()).max(z.abs()).max(w.abs());
    if !(m.is_finite() && m > 0.0) {
        return None;
    }
    let (x, y, z, w) = (x / m, y / m, z / m, w / m);
    let n = (x * x + y * y + z * z + w * w).sqrt();
    Some(yaw_from_quaternion(x / n, y / n, z / n, w / n))
}

/// sin(h)/h, smooth through h = 0: a Taylor series for |h| < 0.5 (error below
/// 3e-17), `sin(h)/h` beyond.
#[inline]
pub fn sinc(h: f64) -> f64 {
    if h.abs() < 0.5 {
        sinc_series(h * h)
    } else {
        h.sin() / h
    }
}

/// Series of sin(h)/h in u = h², exact to rounding for |h| < 0.5:
/// Σ (−u)ᵏ/(2k+1)!, k = 0…6, by Horner with constant coefficients.
#[inline(always)]
pub(crate) fn sinc_series(u: f64) -> f64 {
    const C: [f64; 7] = [
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
    ];
    horner(u, &C)
}

#[inline(always)]
fn horner(u: f64, c: &[f64]) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * u + k)
}

/// Implements `approx`'s comparisons field by field (the largest of the
/// fields' differences decides), so tests can write
/// `assert_abs_diff_eq!(pose, expected, epsilon = 1e-12)`.
macro_rules! approx_fields {
    ($t:ty, $($f:ident),+) => {
        impl approx::AbsDiffEq for $t {
            type Epsilon = f64;
            fn default_epsilon() -> f64 {
                f64::EPSILON
            }
            fn abs_diff_eq(&self, other: &Self, epsilon: f64) -> bool {
                $(self.$f.abs_diff_eq(&other.$f, epsilon))&&+
            }
        }
        impl approx::RelativeEq for $t {
            fn default_max_relative() -> f64 {
                f64::EPSILON
            }
            fn relative_eq(&self, other: &Self, epsilon: f64, max_relative: f64) -> bool {
                $(self.$f.relative_eq(&other.$f, epsilon, max_relative))&&+
            }
        }
    };
}

approx_fields!(Pose2, x, y, theta);
approx_fields!(Twist2, v, omega);
approx_fields!(WheelSpeeds, left, right);

/// A number for a message: as written when it reads well, in e-notation
/// when it would take dozens of digits (`1e300`, `1e-320`; Rust's `{}`
/// writes every digit of those).
///
/// ```
/// use duckiebot::Shown;
/// assert_eq!(Shown(0.005).to_string(), "0.005");
/// assert_eq!(Shown(1e300).to_string(), "1e300");
/// assert_eq!(Shown(-1e-320).to_string(), "-1e-320");
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shown(pub f64);

impl std::fmt::Display for Shown {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || (1e-4..1e7).contains(&a) || !a.is_finite() {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}
