//! The odometry job without I/O (MODEL.md §4, §12, §13): inputs are
//! pushed in as they are read or arrive, estimates are polled out, and
//! [`OdometryJob::finish`] gives the summary. The file commands, the
//! Python package and the ROS node all drive this one job, so the rules of
//! a stream (order, merging the IMU by stamp, the IMU on another clock,
//! counter resets, slip, the warnings) are written once, here.
//!
//! A driver feeds the stream the job [`wants`](OdometryJob::wants) next,
//! and [`ends`](OdometryJob::end) a stream when it has no more: the job
//! holds at most one input per stream (the merge needs the next input of
//! both to know which comes first), so memory stays flat whatever the
//! length of the logs.

pub use super::exchange::{
    Estimate, Input, JobSummary, MAX_HELD, Refused, ResetPolicy, Stream, Take, Warning,
};
use crate::pipeline::{GyroSummary, MAX_GYRO_WAITING, MAX_IMU_APART, MAX_SLIPS, OdometryConfig};
use crate::time::Stamp;
use duckiebot::{
    CounterUnwrapper, CountsToTravel, Covariance3, EventOdometry, FusedSample, Fusion, FusionInput,
    GyroConfig, GyroOdometry, ImuSample, Odometry, OdometryError, OdometrySample, PairedOdometry,
    PerWheel, SlipInterval, SlipIntervals, Wheel,
};
use std::collections::VecDeque;

/// A sequence number that goes back below this is a publisher that
/// restarted (rospy starts each publisher's at 0).
const SEQ_RESTART: u32 = 16;

/// The gyro's turn over the wheels' that counts as agreeing: within a
/// factor of two (a wrong unit is 57 times, a gyro upside down −1).
const GYRO_AGREES: std::ops::RangeInclusive<f64> = 0.5..=2.0;

/// One wheel's counter under [`ResetPolicy::Rebase`].
#[derive(Debug, Clone)]
struct Rebase {
    unwrap: CounterUnwrapper,
    /// The count handed on (wrapped).
    handed: i64,
    /// The last (seconds since the origin, unwrapped count).
    previous: Option<(f64, i64)>,
    seq: Option<u32>,
}

/// The gyro's side of a gyro-aided job.
struct Gyro {
    filter: GyroOdometry,
    travel: CountsToTravel,
    /// Samples waiting until the wheels' inputs before them are out.
    queue: VecDeque<FusionInput>,
    /// The latest time the wheels have been released up to, s.
    released: f64,
    slips: SlipIntervals,
    summary: GyroSummary,
    /// Samples before the encoders' first input, after their last.
    before: u64,
    after: u64,
    /// Silences longer than the filter's timeout; the longest (length,
    /// start).
    silences: u64,
    longest: (f64, f64),
    last: f64,
    /// Whether its disagreement with the wheels was said (live, once).
    disagreement_said: bool,
}

/// The odometry job (see the module's documentation).
pub struct OdometryJob {
    config: OdometryConfig,
    resets: ResetPolicy,
    /// Whether the encoders' rows are paired (from the first).
    paired: Option<bool>,
    /// The encoders' first stamp: the job's times are seconds from it.
    origin: Option<Stamp>,
    /// The IMU's first stamp.
    first_imu: Option<Stamp>,
    /// Per stream: the latest stamp taken.
    last: [Option<Stamp>; 2],
    /// Per stream: the inputs held for the merge (a driver that feeds
    /// what the job [`wants`](Self::wants) has at most one held).
    held: [VecDeque<Input>; 2],
    ended: [bool; 2],
    finished: bool,
    wheels_paired: PairedOdometry,
    events: EventOdometry,
    rebase: [Rebase; 2],
    check: Odometry,
    /// Inputs of each wheel so far.
    seen: PerWheel<u64>,
    gyro: Option<Gyro>,
    /// The stamps of the encoder inputs not yet estimated, in order.
    pending: VecDeque<Stamp>,
    /// The wheels' inputs an encoder input releases to the filter.
    wheels: Vec<(FusionInput, Option<Stamp>)>,
    out: VecDeque<Estimate>,
    warnings: VecDeque<Warning>,
    estimates: u64,
}

