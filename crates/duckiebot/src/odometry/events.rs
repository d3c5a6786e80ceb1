//! Event odometry: the two wheels' separate encoder streams paired at
//! each event's instant (MODEL.md §4), the Duckiebot's case.

use super::{BLOCK, Odometry, OdometryError, OdometrySample, check_time, count_error};
use crate::encoder::{CounterUnwrapper, PerWheel, Wheel};
use crate::integrate::{PoseStep, StepMethod, with_method};
use crate::params::RobotParams;

/// How [`EventOdometry`] finds the other wheel's count at an event's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pairing {
    /// Linear interpolation between the other wheel's events before and
    /// after (waits for the next one, at most `max_gap`).
    #[default]
    Interpolate,
    /// The plain method: the other wheel's last count, held.
    Hold,
}

/// Both [`Pairing`]s.
pub const PAIRINGS: [Pairing; 2] = [Pairing::Interpolate, Pairing::Hold];

crate::choice!(Pairing, "pairing", PAIRINGS, [
    Interpolate => "interpolate",
    Hold => "hold",
]);

/// The most events [`EventOdometry`] holds back waiting for the other
/// wheel: 65 536, half an hour of one wheel at 30 Hz. Beyond it the oldest
/// is released with the other wheel held, as after `max_gap`, so memory is
/// bounded whatever `max_gap` says (a wheel silent that long is stopped or
/// absent).
pub const MAX_PENDING: usize = 1 << 16;

/// Odometry from the two wheels' separate event streams (`t,wheel,ticks`),
/// the Duckiebot's case (MODEL.md §4): one pose per event, in input order.
///
/// At each event the other wheel's count is interpolated linearly between
/// its events before and after, so both wheels are read at the same instant
/// and the heading does not jitter by a tick period's worth of turning. This
/// needs the other wheel's *next* event, so an estimate is released once that
/// event has arrived; a wheel silent for longer than `max_gap` seconds is
/// taken to hold its count, so the estimate never freezes and memory stays
/// bounded ([`MAX_PENDING`] events at most). Counts are cumulative, so
/// whatever the pairing no tick is lost or counted twice: a wheel that
/// resumes after a long gap has its ticks applied from then on. Before a wheel's first event its travel is zero; the first
/// event of each wheel is that counter's zero.
///
/// Use: over a whole stream, [`EventOdometry::estimates`]:
///
/// ```
/// use duckiebot::{EventOdometry, RobotParams, Wheel};
/// let robot = RobotParams::db21m();
/// // One revolution of each wheel (135 ticks) in a second.
/// let ticks = [(0.0, Wheel::Left, 0), (0.0, Wheel::Right, 0), (1.0, Wheel::Left, 135), (1.0, Wheel::Right, 135)];
/// let poses: Vec<_> = EventOdometry::for_robot(&robot).estimates(ticks).collect::<Result<_, _>>().unwrap();
/// assert_eq!(poses.len(), 4);
/// assert!((poses[3].pose.x - 2.0 * std::f64::consts::PI * 0.0318).abs() < 1e-12);
/// ```
///
/// Event by event (a stream read as it comes): [`EventOdometry::push`]
/// each event, then drain [`EventOdometry::pop_ready`]; at the end call
/// [`EventOdometry::finish`] and drain again.
#[derive(Debug, Clone)]
pub struct EventOdometry {
    odometry: Odometry,
    pairing: Pairing,
    max_gap: f64,
    unwrap: PerWheel<CounterUnwrapper>,
    /// Each wheel's last event: time and unwrapped count.
    last: PerWheel<Option<(f64, i64)>>,
    /// Events read and not yet taken, in input order: the pairs found,
    /// then the last `waiting` events, which wait for the other wheel's next
    /// one (their own count set, the other's not yet known). Those are all
    /// of one wheel (`waiting_wheel`), since an event of the other releases
    /// them, and nothing after them is found before they are.
    pending: Queue<PairedCounts>,
    waiting: usize,
    waiting_wheel: Wheel,
    /// Counts (ticks, fractional) used at the last released estimate.
    used: PerWheel<f64>,
    latest: Option<f64>,
}

