//! Pose steps over one interval (MODEL.md §3).
//!
//! Each step takes the travel of A, d_A = (d_r + d_l)/2 (m), and the heading
//! change Δθ = (d_r − d_l)/(2L) (rad) over the interval.

use crate::pose::{Pose2, sinc};
use std::str::FromStr;

/// How a pose is advanced over one interval (MODEL.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PoseStep {
    /// The lecture's and the course exercise's update, heading at the start:
    /// x += d_A cos θ, y += d_A sin θ, θ += Δθ.
    Euler,
    /// Duckietown's dead-reckoning node: θ += Δθ first, then
    /// x += d_A cos θ', y += d_A sin θ' with the new heading.
    EulerNewHeading,
    /// Second order: x += d_A cos(θ + Δθ/2), y += d_A sin(θ + Δθ/2).
    Midpoint,
    /// The SE(2) exponential, exact for constant wheel speeds over the interval:
    /// x += d_A (sin(θ+Δθ) − sin θ)/Δθ, y −= d_A (cos(θ+Δθ) − cos θ)/Δθ,
    /// computed as a chord d_A·sinc(Δθ/2) along θ + Δθ/2, with a series for
    /// sinc so that it is smooth through Δθ = 0.
    #[default]
    Exact,
}

/// Every [`PoseStep`], in the order reports list them.
pub const POSE_STEPS: [PoseStep; 4] = [
    PoseStep::Euler,
    PoseStep::EulerNewHeading,
    PoseStep::Midpoint,
    PoseStep::Exact,
];

crate::choice!(PoseStep, "method", POSE_STEPS, [
    Euler => "euler",
    EulerNewHeading => "euler-new-heading",
    Midpoint => "midpoint",
    Exact => "exact",
]);

impl PoseStep {
    /// Advances `pose` by d_A (m) and Δθ (rad). Reference implementation with
    /// one `sin_cos` per step; [`HeadingIntegrator`] is the fast equivalent.
    ///
    /// ```
    /// use duckiebot::{Pose2, PoseStep};
    /// // A quarter circle of radius 1: d_A = π/2, Δθ = π/2 → (1, 1, π/2).
    /// let q = PoseStep::Exact.apply(Pose2::default(), std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
    /// assert!((q.x - 1.0).abs() < 1e-12 && (q.y - 1.0).abs() < 1e-12);
    /// ```
    pub fn apply(self, pose: Pose2, d_center: f64, d_theta: f64) -> Pose2 {
        let (chord, dir) = match self {
            PoseStep::Euler => (d_center, pose.theta),
            PoseStep::EulerNewHeading => (d_center, pose.theta + d_theta),
            PoseStep::Midpoint => (d_center, pose.theta + 0.5 * d_theta),
            PoseStep::Exact => (d_center * sinc(0.5 * d_theta), pose.theta + 0.5 * d_theta),
        };
        let (s, c) = dir.sin_cos();
        Pose2::new(pose.x + chord * c, pose.y + chord * s, pose.theta + d_theta)
    }
}

/// Steps between exact re-synchronisations of the heading's (cos, sin) with θ.
const RESYNC_EVERY: u32 = 1024;

/// One pose step method as a zero-sized type, so that code generic over it
/// is compiled once per method and a loop inside it does not branch on the
/// method; [`with_method!`] picks the type from a [`PoseStep`] by an
/// exhaustive match, so a new method cannot be forgotten.
pub(crate) trait StepMethod {
    /// The step in the frame of the heading at the start (forward, left),
    /// from d_A, the rotation (cos Δθ, sin Δθ) and the
    /// [`arc_coefficients`] (A, B) of Δθ.
    fn frame(d_center: f64, cos_d: f64, sin_d: f64, a: f64, b: f64) -> (f64, f64);
}

/// [`PoseStep::Euler`].
pub(crate) struct EulerStep;
/// [`PoseStep::EulerNewHeading`].
pub(crate) struct EulerNewHeadingStep;
/// [`PoseStep::Midpoint`].
pub(crate) struct MidpointStep;
/// [`PoseStep::Exact`].
pub(crate) struct ExactStep;

