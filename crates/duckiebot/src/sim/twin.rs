//! A synthetic twin of a real Duckiebot run with motion capture (MODEL.md
//! §4, §9.6): what a calibration meets on a real log, made with known
//! answers.
//!
//! The run: mostly left turns and straights at joystick speeds (about
//! 0.14 m/s, a stop every few seconds, turns up to 3.5 rad/s, small
//! back-ups), 6–7 m in about a minute. What is recorded:
//! - encoder events at 25 Hz per wheel (never together), stamped by a
//!   recorder (a few milliseconds after publishing), some twice a fraction
//!   of a millisecond apart with the same count, and a 0.3 s gap in the
//!   right wheel's stream;
//! - motion capture at 100 Hz on its own clock (0.9 s late by default):
//!   only the position of a marker a few centimetres off the axle midpoint,
//!   with 0.1 mm of noise;
//! - at one sharp corner, a third of a radian of turn that no wheel sees
//!   (slip).
//!
//! The true robot, marker offset and clock offset are drawn from the seed
//! around the nominal robot, so trials can check that an estimator
//! recovers them.

use super::path::{EncoderLog, Path, Slip, SlippedPath, encoder_events};
use crate::encoder::{Direction, Wheel};
use crate::params::RobotParams;
use crate::pose::{Pose2, Twist2};
use crate::truth::Trajectory;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::f64::consts::FRAC_PI_2;

/// How the twin is made; [`MocapTwin::default`] is the real run's
/// character (MODEL.md §4).
#[derive(Debug, Clone, PartialEq)]
pub struct MocapTwin {
    /// The robot the true one is drawn around.
    pub nominal: RobotParams,
    /// Relative standard deviation of each true wheel radius (0.005).
    pub radius_spread: f64,
    /// Relative standard deviation of the true baseline (0.015).
    pub baseline_spread: f64,
    /// Largest marker offset along and across the robot, m (0.04, 0.03):
    /// drawn uniformly within.
    pub marker_range: (f64, f64),
    /// Truth clock − encoder clock, s (0.9).
    pub clock_offset: f64,
    /// Turn at the sharp corner that the wheels do not see, rad (0.33).
    pub slip: f64,
    /// Encoder messages per second per wheel (25).
    pub encoder_rate: f64,
    /// Motion-capture samples per second (100).
    pub truth_rate: f64,
    /// Standard deviation of each captured coordinate, m (1e-4).
    pub truth_noise: f64,
    /// Length of the gap in the right wheel's stream, s (0.3).
    pub gap: f64,
    /// Fraction of encoder messages recorded twice (0.03).
    pub duplicates: f64,
    /// The recorder's latency, s: each message is stamped this much after
    /// it was published, drawn uniformly within (0.001, 0.006).
    pub recorder_latency: (f64, f64),
}

impl Default for MocapTwin {
    fn default() -> Self {
        Self {
            nominal: RobotParams::db21m(),
            radius_spread: 0.005,
            baseline_spread: 0.015,
            marker_range: (0.04, 0.03),
            clock_offset: 0.9,
            slip: 0.33,
            encoder_rate: 25.0,
            truth_rate: 100.0,
            truth_noise: 1e-4,
            gap: 0.3,
            duplicates: 0.03,
            recorder_latency: (0.001, 0.006),
        }
    }
}

/// One twin run: the logs and the answers.
#[derive(Debug, Clone)]
pub struct TwinRun {
    /// The true robot (radii and baseline drawn; the rest nominal).
    pub robot: RobotParams,
    /// The marker's position in the body frame (forward, left), m.
    pub marker: (f64, f64),
    /// Truth clock − encoder clock, s.
    pub clock_offset: f64,
    /// The recorder's mean latency, s: the offset that aligns the recorded
    /// events with the truth is `clock_offset − latency`.
    pub latency: f64,
    /// The slip: start (encoder clock, s), duration (s) and size (rad).
    pub slip: (f64, f64, f64),
    /// Encoder events `(t, wheel, count)` as recorded, in time order.
    pub events: Vec<(f64, Wheel, i64)>,
    /// The marker's captured positions on the truth clock (no heading).
    pub truth: Trajectory,
    path: SlippedPath,
}

impl TwinRun {
    /// The true pose of A at `t` on the encoder clock, slip included.
    pub fn pose_at(&self, t: f64) -> Pose2 {
        self.path.pose_at(t)
    }

    /// The pose of A at `t` had the robot not slipped: what odometry with
    /// the true robot gives.
    pub fn unslipped_pose_at(&self, t: f64) -> Pose2 {
        self.path.path.pose_at(t)
    }

    /// The encoder log's span, s.
    pub fn duration(&self) -> f64 {
        self.path.path.duration()
    }
}