impl OdometryJob {
    /// A job with `config` (validated: [`OdometryConfig::validate`]),
    /// gyro-aided with `fusion` when given.
    pub fn new(config: OdometryConfig, fusion: Option<Fusion>) -> Self {
        let p = &config.params;
        // (Gyro-aided, the wheels' noise is the filter's: the counts only
        // give the travel.)
        let mut odometry =
            Odometry::new(p, config.method).with_max_wheel_speed(config.max_wheel_speed);
        let check = odometry.clone();
        if let (Some(noise), None) = (config.noise, fusion) {
            odometry = odometry.with_noise(noise);
        }
        let gyro = fusion.map(|fusion| {
            let mut cfg = GyroConfig::default();
            if let Some(noise) = config.noise {
                cfg.wheel_noise = noise;
            }
            Gyro {
                filter: GyroOdometry::new(p, fusion, cfg),
                travel: CountsToTravel::new(p),
                queue: VecDeque::new(),
                released: f64::NEG_INFINITY,
                slips: SlipIntervals::default(),
                summary: GyroSummary::default(),
                before: 0,
                after: 0,
                silences: 0,
                longest: (0.0, 0.0),
                last: f64::NEG_INFINITY,
                disagreement_said: false,
            }
        });
        let rebase = Rebase {
            unwrap: CounterUnwrapper::new(p.counter_bits),
            handed: 0,
            previous: None,
            seq: None,
        };
        Self {
            wheels_paired: PairedOdometry::new(odometry.clone(), p.counter_bits),
            events: EventOdometry::new(odometry, config.pairing, p.counter_bits, config.max_gap),
            rebase: [rebase.clone(), rebase],
            check,
            seen: PerWheel::both(0),
            ended: [false, fusion.is_none()],
            gyro,
            config,
            resets: ResetPolicy::Refuse,
            paired: None,
            origin: None,
            first_imu: None,
            last: [None; 2],
            held: Default::default(),
            finished: false,
            pending: VecDeque::new(),
            wheels: Vec::new(),
            out: VecDeque::new(),
            warnings: VecDeque::new(),
            estimates: 0,
        }
    }

    /// With counter resets taken as `resets` says.
    pub fn with_resets(mut self, resets: ResetPolicy) -> Self {
        self.resets = resets;
        self
    }

    /// Whether the job is gyro-aided.
    pub fn gyro_aided(&self) -> bool {
        self.gyro.is_some()
    }

    /// The stream whose next input the job needs to go on (`None` once
    /// both have ended).
    pub fn wants(&self) -> Option<Stream> {
        if self.held[0].is_empty() && !self.ended[0] {
            Some(Stream::Encoders)
        } else if self.held[1].is_empty() && !self.ended[1] && !self.nothing_to_aid() {
            Some(Stream::Imu)
        } else {
            None
        }
    }

    /// The encoders have ended without an input: the IMU has nothing to
    /// aid.
    fn nothing_to_aid(&self) -> bool {
        self.ended[0] && self.origin.is_none()
    }

    /// The encoders' first stamp, once known.
    pub fn origin(&self) -> Option<Stamp> {
        self.origin
    }

    /// Takes `input`, or refuses it (the job unchanged).
    #[inline]
    pub fn push(&mut self, input: Input) -> Result<(), Refused> {
        let stream = input.stream();
        let i = stream.index();
        let t = input.t();
        self.admit(stream, t)?;
        // The hot paths (a log's rows to a wheels-only job): straight to
        // the pairing or the pose steps.
        if self.gyro.is_none()
            && let (Some(origin), Some(paired)) = (self.origin, self.paired)
        {
            let taken = match input {
                Input::Paired { left, right, .. } if paired => {
                    Some(self.stage(t, left, right, origin))
                }
                Input::Ticks { wheel, count, .. }
                    if !paired && self.resets == ResetPolicy::Refuse =>
                {
                    Some(self.event(t, wheel, count, t.seconds_since(origin)))
                }
                _ => None,
            };
            if let Some(taken) = taken {
                taken?;
                self.last[0] = Some(t);
                return Ok(());
            }
        }
        match input {
            Input::Imu { gyro_z, accel, .. } => {
                ImuSample::check(gyro_z, accel.as_ref()).map_err(Refused::Imu)?;
                if self.first_imu.is_none()
                    && let Some(origin) = self.origin
                {
                    apart(t, origin)?;
                }
            }
            _ => self.admit_encoders(input, t)?,
        }
        if self.gyro.is_none() {
            // Wheels only: nothing to merge.
            self.take_encoders(input)?;
            self.commit(input);
            return Ok(());
        }
        if self.held[i].len() >= MAX_HELD {
            return Err(Refused::Held { stream });
        }
        // Taken at once when nothing of its stream waits and the other's
        // next is later (or that stream has ended); held otherwise.
        let other = &self.held[1 - i];
        let now = self.held[i].is_empty()
            && (self.ended[1 - i]
                || other.front().is_some_and(|o| match stream {
                    Stream::Encoders => o.t() > t,
                    Stream::Imu => t <= o.t(),
                }));
        // (A gyro-aided job's refusal while taking inputs in order ends
        // the run: see [`Refused`].)
        self.commit(input);
        if now {
            self.take(input)
        } else {
            self.held[i].push_back(input);
            self.advance()
        }
    }