impl StepMethod for EulerStep {
    #[inline(always)]
    fn frame(d_center: f64, _: f64, _: f64, _: f64, _: f64) -> (f64, f64) {
        (d_center, 0.0)
    }
}

impl StepMethod for EulerNewHeadingStep {
    #[inline(always)]
    fn frame(d_center: f64, cos_d: f64, sin_d: f64, _: f64, _: f64) -> (f64, f64) {
        (d_center * cos_d, d_center * sin_d)
    }
}

impl StepMethod for MidpointStep {
    #[inline(always)]
    fn frame(d_center: f64, _: f64, _: f64, a: f64, b: f64) -> (f64, f64) {
        // A + iB = sinc(Δθ/2) e^{iΔθ/2}: its direction is the mid-heading.
        let k = d_center / a.hypot(b);
        (k * a, k * b)
    }
}

impl StepMethod for ExactStep {
    #[inline(always)]
    fn frame(d_center: f64, _: f64, _: f64, a: f64, b: f64) -> (f64, f64) {
        (d_center * a, d_center * b)
    }
}

/// Evaluates `$body` with the type `$m` set to the [`StepMethod`] of
/// `$method`, a [`PoseStep`].
macro_rules! with_method {
    ($method:expr, $m:ident => $body:expr) => {
        match $method {
            $crate::integrate::PoseStep::Euler => {
                type $m = $crate::integrate::EulerStep;
                $body
            }
            $crate::integrate::PoseStep::EulerNewHeading => {
                type $m = $crate::integrate::EulerNewHeadingStep;
                $body
            }
            $crate::integrate::PoseStep::Midpoint => {
                type $m = $crate::integrate::MidpointStep;
                $body
            }
            $crate::integrate::PoseStep::Exact => {
                type $m = $crate::integrate::ExactStep;
                $body
            }
        }
    };
}
pub(crate) use with_method;

/// Below this |Δθ| (rad) [`arc_coefficients`] uses its series.
const SERIES_LIMIT: f64 = 0.3;

/// The arc's coefficients (A, B) = (sin Δθ / Δθ, (1 − cos Δθ)/Δθ), so that
/// the exact step is x + i·y += d_A (A + iB) e^{iθ} and the heading turns by
/// cos Δθ = 1 − Δθ B, sin Δθ = Δθ A. For |Δθ| < 0.3 both come from their
/// Taylor series in u = Δθ² (six terms each, truncation below 1e-16,
/// evaluated by Estrin's scheme for a short dependency chain), so they are
/// smooth through Δθ = 0; beyond, from `sin_cos`.
#[inline(always)]
pub(crate) fn arc_coefficients(d_theta: f64) -> (f64, f64) {
    if series_holds(d_theta) {
        arc_series(d_theta)
    } else {
        arc_trig(d_theta)
    }
}

/// Whether [`arc_series`] is exact to rounding at this Δθ.
#[inline(always)]
pub(crate) fn series_holds(d_theta: f64) -> bool {
    d_theta.abs() < SERIES_LIMIT
}

/// [`arc_coefficients`] by `sin_cos`, for |Δθ| ≥ 0.3 rad.
#[inline(never)]
pub(crate) fn arc_trig(d_theta: f64) -> (f64, f64) {
    let (s, c) = d_theta.sin_cos();
    (s / d_theta, (1.0 - c) / d_theta)
}

/// [`arc_coefficients`] by the series: branch-free, so that a loop of them
/// vectorises; exact to rounding where [`series_holds`].
#[inline(always)]
pub(crate) fn arc_series(d_theta: f64) -> (f64, f64) {
    {
        // Σ (−u)ᵏ/(2k+1)! and Σ (−u)ᵏ/(2k+2)!, k = 0…5.
        const A: [f64; 6] = [
            1.0,
            -1.0 / 6.0,
            1.0 / 120.0,
            -1.0 / 5040.0,
            1.0 / 362_880.0,
            -1.0 / 39_916_800.0,
        ];
        const B: [f64; 6] = [
            1.0 / 2.0,
            -1.0 / 24.0,
            1.0 / 720.0,
            -1.0 / 40_320.0,
            1.0 / 3_628_800.0,
            -1.0 / 479_001_600.0,
        ];
        let u = d_theta * d_theta;
        let u2 = u * u;
        let estrin =
            |c: &[f64; 6]| (c[0] + c[1] * u) + u2 * ((c[2] + c[3] * u) + u2 * (c[4] + c[5] * u));
        (estrin(&A), estrin(&B) * d_theta)
    }
}

