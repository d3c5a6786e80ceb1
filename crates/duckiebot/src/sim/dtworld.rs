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

/// The model's constants, as duckietown-world names them
/// (`DynamicModelParameters`): v̇ = −u1 v − u2 ω + u3 ω² + uar·u_r + ual·u_l,
/// ω̇ = −w1 ω − w2 v − w3 v ω + war·u_r − wal·u_l.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DtwParams {
    /// 1/s.
    pub u1: f64,
    /// ω → v̇.
    pub u2: f64,
    /// ω² → v̇.
    pub u3: f64,
    /// 1/s.
    pub w1: f64,
    /// v → ω̇.
    pub w2: f64,
    /// vω → ω̇.
    pub w3: f64,
    /// Right and left duty → v̇, m/s².
    pub uar: f64,
    /// m/s².
    pub ual: f64,
    /// Right and left duty → ω̇, rad/s².
    pub war: f64,
    /// rad/s².
    pub wal: f64,
    /// The actuation delay, s (0: none, as `get_DB18_nominal(delay=0)`).
    pub delay: f64,
}

impl DtwParams {
    /// `get_DB18_nominal(delay)`: u1 = 5, w1 = 4, α_u = 1.5, α_w = 15, the
    /// couplings zero.
    pub fn db18_nominal(delay: f64) -> Self {
        Self::of(&IdentifiedModel::default(), delay)
    }

    /// The identified model `m` with `delay`.
    pub fn of(m: &IdentifiedModel, delay: f64) -> Self {
        Self {
            u1: m.u1,
            u2: m.u2,
            u3: m.u3,
            w1: m.w1,
            w2: m.w2,
            w3: m.w3,
            uar: m.alpha_u,
            ual: m.alpha_u,
            war: m.alpha_w,
            wal: m.alpha_w,
            delay,
        }
    }
}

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

impl DtwState {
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
    pub fn integrate(&self, p: &DtwParams, dt: f64, command: [f64; 2]) -> Self {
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
    fn step(&mut self, p: &DtwParams, dt: f64, [left, right]: [f64; 2]) {
        let (l, r) = (left.clamp(-1.0, 1.0), right.clamp(-1.0, 1.0));
        let (u, w) = (self.v, self.omega);
        let u_dot = (-p.u1 * u - p.u2 * w + p.u3 * w * w) + (p.uar * r + p.ual * l);
        let w_dot = (-p.w1 * w - p.w2 * u - p.w3 * u * w) + (p.war * r - p.wal * l);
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