    /// `input` taken (or held): the latest of its stream, and the first
    /// encoder input's stamp and kind, or the IMU's first stamp.
    fn commit(&mut self, input: Input) {
        let t = input.t();
        self.last[input.stream().index()] = Some(t);
        match input {
            Input::Imu { .. } => {
                self.first_imu.get_or_insert(t);
            }
            _ => {
                self.origin.get_or_insert(t);
                self.paired = Some(matches!(input, Input::Paired { .. }));
            }
        }
    }

    /// Refuses an input of `stream` stamped `t` after the stream's end, or
    /// earlier than its input before.
    #[inline(always)]
    fn admit(&self, stream: Stream, t: Stamp) -> Result<(), Refused> {
        let i = stream.index();
        if self.finished || self.ended[i] {
            return Err(Refused::Ended);
        }
        match self.last[i].filter(|&p| t < p) {
            Some(previous) => Err(Refused::Backwards {
                stream,
                t,
                previous,
            }),
            None => Ok(()),
        }
    }

    /// One wheel's event (its count rebased if need be) to the pairing.
    #[inline(always)]
    fn event(&mut self, t: Stamp, wheel: Wheel, count: i64, now: f64) -> Result<(), Refused> {
        self.events
            .push(now, wheel, count)
            .map_err(|error| Refused::Model {
                error,
                paired: false,
            })?;
        self.seen[wheel] += 1;
        self.pending.push_back(t);
        Ok(())
    }

    /// A wheels-only job's paired row, checked, its pose step to come.
    #[inline(always)]
    fn stage(&mut self, t: Stamp, left: i64, right: i64, origin: Stamp) -> Result<(), Refused> {
        self.wheels_paired
            .stage(t.seconds_since(origin), left, right)
            .map_err(|error| Refused::Model {
                error,
                paired: true,
            })?;
        self.pending.push_back(t);
        Ok(())
    }

    /// Checks an encoder input against the ones before (the same kind, a
    /// count that fits the counter when rebasing, the IMU's first stamp
    /// near it); nothing changes.
    #[inline]
    fn admit_encoders(&self, input: Input, t: Stamp) -> Result<(), Refused> {
        let paired = matches!(input, Input::Paired { .. });
        if self.paired.is_some_and(|p| p != paired) {
            return Err(Refused::Mixed { paired });
        }
        if let Input::Ticks { wheel, count, .. } = input
            && self.resets == ResetPolicy::Rebase
        {
            self.rebase[wheel.index()]
                .unwrap
                .check(count)
                .map_err(|e| Refused::Model {
                    error: OdometryError::Count { wheel, source: e },
                    paired,
                })?;
        }
        // (An IMU refused as on another clock, and ended, is no more
        // compared.)
        if self.origin.is_none()
            && !self.ended[1]
            && let Some(first) = self.first_imu
        {
            apart(first, t)?;
        }
        Ok(())
    }

    /// Declares that no encoder input stamped before `t` will come (a live
    /// stream's silence, found by the clock): in a wheels-only job of
    /// encoder events, those waiting for a wheel that will then have been
    /// silent for longer than `max_gap` are released with its count held,
    /// as its next input would release them (MODEL.md §4), and come out at
    /// [`poll`](Self::poll). (A gyro-aided job's estimates wait for the
    /// filter's window to close, as they would offline.)
    pub fn quiet_until(&mut self, t: Stamp) {
        if let (None, Some(origin), Some(false)) = (&self.gyro, self.origin, self.paired) {
            self.events.advance_to(t.seconds_since(origin));
        }
    }

