//! The estimator in virtual time: messages at scripted instants, a clock
//! that moves only while the estimator waits. No sleeps, no wall clock:
//! the heartbeats' count, spacing and covariance growth are exact.

use super::{Collect, drive, settings};
use duckiebot_io::Stamp;
use duckiebot_io::log::Tick;
use duckiebot_ros::live::{self, Inbox, Input, Msg, Settings};
use std::collections::VecDeque;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// Messages at virtual times from `base`, and the virtual clock.
pub(crate) struct Script {
    base: Instant,
    now: Duration,
    msgs: VecDeque<(Duration, Msg)>,
}

impl Script {
    /// The inputs `msgs` make at their virtual times (the inputs' arrival
    /// is set to them), in time order, then shutdown at `end`.
    pub(crate) fn timed(msgs: Vec<(Duration, Input)>, end: Duration) -> Self {
        let base = Instant::now();
        let mut msgs: VecDeque<(Duration, Msg)> = msgs
            .into_iter()
            .map(|(at, input)| (at, Msg::Input(input, base + at)))
            .collect();
        msgs.push_back((end, Msg::Shutdown));
        Self {
            base,
            now: Duration::ZERO,
            msgs,
        }
    }

    /// `ticks` arriving at their stamps (from the first), then shutdown
    /// `tail` after the last.
    fn of(ticks: &[Tick], tail: Duration) -> Self {
        let base = Instant::now();
        let t0 = ticks[0].t;
        let at = |t: Stamp| Duration::from_nanos((t.nanos() - t0.nanos()) as u64);
        let mut msgs: VecDeque<(Duration, Msg)> = ticks
            .iter()
            .map(|e| {
                let input = Input::Tick {
                    wheel: e.wheel,
                    t: e.t,
                    data: e.count,
                    seq: 0,
                };
                (at(e.t), Msg::Input(input, base + at(e.t)))
            })
            .collect();
        let last = msgs.back().map_or(Duration::ZERO, |m| m.0);
        msgs.push_back((last + tail, Msg::Shutdown));
        Self {
            base,
            now: Duration::ZERO,
            msgs,
        }
    }
}

impl Inbox for Script {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError> {
        match self.msgs.front() {
            Some((at, _)) if *at <= self.now + timeout => {
                self.now = self.now.max(*at);
                Ok(self.msgs.pop_front().expect("a message").1)
            }
            Some(_) => {
                self.now += timeout;
                Err(RecvTimeoutError::Timeout)
            }
            None => Err(RecvTimeoutError::Disconnected),
        }
    }
    fn now(&self) -> Instant {
        self.base + self.now
    }
}

fn run(ticks: &[Tick], tail: Duration, s: &Settings) -> Collect {
    let mut c = Collect::default();
    live::run(Script::of(ticks, tail), s, &mut c);
    c
}

#[test]
fn a_silence_brings_heartbeats_every_100_ms_each_grown_by_its_own_silence() {
    let s = settings(); // a 60 ms timeout, wheels only
    let ticks = drive(100.0, 30, [0, 0]);
    let c = run(&ticks, Duration::from_millis(1000), &s);
    let beats: Vec<_> = c.estimates.iter().filter(|p| p.heartbeat).collect();
    // The estimate the beats repeat: the last one out before them.
    let first_beat = c.estimates.iter().position(|p| p.heartbeat).expect("beats");
    let last = c.estimates[first_beat - 1];
    assert!(!last.heartbeat);
    // The last estimate goes out once the other wheel has been silent for
    // the timeout; the first beat 100 ms after it, then one every 100 ms
    // until the shutdown 1 s after the last message: 9 of them.
    assert_eq!(
        beats.len(),
        9,
        "{:?}",
        beats.iter().map(|b| b.t).collect::<Vec<_>>()
    );
    for w in beats.windows(2) {
        assert_eq!(w[1].t.nanos() - w[0].t.nanos(), 100_000_000);
    }
    for b in &beats {
        assert_eq!(b.pose, last.pose);
        assert_eq!((b.twist, b.heartbeat), ((0.0, 0.0), true));
        let silence = b.t.seconds_since(last.t);
        let d = s.stale_speed * silence;
        let grown = d * d;
        assert!(
            ((b.covariance[(0, 0)] - last.covariance[(0, 0)]) - grown).abs() <= 1e-18,
            "{silence} s: {} vs {grown}",
            b.covariance[(0, 0)] - last.covariance[(0, 0)]
        );
        let turn = (d / s.config.params.half_axle).powi(2);
        assert!(((b.covariance[(2, 2)] - last.covariance[(2, 2)]) - turn).abs() <= 1e-15);
    }
}

#[test]
fn a_stream_without_silence_brings_no_heartbeat_and_every_message_its_estimate() {
    let s = settings();
    let ticks = drive(100.0, 30, [0, 0]);
    // Shut down as the last message arrives: no silence at all.
    let c = run(&ticks, Duration::ZERO, &s);
    assert_eq!(c.estimates.iter().filter(|p| p.heartbeat).count(), 0);
    assert_eq!(c.poses().len(), ticks.len());
}

/// Gyro-aided by default, on a robot whose IMU never sends: the runs are
/// the wheels' alone from the start, with the wheels' own covariance (the
/// offline wheels-only odometry's, to the bit: not a gyro filter's without
/// a gyro, whose heading σ grows to tens of degrees), and it is said once,
/// five seconds after the wheels' first message.
#[test]
fn an_imu_that_never_comes_is_said_once_and_the_wheels_covariance_kept() {
    let s = super::gyro_settings();
    let ticks = drive(100.0, 300, [0, 0]); // 10 s
    let c = run(&ticks, Duration::from_millis(200), &s);
    let missing: Vec<_> = c.warnings.iter().filter(|w| w.0 == "imu-none").collect();
    assert_eq!(missing.len(), 1, "{:?}", c.warnings);
    assert!(
        missing[0].1.contains("no sample in the 5 s"),
        "{}",
        missing[0].1
    );
    super::assert_same(&c.poses(), &super::offline(&ticks));
    // Said once the wheels had run 5 s: of the 600 estimates, the ones
    // before it came out unwarned (the warning is not at the end).
    assert_eq!(c.warnings.len(), 1, "{:?}", c.warnings);
}
