//! Kinematic driving along a fixed path and the encoder events it produces
//! (MODEL.md §2, §3, §4): the truth and what the robot's encoders would report.
//!
//! A [`Path`] is a list of [`Segment`]s, each holding constant wheel speeds
//! for a duration, so the truth at any instant is exact (the SE(2) arc of
//! MODEL.md §3), and so are the wheel angles the encoders quantise.

use crate::encoder::{Direction, Encoder, Wheel};
use crate::integrate::PoseStep;
use crate::kinematics::{forward, inverse};
use crate::params::RobotParams;
use crate::pose::{Pose2, Twist2, WheelSpeeds};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Constant wheel speeds held for `duration` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// s, > 0.
    pub duration: f64,
    /// rad/s.
    pub wheels: WheelSpeeds,
}

/// A driven path: piecewise-constant wheel speeds from the origin, heading +x.
#[derive(Debug, Clone)]
pub struct Path {
    params: RobotParams,
    segments: Vec<Segment>,
    /// Start time, pose and wheel angles of each segment, plus the end.
    starts: Vec<(f64, Pose2, [f64; 2])>,
}

/// The built-in paths of `duckiebot demo`.
pub const PATH_NAMES: [&str; 3] = ["circle", "square", "figure-eight"];

/// Forward speed of the built-in paths, m/s.
pub const DEMO_SPEED: f64 = 0.3;

impl Path {
    /// A path from its segments, for `params`' wheels.
    pub fn new(params: &RobotParams, segments: Vec<Segment>) -> Self {
        let mut starts = Vec::with_capacity(segments.len() + 1);
        let (mut t, mut pose, mut phi) = (0.0, Pose2::default(), [0.0, 0.0]);
        starts.push((t, pose, phi));
        for s in &segments {
            let twist = forward(params, s.wheels);
            pose = PoseStep::Exact.apply(pose, twist.v * s.duration, twist.omega * s.duration);
            phi = [
                phi[0] + s.wheels.left * s.duration,
                phi[1] + s.wheels.right * s.duration,
            ];
            t += s.duration;
            starts.push((t, pose, phi));
        }
        Self {
            params: params.clone(),
            segments,
            starts,
        }
    }

    /// Segments holding each twist for its duration (s).
    pub fn from_twists(params: &RobotParams, twists: &[(f64, Twist2)]) -> Self {
        let segments = twists
            .iter()
            .map(|&(duration, twist)| Segment {
                duration,
                wheels: inverse(params, twist),
            })
            .collect();
        Self::new(params, segments)
    }

    /// A built-in path by name (see [`PATH_NAMES`]), at [`DEMO_SPEED`], with
    /// half a second at rest before and after:
    /// `circle` one loop of radius 0.5 m counter-clockwise; `square` 1 m
    /// sides, turning left in place at 2 rad/s; `figure-eight` a loop of
    /// radius 0.5 m to the left, then one to the right.
    pub fn builtin(params: &RobotParams, name: &str) -> Option<Self> {
        let v = DEMO_SPEED;
        let rest = (0.5, Twist2::new(0.0, 0.0));
        let loop_time = TAU * 0.5 / v;
        let body: Vec<(f64, Twist2)> = match name {
            "circle" => vec![(loop_time, Twist2::new(v, v / 0.5))],
            "square" => (0..4)
                .flat_map(|_| {
                    [
                        (1.0 / v, Twist2::new(v, 0.0)),
                        (FRAC_PI_2 / 2.0, Twist2::new(0.0, 2.0)),
                    ]
                })
                .collect(),
            "figure-eight" => vec![
                (loop_time, Twist2::new(v, v / 0.5)),
                (loop_time, Twist2::new(v, -v / 0.5)),
            ],
            _ => return None,
        };
        let mut all = vec![rest];
        all.extend(body);
        all.push(rest);
        Some(Self::from_twists(params, &all))
    }

    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.starts.last().map_or(0.0, |s| s.0)
    }

    /// The segments.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Distance travelled by A, m.
    pub fn distance(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| forward(&self.params, s.wheels).v.abs() * s.duration)
            .sum()
    }

    fn segment_index(&self, t: f64) -> usize {
        let i = self.starts.partition_point(|s| s.0 <= t);
        i.saturating_sub(1)
            .min(self.segments.len().saturating_sub(1))
    }

    /// The true pose and wheel angles (rad) at time `t` (clamped to the path).
    pub fn state_at(&self, t: f64) -> (Pose2, [f64; 2]) {
        if self.segments.is_empty() {
            return (Pose2::default(), [0.0; 2]);
        }
        let i = self.segment_index(t);
        let (t0, pose, phi) = self.starts[i];
        let s = self.segments[i];
        let dt = (t - t0).clamp(0.0, s.duration);
        let twist = forward(&self.params, s.wheels);
        (
            PoseStep::Exact.apply(pose, twist.v * dt, twist.omega * dt),
            [phi[0] + s.wheels.left * dt, phi[1] + s.wheels.right * dt],
        )
    }

    /// The true pose at time `t`.
    pub fn pose_at(&self, t: f64) -> Pose2 {
        self.state_at(t).0
    }

    /// The wheel command (rad/s) in force at time `t`.
    pub fn wheels_at(&self, t: f64) -> WheelSpeeds {
        self.segments
            .get(self.segment_index(t))
            .map_or(WheelSpeeds::default(), |s| s.wheels)
    }
}