impl EventOdometry {
    /// Over `odometry`; `max_gap` in seconds (0.5 s bridges the 0.3 s gaps
    /// seen in real Duckiebot logs).
    pub fn new(odometry: Odometry, pairing: Pairing, counter_bits: u32, max_gap: f64) -> Self {
        Self {
            odometry,
            pairing,
            max_gap,
            unwrap: PerWheel::both(CounterUnwrapper::new(counter_bits)),
            last: PerWheel::default(),
            pending: Queue::default(),
            waiting: 0,
            waiting_wheel: Wheel::Left,
            used: PerWheel::default(),
            latest: None,
        }
    }

    /// The Duckiebot's defaults for `params`: exact steps, interpolated
    /// pairing, silences up to 0.5 s bridged, the robot's counter width.
    pub fn for_robot(params: &RobotParams) -> Self {
        Self::new(
            Odometry::new(params, PoseStep::Exact),
            Pairing::Interpolate,
            params.counter_bits,
            0.5,
        )
    }

    /// Odometry over a whole stream of events `(t, wheel, raw count)`: one
    /// estimate per accepted event, in input order (the last ones once the
    /// stream ends). A refused event comes out as [`Refused`], in its place,
    /// and changes nothing; the stream goes on after it.
    pub fn estimates<I>(self, events: I) -> Drain<I::IntoIter, OdometrySample>
    where
        I: IntoIterator<Item = (f64, Wheel, i64)>,
    {
        Drain::new(self, events.into_iter())
    }

    /// Both wheels' counts at each accepted event's instant (see
    /// [`EventOdometry::pop_paired`]), over a whole stream, refused events
    /// in their place.
    pub fn paired_counts<I>(self, events: I) -> Drain<I::IntoIter, PairedCounts>
    where
        I: IntoIterator<Item = (f64, Wheel, i64)>,
    {
        Drain::new(self, events.into_iter())
    }

    /// Reads one event: time `t` (s, never earlier than the previous event of
    /// either wheel) and `wheel`'s raw cumulative count. A refused event
    /// changes nothing. The pairs it completes are found now, as if
    /// [`EventOdometry::pop_ready`] were drained after every push (as it
    /// should be).
    pub fn push(&mut self, t: f64, wheel: Wheel, raw: i64) -> Result<(), OdometryError> {
        check_time(t, self.latest.unwrap_or(f64::NEG_INFINITY))?;
        let u = &mut self.unwrap[wheel];
        u.check(raw).map_err(|source| count_error(wheel, source))?;
        let count = u.peek(raw);
        if let Some((t0, c0)) = self.last[wheel] {
            self.odometry.speed.check(wheel, count - c0, t - t0)?;
        }
        u.commit(raw, count);
        let before = self.last[wheel].replace((t, count));
        self.latest = Some(t);
        if self.waiting > 0 {
            let w = self.waiting_wheel;
            let run = self.pending.last_mut(self.waiting);
            let newest = run[run.len() - 1];
            let (tb, cb) = (newest.t, newest[w]);
            if wheel == w {
                // Events of one instant all take its last count (the wheel's
                // count at that instant): set once the instant is over, and
                // read from the newest while it lasts (see `own_count`).
                if tb < t {
                    for e in run.iter_mut().rev() {
                        if e.t != tb {
                            break;
                        }
                        e[w] = cb;
                    }
                }
            } else {
                // The other wheel's next event: every waiting event is read
                // at its instant between that wheel's last event and this;
                // after a silence longer than max_gap, that wheel held its
                // count (as when the silence is found otherwise: see
                // `advance_to`).
                let silent = before.is_some_and(|(t0, _)| t - t0 > self.max_gap);
                for e in run {
                    let tp = e.t;
                    if tp == tb {
                        e[w] = cb;
                    }
                    e[wheel] = if t == tp {
                        count as f64
                    } else {
                        match before {
                            None => 0.0, // before this wheel's first event
                            Some((t0, c0)) if t0 == tp || silent => c0 as f64,
                            Some((t0, c0)) => {
                                let f = (tp - t0) / (t - t0);
                                c0 as f64 + f * (count - c0) as f64
                            }
                        }
                    };
                }
                self.waiting = 0;
            }
        }
        // This event: its other wheel's count now if known (reported at
        // this instant, or held), else it waits for that wheel's next.
        let mut pair = PairedCounts {
            t,
            left: 0.0,
            right: 0.0,
        };
        pair[wheel] = count as f64;
        let other = self.last[wheel.other()];
        match other {
            Some((t0, c0)) if t0 == t || self.pairing == Pairing::Hold => {
                // (Nothing waits then: an event of the other wheel at `t`
                // released the waiting ones, and Hold waits for nothing.)
                pair[wheel.other()] = c0 as f64;
            }
            None if self.pairing == Pairing::Hold => {}
            _ => {
                self.waiting += 1;
                self.waiting_wheel = wheel;
            }
        }
        self.pending.push_back(pair);
        // A wheel silent for longer than max_gap, or too many waiting: the
        // oldest are taken with the other wheel's count held.
        while self.waiting > 0 {
            let tp = self.pending.last_mut(self.waiting)[0].t;
            if t - tp > self.max_gap || self.waiting > MAX_PENDING {
                self.release_held();
            } else {
                break;
            }
        }
        Ok(())
    }