/// The fast pose integrator: keeps (cos θ, sin θ) and turns it by each step's
/// rotation, from `arc_coefficients`, so a step costs a few multiplications
/// instead of a `sin_cos`. Every 1024 steps the pair is recomputed from θ, so
/// rounding cannot accumulate. Agrees with [`PoseStep::apply`] to about
/// 1e-15 per step.
#[derive(Debug, Clone, Copy)]
pub struct HeadingIntegrator {
    method: PoseStep,
    pose: Pose2,
    cos: f64,
    sin: f64,
    since_resync: u32,
}

impl HeadingIntegrator {
    /// Starts at `pose`.
    pub fn new(method: PoseStep, pose: Pose2) -> Self {
        let (sin, cos) = pose.theta.sin_cos();
        Self {
            method,
            pose,
            cos,
            sin,
            since_resync: 0,
        }
    }

    /// The current pose.
    #[inline]
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The method in use.
    pub fn method(&self) -> PoseStep {
        self.method
    }

    /// Advances by d_A (m) and Δθ (rad).
    #[inline]
    pub fn step(&mut self, d_center: f64, d_theta: f64) {
        with_method!(self.method, M => self.step_as::<M>(d_center, d_theta))
    }

    /// [`HeadingIntegrator::step`] with the method `M` fixed at compile
    /// time; `M` must match `self.method`.
    #[inline(always)]
    pub(crate) fn step_as<M: StepMethod>(&mut self, d_center: f64, d_theta: f64) {
        let (a, b) = arc_coefficients(d_theta);
        self.step_with::<M>(d_center, d_theta, a, b);
    }

    /// [`HeadingIntegrator::step_as`] with the [`arc_coefficients`] of
    /// `d_theta` already computed.
    #[inline(always)]
    pub(crate) fn step_with<M: StepMethod>(&mut self, d_center: f64, d_theta: f64, a: f64, b: f64) {
        let (cos_d, sin_d) = (1.0 - d_theta * b, d_theta * a);
        let (c, s) = (self.cos, self.sin);
        let (c_new, s_new) = (c * cos_d - s * sin_d, s * cos_d + c * sin_d);
        // The step in the frame of the heading at the start: (forward, left).
        let (f, l) = M::frame(d_center, cos_d, sin_d, a, b);
        self.pose.x += c * f - s * l;
        self.pose.y += s * f + c * l;
        self.pose.theta += d_theta;
        self.since_resync += 1;
        if self.since_resync >= RESYNC_EVERY {
            self.since_resync = 0;
            (self.sin, self.cos) = self.pose.theta.sin_cos();
        } else {
            (self.cos, self.sin) = (c_new, s_new);
        }
    }
}

/// How the simulator integrates a model over one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integrator {
    /// Forward Euler on the model's velocity states from the previous
    /// velocities, then the exact SE(2) pose step with the updated velocities
    /// held over the step (duckietown-world's scheme; first order).
    Euler,
    /// Classical fourth-order Runge–Kutta on the whole state.
    Rk4,
    /// Adaptive Dormand–Prince 5(4) with these tolerances, as many internal
    /// steps as the tolerance needs within each time step.
    Dopri5 {
        /// Absolute tolerance per state component (SI units).
        atol: f64,
        /// Relative tolerance.
        rtol: f64,
    },
}

impl Integrator {
    /// The largest h/τ for which the method is stable on ẏ = −y/τ: 2 for
    /// forward Euler (|1 − h/τ| ≤ 1), 2.785 for RK4 (the real end of its
    /// stability region, |1 + z + z²/2 + z³/6 + z⁴/24| ≤ 1 at z = −2.785);
    /// `None` for the adaptive method, which chooses its own steps.
    pub fn stability_limit(&self) -> Option<f64> {
        match self {
            Integrator::Euler => Some(2.0),
            Integrator::Rk4 => Some(2.785),
            Integrator::Dopri5 { .. } => None,
        }
    }