    /// Ends `stream`: no more inputs come from it.
    pub fn end(&mut self, stream: Stream) -> Result<(), Refused> {
        if !self.ended[stream.index()] {
            self.ended[stream.index()] = true;
            if stream == Stream::Imu && self.origin.is_none() {
                // Samples before any encoder input (or of another clock,
                // refused as such): nothing they could aid.
                self.held[1].clear();
            }
            self.advance()?;
        }
        Ok(())
    }

    /// The next estimate, in order, when there is one.
    pub fn poll(&mut self) -> Option<Estimate> {
        if self.out.is_empty() && self.gyro.is_none() {
            self.release_wheels();
        }
        self.out.pop_front()
    }

    /// Every estimate ready, in order, to `each` (as [`poll`](Self::poll)
    /// until `None`; a wheels-only job's go straight from the pose steps,
    /// taken together, to `each`).
    #[inline]
    pub fn drain(&mut self, mut each: impl FnMut(Estimate)) {
        struct Each<F>(F);
        impl<F: FnMut(Estimate)> Take for Each<F> {
            fn wheels(
                &mut self,
                t: Stamp,
                sample: OdometrySample,
                covariance: Option<Covariance3>,
            ) {
                (self.0)(Estimate::Wheels {
                    t,
                    sample,
                    covariance,
                })
            }
            fn fused(&mut self, t: Stamp, sample: &FusedSample) {
                (self.0)(Estimate::Fused { t, sample: *sample })
            }
        }
        self.drain_into(&mut Each(&mut each));
    }

    /// [`drain`](Self::drain) into `to`, each estimate by its kind (no
    /// [`Estimate`] made on the wheels' way).
    #[inline]
    pub fn drain_into(&mut self, to: &mut impl Take) {
        while let Some(e) = self.out.pop_front() {
            match e {
                Estimate::Wheels {
                    t,
                    sample,
                    covariance,
                } => to.wheels(t, sample, covariance),
                Estimate::Fused { t, sample } => to.fused(t, &sample),
            }
        }
        if self.gyro.is_some() {
            return;
        }
        let (pending, n) = (&mut self.pending, &mut self.estimates);
        let mut give = |sample, covariance| {
            *n += 1;
            to.wheels(pending.pop_front().unwrap_or_default(), sample, covariance);
        };
        // (One of the two has inputs: the encoders' rows are all paired
        // or all events.)
        let (paired, events) = (&mut self.wheels_paired, &mut self.events);
        if self.config.noise.is_some() {
            while let Some(sample) = paired.pop_ready() {
                give(sample, paired.odometry().covariance());
            }
            while let Some(sample) = events.pop_ready() {
                give(sample, events.odometry().covariance());
            }
        } else {
            paired.drain_ready(|s| give(s, None));
            events.drain_ready(|s| give(s, None));
        }
    }

    /// The next warning, as it arises.
    pub fn poll_warning(&mut self) -> Option<Warning> {
        self.warnings.pop_front()
    }

    /// Ends both streams and releases every estimate still held (those
    /// waiting for the other wheel's next input); [`poll`](Self::poll)
    /// gives them. The summary, or why the run has no estimate.
    pub fn finish(&mut self) -> Result<JobSummary, Refused> {
        if self.finished {
            return Err(Refused::Ended);
        }
        self.ended = [true; 2];
        self.advance()?;
        self.finished = true;
        if self.gyro.is_none() {
            self.release_wheels();
        }
        // An event log's two wheels, gyro-aided or not.
        if self.estimates + self.pending.len() as u64 > 0
            && self.paired == Some(false)
            && let Some(missing) = Wheel::BOTH.into_iter().find(|&w| self.seen[w] == 0)
        {
            return Err(Refused::OneWheel { missing });
        }
        // A wheel that barely reports gives a heading of the other's
        // travel alone: fewer than 1 % of the other's inputs (of at least
        // 100) is refused, with the counts.
        if self.paired == Some(false) {
            let (l, r) = (self.seen[Wheel::Left], self.seen[Wheel::Right]);
            if l.max(r) >= 100 && l.min(r) * 100 < l.max(r) {
                return Err(Refused::BarelyOneWheel { left: l, right: r });
            }
        }
        if self.gyro.is_none() {
            self.events.finish();
            self.release_wheels();
        } else {
            self.finish_gyro()?;
        }
        if self.estimates == 0 {
            return Err(Refused::Empty);
        }
        Ok(JobSummary {
            estimates: self.estimates,
            gyro: self.gyro.as_ref().map(|g| g.summary.clone()),
        })
    }