/// A turn of the chassis about A that no wheel sees (MODEL.md §12): `turn`
/// rad, growing evenly from `t` over `duration` s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slip {
    /// Start, s.
    pub t: f64,
    /// s, > 0.
    pub duration: f64,
    /// rad.
    pub turn: f64,
}

/// A [`Path`] on which the robot slips: every slip rotates all the motion
/// after it about A. The encoders still see the path's wheel angles.
#[derive(Debug, Clone)]
pub struct SlippedPath {
    /// The path as the wheels drive it.
    pub path: Path,
    /// The slips, in time order.
    pub slips: Vec<Slip>,
}

impl SlippedPath {
    /// The slips' extra turn by `t`, rad.
    pub fn extra_turn(&self, t: f64) -> f64 {
        self.slips
            .iter()
            .map(|s| s.turn * ((t - s.t) / s.duration).clamp(0.0, 1.0))
            .sum()
    }

    /// The true pose of A at `t`, slips included.
    pub fn pose_at(&self, t: f64) -> Pose2 {
        // Walk the slips: before each, the motion is the path's, rotated by
        // the turns so far about where the slip started.
        let mut base = Pose2::default(); // where the path's frame sits
        for s in self.slips.iter().take_while(|s| s.t < t) {
            let a = self.path.pose_at(s.t);
            let extra = s.turn * ((t - s.t) / s.duration).min(1.0);
            let at = base.compose(&a);
            let pivot = Pose2::new(at.x, at.y, at.theta + extra);
            base = pivot.compose(&a.relative(&Pose2::default()));
        }
        base.compose(&self.path.pose_at(t))
    }

    /// The true yaw rate at `t`, rad/s: the path's and the slips' in force.
    pub fn yaw_rate(&self, t: f64) -> f64 {
        let omega = forward(&self.path.params, self.path.wheels_at(t)).omega;
        let t_end = self.path.duration();
        let driving = if (0.0..t_end).contains(&t) {
            omega
        } else {
            0.0
        };
        driving
            + self
                .slips
                .iter()
                .filter(|s| (s.t..s.t + s.duration).contains(&t))
                .map(|s| s.turn / s.duration)
                .sum::<f64>()
    }
}

/// How the encoders publish (MODEL.md §4). Defaults: the Duckiebot's two
/// encoder nodes started together: 30 Hz per wheel, the right wheel's
/// messages 3 ms after the left's, ±1 ms of uniform jitter, direction from
/// the last command, a 32-bit counter.
#[derive(Debug, Clone, PartialEq)]
pub struct EncoderLog {
    /// Publish rate per wheel (left, right), Hz.
    pub rate_hz: [f64; 2],
    /// Time of each wheel's first message, s.
    pub phase: [f64; 2],
    /// Each message's time moves by a uniform draw in ±jitter, s (kept below
    /// half a period so that a wheel's messages stay in order).
    pub jitter: f64,
    /// Where a pulse's sign comes from.
    pub direction: Direction,
    /// Counter width, bits.
    pub counter_bits: u32,
    /// Count of each wheel's encoder at time 0 (to exercise wrap-around).
    pub initial_count: [i64; 2],
    /// Seed of the jitter.
    pub seed: u64,
}

