//! The live estimator behind the ROS node (MODEL.md §13), free of ROS: the
//! messages come in on a channel as they arrive, the estimates go out to a
//! callback.
//!
//! The estimates are those of the offline pipeline itself: each *run* is a
//! call of [`run_odometry`] (or [`run_gyro_odometry`] with an IMU) over
//! sources that read the channel, so that `rosbag play` of a log through
//! the node gives `duckiebot odometry`'s numbers on it, to the bit. What
//! the sources do on top, since a live stream cannot be refused as a file
//! can:
//! - **Merge**: the two wheels' messages (over two connections) are put in
//!   stamp order, as the offline reader sorts a bag, by holding a wheel's
//!   message until the other wheel has sent one at least as late (each
//!   wheel's come in order), or has been silent for [`Settings::timeout`].
//! - **Drop**: a message older than its wheel's last, or than what the
//!   merge has already released, and IMU samples with non-finite values or
//!   out of order, are dropped with a warning.
//! - **Counter reset**: a change of count faster than a wheel turns, or
//!   across a restart of its publisher (the header's sequence number going
//!   back), is taken as no motion, and the count goes on from there. A wrap
//!   of the counter is just counted on.
//! - **Silence**: while both wheels are silent for longer than the timeout
//!   the last estimate is re-published every [`HEARTBEAT`] with zero twist
//!   and a covariance that grows at [`Settings::stale_speed`] (the robot
//!   may be moving unseen). The run goes on: when the wheels speak again
//!   the ticks over the silence count, as offline.
//! - **Clock going back**: a wheel whose every message is older than its
//!   last for the timeout (a log played again, a clock set back) ends the
//!   run; the next starts at the pose reached, its covariance grown by the
//!   silence, composed (MODEL.md §13).
//! - **IMU**: a run is gyro-aided when an IMU sample has come within the
//!   timeout before it starts (or, at the node's start, comes within the
//!   timeout after); an IMU that falls silent for the timeout leaves the
//!   run to the wheels, and when it is back a gyro-aided run starts.
//! - **End**: at shutdown the run ends as a file does (the estimates still
//!   waiting for the other wheel's next message are released).

use duckiebot::TwistWindow;
use duckiebot::{CounterUnwrapper, Covariance3, Fusion, Odometry, Pose2, Wheel};
use duckiebot_io::imulog::{ImuRow, ImuSource};
use duckiebot_io::pipeline::{
    EncoderSource, MAX_IMU_APART, OdometryConfig, PoseSink, run_gyro_odometry, run_odometry,
};
use duckiebot_io::{EncoderRow, InputError, LogFormat, Stamp};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::Path;
use std::rc::Rc;
use std::sync::mpsc::{Receiver, RecvTimeoutError};

/// Where the messages come from, and the time: a channel the estimator
/// waits on (the node's drives the ROS client's I/O while it waits, on the
/// same thread) and the clock it waits by. The estimator reads the time
/// only here, so that a test may run it in virtual time.
pub trait Inbox {
    /// The next message, waiting `timeout` at most.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError>;
    /// Now (the wall clock's monotonic time, by default).
    fn now(&self) -> Instant {
        Instant::now()
    }
}

impl Inbox for Receiver<Msg> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError> {
        Receiver::recv_timeout(self, timeout)
    }
}
use std::time::{Duration, Instant};

/// A header sequence number that goes back below this is a publisher
/// that restarted (rospy starts each publisher's at 0).
const SEQ_RESTART: u32 = 16;
/// How often the last pose is re-published while the encoders are silent.
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// The most messages held per stream (a wheel waiting for the other); the
/// oldest is dropped beyond it.
pub const MAX_HELD: usize = 10_000;

/// What the node runs with.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The odometry, as `duckiebot odometry` takes it.
    pub config: OdometryConfig,
    /// Gyro-aided with this fusion when an IMU streams; `None`: wheels only.
    pub fusion: Option<Fusion>,
    /// Silence after which a stream is taken to have stopped.
    pub timeout: Duration,
    /// How fast the robot may move unseen while the encoders are silent,
    /// m/s (the heading: this over the half axle, rad/s).
    pub stale_speed: f64,
}