    /// Takes the held inputs in stamp order (the IMU's first on a tie) as
    /// far as the merge can tell.
    #[inline]
    fn advance(&mut self) -> Result<(), Refused> {
        loop {
            let imu_first = match (self.held[0].front(), self.held[1].front()) {
                (Some(e), Some(s)) => s.t() <= e.t(),
                (Some(_), None) if self.ended[1] => false,
                (None, Some(_)) if self.ended[0] => true,
                _ => return Ok(()),
            };
            let input = self.held[usize::from(imu_first)]
                .pop_front()
                .expect("chosen above");
            self.take(input)?;
        }
    }

    /// One input, its turn come.
    #[inline]
    fn take(&mut self, input: Input) -> Result<(), Refused> {
        match input {
            Input::Imu { t, gyro_z, accel } => self.take_imu(t, gyro_z, accel),
            _ => self.take_encoders(input),
        }
    }

    fn origin_or(&self, t: Stamp) -> Stamp {
        self.origin.unwrap_or(t)
    }

    /// One encoder input, in order.
    #[inline]
    fn take_encoders(&mut self, input: Input) -> Result<(), Refused> {
        let origin = self.origin_or(input.t());
        let paired = matches!(input, Input::Paired { .. });
        let model = |error| Refused::Model { error, paired };
        let now = input.t().seconds_since(origin);
        // (One buffer for the job's life: an event releases a pair or two.)
        let mut wheels = std::mem::take(&mut self.wheels);
        wheels.clear();
        match input {
            Input::Ticks { t, wheel, .. } => {
                // (The counter's state and its warning only once the event
                // is taken: a refused input changes nothing.)
                let (count, rebased) = self.rebased(input, now);
                self.event(t, wheel, count, now)?;
                if let Some((state, warning)) = rebased {
                    self.rebase[wheel.index()] = state;
                    self.warnings.extend(warning);
                }
                if let Some(gyro) = &mut self.gyro {
                    while let Some(c) = self.events.pop_paired() {
                        wheels.push((gyro.travel.input(c), None));
                    }
                }
            }
            Input::Paired { t, left, right } if self.gyro.is_some() => {
                let (d_left, d_right) =
                    self.wheels_paired.travel(now, left, right).map_err(model)?;
                let d = FusionInput::Wheels {
                    t: now,
                    d_left,
                    d_right,
                };
                wheels.push((d, Some(t)));
            }
            Input::Paired { t, left, right } => self.stage(t, left, right, origin)?,
            Input::Imu { .. } => unreachable!("an encoder input"),
        }
        let Some(gyro) = &mut self.gyro else {
            self.wheels = wheels;
            return Ok(());
        };
        let horizon = if self.events.pending() == 0 {
            now
        } else {
            wheels.last().map_or(gyro.released, |w| w.0.t())
        };
        let mut out = Out {
            out: &mut self.out,
            pending: &mut self.pending,
            estimates: &mut self.estimates,
            origin,
        };
        for &(input, stamp) in &wheels {
            while gyro.queue.front().is_some_and(|g| g.t() <= input.t()) {
                let g = gyro.queue.pop_front().expect("checked");
                out.feed(gyro, g).map_err(model)?;
            }
            out.pending.extend(stamp);
            gyro.released = input.t();
            out.feed(gyro, input).map_err(model)?;
        }
        if !gyro.disagreement_said
            && let Some(ratio) = gyro.filter.agreement()
            && !GYRO_AGREES.contains(&ratio)
        {
            gyro.disagreement_said = true;
            let imu = &self.config.params.imu;
            self.warnings.push_back(Warning::GyroDisagrees {
                ratio,
                imu: (imu.scale_error, imu.mounting_sign),
            });
        }
        self.wheels = wheels;
        out.drain_to(gyro, horizon).map_err(model)
    }

