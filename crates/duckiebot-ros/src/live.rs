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
//!   messages until the other wheel has one as late, or has been silent for
//!   [`Settings::timeout`].
//! - **Drop**: a message older than its wheel's last, or than what the
//!   merge has already released, and IMU samples with non-finite values or
//!   out of order, are dropped with a warning.
//! - **Rebase**: a change of count faster than a wheel turns (a counter
//!   reset: the encoder node restarted) is taken as no motion, and the
//!   counter goes on from there. A wrap of the counter is just counted on.
//! - **End of a run**: when both wheels have been silent for the timeout
//!   (or at shutdown), the run ends and its last estimates are flushed
//!   (offline: the end of the file). Until the encoders speak again the
//!   last pose is re-published every [`HEARTBEAT`] with zero twist and a
//!   covariance that grows at [`Settings::stale_speed`]: the robot may be
//!   moving unseen. The next run starts at the pose and covariance reached
//!   (composed: MODEL.md §13), counting each wheel from its first message.
//! - **Clock going back**: a wheel whose every message is older than its
//!   last for the timeout (a log played again, a clock set back) ends the
//!   run; the next starts from the pose reached, on the new clock.
//! - **IMU**: a run is gyro-aided when an IMU sample has come within the
//!   timeout before it starts (or, at the node's start, comes within the
//!   timeout after); an IMU that falls silent for the timeout leaves the
//!   rest of that run to the wheels.

use duckiebot::{CounterUnwrapper, Covariance3, Fusion, Odometry, Pose2, Wheel};
use duckiebot_io::bagout::{TwistWindow, pose_covariance};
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

/// Where the messages come from: a channel the estimator waits on (the
/// node's drives the ROS client's I/O while it waits, on the same thread).
pub trait Inbox {
    /// The next message, waiting `timeout` at most.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError>;
}

impl Inbox for Receiver<Msg> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError> {
        Receiver::recv_timeout(self, timeout)
    }
}
use std::time::{Duration, Instant};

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

/// The messages read and not yet used, shared by a run's two sources.
struct Feed<'a> {
    rx: Box<dyn Inbox + 'a>,
    timeout: Duration,
    /// Per wheel: messages held (stamp, raw count, arrival).
    held: [VecDeque<(Stamp, i64, Instant)>; 2],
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
    /// last released (seconds since origin, count) for the speed check.
    unwrap: [CounterUnwrapper; 2],
    handed: [i64; 2],
    previous: [Option<(f64, i64)>; 2],
    check: Odometry,
    bits: u32,
    /// When the latest message arrived.
    newest: Instant,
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
    /// Warnings not yet reported (at most [`MAX_HELD`]).
    warnings: Vec<(&'static str, String)>,
}

fn index(w: Wheel) -> usize {
    match w {
        Wheel::Left => 0,
        Wheel::Right => 1,
    }
}