impl Settings {
    /// The node's defaults (`duckiebot-node --help`) for `params`' robot:
    /// exact steps, interpolated pairing bridging 0.5 s, wheel noise
    /// 1e-5,1e-5, the gyro-aided EKF, a 0.5 s timeout, 0.5 m/s unseen.
    pub fn defaults(params: duckiebot::RobotParams) -> Self {
        use duckiebot::options::defaults;
        Self {
            config: OdometryConfig {
                noise: Some(duckiebot::WheelNoise::FLOOR),
                ..OdometryConfig::default_for(&params)
            },
            fusion: Some(defaults::FUSION),
            timeout: Duration::from_secs_f64(defaults::TIMEOUT),
            stale_speed: defaults::STALE_SPEED,
        }
    }

    /// A timeout of `secs` s, if [`Opt::Timeout`](duckiebot::Opt::Timeout)
    /// takes it.
    pub fn timeout_of(secs: f64) -> Result<Duration, duckiebot::OptionError> {
        duckiebot::Opt::Timeout
            .check(secs)
            .map(Duration::from_secs_f64)
    }

    /// Each option within what it takes ([`duckiebot::Opt::range`]): the
    /// odometry's, the timeout and the unseen speed.
    pub fn validate(&self) -> Result<(), duckiebot::OptionError> {
        self.config.validate()?;
        Self::timeout_of(self.timeout.as_secs_f64())?;
        duckiebot::Opt::StaleSpeed.check(self.stale_speed)?;
        Ok(())
    }
}

/// One message as it reaches the node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// A wheel's cumulative count (the message's `data`) at its stamp.
    Tick {
        /// Which wheel.
        wheel: Wheel,
        /// The header stamp.
        t: Stamp,
        /// The raw count.
        data: i64,
        /// The header's sequence number (a publisher that restarts counts
        /// it from zero again; 0 when not set).
        seq: u32,
    },
    /// An IMU sample.
    Imu {
        /// The header stamp.
        t: Stamp,
        /// Yaw rate, rad/s.
        gyro_z: f64,
        /// Linear acceleration, m/s².
        accel: [f64; 3],
    },
}

/// What the channel carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Msg {
    /// A message and when it arrived.
    Input(Input, Instant),
    /// Flush and stop.
    Shutdown,
}

/// One estimate to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// Stamp: the input message's (a heartbeat's: the last one's plus the
    /// silence since it arrived).
    pub t: Stamp,
    /// The pose in the odometry frame.
    pub pose: Pose2,
    /// Its covariance over (x, y, θ).
    pub covariance: Covariance3,
    /// Forward speed, m/s, and yaw rate, rad/s.
    pub twist: (f64, f64),
    /// The twist's 6×6 covariance (row-major).
    pub twist_covariance: [f64; 36],
    /// Whether this is a heartbeat (no new input: publish no transform).
    pub heartbeat: bool,
    /// Whether it was released by a silence (the end of a run), not by an
    /// input's arrival.
    pub flushed: bool,
    /// When the input whose arrival released this estimate arrived (for
    /// latency).
    pub arrival: Instant,
    /// When this estimate's own encoder message arrived (its age: the
    /// pairing waits for the other wheel's next message).
    pub own_arrival: Instant,
}