    /// `input`'s count to hand on: under [`ResetPolicy::Rebase`], a change
    /// faster than the wheel turns, or across its publisher's restart (the
    /// sequence number going back), is a counter reset, taken as no
    /// motion; the count goes on from there (MODEL.md §13).
    fn rebased(&self, input: Input, now: f64) -> (i64, Option<(Rebase, Option<Warning>)>) {
        let Input::Ticks {
            t,
            wheel,
            count: data,
            seq,
        } = input
        else {
            unreachable!("a wheel's input")
        };
        if self.resets == ResetPolicy::Refuse {
            return (data, None);
        }
        let mut r = self.rebase[wheel.index()].clone();
        let mut warning = None;
        let count = r.unwrap.push_checked(data);
        match r.previous {
            None => r.handed = data,
            Some((t0, c0)) => {
                let delta = count - c0;
                // A publisher starts its sequence at 0: a sequence that
                // goes back (modulo 2³², so a wrap is no restart) to a
                // small number is a new publisher (two publishers on one
                // topic interleave theirs: no restart either).
                let seq = seq.unwrap_or(0);
                let back = r.seq.map_or(0, |s| s.wrapping_sub(seq));
                let restarted = seq < SEQ_RESTART && back > 0 && back < 1 << 31;
                if !restarted && self.check.check_speed(wheel, delta, now - t0).is_ok() {
                    r.handed = r.handed.wrapping_add(delta);
                } else {
                    warning = Some(Warning::CounterReset {
                        wheel,
                        delta,
                        t,
                        restarted,
                    });
                }
            }
        }
        r.previous = Some((now, count));
        r.seq = seq.or(r.seq);
        let shift = 64 - self.config.params.counter_bits;
        ((r.handed << shift) >> shift, Some((r, warning)))
    }

    /// One IMU sample, in order.
    #[inline]
    fn take_imu(&mut self, t: Stamp, gyro_z: f64, accel: Option<[f64; 3]>) -> Result<(), Refused> {
        let paired = self.paired == Some(true);
        let gyro = self
            .gyro
            .as_mut()
            .expect("only a gyro-aided job takes the IMU");
        gyro.summary.imu_samples += 1;
        let Some(origin) = self.origin else {
            // No encoder input at all: nothing to aid.
            return Ok(());
        };
        let now = t.seconds_since(origin);
        if now - gyro.last > gyro.filter.gyro_timeout() && gyro.last.is_finite() {
            gyro.silences += 1;
            if now - gyro.last > gyro.longest.0 {
                gyro.longest = (now - gyro.last, gyro.last);
            }
        }
        gyro.last = now;
        if now < 0.0 {
            gyro.before += 1;
            return Ok(());
        }
        if self.held[0].is_empty() {
            // (The encoders have ended: the IMU is taken first otherwise.)
            gyro.after += 1;
            return Ok(());
        }
        if gyro.queue.len() >= MAX_GYRO_WAITING {
            return Err(Refused::ImuWaiting);
        }
        gyro.queue.push_back(FusionInput::Gyro(ImuSample {
            t: now,
            gyro_z,
            accel,
        }));
        let horizon = if self.events.pending() == 0 {
            now
        } else {
            gyro.released
        };
        let mut out = Out {
            out: &mut self.out,
            pending: &mut self.pending,
            estimates: &mut self.estimates,
            origin,
        };
        out.drain_to(gyro, horizon)
            .map_err(|error| Refused::Model { error, paired })
    }

    /// The wheels-only job's estimates so far, to the output.
    fn release_wheels(&mut self) {
        let mut out = std::mem::take(&mut self.out);
        self.drain(|e| out.push_back(e));
        self.out = out;
    }

