//! The arrivals: what has come in and not yet gone to a run's job, merged
//! into stamp order, and what each stream was last heard.

use super::{Input, MAX_HELD, Settings};
use duckiebot::{CounterUnwrapper, Wheel};
use duckiebot_io::Stamp;
use std::collections::VecDeque;
use std::time::Instant;

/// A wheel's message held for the merge.
#[derive(Debug, Clone, Copy)]
pub(super) struct Held {
    pub t: Stamp,
    pub data: i64,
    pub seq: u32,
    pub at: Instant,
}

/// An IMU sample waiting for a run's job.
#[derive(Debug, Clone, Copy)]
pub(super) struct ImuHeld {
    pub t: Stamp,
    pub gyro_z: f64,
    pub accel: [f64; 3],
}

/// What filing a message came to.
pub(super) enum Filed {
    /// A wheel's message, held for the merge.
    Tick,
    /// An IMU sample, waiting for a job.
    Imu,
    /// Dropped, for this reason (a warning of this kind).
    Dropped(&'static str, String),
}

/// The messages in, not yet taken.
pub(super) struct Feed {
    /// Per wheel: messages held for the merge.
    pub held: [VecDeque<Held>; 2],
    pub imu: VecDeque<ImuHeld>,
    /// When each stream last delivered (left, right, IMU).
    pub heard: [Option<Instant>; 3],
    /// The latest stamp held or released per wheel, and released overall.
    pub last_in: [Option<Stamp>; 2],
    pub released: Option<Stamp>,
    /// The latest IMU stamp filed.
    pub imu_in: Option<Stamp>,
    /// Per wheel: since when every message has been older than the last.
    dropping: [Option<Instant>; 2],
    /// Those lasted the timeout: the run ends, the next starts afresh.
    pub clock_went_back: bool,
    pub shutdown: bool,
    /// When the latest message arrived.
    pub newest: Instant,
    /// Since when a stream not yet heard from is expected (the node's or
    /// the run's start).
    pub since: Instant,
    /// The counter's range.
    range: CounterUnwrapper,
}

impl Feed {
    pub fn new(settings: &Settings, start: Instant) -> Self {
        Self {
            held: Default::default(),
            imu: VecDeque::new(),
            heard: [None; 3],
            last_in: [None; 2],
            released: None,
            imu_in: None,
            dropping: [None; 2],
            clock_went_back: false,
            shutdown: false,
            newest: start,
            since: start,
            range: CounterUnwrapper::new(settings.config.params.counter_bits),
        }
    }

    /// Whether any wheel's message is held.
    pub fn any_held(&self) -> bool {
        self.held.iter().any(|h| !h.is_empty())
    }

    /// Whether stream `i` may still deliver (heard from within the timeout,
    /// or not yet heard from at all and for no longer than the timeout).
    pub fn expected(&self, i: usize, now: Instant, s: &Settings) -> bool {
        let at = self.heard[i].unwrap_or(self.since);
        now.duration_since(at) <= s.timeout
    }

    /// Time since the encoders' last message, s.
    pub fn silence(&self, now: Instant) -> f64 {
        let at = self.heard[..2].iter().flatten().max().copied();
        at.map_or(0.0, |at| now.saturating_duration_since(at).as_secs_f64())
    }

    /// Forgets what is held, of a clock gone back.
    pub fn forget(&mut self) {
        self.held = Default::default();
        self.imu.clear();
        self.imu_in = None;
        self.last_in = [None; 2];
        self.released = None;
    }

    /// Files `input`, which arrived `at`.
    pub fn file(&mut self, input: Input, at: Instant, s: &Settings) -> Filed {
        self.newest = at;
        match input {
            Input::Tick {
                wheel,
                t,
                data,
                seq,
            } => {
                let i = wheel.index();
                self.heard[i] = Some(at);
                let old = match (
                    self.last_in[i].filter(|&l| t < l),
                    self.released.filter(|&r| t < r),
                ) {
                    (Some(last), _) => Some((
                        "order",
                        format!(
                            "{wheel} encoder: a message stamped {t} s after one of {last} s: dropped"
                        ),
                    )),
                    (None, Some(r)) => Some((
                        "late",
                        format!(
                            "{wheel} encoder: a message stamped {t} s came after the estimates up to {r} s were out (its wheel was silent for longer than the timeout): dropped"
                        ),
                    )),
                    (None, None) => None,
                };
                if let Some((kind, text)) = old {
                    // Only old messages for the timeout: the clock went
                    // back (a log played again, a clock set back).
                    let since = *self.dropping[i].get_or_insert(at);
                    if at.duration_since(since) > s.timeout {
                        self.clock_went_back = true;
                        self.dropping = [None; 2];
                        return Filed::Dropped(
                            "clock",
                            format!(
                                "{wheel} encoder: only messages older than the last for {:?}: the clock went back; starting again from the pose reached",
                                s.timeout
                            ),
                        );
                    }
                    return Filed::Dropped(kind, text);
                }
                self.dropping[i] = None;
                if self.range.check(data).is_err() {
                    return Filed::Dropped(
                        "range",
                        format!(
                            "{wheel} encoder: count {data} does not fit a {}-bit counter: dropped",
                            s.config.params.counter_bits
                        ),
                    );
                }
                self.last_in[i] = Some(t);
                if self.held[i].len() >= MAX_HELD {
                    self.held[i].pop_front();
                }
                self.held[i].push_back(Held { t, data, seq, at });
                Filed::Tick
            }
            Input::Imu { t, gyro_z, accel } => {
                // (A stream of unusable samples is a silent IMU: the
                // wheels do not wait for it.)
                if let Err(e) = duckiebot::ImuSample::check(gyro_z, Some(&accel)) {
                    return Filed::Dropped(
                        "imu",
                        format!("IMU: the sample at {t} s: {e}: dropped"),
                    );
                }
                if let Some(last) = self.imu_in.filter(|&l| t < l) {
                    return Filed::Dropped(
                        "imu",
                        format!("IMU: a sample stamped {t} s after one of {last} s: dropped"),
                    );
                }
                self.imu_in = Some(t);
                self.heard[2] = Some(at);
                if self.imu.len() >= MAX_HELD {
                    self.imu.pop_front();
                }
                self.imu.push_back(ImuHeld { t, gyro_z, accel });
                Filed::Imu
            }
        }
    }

    /// The next wheel message in stamp order, when the merge can tell, and
    /// whether it was released by the other wheel's silence.
    pub fn pop_tick(&mut self, now: Instant, s: &Settings) -> Option<(Wheel, Held, bool)> {
        // The earlier head (ties: left, as the offline reader sorts), once
        // the other wheel cannot send anything earlier: it has sent one
        // as late (each wheel's come in order), or it is silent.
        let wheel = match (self.held[0].front(), self.held[1].front()) {
            (Some(l), Some(r)) if r.t < l.t => Wheel::Right,
            (Some(_), _) => Wheel::Left,
            (None, Some(_)) => Wheel::Right,
            (None, None) => return None,
        };
        let (i, o) = (wheel.index(), wheel.other().index());
        let t = self.held[i].front()?.t;
        let by_silence = if self.last_in[o].is_some_and(|l| l >= t) {
            false
        } else if self.shutdown || !self.expected(o, now, s) {
            true
        } else {
            return None;
        };
        let m = self.held[i].pop_front()?;
        self.released = Some(m.t);
        Some((wheel, m, by_silence))
    }
}