impl MocapTwin {
    /// The run of `seed`.
    pub fn run(&self, seed: u64) -> TwinRun {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let unit = Normal::new(0.0, 1.0).expect("valid");
        let mut robot = self.nominal.clone();
        robot.wheel_radius_left *= 1.0 + self.radius_spread * unit.sample(&mut rng);
        robot.wheel_radius_right *= 1.0 + self.radius_spread * unit.sample(&mut rng);
        robot.half_axle *= 1.0 + self.baseline_spread * unit.sample(&mut rng);
        let marker = (
            rng.random_range(-1.0..=1.0) * self.marker_range.0,
            rng.random_range(-1.0..=1.0) * self.marker_range.1,
        );
        let (twists, slip_start) = drive(&mut rng);
        let path = Path::from_twists(&robot, &twists);
        let slip = (slip_start, 0.3, self.slip);
        let events = self.recorded_events(&robot, &path, seed, &mut rng);
        let mut run = TwinRun {
            robot,
            marker,
            clock_offset: self.clock_offset,
            latency: 0.5 * (self.recorder_latency.0 + self.recorder_latency.1),
            slip,
            events,
            truth: Trajectory::default(),
            path: SlippedPath {
                path,
                slips: vec![Slip {
                    t: slip.0,
                    duration: slip.1,
                    turn: slip.2,
                }],
            },
        };
        run.truth = self.capture(&run, &mut rng);
        run
    }

    /// The encoders' messages as a recorder stamps them: a latency of 1–6
    /// ms, some twice, a gap in the right wheel's stream.
    fn recorded_events(
        &self,
        robot: &RobotParams,
        path: &Path,
        seed: u64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Vec<(f64, Wheel, i64)> {
        let log = EncoderLog {
            rate_hz: [self.encoder_rate; 2],
            phase: [0.0, 0.4 / self.encoder_rate],
            jitter: 0.002,
            direction: Direction::LastCommand,
            seed,
            ..EncoderLog::default()
        };
        let gap_start = 0.45 * path.duration();
        let mut out = Vec::new();
        for e in encoder_events(robot, path, &log) {
            let t = e.t();
            if e.wheel == Wheel::Right && (gap_start..gap_start + self.gap).contains(&t) {
                continue;
            }
            let (lo, hi) = self.recorder_latency;
            let stamp = t + if hi > lo {
                rng.random_range(lo..hi)
            } else {
                lo
            };
            out.push((stamp, e.wheel, e.count));
            if rng.random_range(0.0..1.0) < self.duplicates {
                out.push((stamp + rng.random_range(0.0002..0.0008), e.wheel, e.count));
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }

    /// The marker's positions at the capture rate on the truth clock, from
    /// a second before the encoders to a second after.
    fn capture(&self, run: &TwinRun, rng: &mut Xoshiro256PlusPlus) -> Trajectory {
        let noise = Normal::new(0.0, self.truth_noise).expect("valid");
        let dt = 1.0 / self.truth_rate;
        let n = ((run.duration() + 2.0) / dt) as usize;
        let mut track = Trajectory::default();
        for k in 0..=n {
            let t = -1.0 + k as f64 * dt; // encoder clock
            let a = run.pose_at(t);
            let p = a.compose(&Pose2::new(run.marker.0, run.marker.1, 0.0));
            track.t.push(t + self.clock_offset);
            track.x.push(p.x + noise.sample(rng));
            track.y.push(p.y + noise.sample(rng));
        }
        track
    }
}

/// A joystick run: laps of straights and corners (three left, one right),
/// stops between, a short back-up after some straights; speeds and lengths
/// drawn. Returns the twists and the start of the sharpest corner (the
/// slip's place: an in-place left turn in the second half).
fn drive(rng: &mut Xoshiro256PlusPlus) -> (Vec<(f64, Twist2)>, f64) {
    let mut twists = vec![(1.0, Twist2::new(0.0, 0.0))];
    let mut t = 1.0;
    let mut slip_start = None;
    fn push(twists: &mut Vec<(f64, Twist2)>, t: &mut f64, d: f64, v: f64, w: f64) {
        twists.push((d, Twist2::new(v, w)));
        *t += d;
    }
    for lap in 0..3 {
        for corner in 0..4 {
            let v = rng.random_range(0.11..0.17);
            push(&mut twists, &mut t, rng.random_range(1.8..2.8), v, 0.0);
            push(&mut twists, &mut t, rng.random_range(0.3..0.7), 0.0, 0.0);
            if (lap + corner) % 3 == 1 {
                push(&mut twists, &mut t, 0.5, -0.06, 0.0);
                push(&mut twists, &mut t, 0.3, 0.0, 0.0);
            }
            let left = corner != 2;
            let sign = if left { 1.0 } else { -1.0 };
            if corner == 1 {
                // A sharp corner: in place at 3.5 rad/s.
                let w = 3.5;
                if lap == 1 {
                    slip_start = Some(t + 0.05);
                }
                push(&mut twists, &mut t, FRAC_PI_2 / w, 0.0, sign * w);
            } else {
                // A rounded corner of radius 0.1–0.3 m.
                let (v, radius) = (rng.random_range(0.08..0.14), rng.random_range(0.1..0.3));
                let w = v / radius;
                push(&mut twists, &mut t, FRAC_PI_2 / w, v, sign * w);
            }
            push(&mut twists, &mut t, rng.random_range(0.2..0.5), 0.0, 0.0);
        }
    }
    push(&mut twists, &mut t, 1.0, 0.0, 0.0);
    (
        twists,
        slip_start.expect("the middle lap has a sharp corner"),
    )
}
