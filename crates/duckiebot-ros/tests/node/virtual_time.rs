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
    let c = run(&ticks, Duration::from_millis(2000), &s);
    let beats: Vec<_> = c.estimates.iter().filter(|p| p.heartbeat).collect();
    // The estimate the beats repeat: the stream's very last (the one that
    // waited for the other wheel, released once the silence was longer
    // than max_gap, 0.5 s, half again), before any beat.
    let first_beat = c.estimates.iter().position(|p| p.heartbeat).expect("beats");
    assert_eq!(first_beat, 60, "every estimate before the first beat");
    let last = c.estimates[first_beat - 1];
    assert_eq!(last.t, ticks[59].t);
    // It goes out 750 ms into the silence; the first beat 100 ms after it,
    // then one every 100 ms until the shutdown 2 s after the last message:
    // 12 of them, each stamped by the silence beyond the 60 ms timeout (the
    // first 850 − 60 = 790 ms after the last estimate).
    assert_eq!(
        beats.len(),
        12,
        "{:?}",
        beats.iter().map(|b| b.t).collect::<Vec<_>>()
    );
    for w in beats.windows(2) {
        assert_eq!(w[1].t.nanos() - w[0].t.nanos(), 100_000_000);
    }
    let into = beats[0].t.seconds_since(last.t);
    assert!((0.78..0.80).contains(&into), "first beat {into} s on");
    for b in &beats {
        assert_eq!(b.pose, last.pose);
        assert_eq!((b.twist, b.heartbeat), ((0.0, 0.0), true));
        let silence = b.t.seconds_since(last.t);
        let d = s.stale_speed * silence;
        let grown = d * d;
        assert!(
            ((b.covariance[(0, 0)] - last.covariance[(0, 0)]) - grown).abs() <= 1e-14 * grown,
            "{silence} s: {} vs {grown}",
            b.covariance[(0, 0)] - last.covariance[(0, 0)]
        );
        let turn = (d / s.config.params.half_axle).powi(2);
        assert!(((b.covariance[(2, 2)] - last.covariance[(2, 2)]) - turn).abs() <= 1e-14 * turn);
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

/// Every published stamp is at least the one before, whatever the stream:
/// both wheels stopping at the end (3 s of silence, then the shutdown),
/// a log played at half speed with a 2 s stop of both wheels in it, and at
/// twenty times. The held estimates go out before any heartbeat, so the
/// pose the heartbeats repeat is the stream's true last one (the offline
/// command's).
#[test]
fn published_stamps_never_go_back() {
    let s = settings();
    // 4 s of driving, both wheels stopped from 2 s to 4 s (no messages).
    let all = drive(200.0, 180, [0, 0]);
    let stop = |e: &Tick| (202.0..204.0).contains(&e.t.as_secs_f64());
    let ticks: Vec<Tick> = all.iter().filter(|e| !stop(e)).copied().collect();
    let off = super::offline(&ticks);
    for rate in [1.0, 0.5, 20.0] {
        let t0 = ticks[0].t;
        let msgs = ticks
            .iter()
            .map(|e| {
                let at = Duration::from_secs_f64(e.t.seconds_since(t0) / rate);
                (at, super::tick(e))
            })
            .collect::<Vec<_>>();
        let end = msgs.last().unwrap().0 + Duration::from_secs(3);
        let mut c = Collect::default();
        live::run(Script::timed(msgs, end), &s, &mut c);
        for w in c.estimates.windows(2) {
            assert!(
                w[1].t >= w[0].t,
                "at -r {rate}: {} after {} (heartbeat {} after {})",
                w[1].t,
                w[0].t,
                w[1].heartbeat,
                w[0].heartbeat
            );
        }
        super::assert_same(&c.poses(), &off);
        let beats: Vec<_> = c.estimates.iter().filter(|p| p.heartbeat).collect();
        assert!(
            !beats.is_empty(),
            "at -r {rate}: no heartbeat in 3 s of silence"
        );
        let last = off.last().unwrap();
        assert!(
            beats.iter().rev().take(5).all(|b| b.pose == last.1),
            "at -r {rate}: the heartbeats repeat another pose than the last"
        );
    }
}
