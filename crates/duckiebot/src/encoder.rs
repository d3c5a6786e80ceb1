//! The wheel-encoder sensor model and counter unwrapping (MODEL.md §4).
//!
//! An incremental encoder gives one pulse every α = 2π/N_tot rad of wheel
//! rotation. The Duckiebot's has a single channel, so it cannot tell the
//! direction: its driver adds or subtracts each pulse by the sign of the last
//! wheel command.

use std::f64::consts::TAU;
use std::ops::{Index, IndexMut};

/// One of the two wheels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Wheel {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

impl Wheel {
    /// 0 for left, 1 for right.
    pub fn index(self) -> usize {
        match self {
            Wheel::Left => 0,
            Wheel::Right => 1,
        }
    }

    /// `left` or `right`.
    pub fn name(self) -> &'static str {
        match self {
            Wheel::Left => "left",
            Wheel::Right => "right",
        }
    }

    /// Both wheels, left first.
    pub const BOTH: [Wheel; 2] = [Wheel::Left, Wheel::Right];

    /// The other wheel.
    pub fn other(self) -> Wheel {
        match self {
            Wheel::Left => Wheel::Right,
            Wheel::Right => Wheel::Left,
        }
    }
}

impl std::fmt::Display for Wheel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One value per wheel, indexed by [`Wheel`]: `counts[wheel]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct PerWheel<T> {
    /// The left wheel's.
    pub left: T,
    /// The right wheel's.
    pub right: T,
}

impl<T> PerWheel<T> {
    /// From the left and the right value.
    pub const fn new(left: T, right: T) -> Self {
        Self { left, right }
    }

    /// The same value for both wheels.
    pub fn both(value: T) -> Self
    where
        T: Clone,
    {
        Self::new(value.clone(), value)
    }

    /// Each value through `f`.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> PerWheel<U> {
        PerWheel::new(f(self.left), f(self.right))
    }
}

impl<T> Index<Wheel> for PerWheel<T> {
    type Output = T;
    #[inline]
    fn index(&self, wheel: Wheel) -> &T {
        match wheel {
            Wheel::Left => &self.left,
            Wheel::Right => &self.right,
        }
    }
}

impl<T> IndexMut<Wheel> for PerWheel<T> {
    #[inline]
    fn index_mut(&mut self, wheel: Wheel) -> &mut T {
        match wheel {
            Wheel::Left => &mut self.left,
            Wheel::Right => &mut self.right,
        }
    }
}

/// Where the sign of each pulse comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Direction {
    /// A second (quadrature) channel: the true direction of rotation.
    Quadrature,
    /// The sign of the last non-zero wheel command (the Duckiebot, MODEL.md §4).
    /// A wheel that turns against its command (coasting, pushed) is counted
    /// the wrong way.
    #[default]
    LastCommand,
}

/// Reads out wrapped counter values: the count is kept in two's complement
/// with `bits` bits, as an `intN` message field would carry it.
pub fn wrap_count(count: i64, bits: u32) -> i64 {
    if bits >= 64 {
        return count;
    }
    let shift = 64 - bits;
    (count << shift) >> shift
}

/// One wheel's encoder: quantises the wheel angle to whole pulses and counts
/// them with a sign (MODEL.md §4).
#[derive(Debug, Clone)]
pub struct Encoder {
    alpha: f64,
    direction: Direction,
    counter_bits: u32,
    /// floor(φ/α) at the last update.
    index: i64,
    /// The signed cumulative count (unwrapped).
    count: i64,
    /// +1 or −1: the sign of the last non-zero command.
    command_sign: i64,
}

impl Encoder {
    /// An encoder with `ticks_per_revolution` pulses per turn, starting at
    /// wheel angle `phi0` (rad) with count 0.
    pub fn new(
        ticks_per_revolution: u32,
        direction: Direction,
        counter_bits: u32,
        phi0: f64,
    ) -> Self {
        let alpha = TAU / f64::from(ticks_per_revolution.max(1));
        Self {
            alpha,
            direction,
            counter_bits: counter_bits.clamp(2, 64),
            index: (phi0 / alpha).floor() as i64,
            count: 0,
            command_sign: 1,
        }
    }

    /// α = 2π/N_tot, rad per pulse.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Records the sign of a new wheel command; zero keeps the previous sign.
    pub fn command(&mut self, command: f64) {
        if command > 0.0 {
            self.command_sign = 1;
        } else if command < 0.0 {
            self.command_sign = -1;
        }
    }

    /// Moves the wheel to angle `phi` (rad): every pulse boundary k·α crossed
    /// since the last update is one pulse, signed by [`Direction`].
    pub fn update(&mut self, phi: f64) {
        let index = (phi / self.alpha).floor() as i64;
        let moved = index - self.index;
        self.index = index;
        self.count += match self.direction {
            Direction::Quadrature => moved,
            Direction::LastCommand => moved.abs() * self.command_sign,
        };
    }

    /// [`Encoder::update`], losing each pulse with probability `miss`
    /// (dirt on the disc, a slow interrupt), drawn from `rng`.
    pub fn update_lossy(&mut self, phi: f64, miss: f64, rng: &mut impl rand::Rng) {
        if miss <= 0.0 {
            return self.update(phi);
        }
        let index = (phi / self.alpha).floor() as i64;
        let moved = index - self.index;
        self.index = index;
        let kept = (0..moved.unsigned_abs())
            .filter(|_| rand::RngExt::random::<f64>(rng) >= miss)
            .count() as i64;
        let sign = match self.direction {
            Direction::Quadrature => moved.signum(),
            Direction::LastCommand => self.command_sign,
        };
        self.count += kept * sign;
    }

    /// The unwrapped count, ticks.
    pub fn count(&self) -> i64 {
        self.count
    }

    /// The count as published, wrapped to the counter's width.
    pub fn published(&self) -> i64 {
        wrap_count(self.count, self.counter_bits)
    }
}

/// A published count outside the counter's range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("count {value} does not fit a {bits}-bit counter")]
pub struct CountOutOfRange {
    /// The value read.
    pub value: i64,
    /// The counter width.
    pub bits: u32,
}

/// Turns a wrapped cumulative counter back into an unbounded one.
///
/// Each change is taken modulo 2^bits with the smallest magnitude, so a
/// 32-bit counter going from 2147483647 to −2147483648 has moved by +1. A
/// value outside both the signed and the unsigned range of the width is an
/// error. The first value read is the zero: [`CounterUnwrapper::push`]
/// returns counts relative to it.
#[derive(Debug, Clone, Copy)]
pub struct CounterUnwrapper {
    /// 64 − bits: a change is wrapped by shifting left and back.
    shift: u32,
    bits: u32,
    /// Smallest signed and largest unsigned value of the width.
    range: (i64, i64),
    last: Option<i64>,
    total: i64,
}

impl CounterUnwrapper {
    /// An unwrapper for a `bits`-bit counter (clamped to 2..=64; robot
    /// files allow 2..=63).
    pub fn new(bits: u32) -> Self {
        let bits = bits.clamp(2, 64);
        let range = if bits == 64 {
            (i64::MIN, i64::MAX)
        } else {
            (-(1i64 << (bits - 1)), (1i64 << bits) - 1)
        };
        Self {
            shift: 64 - bits,
            bits,
            range,
            last: None,
            total: 0,
        }
    }

    /// Whether `raw` fits the counter's width.
    #[inline]
    pub fn check(&self, raw: i64) -> Result<(), CountOutOfRange> {
        if raw < self.range.0 || raw > self.range.1 {
            Err(CountOutOfRange {
                value: raw,
                bits: self.bits,
            })
        } else {
            Ok(())
        }
    }

    /// Reads the next raw value; returns the count since the first value.
    /// A refused value changes nothing.
    ///
    /// ```
    /// let mut u = duckiebot::CounterUnwrapper::new(16);
    /// assert_eq!(u.push(32766), Ok(0));
    /// assert_eq!(u.push(-32767), Ok(3)); // 32767, −32768, −32767
    /// assert_eq!(u.push(32767), Ok(1)); // back down by 2
    /// ```
    #[inline]
    pub fn push(&mut self, raw: i64) -> Result<i64, CountOutOfRange> {
        self.check(raw)?;
        Ok(self.push_checked(raw))
    }

    /// [`CounterUnwrapper::push`] for a value already [`check`](Self::check)ed.
    #[inline]
    pub fn push_checked(&mut self, raw: i64) -> i64 {
        self.total = self.peek(raw);
        self.last = Some(raw);
        self.total
    }

    /// Reads `raw` whose count [`CounterUnwrapper::peek`] gave as `total`.
    #[inline]
    pub(crate) fn commit(&mut self, raw: i64, total: i64) {
        self.total = total;
        self.last = Some(raw);
    }

    /// What [`CounterUnwrapper::push_checked`] would return for `raw`,
    /// without reading it.
    #[inline]
    pub fn peek(&self, raw: i64) -> i64 {
        match self.last {
            Some(last) => {
                let delta = (raw.wrapping_sub(last) << self.shift) >> self.shift;
                self.total.wrapping_add(delta)
            }
            None => self.total,
        }
    }
}
