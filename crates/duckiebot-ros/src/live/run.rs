//! The estimator's states: idle (waiting for a wheel, heart-beating while
//! silent), running (a job fed what it wants), and after a run, a clock
//! gone back (what is held forgotten) or stopping.

use super::feed::{Feed, Filed};
use super::{HEARTBEAT, Inbox, Msg, Published, Report, Settings, heartbeat};
use duckiebot::{Covariance3, Pose2, TwistWindow, odometry::compose};
use duckiebot_io::{Estimate, Input as JobInput, OdometryJob, Refused, ResetPolicy, Stream};
use std::collections::VecDeque;
use std::sync::mpsc::RecvTimeoutError;
use std::time::{Duration, Instant};

/// One run: a job from the pose reached.
struct Run {
    job: OdometryJob,
    /// The pose and covariance the run starts at (none for the first).
    from: Option<(Pose2, Covariance3)>,
    /// The encoders have ended (the run is ending).
    ended: bool,
    /// The IMU is given up for this run; it is on another clock; it came
    /// back (or late): a run that uses it starts.
    imu_dead: bool,
    imu_foreign: bool,
    imu_back: bool,
    /// The last tick given was released by the other wheel's silence.
    by_silence: bool,
    /// The arrivals of the ticks given and not yet estimated, in order.
    arrivals: VecDeque<Instant>,
}

impl Run {
    /// The encoders end: the run is ending.
    fn end_encoders(&mut self) -> Result<(), Refused> {
        self.ended = true;
        self.job.end(Stream::Encoders)
    }

    /// The IMU is given up for this run.
    fn end_imu(&mut self) -> Result<(), Refused> {
        self.imu_dead = true;
        self.job.end(Stream::Imu)
    }
}

struct Estimator<'a, I: Inbox> {
    rx: I,
    settings: &'a Settings,
    report: &'a mut dyn Report,
    feed: Feed,
    /// The last estimate published, and when the next heartbeat is due.
    last: Option<Published>,
    next_beat: Instant,
    twist: TwistWindow,
    /// When the first wheel message came, and whether an IMU that never
    /// came was said.
    first_tick: Option<Instant>,
    imu_missing_said: bool,
    /// The encoders' first stamp and its arrival (their clock against the
    /// wall's).
    clock: Option<(duckiebot_io::Stamp, Instant)>,
}

/// How long after the wheels' first message an IMU that never came is
/// said (the runs are the wheels' alone meanwhile).
pub const IMU_GRACE: Duration = Duration::from_secs(5);

/// Runs the estimator on `rx` until [`Msg::Shutdown`] (or every sender
/// gone), every estimate and warning to `report`.
pub fn run(rx: impl Inbox, settings: &Settings, report: &mut impl Report) {
    let start = rx.now();
    let mut e = Estimator {
        rx,
        settings,
        report,
        feed: Feed::new(settings, start),
        last: None,
        next_beat: start,
        twist: TwistWindow::new(&settings.config.params),
        first_tick: None,
        imu_missing_said: false,
        clock: None,
    };
    let mut first = true;
    loop {
        // Idle: wait for a wheel's message (heart-beating while none comes).
        while !e.feed.any_held() && !e.feed.shutdown {
            e.wait_beating(None);
        }
        if !e.feed.any_held() {
            break; // shut down with nothing to read
        }
        if first {
            e.await_imu();
        }
        let mut run = e.start_run(first);
        first = false;
        e.drive(&mut run);
        if std::mem::take(&mut e.feed.clock_went_back) {
            // What is still held, or buffered from the IMU, is of the old
            // clock.
            e.feed.forget();
            e.clock = None;
        }
        if e.feed.shutdown && !e.feed.any_held() {
            break;
        }
    }
}