impl Default for EncoderLog {
    fn default() -> Self {
        Self {
            rate_hz: [30.0, 30.0],
            phase: [0.0, 0.003],
            jitter: 0.001,
            direction: Direction::LastCommand,
            counter_bits: 32,
            initial_count: [0, 0],
            seed: 1,
        }
    }
}

/// One encoder message: the published cumulative count of one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EncoderEvent {
    /// Time in whole nanoseconds, as in a ROS header stamp.
    pub t_ns: i64,
    /// Which wheel.
    pub wheel: Wheel,
    /// The count as published (wrapped to the counter width).
    pub count: i64,
}

impl EncoderEvent {
    /// Time in seconds.
    pub fn t(&self) -> f64 {
        // A division rounds once, so 2200302 ns prints as 0.002200302.
        self.t_ns as f64 / 1e9
    }
}

/// The messages both encoders publish while the robot drives `path`, in time
/// order. Times are whole nanoseconds, as in a ROS header stamp.
pub fn encoder_events(params: &RobotParams, path: &Path, log: &EncoderLog) -> Vec<EncoderEvent> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(log.seed);
    let end = path.duration();
    // (time ns, 0 left / 1 right / 2 command change, segment index)
    let mut times: Vec<(i64, usize, usize)> = Vec::new();
    for w in 0..2 {
        let period = 1.0 / log.rate_hz[w];
        let jitter = log.jitter.min(0.49 * period);
        let mut k = 0u64;
        loop {
            let nominal = log.phase[w] + k as f64 * period;
            if nominal > end {
                break;
            }
            let t = if jitter > 0.0 {
                nominal + rng.random_range(-jitter..=jitter)
            } else {
                nominal
            };
            times.push((to_ns(t.clamp(0.0, end)), w, 0));
            k += 1;
        }
    }
    let mut t = 0.0;
    for (i, s) in path.segments().iter().enumerate() {
        times.push((to_ns(t), 2, i));
        t += s.duration;
    }
    times.sort();
    let mut enc: Vec<Encoder> = (0..2)
        .map(|_| {
            Encoder::new(
                params.ticks_per_revolution,
                log.direction,
                log.counter_bits,
                0.0,
            )
        })
        .collect();
    let mut events = Vec::with_capacity(times.len());
    for (t_ns, w, segment) in times {
        let t = t_ns as f64 / 1e9;
        let (_, phi) = path.state_at(t);
        enc[0].update(phi[0]);
        enc[1].update(phi[1]);
        if w == 2 {
            let cmd = path.segments()[segment].wheels;
            enc[0].command(cmd.left);
            enc[1].command(cmd.right);
        } else {
            let wheel = if w == 0 { Wheel::Left } else { Wheel::Right };
            let count =
                crate::encoder::wrap_count(enc[w].count() + log.initial_count[w], log.counter_bits);
            events.push(EncoderEvent { t_ns, wheel, count });
        }
    }
    events
}

fn to_ns(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// Event odometry over a whole simulated log (max gap 0.5 s): one estimate
/// per event, in order, or the first event refused.
pub fn dead_reckon(
    params: &RobotParams,
    method: PoseStep,
    pairing: crate::Pairing,
    events: &[EncoderEvent],
) -> Result<Vec<crate::OdometrySample>, crate::Refused> {
    crate::EventOdometry::new(
        crate::Odometry::new(params, method),
        pairing,
        params.counter_bits,
        0.5,
    )
    .estimates(events.iter().map(|e| (e.t(), e.wheel, e.count)))
    .collect()
}

/// Where the robot truly was at a time: a [`Path`]'s exact poses, or a
/// simulation's [`Recording`](crate::Recording).
pub trait TruthSource {
    /// The true pose at `t`, s.
    fn pose_at(&self, t: f64) -> Pose2;
}

impl TruthSource for Path {
    fn pose_at(&self, t: f64) -> Pose2 {
        Path::pose_at(self, t)
    }
}

/// Compares estimates with the truth at their timestamps
/// ([`crate::truth::Errors`]).
pub fn track_error(
    truth: &(impl TruthSource + ?Sized),
    samples: &[crate::OdometrySample],
) -> crate::truth::ErrorSummary {
    let mut e = crate::truth::Errors::default();
    for s in samples {
        let real = truth.pose_at(s.t);
        e.push_pose(s.pose.distance(&real), s.pose.theta - real.theta);
    }
    e.summary()
}