/// What the estimator reports beside the estimates, for the node's log.
pub trait Report {
    /// A published estimate.
    fn estimate(&mut self, p: Published);
    /// Something worth a warning (the node rate-limits them by `kind`).
    fn warn(&mut self, kind: &'static str, text: String);
}

/// A wheel's message held for the merge.
#[derive(Debug, Clone, Copy)]
struct Held {
    t: Stamp,
    data: i64,
    seq: u32,
    at: Instant,
}

/// The messages read and not yet used, shared by a run's two sources.
struct Feed<'a> {
    rx: &'a mut dyn Inbox,
    /// Per wheel: messages held (stamp, raw count, arrival).
    held: [VecDeque<Held>; 2],
    imu: VecDeque<(ImuRow, Instant)>,
    /// When each stream last delivered (left, right, IMU).
    heard: [Option<Instant>; 3],
    /// The latest stamp held or released per wheel, and released overall.
    last_in: [Option<Stamp>; 2],
    released: Option<Stamp>,
    shutdown: bool,
    /// This run: when it started, its origin, whether the encoders ended,
    /// whether the IMU is used / has been given up.
    run_start: Instant,
    origin: Option<Stamp>,
    ended: bool,
    imu_dead: bool,
    last_imu: Option<Stamp>,
    /// Per wheel: the counter as read, the count handed on (wrapped), the
    /// last released (seconds since origin, count) for the reset check.
    unwrap: [CounterUnwrapper; 2],
    handed: [i64; 2],
    previous: [Option<(f64, i64)>; 2],
    check: Odometry,
    /// When the latest message arrived.
    newest: Instant,
    /// Per wheel: the last message's sequence number.
    seq: [Option<u32>; 2],
    /// Whether this run is gyro-aided; an IMU sample came that it cannot
    /// use (the run ends, the next is gyro-aided).
    gyro_run: bool,
    imu_back: bool,
    /// This run's IMU is on another clock: its samples start no run.
    imu_foreign: bool,
    in_run: bool,
    /// The latest IMU stamp filed.
    imu_in: Option<Stamp>,
    /// Per wheel: since when every message has been older than the last.
    dropping: [Option<Instant>; 2],
    /// Those lasted the timeout: the run ends, the next starts afresh.
    clock_went_back: bool,
    /// Whether the last tick released was released by the other wheel's
    /// silence (not by a message's arrival).
    by_silence: bool,
    /// The arrivals of the ticks released and not yet estimated, in order
    /// (one estimate comes out per tick, in order).
    arrivals: VecDeque<Instant>,
    /// Where estimates and warnings go.
    report: &'a mut dyn Report,
    /// The last estimate published, and when the next heartbeat is due.
    last: Option<Published>,
    next_beat: Instant,
    settings: &'a Settings,
}

