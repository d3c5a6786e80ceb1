//! What a stream of estimates carries beside the pose (MODEL.md §13): the
//! twist over a short window, a run composed onto the pose another ended
//! at, and the covariance an unseen stretch adds.

use super::Covariance3;
use crate::params::RobotParams;
use crate::pose::Pose2;

/// The window over which a stream's twist is taken, s: three encoder
/// periods at 30 Hz.
pub const TWIST_WINDOW: f64 = 0.1;

/// The twist of each estimate of a stream of them, as the bag writer and the ROS
/// node give it (MODEL.md §13): over the last [`TWIST_WINDOW`], with the ticks'
/// rounding as its covariance.
#[derive(Debug, Clone)]
pub struct TwistWindow {
    /// The estimates of the last [`TWIST_WINDOW`] (and the one before).
    recent: std::collections::VecDeque<(i64, Pose2)>,
    twist: (f64, f64),
    /// (m_l² + m_r²)/24 and 1/L², for the twist's covariance.
    rounding: f64,
    inv_half_axle_sq: f64,
}

impl TwistWindow {
    /// For `params`' robot, before any estimate.
    pub fn new(params: &RobotParams) -> Self {
        let (ml, mr) = params.metres_per_tick();
        Self {
            recent: std::collections::VecDeque::new(),
            twist: (0.0, 0.0),
            rounding: (ml * ml + mr * mr) / 24.0,
            inv_half_axle_sq: 1.0 / (params.half_axle * params.half_axle),
        }
    }

    /// Forgets the estimates before: the next twist is zero.
    pub fn clear(&mut self) {
        self.recent.clear();
        self.twist = (0.0, 0.0);
    }

    /// The twist (v m/s, ω rad/s) at the estimate `pose` stamped `t_ns`
    /// (never earlier than the one before), and its row-major 6×6
    /// covariance.
    pub fn next(&mut self, t_ns: i64, pose: Pose2) -> ((f64, f64), [f64; 36]) {
        let t = t_ns;
        // The latest estimate at least a window old (or the first).
        let window = (TWIST_WINDOW * 1e9) as i64;
        while self.recent.len() >= 2 && t - self.recent[1].0 >= window {
            self.recent.pop_front();
        }
        let mut span = 0.0;
        if let Some(&(t0, p0)) = self.recent.front() {
            let dt = (t - t0) as f64 * 1e-9;
            if dt > 0.0 {
                self.twist = step_twist(&p0, &pose, dt);
                span = dt;
            }
        }
        self.recent.push_back((t, pose));
        let mut cov = [0.0; 36];
        if span > 0.0 {
            cov[0] = self.rounding / (span * span);
            cov[35] = cov[0] * self.inv_half_axle_sq;
        }
        (self.twist, cov)
    }
}

/// The body twist (forward speed, yaw rate) of the step from `a` to `b`
/// over `dt` s: the exact arc through both poses, its length signed by the
/// direction of travel.
pub(crate) fn step_twist(a: &Pose2, b: &Pose2, dt: f64) -> (f64, f64) {
    let turn = b.theta - a.theta;
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    // The chord points along the mean heading; the arc is longer than the
    // chord by (turn/2)/sin(turn/2).
    let (s, c) = (a.theta + 0.5 * turn).sin_cos();
    let along = dx * c + dy * s;
    let half = 0.5 * turn;
    let arc = if half.abs() < 1e-6 {
        1.0 + half * half / 6.0
    } else {
        half / half.sin()
    };
    (along * arc / dt, turn / dt)
}

/// `start ⊕ q` and its covariance: J_s Σ_s J_sᵀ + J_q Σ_q J_qᵀ (MODEL.md
/// §13).
pub fn compose(start: (Pose2, Covariance3), q: Pose2, q_cov: Covariance3) -> (Pose2, Covariance3) {
    let (s, sc) = start;
    let (sn, cs) = s.theta.sin_cos();
    let pose = s.compose(&q);
    let js = Covariance3::new(
        1.0,
        0.0,
        -sn * q.x - cs * q.y,
        0.0,
        1.0,
        cs * q.x - sn * q.y,
        0.0,
        0.0,
        1.0,
    );
    let jq = Covariance3::new(cs, -sn, 0.0, sn, cs, 0.0, 0.0, 0.0, 1.0);
    (pose, js * sc * js.transpose() + jq * q_cov * jq.transpose())
}

/// `covariance` grown by a stretch the robot may have moved `distance` m
/// unseen: (d)² in x and y and (d / half axle)² in θ (MODEL.md §13).
pub fn grow_unseen(mut covariance: Covariance3, distance: f64, half_axle: f64) -> Covariance3 {
    covariance[(0, 0)] += distance * distance;
    covariance[(1, 1)] += distance * distance;
    covariance[(2, 2)] += (distance / half_axle).powi(2);
    covariance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_twist_of_an_arc_is_its_speed_and_rate() {
        // A quarter circle of radius 0.5 m in 2 s: v = (π/4)/2, ω = (π/2)/2.
        let a = Pose2 {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        };
        let b = Pose2 {
            x: 0.5,
            y: 0.5,
            theta: std::f64::consts::FRAC_PI_2,
        };
        let (v, w) = step_twist(&a, &b, 2.0);
        assert!((v - std::f64::consts::PI / 8.0).abs() < 1e-12, "{v}");
        assert!((w - std::f64::consts::PI / 4.0).abs() < 1e-12, "{w}");
        // Backwards along a line.
        let c = Pose2 {
            x: -0.3,
            y: 0.0,
            theta: 0.0,
        };
        let (v, w) = step_twist(&a, &c, 0.5);
        assert!((v + 0.6).abs() < 1e-12 && w == 0.0);
    }

    #[test]
    fn an_unseen_stretch_grows_the_covariance_by_its_square() {
        // Half a metre unseen, a half axle of a quarter: exact in binary.
        let c = grow_unseen(Covariance3::identity(), 0.5, 0.25);
        assert_eq!((c[(0, 0)], c[(1, 1)], c[(2, 2)]), (1.25, 1.25, 5.0));
        assert_eq!(c[(0, 1)], 0.0);
    }
}