    /// Which method this is.
    pub fn kind(&self) -> IntegratorKind {
        match self {
            Integrator::Euler => IntegratorKind::Euler,
            Integrator::Rk4 => IntegratorKind::Rk4,
            Integrator::Dopri5 { .. } => IntegratorKind::Dopri5,
        }
    }

    /// `euler`, `rk4` or `dopri5`.
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// The method `kind`; `dopri5` with `tolerance` as its absolute and
    /// relative tolerance.
    pub fn of(kind: IntegratorKind, tolerance: f64) -> Self {
        match kind {
            IntegratorKind::Euler => Integrator::Euler,
            IntegratorKind::Rk4 => Integrator::Rk4,
            IntegratorKind::Dopri5 => Integrator::Dopri5 {
                atol: tolerance,
                rtol: tolerance,
            },
        }
    }
}

/// The [`Integrator`] methods by name, without their tolerances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegratorKind {
    /// [`Integrator::Euler`].
    Euler,
    /// [`Integrator::Rk4`].
    Rk4,
    /// [`Integrator::Dopri5`].
    Dopri5,
}

/// Every [`IntegratorKind`].
pub const INTEGRATORS: [IntegratorKind; 3] = [
    IntegratorKind::Euler,
    IntegratorKind::Rk4,
    IntegratorKind::Dopri5,
];

crate::choice!(IntegratorKind, "integrator", INTEGRATORS, [
    Euler => "euler",
    Rk4 => "rk4",
    Dopri5 => "dopri5",
]);

impl FromStr for Integrator {
    type Err = crate::UnknownChoice;
    /// `dopri5` gets atol = 1e-9, rtol = 1e-7.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s.parse::<IntegratorKind>()? {
            IntegratorKind::Dopri5 => Integrator::Dopri5 {
                atol: 1e-9,
                rtol: 1e-7,
            },
            kind => Integrator::of(kind, 0.0),
        })
    }
}

#[inline(always)]
fn axpy<const N: usize>(y: &[f64; N], h: f64, terms: &[(f64, &[f64; N])]) -> [f64; N] {
    let mut out = *y;
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (c, k) in terms {
            acc += c * k[i];
        }
        *o += h * acc;
    }
    out
}

/// One explicit Euler step of ẏ = f(y): y + h f(y).
pub fn euler_step<const N: usize>(
    f: impl Fn(&[f64; N]) -> [f64; N],
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k = f(y);
    axpy(y, h, &[(1.0, &k)])
}

/// One classical Runge–Kutta step of ẏ = f(y).
#[inline]
pub fn rk4_step<const N: usize>(
    f: impl Fn(&[f64; N]) -> [f64; N],
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k1 = f(y);
    let k2 = f(&axpy(y, 0.5 * h, &[(1.0, &k1)]));
    let k3 = f(&axpy(y, 0.5 * h, &[(1.0, &k2)]));
    let k4 = f(&axpy(y, h, &[(1.0, &k3)]));
    axpy(
        y,
        h / 6.0,
        &[(1.0, &k1), (2.0, &k2), (2.0, &k3), (1.0, &k4)],
    )
}

/// Why an adaptive step gave up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    /// The step size fell below 1e-12 of the interval (a singularity, or a
    /// tolerance the problem cannot meet).
    #[error("the adaptive step size fell to {h:e} s: the tolerance cannot be met")]
    StepTooSmall {
        /// The last step size tried, s.
        h: f64,
    },
    /// The state became NaN or infinite.
    #[error("the state became non-finite")]
    NonFinite,
}

/// Dormand–Prince 5(4) with step-size control (Hairer, Nørsett & Wanner,
/// "Solving ODEs I", II.5): the fifth-order solution is kept, the embedded
/// fourth-order one gives the error estimate, measured as the RMS over the
/// components of eᵢ/(atol + rtol·max(|yᵢ|, |y'ᵢ|)) and kept ≤ 1.
#[derive(Debug, Clone, Copy)]
pub struct Dopri5 {
    /// Absolute tolerance.
    pub atol: f64,
    /// Relative tolerance.
    pub rtol: f64,
    /// The step size to try next, s (0: choose from the first interval).
    pub h: f64,
    /// Steps taken so far, accepted and rejected.
    pub steps: (u64, u64),
}

