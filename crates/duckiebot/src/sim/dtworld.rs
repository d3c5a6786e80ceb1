//! duckietown-world's DB18 platform dynamics, step for step (MODEL.md
//! §8.4): the identified velocity model as duckietown-world's
//! `DynamicModel` integrates it, behind its `ApplyDelay` wrapper, with that
//! wrapper's own clock and rounding, so that the Duckietown gym simulator
//! can swap it in and see the same poses.
//!
//! It differs from [`Simulator`](super::Simulator) with the `pwm` model in
//! the delay only: duckietown-world stamps each command with a clock summed
//! step by step (t += dt) and picks the command nearest to t − delay by
//! exact float comparisons, so at 30 Hz and 0.15 s (4.5 steps, a tie every
//! step) rounding decides between a lag of 3 and of 4 steps (45 and 251 of
//! 296 steps in a 10 s run). The simulator breaks such ties the same way
//! every step; this type breaks them as duckietown-world does.

use crate::dynamics::IdentifiedModel;

// (duckietown-world's `get_DB18_nominal(delay)` is
// `IdentifiedModel { delay, ..IdentifiedModel::default() }`: its left and
// right duty gains are equal, α_u and α_w.)

/// The state after some steps: the pose as duckietown-world keeps it (a
/// rotation and a translation, composed step by step), the body-frame
/// velocities, the clock and the commands still to be applied.
#[derive(Debug, Clone, PartialEq)]
pub struct DtwState {
    /// Translation, m.
    pub x: f64,
    /// m.
    pub y: f64,
    /// cos θ and sin θ of the rotation.
    pub rotation: (f64, f64),
    /// Forward speed, m/s.
    pub v: f64,
    /// Yaw rate, rad/s.
    pub omega: f64,
    /// The clock, s: t0 plus every dt, summed.
    pub t: f64,
    /// The commands given (left, right) and their stamps.
    buffer: Vec<(f64, [f64; 2])>,
}

/// Why a state or a step of the DB18 dynamics was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DtwError {
    /// Not a state a robot can be in.
    #[error("{0}")]
    State(String),
    /// Not a step the clock can take.
    #[error("{0}")]
    Step(String),
}

/// The largest clock a state may start at, s (its steps of a frame must
/// still move it: at 10¹⁰ s a step is exact to 2 µs).
pub const MAX_T0: f64 = 1e10;
/// The fastest a state may move at the start, m/s, and turn, rad/s (the
/// DB18's own speeds are under 1 m/s and 10 rad/s).
pub const MAX_SPEED: (f64, f64) = (100.0, 1000.0);

impl DtwState {
    /// [`DtwState::new`], refused unless every number is finite, `t0` within
    /// ±[`MAX_T0`], the position within 10⁹ m, the speeds within
    /// [`MAX_SPEED`] and the rotation one (to 10⁻⁶).
    pub fn checked(
        t0: f64,
        x: f64,
        y: f64,
        rotation: (f64, f64),
        v: f64,
        omega: f64,
    ) -> Result<Self, DtwError> {
        let bad = |why: String| Err(DtwError::State(why));
        let all = [t0, x, y, rotation.0, rotation.1, v, omega];
        if !all.iter().all(|a| a.is_finite()) {
            return bad("c0 and t0 must hold finite numbers".into());
        }
        if t0.abs() > MAX_T0 {
            return bad(format!(
                "t0 = {} s is beyond ±{MAX_T0:e} s: a frame's step would not move the clock",
                crate::Shown(t0)
            ));
        }
        if x.abs().max(y.abs()) > 1e9 {
            return bad("q0's position is beyond 1e9 m".into());
        }
        if v.abs() > MAX_SPEED.0 || omega.abs() > MAX_SPEED.1 {
            return bad(format!(
                "v0 moves at {} m/s and turns at {} rad/s: beyond {} m/s or {} rad/s no Duckiebot moves",
                crate::Shown(v),
                crate::Shown(omega),
                MAX_SPEED.0,
                MAX_SPEED.1
            ));
        }
        let (c, s) = rotation;
        if ((c * c + s * s) - 1.0).abs() > 1e-6 {
            return bad("q0 is not a pose: its rotation part is not a rotation".into());
        }
        Ok(Self::new(t0, x, y, rotation, v, omega))
    }