    /// Releases the first waiting event with the other wheel's last count
    /// held (0 before that wheel's first event); its own count is the
    /// newest waiting event's if it is of the same instant (still going on).
    fn release_held(&mut self) {
        let w = self.waiting_wheel;
        let held = self.last[w.other()].map_or(0.0, |e| e.1 as f64);
        let run = self.pending.last_mut(self.waiting);
        let newest = run[run.len() - 1];
        let e = &mut run[0];
        if e.t == newest.t {
            e[w] = newest[w];
        }
        e[w.other()] = held;
        self.waiting -= 1;
    }

    /// Declares that no event comes before `t` (s): the events waiting for
    /// a wheel that will then have been silent for longer than `max_gap`
    /// are released with its count held, as its next event would release
    /// them. A live stream's silence, found by the clock rather than by
    /// the next event: the estimates are those of the whole stream read
    /// at once.
    pub fn advance_to(&mut self, t: f64) {
        while self.waiting > 0 {
            let since = match self.last[self.waiting_wheel.other()] {
                Some((t0, _)) => t0,
                None => self.pending.last_mut(self.waiting)[0].t,
            };
            if t - since > self.max_gap {
                self.release_held();
            } else {
                break;
            }
        }
    }

    /// Declares the end of the input: every waiting event is released,
    /// the other wheel held.
    pub fn finish(&mut self) {
        while self.waiting > 0 {
            self.release_held();
        }
    }

    /// Events read but not yet taken.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// The next estimate, in input order, once it can be computed.
    pub fn pop_ready(&mut self) -> Option<OdometrySample> {
        let PairedCounts { t, left, right } = self.pop_paired()?;
        self.odometry
            .step_ticks(left - self.used.left, right - self.used.right);
        self.used = PerWheel::new(left, right);
        Some(self.odometry.sample(t))
    }

    /// Every estimate that can be computed now, in input order, to `each`:
    /// the same as draining [`EventOdometry::pop_ready`], faster (the pose
    /// steps taken in blocks).
    pub fn drain_ready(&mut self, mut each: impl FnMut(OdometrySample)) {
        with_method!(self.odometry.integrator.method(), M => self.drain_ready_as::<M>(&mut each))
    }