impl Dopri5 {
    /// A stepper with these tolerances.
    pub fn new(atol: f64, rtol: f64) -> Self {
        Self {
            atol,
            rtol,
            h: 0.0,
            steps: (0, 0),
        }
    }

    /// Integrates ẏ = f(y) from `y` over an interval of length `span` (s),
    /// landing exactly on its end.
    pub fn advance<const N: usize>(
        &mut self,
        f: impl Fn(&[f64; N]) -> [f64; N],
        y: &[f64; N],
        span: f64,
    ) -> Result<[f64; N], OdeError> {
        const C2: f64 = 1.0 / 5.0;
        const A3: [f64; 2] = [3.0 / 40.0, 9.0 / 40.0];
        const A4: [f64; 3] = [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0];
        const A5: [f64; 4] = [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
        ];
        const A6: [f64; 5] = [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
        ];
        const B: [f64; 6] = [
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ];
        // b − b* (fifth minus fourth order), for the error estimate.
        const E: [f64; 7] = [
            71.0 / 57600.0,
            0.0,
            -71.0 / 16695.0,
            71.0 / 1920.0,
            -17253.0 / 339200.0,
            22.0 / 525.0,
            -1.0 / 40.0,
        ];
        let mut y = *y;
        let mut done = 0.0;
        let mut h = if self.h > 0.0 { self.h.min(span) } else { span };
        let mut k1 = f(&y);
        while done < span {
            let last = h >= span - done;
            if last {
                h = span - done;
            }
            let k2 = f(&axpy(&y, h, &[(C2, &k1)]));
            let k3 = f(&axpy(&y, h, &[(A3[0], &k1), (A3[1], &k2)]));
            let k4 = f(&axpy(&y, h, &[(A4[0], &k1), (A4[1], &k2), (A4[2], &k3)]));
            let k5 = f(&axpy(
                &y,
                h,
                &[(A5[0], &k1), (A5[1], &k2), (A5[2], &k3), (A5[3], &k4)],
            ));
            let k6 = f(&axpy(
                &y,
                h,
                &[
                    (A6[0], &k1),
                    (A6[1], &k2),
                    (A6[2], &k3),
                    (A6[3], &k4),
                    (A6[4], &k5),
                ],
            ));
            let y5 = axpy(
                &y,
                h,
                &[
                    (B[0], &k1),
                    (B[2], &k3),
                    (B[3], &k4),
                    (B[4], &k5),
                    (B[5], &k6),
                ],
            );
            let k7 = f(&y5);
            let mut sum = 0.0;
            for i in 0..N {
                let e = h
                    * (E[0] * k1[i]
                        + E[2] * k3[i]
                        + E[3] * k4[i]
                        + E[4] * k5[i]
                        + E[5] * k6[i]
                        + E[6] * k7[i]);
                let scale = self.atol + self.rtol * y[i].abs().max(y5[i].abs());
                sum += (e / scale) * (e / scale);
            }
            let err = (sum / N as f64).sqrt();
            if !err.is_finite() || y5.iter().any(|v| !v.is_finite()) {
                if h < 1e-12 * span {
                    return Err(OdeError::NonFinite);
                }
                self.steps.1 += 1;
                h *= 0.2;
                continue;
            }
            let factor = if err == 0.0 {
                5.0
            } else {
                (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
            };
            if err <= 1.0 {
                self.steps.0 += 1;
                done = if last { span } else { done + h };
                y = y5;
                k1 = k7; // first same as last
                if !last {
                    self.h = h * factor;
                }
                h *= factor;
            } else {
                self.steps.1 += 1;
                h *= factor.min(1.0);
                if h < 1e-12 * span {
                    return Err(OdeError::StepTooSmall { h });
                }
            }
        }
        Ok(y)
    }
}