    /// The gyro-aided job's end: the events still held, the gyro's last
    /// samples among them, the filter's last window, and the warnings.
    fn finish_gyro(&mut self) -> Result<(), Refused> {
        let paired = self.paired == Some(true);
        let model = |error| Refused::Model { error, paired };
        let origin = self.origin.unwrap_or_default();
        let gyro = self.gyro.as_mut().expect("gyro-aided");
        self.events.finish();
        let mut rest: Vec<FusionInput> = Vec::new();
        while let Some(c) = self.events.pop_paired() {
            rest.push(gyro.travel.input(c));
        }
        let rest: Vec<FusionInput> = duckiebot::merge_inputs(
            rest,
            gyro.queue.drain(..).filter_map(|g| match g {
                FusionInput::Gyro(s) => Some(s),
                FusionInput::Wheels { .. } => None,
            }),
        )
        .collect();
        let mut out = Out {
            out: &mut self.out,
            pending: &mut self.pending,
            estimates: &mut self.estimates,
            origin,
        };
        for input in rest {
            out.feed(gyro, input).map_err(model)?;
        }
        gyro.filter
            .finish(&mut |f| out.emit(&mut gyro.slips, &mut gyro.summary, f));
        if let Some(s) = gyro.slips.finish() {
            keep_slip(&mut gyro.summary, origin, s);
        }
        let g = &mut gyro.summary;
        g.bias = gyro.filter.bias();
        // A gyro that disagrees with the wheels in scale, sign or presence
        // gives no heading: the run is refused, its outputs not committed.
        if let Some(ratio) = gyro.filter.agreement()
            && !GYRO_AGREES.contains(&ratio)
        {
            let imu = &self.config.params.imu;
            return Err(Refused::Gyro {
                ratio,
                imu: (imu.scale_error, imu.mounting_sign),
            });
        }
        let end = self.last[0].map_or(0.0, |t| t.seconds_since(origin));
        let within = g.imu_samples - gyro.before - gyro.after;
        // A sample or two of the IMU's before the encoders' first input is
        // how two nodes started together look: not worth a word.
        if gyro.before > 2 {
            g.warnings.push(Warning::ImuBefore {
                samples: gyro.before,
                origin,
            });
        }
        if gyro.after > 2 && within > 0 {
            g.warnings.push(Warning::ImuAfter {
                samples: gyro.after,
                end: origin.plus_seconds(end),
            });
        }
        let timeout = gyro.filter.gyro_timeout();
        if gyro.last.is_finite() && end - gyro.last > timeout {
            gyro.silences += 1;
            if end - gyro.last > gyro.longest.0 {
                gyro.longest = (end - gyro.last, gyro.last);
            }
        }
        if within == 0 {
            g.warnings.push(Warning::NoImuWithin {
                start: origin,
                end: origin.plus_seconds(end),
            });
        } else if gyro.silences > 0 {
            g.warnings.push(Warning::ImuSilent {
                times: gyro.silences,
                longest: gyro.longest.0,
                from: origin.plus_seconds(gyro.longest.1),
                timeout,
            });
        }
        Ok(())
    }
}

/// Refuses an IMU whose first stamp `t` is far from the encoders' first.
fn apart(t: Stamp, encoders: Stamp) -> Result<(), Refused> {
    let apart = t.seconds_since(encoders);
    if apart.abs() > MAX_IMU_APART {
        return Err(Refused::ImuApart { t, encoders, apart });
    }
    Ok(())
}

/// Where a gyro-aided job's estimates go.
struct Out<'a> {
    out: &'a mut VecDeque<Estimate>,
    pending: &'a mut VecDeque<Stamp>,
    estimates: &'a mut u64,
    origin: Stamp,
}

impl Out<'_> {
    #[inline]
    fn emit(&mut self, slips: &mut SlipIntervals, summary: &mut GyroSummary, f: FusedSample) {
        let t = self.pending.pop_front().unwrap_or_default();
        if let Some(s) = slips.push(&f) {
            keep_slip(summary, self.origin, s);
        }
        self.out.push_back(Estimate::Fused { t, sample: f });
        *self.estimates += 1;
    }

    #[inline]
    fn feed(&mut self, gyro: &mut Gyro, input: FusionInput) -> Result<(), OdometryError> {
        let Gyro {
            filter,
            slips,
            summary,
            ..
        } = gyro;
        filter.push(input, &mut |f| self.emit(slips, summary, f))
    }

    /// The gyro's samples up to `horizon` s to the filter.
    #[inline]
    fn drain_to(&mut self, gyro: &mut Gyro, horizon: f64) -> Result<(), OdometryError> {
        while gyro.queue.front().is_some_and(|g| g.t() <= horizon) {
            let g = gyro.queue.pop_front().expect("checked");
            self.feed(gyro, g)?;
        }
        Ok(())
    }
}

fn keep_slip(gyro: &mut GyroSummary, origin: Stamp, s: SlipInterval) {
    if gyro.slips.len() < MAX_SLIPS {
        gyro.slips
            .push((origin.plus_seconds(s.t0), origin.plus_seconds(s.t1), s.turn));
    } else {
        gyro.more_slips += 1;
    }
}