impl Feed<'_> {
    /// Whether stream `i` may still deliver (heard from within the timeout,
    /// or not yet heard from at all and the run younger than the timeout).
    fn expected(&self, i: usize, now: Instant) -> bool {
        match self.heard[i] {
            Some(at) => now.duration_since(at) <= self.timeout,
            None => now.duration_since(self.run_start) <= self.timeout,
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
        if self.warnings.len() < MAX_HELD {
            self.warnings.push((kind, text));
        }
    }

    fn file(&mut self, input: Input, at: Instant) {
        self.newest = at;
        match input {
            Input::Tick { wheel, t, data } => {
                let i = index(wheel);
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
                    if at.duration_since(since) > self.timeout {
                        self.clock_went_back = true;
                        self.dropping = [None; 2];
                        return self.warn(
                            "clock",
                            format!("{wheel} encoder: only messages older than the last for {:?}: the clock went back; starting again from the pose reached", self.timeout),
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
                            self.bits
                        ),
                    );
                }
                self.last_in[i] = Some(t);
                if self.held[i].len() >= MAX_HELD {
                    self.held[i].pop_front();
                }
                self.held[i].push_back((t, data, at));
            }
            Input::Imu { t, gyro_z, accel } => {
                // (A stream of unusable samples is a silent IMU: the
                // wheels do not wait for it.)
                if !(gyro_z.is_finite() && accel.iter().all(|a| a.is_finite())) {
                    return self.warn(
                        "imu",
                        format!("IMU: a sample at {t} s with a non-finite value: dropped"),
                    );
                }
                if let Some(last) = self.imu_in.filter(|&l| t < l) {
                    return self.warn(
                        "imu",
                        format!("IMU: a sample stamped {t} s after one of {last} s: dropped"),
                    );
                }
                self.imu_in = Some(t);
                self.heard[2] = Some(at);
                if self.imu_dead {
                    return;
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
    fn pop_tick(&mut self, now: Instant) -> Option<(Wheel, Stamp, i64, Instant)> {
        let wheel = match (self.held[0].front(), self.held[1].front()) {
            (Some(l), Some(r)) => {
                self.by_silence = false;
                if r.0 < l.0 { Wheel::Right } else { Wheel::Left }
            }
            (Some(_), None) if self.shutdown || !self.expected(1, now) => {
                self.by_silence = true;
                Wheel::Left
            }
            (None, Some(_)) if self.shutdown || !self.expected(0, now) => {
                self.by_silence = true;
                Wheel::Right
            }
            _ => return None,
        };
        let (t, data, at) = self.held[index(wheel)].pop_front()?;
        Some((wheel, t, data, at))
    }

    /// `wheel`'s count to hand on for `data` at `t`: a change faster than
    /// the wheel turns (a reset) is taken as none.
    fn rebase(&mut self, wheel: Wheel, t: Stamp, data: i64) -> i64 {
        let i = index(wheel);
        let origin = *self.origin.get_or_insert(t);
        let secs = t.seconds_since(origin);
        let count = self.unwrap[i].push_checked(data);
        match self.previous[i] {
            None => self.handed[i] = data,
            Some((t0, c0)) => {
                let delta = count - c0;
                if self.check.check_speed(wheel, delta, secs - t0).is_ok() {
                    self.handed[i] = self.handed[i].wrapping_add(delta);
                } else {
                    self.warn(
                        "reset",
                        format!("{wheel} encoder: the count jumps by {delta} ticks at {t} s (a counter reset?): taken as no motion"),
                    );
                }
            }
        }
        self.previous[i] = Some((secs, count));
        let shift = 64 - self.bits;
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
        self.unwrap = [CounterUnwrapper::new(self.bits); 2];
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
            let now = Instant::now();
            if f.clock_went_back {
                f.ended = true;
                return Ok(None);
            }
            if let Some((wheel, t, data, at)) = f.pop_tick(now) {
                let ticks = f.rebase(wheel, t, data);
                f.released = Some(t);
                f.arrivals.push_back(at);
                return Ok(Some(EncoderRow::Event { t, wheel, ticks }));
            }
            let idle = f.held.iter().all(VecDeque::is_empty);
            if f.ended || (idle && (f.shutdown || (!f.expected(0, now) && !f.expected(1, now)))) {
                f.ended = true;
                return Ok(None);
            }
            let timeout = f.timeout;
            f.wait(timeout.min(Duration::from_millis(50)));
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
            let now = Instant::now();
            if let Some((row, _)) = f.imu.pop_front() {
                // The pipeline refuses an IMU log far from the encoders'
                // (another clock): the IMU is left out of this run.
                if let Some(o) = f.origin.filter(|_| f.last_imu.is_none())
                    && row.t.seconds_since(o).abs() > MAX_IMU_APART
                {
                    f.warn("imu", format!("IMU: stamped {} s, more than {MAX_IMU_APART} s from the encoders' ({o} s): another clock? The wheels alone until the encoders next pause", row.t));
                    f.imu_dead = true;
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
                    f.warn("imu-silent", "IMU: silent for longer than the timeout: the wheels alone until the encoders next pause".into());
                }
                f.imu_dead = true;
                return Ok(None);
            }
            let timeout = f.timeout;
            f.wait(timeout.min(Duration::from_millis(50)));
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
struct NodeSink<'a, 'f, R: Report> {
    feed: Rc<RefCell<Feed<'f>>>,
    start: Option<(Pose2, Covariance3)>,
    twist: &'a mut TwistWindow,
    report: &'a mut R,
    last: &'a mut Option<Published>,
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

impl<R: Report> NodeSink<'_, '_, R> {
    fn publish(&mut self, t: Stamp, pose: Pose2, covariance: Covariance3) {
        let (pose, covariance) = match self.start {
            Some(start) => compose(start, pose, covariance),
            None => (pose, covariance),
        };
        let (twist, twist_covariance) = self.twist.next(t, pose);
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
        drop(f);
        *self.last = Some(p);
        self.report.estimate(p);
        for (kind, text) in self.feed.borrow_mut().warnings.drain(..) {
            self.report.warn(kind, text);
        }
    }
}

impl<R: Report> PoseSink for NodeSink<'_, '_, R> {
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

/// The 6×6 pose covariance of a published estimate (as the bag writer's).
pub fn message_covariance(p: &Published) -> [f64; 36] {
    pose_covariance(Some(&p.covariance))
}

/// Runs the estimator on `rx` until [`Msg::Shutdown`] (or every sender
/// gone), every estimate and warning to `report`.
pub fn run<'a>(rx: impl Inbox + 'a, settings: &Settings, report: &mut impl Report) {
    let params = &settings.config.params;
    let feed = Rc::new(RefCell::new(Feed {
        rx: Box::new(rx),
        timeout: settings.timeout,
        held: Default::default(),
        imu: VecDeque::new(),
        heard: [None; 3],
        last_in: [None; 2],
        released: None,
        shutdown: false,
        run_start: Instant::now(),
        origin: None,
        ended: false,
        imu_dead: false,
        last_imu: None,
        unwrap: [CounterUnwrapper::new(params.counter_bits); 2],
        handed: [0; 2],
        previous: [None; 2],
        check: Odometry::new(params, settings.config.method)
            .with_max_wheel_speed(settings.config.max_wheel_speed),
        bits: params.counter_bits,
        newest: Instant::now(),
        imu_in: None,
        dropping: [None; 2],
        clock_went_back: false,
        by_silence: false,
        arrivals: VecDeque::new(),
        warnings: Vec::new(),
    }));
    let mut twist = TwistWindow::new(params);
    let mut last: Option<Published> = None;
    let mut first_run = true;
    let flush = |feed: &Rc<RefCell<Feed<'_>>>, report: &mut dyn FnMut(&'static str, String)| {
        for (kind, text) in feed.borrow_mut().warnings.drain(..) {
            report(kind, text);
        }
    };
    loop {
        // Idle: wait for a wheel's message, re-publishing the last pose
        // with a growing covariance while none comes.
        let mut next_beat = Instant::now() + HEARTBEAT;
        loop {
            let mut f = feed.borrow_mut();
            if f.held.iter().any(|h| !h.is_empty()) || f.shutdown {
                break;
            }
            let now = Instant::now();
            if now >= next_beat {
                if let Some(p) = last.as_ref() {
                    let beat = heartbeat(p, now, settings, params.half_axle);
                    drop(f);
                    report.estimate(beat);
                    next_beat = now + HEARTBEAT;
                    continue;
                }
                next_beat = now + HEARTBEAT;
            }
            f.wait(next_beat.saturating_duration_since(now));
        }
        flush(&feed, &mut |k, t| report.warn(k, t));
        if feed.borrow().held.iter().all(VecDeque::is_empty) {
            break; // shut down with nothing to read
        }
        let now = Instant::now();
        // The pose reached, and what the silence before this run added.
        let start = last.map(|p| {
            let b = heartbeat(&p, now, settings, params.half_axle);
            (b.pose, b.covariance)
        });
        let gyro = {
            let mut f = feed.borrow_mut();
            f.start_run(now);
            settings.fusion.filter(|_| {
                f.heard[2].is_some_and(|at| now.duration_since(at) <= f.timeout)
                    || (first_run && f.heard[2].is_none())
            })
        };
        twist.clear();
        let mut sink = NodeSink {
            feed: feed.clone(),
            start: if first_run { None } else { start },
            twist: &mut twist,
            report,
            last: &mut last,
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
        // A run's silence counts from its last input's arrival.
        if let Some(p) = last.as_mut() {
            p.arrival = feed.borrow().heard[..2]
                .iter()
                .flatten()
                .max()
                .copied()
                .unwrap_or(p.arrival);
        }
        flush(&feed, &mut |k, t| report.warn(k, t));
        {
            let mut f = feed.borrow_mut();
            if std::mem::take(&mut f.clock_went_back) {
                // What is still held, or buffered from the IMU, is of the
                // old clock.
                f.held = Default::default();
                f.imu.clear();
                f.imu_in = None;
                f.last_in = [None; 2];
                f.released = None;
            }
        }
        if let Err(e) = result {
            report.warn(
                "run",
                format!("odometry stopped ({e}); going on from the last pose"),
            );
        }
        if feed.borrow().shutdown && feed.borrow().held.iter().all(VecDeque::is_empty) {
            break;
        }
    }
}

/// The last estimate `p` re-published at `now`: stamped the silence later,
/// zero twist, the covariance grown by (v Δt)² in x and y and (v Δt / half
/// axle)² in θ, v the settings' stale speed.
fn heartbeat(p: &Published, now: Instant, settings: &Settings, half_axle: f64) -> Published {
    let silence = now.saturating_duration_since(p.arrival).as_secs_f64();
    let d = settings.stale_speed * silence;
    let mut covariance = p.covariance;
    covariance[(0, 0)] += d * d;
    covariance[(1, 1)] += d * d;
    covariance[(2, 2)] += (d / half_axle).powi(2);
    Published {
        t: p.t.plus_seconds(silence),
        covariance,
        twist: (0.0, 0.0),
        twist_covariance: [0.0; 36],
        heartbeat: true,
        ..*p
    }
}