    fn drain_ready_as<M: StepMethod>(&mut self, each: &mut impl FnMut(OdometrySample)) {
        let (ml, mr) = self.odometry.metres_per_tick;
        let mut t = [0.0f64; BLOCK];
        let (mut dl, mut dr) = ([0.0f64; BLOCK], [0.0f64; BLOCK]);
        loop {
            let mut n = 0;
            while n < BLOCK {
                let Some(c) = self.pop_paired() else {
                    break;
                };
                t[n] = c.t;
                dl[n] = (c.left - self.used.left) * ml;
                dr[n] = (c.right - self.used.right) * mr;
                self.used = PerWheel::new(c.left, c.right);
                n += 1;
            }
            if n == 0 {
                return;
            }
            self.odometry
                .step_block_as::<M>(&t[..n], &dl[..n], &dr[..n], each);
        }
    }

    /// Pairs found and not yet taken.
    pub fn ready(&self) -> usize {
        self.pending.len() - self.waiting
    }

    /// The next event's time with both wheels' cumulative counts at that
    /// instant (ticks since each wheel's first event; the other wheel's
    /// interpolated), without stepping the pose: the pairing alone, for
    /// calibration. Use either this or [`EventOdometry::pop_ready`].
    pub fn pop_paired(&mut self) -> Option<PairedCounts> {
        if self.ready() == 0 {
            return None;
        }
        self.pending.pop_front()
    }

    /// The integrator underneath.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }
}

/// Both wheels' cumulative counts at one instant (ticks since each wheel's
/// first event; the one that did not report then interpolated or held).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedCounts {
    /// s.
    pub t: f64,
    /// Left count, ticks (fractional when interpolated).
    pub left: f64,
    /// Right count, ticks.
    pub right: f64,
}

impl std::ops::Index<Wheel> for PairedCounts {
    type Output = f64;

    #[inline]
    fn index(&self, wheel: Wheel) -> &f64 {
        match wheel {
            Wheel::Left => &self.left,
            Wheel::Right => &self.right,
        }
    }
}

impl std::ops::IndexMut<Wheel> for PairedCounts {
    #[inline]
    fn index_mut(&mut self, wheel: Wheel) -> &mut f64 {
        match wheel {
            Wheel::Left => &mut self.left,
            Wheel::Right => &mut self.right,
        }
    }
}

/// An event [`EventOdometry`] refused, and why: nothing of it was used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("event {index} ({wheel} wheel, t = {t} s): {reason}", wheel = wheel.name())]
pub struct Refused {
    /// Its place in the stream, from 0.
    pub index: usize,
    /// Its time, s.
    pub t: f64,
    /// Its wheel.
    pub wheel: Wheel,
    /// Why.
    #[source]
    pub reason: OdometryError,
}

/// What a [`Drain`] yields: an estimate ([`OdometrySample`]) or the
/// pairing alone ([`PairedCounts`]).
pub trait Drained: Copy + sealed::Sealed {
    /// Takes every item ready now, in input order, to `each`.
    #[doc(hidden)]
    fn take_ready(odometry: &mut EventOdometry, each: &mut impl FnMut(Self));
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for super::OdometrySample {}
    impl Sealed for super::PairedCounts {}
}

impl Drained for OdometrySample {
    #[inline]
    fn take_ready(odometry: &mut EventOdometry, each: &mut impl FnMut(Self)) {
        odometry.drain_ready(each)
    }
}

impl Drained for PairedCounts {
    #[inline]
    fn take_ready(odometry: &mut EventOdometry, each: &mut impl FnMut(Self)) {
        while let Some(c) = odometry.pop_paired() {
            each(c)
        }
    }
}

/// [`EventOdometry`] over a stream of events: see
/// [`EventOdometry::estimates`] and [`EventOdometry::paired_counts`].
/// Events are read ahead until a block of estimates is ready (the pose
/// steps are taken in blocks); what comes out is in input order, a refused
/// event in its place. Consumed whole (`for_each`, `fold`, `collect`,
/// `last`, ...) it hands each item straight on, without a buffer.
pub struct Drain<I, T> {
    odometry: EventOdometry,
    events: I,
    out: Vec<T>,
    next_out: usize,
    /// An event refused after those in `out`.
    refused: Option<Refused>,
    index: usize,
    ended: bool,
}