    /// [`DtwState::integrate`], refused for a `dt` that is not a positive
    /// number of seconds of at most an hour, or too short to move this
    /// state's clock.
    pub fn try_integrate(
        &self,
        p: &IdentifiedModel,
        dt: f64,
        command: [f64; 2],
    ) -> Result<Self, DtwError> {
        if !(dt > 0.0 && dt <= 3600.0) {
            return Err(DtwError::Step(format!(
                "dt must be a positive number of seconds (at most 3600), got {}",
                crate::Shown(dt)
            )));
        }
        if self.t + dt == self.t {
            return Err(DtwError::Step(format!(
                "dt = {} s does not move a clock at {} s",
                crate::Shown(dt),
                crate::Shown(self.t)
            )));
        }
        if !(command[0].is_finite() && command[1].is_finite()) {
            return Err(DtwError::Step(format!(
                "commands must be finite, got ({}, {})",
                command[0], command[1]
            )));
        }
        let next = self.integrate(p, dt, command);
        // Forward Euler diverges on a step far beyond the model's time
        // constants (2/u1 = 0.4 s for the DB18): refused, not NaN later.
        if !(next.v.abs() <= MAX_SPEED.0 && next.omega.abs() <= MAX_SPEED.1) {
            return Err(DtwError::Step(format!(
                "a step of {} s diverges (the speed reaches {} m/s): take shorter steps",
                crate::Shown(dt),
                crate::Shown(next.v)
            )));
        }
        Ok(next)
    }

    /// At `t0`, pose (x, y) and rotation (cos θ, sin θ), moving forward at
    /// `v` and turning at `omega` (duckietown-world's `initialize(c0, t0)`;
    /// its lateral velocity is dropped).
    pub fn new(t0: f64, x: f64, y: f64, rotation: (f64, f64), v: f64, omega: f64) -> Self {
        Self {
            x,
            y,
            rotation,
            v,
            omega,
            t: t0,
            buffer: Vec::new(),
        }
    }

    /// The heading, rad, in (−π, π] as duckietown-world reads it from its
    /// matrix (π itself as −π).
    pub fn theta(&self) -> f64 {
        let th = self.rotation.1.atan2(self.rotation.0);
        if th == std::f64::consts::PI { -th } else { th }
    }

    /// The state after `dt` s with the command (left, right) given now:
    /// duckietown-world's `DelayedDynamics.integrate` (without changing
    /// `self`, which duckietown-world's does).
    pub fn integrate(&self, p: &IdentifiedModel, dt: f64, command: [f64; 2]) -> Self {
        let mut next = self.clone();
        let applied = if p.delay > 0.0 {
            next.buffer.push((self.t, command));
            next.t = self.t + dt;
            let tq = next.t - p.delay;
            let b = &next.buffer;
            let applied = if tq < b[0].0 {
                [0.0, 0.0]
            } else {
                let i = b.partition_point(|e| e.0 < tq);
                if i > 0 && (i == b.len() || (tq - b[i - 1].0).abs() < (tq - b[i].0).abs()) {
                    b[i - 1].1
                } else {
                    b[i].1
                }
            };
            // Stamps older than the last less the delay are never due again.
            let last = b[b.len() - 1].0;
            let cut = b.partition_point(|e| e.0 < last - p.delay);
            next.buffer.drain(..cut);
            applied
        } else {
            next.t = self.t + dt;
            command
        };
        next.step(p, dt, applied);
        next
    }

    /// `DynamicModel.integrate`: the velocities by forward Euler from the
    /// previous ones, then the pose by the SE(2) exponential of the new
    /// ones over dt.
    fn step(&mut self, p: &IdentifiedModel, dt: f64, [left, right]: [f64; 2]) {
        let (l, r) = (left.clamp(-1.0, 1.0), right.clamp(-1.0, 1.0));
        let (u, w) = (self.v, self.omega);
        let u_dot = (-p.u1 * u - p.u2 * w + p.u3 * w * w) + (p.alpha_u * r + p.alpha_u * l);
        let w_dot = (-p.w1 * w - p.w2 * u - p.w3 * u * w) + (p.alpha_w * r - p.alpha_w * l);
        self.v = u + dt * u_dot;
        self.omega = w + dt * w_dot;
        let (a_u, a_w) = (dt * self.v, dt * self.omega);
        let (tx, ty, rc, rs) = if a_w.abs() < 1e-8 {
            (a_u, 0.0, 1.0, 0.0)
        } else {
            let (s, c) = a_w.sin_cos();
            (s / a_w * a_u, (1.0 - c) / a_w * a_u, c, s)
        };
        let (c, s) = self.rotation;
        self.x += c * tx - s * ty;
        self.y += s * tx + c * ty;
        self.rotation = (c * rc - s * rs, s * rc + c * rs);
    }
}