impl Feed<'_> {
    /// Whether stream `i` may still deliver (heard from within the timeout,
    /// or not yet heard from at all and the run younger than the timeout).
    fn expected(&self, i: usize, now: Instant) -> bool {
        match self.heard[i] {
            Some(at) => now.duration_since(at) <= self.settings.timeout,
            None => now.duration_since(self.run_start) <= self.settings.timeout,
        }
    }

    /// Waits for one message (until `deadline` at most) and files it.
    fn wait(&mut self, timeout: Duration) {
        match self.rx.recv_timeout(timeout) {
            Ok(Msg::Input(input, at)) => self.file(input, at),
            Ok(Msg::Shutdown) | Err(RecvTimeoutError::Disconnected) => self.shutdown = true,
            Err(RecvTimeoutError::Timeout) => {}
        }
    }

    fn warn(&mut self, kind: &'static str, text: String) {
        self.report.warn(kind, text);
    }

    /// While both wheels are silent: the last estimate again every
    /// [`HEARTBEAT`], its covariance grown by the silence.
    fn beat(&mut self, now: Instant) {
        let silent = !self.expected(0, now) && !self.expected(1, now);
        if !silent || now < self.next_beat {
            return;
        }
        self.next_beat = now + HEARTBEAT;
        if let Some(p) = self.last {
            let b = heartbeat(&p, self.silence(now), self.settings);
            self.report.estimate(b);
        }
    }

    /// Time since the encoders' last message, s.
    fn silence(&self, now: Instant) -> f64 {
        let at = self.heard[..2].iter().flatten().max().copied();
        at.map_or(0.0, |at| now.saturating_duration_since(at).as_secs_f64())
    }

    /// Waits for a message, at most until the next heartbeat.
    fn wait_beating(&mut self, now: Instant) {
        self.beat(now);
        let until = self.next_beat.max(now + Duration::from_millis(1));
        let d = until
            .saturating_duration_since(now)
            .min(self.settings.timeout)
            .min(Duration::from_millis(50));
        self.wait(d);
    }

    fn file(&mut self, input: Input, at: Instant) {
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
                    if at.duration_since(since) > self.settings.timeout {
                        self.clock_went_back = true;
                        self.dropping = [None; 2];
                        return self.warn(
                            "clock",
                            format!("{wheel} encoder: only messages older than the last for {:?}: the clock went back; starting again from the pose reached", self.settings.timeout),
                        );
                    }
                    return self.warn(kind, text);
                }
                self.dropping[i] = None;
                if self.unwrap[i].check(data).is_err() {
                    return self.warn(
                        "range",
                        format!(
                            "{wheel} encoder: count {data} does not fit a {}-bit counter: dropped",
                            self.settings.config.params.counter_bits
                        ),
                    );
                }
                self.last_in[i] = Some(t);
                if self.held[i].len() >= MAX_HELD {
                    self.held[i].pop_front();
                }
                self.held[i].push_back(Held { t, data, seq, at });
            }
            Input::Imu { t, gyro_z, accel } => {
                // (A stream of unusable samples is a silent IMU: the
                // wheels do not wait for it.)
                if let Err(e) = duckiebot::ImuSample::check(gyro_z, Some(&accel)) {
                    return self.warn("imu", format!("IMU: the sample at {t} s: {e}: dropped"));
                }
                if let Some(last) = self.imu_in.filter(|&l| t < l) {
                    return self.warn(
                        "imu",
                        format!("IMU: a sample stamped {t} s after one of {last} s: dropped"),
                    );
                }
                self.imu_in = Some(t);
                self.heard[2] = Some(at);
                if self.in_run && (self.imu_dead || !self.gyro_run) && !self.imu_foreign {
                    // The IMU is back (or came late): a run that uses it
                    // starts (if the node uses one).
                    self.imu_back = self.settings.fusion.is_some();
                }
                if self.imu.len() >= MAX_HELD {
                    self.imu.pop_front();
                }
                let row = ImuRow {
                    t,
                    gyro_z,
                    accel: Some(accel),
                    yaw: None,
                };
                self.imu.push_back((row, at));
            }
        }
    }

    /// The next wheel message in stamp order, when the merge can tell.
    fn pop_tick(&mut self, now: Instant) -> Option<(Wheel, Held)> {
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
        if self.last_in[o].is_some_and(|l| l >= t) {
            self.by_silence = false;
        } else if self.shutdown || !self.expected(o, now) {
            self.by_silence = true;
        } else {
            return None;
        }
        Some((wheel, self.held[i].pop_front()?))
    }

    /// `wheel`'s count to hand on for message `m`: a change faster than
    /// the wheel turns, or across its publisher's restart (the header's
    /// sequence number going back), is a counter reset, taken as no motion;
    /// the count goes on from there.
    fn rebase(&mut self, wheel: Wheel, m: Held) -> i64 {
        let Held { t, data, seq, .. } = m;
        let i = wheel.index();
        let origin = *self.origin.get_or_insert(t);
        let secs = t.seconds_since(origin);
        let count = self.unwrap[i].push_checked(data);
        match self.previous[i] {
            None => self.handed[i] = data,
            Some((t0, c0)) => {
                let delta = count - c0;
                // A publisher starts its sequence at 0: a sequence that goes
                // back (modulo 2³², so a wrap is no restart) to a small
                // number is a new publisher (two publishers on one topic
                // interleave theirs: no restart either).
                let back = self.seq[i].map_or(0, |s| s.wrapping_sub(seq));
                let restarted = seq < SEQ_RESTART && back > 0 && back < 1 << 31;
                if !restarted && self.check.check_speed(wheel, delta, secs - t0).is_ok() {
                    self.handed[i] = self.handed[i].wrapping_add(delta);
                } else {
                    let why = if restarted {
                        "its publisher restarted"
                    } else {
                        "faster than a wheel turns"
                    };
                    self.warn(
                        "reset",
                        format!("{wheel} encoder: the count jumps by {delta} ticks at {t} s ({why}): a counter reset, taken as no motion"),
                    );
                }
            }
        }
        self.previous[i] = Some((secs, count));
        self.seq[i] = Some(seq);
        let shift = 64 - self.settings.config.params.counter_bits;
        (self.handed[i] << shift) >> shift
    }

    /// Starts a run at `now`.
    fn start_run(&mut self, now: Instant) {
        self.run_start = now;
        self.origin = None;
        self.ended = false;
        self.imu_dead = false;
        self.last_imu = None;
        self.previous = [None; 2];
        self.seq = [None; 2];
        self.unwrap = [CounterUnwrapper::new(self.settings.config.params.counter_bits); 2];
        self.arrivals.clear();
        // IMU samples from before the last run's end are of no use (the
        // pipeline itself skips those before this run's first tick).
        if let Some(end) = self.released {
            self.imu.retain(|(s, _)| s.t > end);
        }
    }
}

/// The encoder source of one run.
struct LiveTicks<'f>(Rc<RefCell<Feed<'f>>>);
/// The IMU source of one run.
struct LiveImu<'f>(Rc<RefCell<Feed<'f>>>);