impl<I: Iterator<Item = (f64, Wheel, i64)>, T: Drained> Drain<I, T> {
    fn new(odometry: EventOdometry, events: I) -> Self {
        Self {
            odometry,
            events,
            out: Vec::new(),
            next_out: 0,
            refused: None,
            index: 0,
            ended: false,
        }
    }

    /// Reads events until a block is ready, an event is refused (kept in
    /// `refused`) or the stream ends.
    #[inline]
    fn read_ahead(&mut self) {
        while self.odometry.ready() < BLOCK {
            let Some((t, wheel, raw)) = self.events.next() else {
                self.odometry.finish();
                self.ended = true;
                return;
            };
            let index = self.index;
            self.index += 1;
            if let Err(reason) = self.odometry.push(t, wheel, raw) {
                self.refused = Some(Refused {
                    index,
                    t,
                    wheel,
                    reason,
                });
                return;
            }
        }
    }
}

impl<I: Iterator<Item = (f64, Wheel, i64)>, T: Drained> Iterator for Drain<I, T> {
    type Item = Result<T, Refused>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(&x) = self.out.get(self.next_out) {
                self.next_out += 1;
                return Some(Ok(x));
            }
            self.out.clear();
            self.next_out = 0;
            if let Some(r) = self.refused.take() {
                return Some(Err(r));
            }
            if self.ended {
                return None;
            }
            self.read_ahead();
            let out = &mut self.out;
            T::take_ready(&mut self.odometry, &mut |x| out.push(x));
        }
    }

    fn fold<B, F>(mut self, init: B, mut f: F) -> B
    where
        F: FnMut(B, Self::Item) -> B,
    {
        // What `next` has buffered first, then block by block.
        let mut acc = Some(init);
        let mut give = |x: Self::Item| acc = acc.take().map(|a| f(a, x));
        for &x in &self.out[self.next_out..] {
            give(Ok(x));
        }
        loop {
            if let Some(r) = self.refused.take() {
                give(Err(r));
            }
            if self.ended {
                break;
            }
            self.read_ahead();
            T::take_ready(&mut self.odometry, &mut |x| give(Ok(x)));
        }
        acc.expect("set after every call")
    }
}

/// A first-in first-out queue over one `Vec` and the index of its front
/// (no ring-buffer wrap on every access: fewer instructions for the whole
/// of event odometry than `VecDeque`, by callgrind). The consumed front is
/// dropped when the vector is full and it is at least half of it (instead
/// of growing): the vector grows only when more than half of it is held,
/// so it stays within four times the most items held at once, and taking a
/// block off the front moves nothing.
#[derive(Debug, Clone)]
struct Queue<T> {
    items: Vec<T>,
    head: usize,
}

impl<T> Default for Queue<T> {
    fn default() -> Self {
        Self {
            items: Vec::new(),
            head: 0,
        }
    }
}

impl<T> Queue<T> {
    #[inline]
    fn len(&self) -> usize {
        self.items.len() - self.head
    }

    #[inline]
    fn push_back(&mut self, item: T) {
        if self.items.len() == self.items.capacity() && 2 * self.head >= self.items.len() {
            self.items.drain(..self.head);
            self.head = 0;
        }
        self.items.push(item);
    }

    /// The last `n` items (`n` at most `len`).
    #[inline]
    fn last_mut(&mut self, n: usize) -> &mut [T] {
        let from = self.items.len() - n;
        &mut self.items[from..]
    }

    #[inline]
    fn pop_front(&mut self) -> Option<T>
    where
        T: Copy,
    {
        let item = *self.items.get(self.head)?;
        self.head += 1;
        if self.head == self.items.len() {
            // Empty: start over at the front of the same allocation.
            self.items.clear();
            self.head = 0;
        }
        Some(item)
    }
}