impl<I: Inbox> Estimator<'_, I> {
    /// At the node's start, with the IMU used: the wheels' first messages
    /// wait (held) for the IMU's first, for the timeout at most, so that a
    /// log played through the node is gyro-aided from its start as it is
    /// offline, and a robot without an IMU runs on its wheels' covariance.
    fn await_imu(&mut self) {
        let s = self.settings;
        if s.fusion.is_none() || self.feed.heard[2].is_some() {
            return;
        }
        let start = self.rx.now();
        self.feed.since = start;
        while self.feed.heard[2].is_none()
            && !self.feed.shutdown
            && self.rx.now().duration_since(start) <= s.timeout
        {
            self.wait_beating(None);
        }
    }

    /// A run from now: gyro-aided when the IMU has been heard within the
    /// timeout, from the pose reached grown by the silence before it.
    fn start_run(&mut self, first: bool) -> Run {
        let now = self.rx.now();
        let s = self.settings;
        let from = self.last.filter(|_| !first).map(|p| {
            let b = heartbeat(
                &p,
                now.saturating_duration_since(p.arrival).as_secs_f64(),
                s,
            );
            (b.pose, b.covariance)
        });
        self.feed.since = now;
        // IMU samples from before the last run's end are of no use.
        if let Some(end) = self.feed.released {
            self.feed.imu.retain(|i| i.t > end);
        }
        let heard = self.feed.heard[2];
        let gyro = s
            .fusion
            .filter(|_| heard.is_some_and(|at| now.duration_since(at) <= s.timeout));
        self.twist.clear();
        Run {
            job: OdometryJob::new(s.config.clone(), gyro).with_resets(ResetPolicy::Rebase),
            from,
            ended: false,
            imu_dead: false,
            imu_foreign: false,
            imu_back: false,
            by_silence: false,
            arrivals: VecDeque::new(),
        }
    }

    /// Feeds `run`'s job what it wants as it comes, publishing each
    /// estimate, until the run ends.
    fn drive(&mut self, run: &mut Run) {
        let s = self.settings;
        while let Some(stream) = run.job.wants() {
            let now = self.rx.now();
            let pushed = match stream {
                Stream::Encoders => {
                    if self.feed.clock_went_back || run.imu_back {
                        run.end_encoders()
                    } else if let Some((wheel, m, by_silence)) = self.feed.pop_tick(now, s) {
                        run.by_silence = by_silence;
                        run.arrivals.push_back(m.at);
                        run.job.push(JobInput::Ticks {
                            t: m.t,
                            wheel,
                            count: m.data,
                            seq: Some(m.seq),
                        })
                    } else if run.ended || (self.feed.shutdown && !self.feed.any_held()) {
                        run.end_encoders()
                    } else {
                        // A silence does not end the run (the ticks over it
                        // count, as offline): the last estimate is
                        // re-published meanwhile.
                        self.wait_beating(Some(run));
                        continue;
                    }
                }
                Stream::Imu => {
                    if let Some(i) = self.feed.imu.pop_front() {
                        let sample = JobInput::Imu {
                            t: i.t,
                            gyro_z: i.gyro_z,
                            accel: Some(i.accel),
                        };
                        match run.job.push(sample) {
                            Err(Refused::ImuApart { t, encoders, .. }) => {
                                self.report.warn("imu", format!("IMU: stamped {t} s, more than {} s from the encoders' ({encoders} s): another clock? The wheels alone in this run", duckiebot_io::pipeline::MAX_IMU_APART));
                                run.imu_foreign = true;
                                self.feed.imu.clear();
                                run.end_imu()
                            }
                            pushed => pushed,
                        }
                    } else if run.ended || run.imu_dead {
                        run.end_imu()
                    } else if self.feed.shutdown || !self.feed.expected(2, now, s) {
                        if self.feed.heard[2].is_some() {
                            self.report.warn("imu-silent", "IMU: silent for longer than the timeout: the wheels alone until it is back".into());
                        }
                        run.end_imu()
                    } else {
                        self.wait_beating(Some(run));
                        continue;
                    }
                }
            };
            if let Err(e) = pushed {
                self.publish_ready(run);
                return self.report.warn(
                    "run",
                    format!("odometry stopped ({e}); going on from the last pose"),
                );
            }
            self.publish_ready(run);
        }
        run.ended = true;
        match run.job.finish() {
            Ok(summary) => {
                self.publish_ready(run);
                // (The IMU's silences and samples beyond the run are said
                // as they happen; what the whole run tells is said here.)
                let told = summary.gyro.iter().flat_map(|g| &g.warnings);
                for w in told.filter(|w| w.kind() == "gyro") {
                    self.report.warn("gyro", w.to_string());
                }
            }
            Err(e) => {
                self.publish_ready(run);
                self.report.warn(
                    "run",
                    format!("odometry stopped ({e}); going on from the last pose"),
                );
            }
        }
    }

    /// The job's warnings and estimates so far, published: composed onto
    /// the run's start, with their twist.
    fn publish_ready(&mut self, run: &mut Run) {
        while let Some(w) = run.job.poll_warning() {
            self.report.warn(w.kind(), w.to_string());
        }
        while let Some(e) = run.job.poll() {
            self.publish(run, e);
        }
    }

    fn publish(&mut self, run: &mut Run, e: Estimate) {
        let (pose, covariance) = e.pose();
        let (pose, covariance) = match run.from {
            Some(start) => compose(start, pose, covariance),
            None => (pose, covariance),
        };
        let t = e.t();
        let (twist, twist_covariance) = self.twist.next(t.nanos(), pose);
        let newest = self.feed.newest;
        let p = Published {
            t,
            pose,
            covariance,
            twist,
            twist_covariance,
            heartbeat: false,
            flushed: run.ended || run.by_silence,
            arrival: newest,
            own_arrival: run.arrivals.pop_front().unwrap_or(newest),
        };
        self.last = Some(p);
        self.next_beat = self.rx.now() + HEARTBEAT;
        self.report.estimate(p);
    }

    /// How fast the encoders' stamps go by the wall clock (1 live; 20 for
    /// a log played at `-r 20`), from their first message to their latest.
    fn stamp_rate(&self) -> f64 {
        match (self.clock, self.feed.last_in.iter().flatten().max()) {
            (Some((t0, at0)), Some(&t)) => {
                let wall = self
                    .feed
                    .newest
                    .saturating_duration_since(at0)
                    .as_secs_f64();
                let rate = t.seconds_since(t0) / wall;
                if wall >= 1.0 && rate.is_finite() && rate > 0.0 {
                    rate
                } else {
                    1.0
                }
            }
            _ => 1.0,
        }
    }

    /// While both wheels are silent: once the silence, in the stamps'
    /// time, is longer than a wheel may be silent and still be
    /// interpolated (`max_gap`, half again for the arrivals' jitter), the
    /// estimates waiting for the other wheel are released with its count
    /// held, as the stream's next message would release them; then, with
    /// nothing held, the last estimate again every [`HEARTBEAT`], stamped
    /// by the silence beyond the timeout, in the stamps' time (so not past
    /// the next message's stamp while messages arrive less than the
    /// timeout late), and its covariance grown by that.
    fn beat(&mut self, now: Instant, run: Option<&mut Run>) {
        let s = self.settings;
        let silent = !self.feed.expected(0, now, s) && !self.feed.expected(1, now, s);
        if !silent {
            return;
        }
        let rate = self.stamp_rate();
        let silence = self.feed.silence(now) * rate;
        let mut holding = false;
        if let Some(run) = run {
            let max_gap = s.config.max_gap;
            if silence > 1.5 * max_gap
                && let Some(&latest) = self.feed.last_in.iter().flatten().max()
            {
                // Nothing older than that may come now (it would be late).
                let quiet = latest.plus_seconds(max_gap).plus_seconds(1e-9);
                if self.feed.released.is_none_or(|r| r < quiet) {
                    run.job.quiet_until(quiet);
                    self.feed.released = Some(quiet);
                    self.publish_ready(run);
                }
            }
            holding = !run.arrivals.is_empty();
        }
        if holding || now < self.next_beat {
            return;
        }
        self.next_beat = now + HEARTBEAT;
        if let Some(p) = self.last {
            let beyond = (silence - s.timeout.as_secs_f64() * rate).max(0.0);
            let b = heartbeat(&p, beyond, s);
            self.report.estimate(b);
        }
    }

    /// Waits for a message, at most until the next heartbeat, and files it
    /// (an IMU sample that a run without the IMU could use ends the run).
    fn wait_beating(&mut self, mut run: Option<&mut Run>) {
        let now = self.rx.now();
        self.beat(now, run.as_deref_mut());
        let until = self.next_beat.max(now + Duration::from_millis(1));
        let d = until
            .saturating_duration_since(now)
            .min(self.settings.timeout)
            .min(Duration::from_millis(50));
        match self.rx.recv_timeout(d) {
            Ok(Msg::Input(input, at)) => match self.feed.file(input, at, self.settings) {
                Filed::Dropped(kind, text) => self.report.warn(kind, text),
                Filed::Imu => {
                    if let Some(run) = run
                        && (run.imu_dead || !run.job.gyro_aided())
                        && !run.imu_foreign
                    {
                        // The IMU is back (or came late): a run that uses
                        // it starts (if the node uses one).
                        run.imu_back = self.settings.fusion.is_some();
                    }
                }
                Filed::Tick => {
                    self.first_tick.get_or_insert(at);
                    if self.clock.is_none() {
                        self.clock = self.feed.last_in.iter().flatten().max().map(|&t| (t, at));
                    }
                }
            },
            Ok(Msg::Shutdown) | Err(RecvTimeoutError::Disconnected) => self.feed.shutdown = true,
            Err(RecvTimeoutError::Timeout) => {}
        }
        self.say_missing_imu();
    }

    /// An IMU that has not sent a sample in [`IMU_GRACE`] since the
    /// wheels' first message is said, once.
    fn say_missing_imu(&mut self) {
        let late = self
            .first_tick
            .is_some_and(|t| self.rx.now().saturating_duration_since(t) > IMU_GRACE);
        if late
            && self.settings.fusion.is_some()
            && self.feed.heard[2].is_none()
            && !std::mem::replace(&mut self.imu_missing_said, true)
        {
            self.report.warn(
                "imu-none",
                format!(
                    "IMU: no sample in the {} s since the wheels' first message: the wheels alone, with their own covariance, until one comes (is the IMU's node running, on the topic this node reads? ~use_imu:=false runs without it)",
                    IMU_GRACE.as_secs()
                ),
            );
        }
    }
}