impl EncoderSource for LiveTicks<'_> {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        let mut f = self.0.borrow_mut();
        loop {
            let now = f.rx.now();
            if f.clock_went_back || f.imu_back {
                f.ended = true;
                return Ok(None);
            }
            if let Some((wheel, m)) = f.pop_tick(now) {
                let ticks = f.rebase(wheel, m);
                let t = m.t;
                f.released = Some(t);
                f.arrivals.push_back(m.at);
                return Ok(Some(EncoderRow::Event { t, wheel, ticks }));
            }
            if f.ended || (f.shutdown && f.held.iter().all(VecDeque::is_empty)) {
                f.ended = true;
                return Ok(None);
            }
            // A silence does not end the run (the ticks over it count, as
            // offline): the last estimate is re-published meanwhile.
            f.wait_beating(now);
        }
    }
    fn line(&self) -> u64 {
        0
    }
    fn file(&self) -> &Path {
        // (Only for errors' text: the node names its topics.)
        Path::new("the encoder topics")
    }
    fn format(&self) -> LogFormat {
        LogFormat::Events
    }
}

impl ImuSource for LiveImu<'_> {
    fn next_sample(&mut self) -> Result<Option<ImuRow>, InputError> {
        let mut f = self.0.borrow_mut();
        loop {
            let now = f.rx.now();
            if let Some((row, _)) = f.imu.pop_front() {
                // The pipeline refuses an IMU log far from the encoders'
                // (another clock): the IMU is left out of this run.
                if let Some(o) = f.origin.filter(|_| f.last_imu.is_none())
                    && row.t.seconds_since(o).abs() > MAX_IMU_APART
                {
                    f.warn("imu", format!("IMU: stamped {} s, more than {MAX_IMU_APART} s from the encoders' ({o} s): another clock? The wheels alone in this run", row.t));
                    f.imu_dead = true;
                    f.imu_foreign = true;
                    f.imu.clear();
                    return Ok(None);
                }
                f.last_imu = Some(row.t);
                return Ok(Some(row));
            }
            if f.ended || f.imu_dead {
                return Ok(None);
            }
            if f.shutdown || !f.expected(2, now) {
                if f.heard[2].is_some() {
                    f.warn("imu-silent", "IMU: silent for longer than the timeout: the wheels alone until it is back".into());
                }
                f.imu_dead = true;
                return Ok(None);
            }
            f.wait_beating(now);
        }
    }
    fn line(&self) -> u64 {
        0
    }
    fn file(&self) -> &Path {
        Path::new("the IMU topic")
    }
}

/// Where a run's estimates go: composed onto the run's start, with their
/// twist, to the report.
struct NodeSink<'a, 'f> {
    feed: Rc<RefCell<Feed<'f>>>,
    /// The pose and covariance the run starts at (none for the first).
    start: Option<(Pose2, Covariance3)>,
    twist: &'a mut TwistWindow,
}

pub use duckiebot::odometry::compose;

impl NodeSink<'_, '_> {
    fn publish(&mut self, t: Stamp, pose: Pose2, covariance: Covariance3) {
        let (pose, covariance) = match self.start {
            Some(start) => compose(start, pose, covariance),
            None => (pose, covariance),
        };
        let (twist, twist_covariance) = self.twist.next(t.nanos(), pose);
        let mut f = self.feed.borrow_mut();
        let p = Published {
            t,
            pose,
            covariance,
            twist,
            twist_covariance,
            heartbeat: false,
            flushed: f.ended || f.by_silence,
            arrival: f.newest,
            own_arrival: f.arrivals.pop_front().unwrap_or(f.newest),
        };
        f.last = Some(p);
        f.next_beat = f.rx.now() + HEARTBEAT;
        f.report.estimate(p);
    }
}

impl PoseSink for NodeSink<'_, '_> {
    fn pose(
        &mut self,
        t: Stamp,
        s: &duckiebot::OdometrySample,
        covariance: Option<Covariance3>,
    ) -> std::io::Result<()> {
        self.publish(t, s.pose, covariance.unwrap_or_else(Covariance3::zeros));
        Ok(())
    }
    fn fused(&mut self, t: Stamp, s: &duckiebot::FusedSample) -> std::io::Result<()> {
        self.publish(t, s.pose, s.covariance);
        Ok(())
    }
}

