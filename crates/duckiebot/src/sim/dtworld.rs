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