/// Runs the estimator on `rx` until [`Msg::Shutdown`] (or every sender
/// gone), every estimate and warning to `report`.
pub fn run(mut rx: impl Inbox, settings: &Settings, report: &mut impl Report) {
    let params = &settings.config.params;
    let start = rx.now();
    let feed = Rc::new(RefCell::new(Feed {
        rx: &mut rx,
        held: Default::default(),
        imu: VecDeque::new(),
        heard: [None; 3],
        last_in: [None; 2],
        released: None,
        shutdown: false,
        run_start: start,
        origin: None,
        ended: false,
        imu_dead: false,
        last_imu: None,
        unwrap: [CounterUnwrapper::new(params.counter_bits); 2],
        handed: [0; 2],
        previous: [None; 2],
        check: Odometry::new(params, settings.config.method)
            .with_max_wheel_speed(settings.config.max_wheel_speed),
        newest: start,
        seq: [None; 2],
        gyro_run: false,
        imu_back: false,
        imu_foreign: false,
        in_run: false,
        imu_in: None,
        dropping: [None; 2],
        clock_went_back: false,
        by_silence: false,
        arrivals: VecDeque::new(),
        report,
        last: None,
        next_beat: start,
        settings,
    }));
    let mut twist = TwistWindow::new(params);
    let mut first_run = true;
    loop {
        // Wait for a wheel's message (heart-beating while none comes).
        loop {
            let mut f = feed.borrow_mut();
            if f.held.iter().any(|h| !h.is_empty()) || f.shutdown {
                break;
            }
            let now = f.rx.now();
            f.wait_beating(now);
        }
        if feed.borrow().held.iter().all(VecDeque::is_empty) {
            break; // shut down with nothing to read
        }
        let now = feed.borrow().rx.now();
        let (start, gyro) = {
            let mut f = feed.borrow_mut();
            // The pose reached, grown by the silence before this run (the
            // clock went back: the motion in between is unknown).
            let start = f.last.map(|p| {
                let b = heartbeat(
                    &p,
                    now.saturating_duration_since(p.arrival).as_secs_f64(),
                    settings,
                );
                (b.pose, b.covariance)
            });
            f.start_run(now);
            let gyro = settings.fusion.filter(|_| {
                f.heard[2].is_some_and(|at| now.duration_since(at) <= f.settings.timeout)
                    || (first_run && f.heard[2].is_none())
            });
            f.gyro_run = gyro.is_some();
            f.imu_back = false;
            f.imu_foreign = false;
            f.in_run = true;
            (start.filter(|_| !first_run), gyro)
        };
        twist.clear();
        let mut sink = NodeSink {
            feed: feed.clone(),
            start,
            twist: &mut twist,
        };
        let mut ticks = LiveTicks(feed.clone());
        let result = match gyro {
            Some(fusion) => {
                let mut imu = LiveImu(feed.clone());
                run_gyro_odometry(
                    &mut ticks,
                    &mut imu,
                    &mut sink,
                    &settings.config,
                    fusion,
                    None,
                )
                .map(|_| ())
            }
            None => run_odometry(&mut ticks, &mut sink, &settings.config, None).map(|_| ()),
        };
        first_run = false;
        let mut f = feed.borrow_mut();
        f.in_run = false;
        if let Err(e) = result {
            f.warn(
                "run",
                format!("odometry stopped ({e}); going on from the last pose"),
            );
        }
        if std::mem::take(&mut f.clock_went_back) {
            // What is still held, or buffered from the IMU, is of the old
            // clock.
            f.held = Default::default();
            f.imu.clear();
            f.imu_in = None;
            f.last_in = [None; 2];
            f.released = None;
        }
        if f.shutdown && f.held.iter().all(VecDeque::is_empty) {
            break;
        }
    }
}

/// The last estimate `p` re-published `silence` s after the encoders' last
/// message: stamped that much later, zero twist, the covariance grown by
/// (v Δt)² in x and y and (v Δt / half axle)² in θ, v the settings' stale
/// speed (MODEL.md §13).
fn heartbeat(p: &Published, silence: f64, settings: &Settings) -> Published {
    let covariance = duckiebot::odometry::grow_unseen(
        p.covariance,
        settings.stale_speed * silence,
        settings.config.params.half_axle,
    );
    Published {
        t: p.t.plus_seconds(silence),
        covariance,
        twist: (0.0, 0.0),
        twist_covariance: [0.0; 36],
        heartbeat: true,
        flushed: false,
        ..*p
    }
}
