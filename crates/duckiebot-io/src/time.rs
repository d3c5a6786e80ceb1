//! Time stamps that lose nothing (SPEC §11).
//!
//! A [`Stamp`] is a whole number of nanoseconds, ROS's resolution: a ROS
//! header's (sec, nsec) fits exactly, and so does a CSV's decimal seconds
//! (parsed digit by digit, never through an `f64`: an `f64` holding epoch
//! seconds resolves only 0.24 µs). The model computes in `f64` seconds
//! measured from an origin of the run ([`Stamp::seconds_since`]): the
//! difference is taken in integers first, so a log in epoch seconds, the
//! same log in seconds from zero and the bag it came from give the same
//! poses. Digits below a nanosecond are rounded to the nearest one.

use std::fmt;

/// Nanoseconds since the clock's zero (the Unix epoch for ROS stamps and
/// recorders; the start of the run for logs that count from zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp(pub i64);

impl Stamp {
    /// From a ROS stamp (sec, nsec).
    pub fn from_sec_nsec(sec: i64, nsec: u32) -> Option<Self> {
        sec.checked_mul(1_000_000_000)?
            .checked_add(i64::from(nsec))
            .map(Stamp)
    }

    /// From seconds (a simulator's clock), rounded to the nanosecond;
    /// `None` if not finite or beyond ±292 years.
    pub fn from_secs_f64(t: f64) -> Option<Self> {
        let ns = (t * 1e9).round();
        (ns.is_finite() && ns.abs() < 9.2e18).then_some(Stamp(ns as i64))
    }

    /// Seconds from `origin` to `self`: the integer difference first, then
    /// one rounding (a division, so that 33 333 333 ns reads 0.033333333).
    #[inline]
    pub fn seconds_since(self, origin: Stamp) -> f64 {
        (i128::from(self.0) - i128::from(origin.0)) as f64 / 1e9
    }

    /// `self` plus `dt` seconds, rounded to the nanosecond (saturating).
    pub fn plus_seconds(self, dt: f64) -> Self {
        let ns = (dt * 1e9).round();
        Stamp(self.0.saturating_add(ns.clamp(-9.2e18, 9.2e18) as i64))
    }

    /// Seconds since the clock's zero, for messages only (lossy).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / 1e9
    }
}

impl fmt::Display for Stamp {
    /// Decimal seconds, exact: `12.0`, `0.033333333`, `-0.5`,
    /// `1700000000.123456789`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut buf = [0u8; 32];
        f.write_str(self.format(&mut buf))
    }
}

impl Stamp {
    /// Writes decimal seconds into `buf` (no allocation; the CSV writers'
    /// hot path) and returns them.
    pub fn format<'a>(&self, buf: &'a mut [u8; 32]) -> &'a str {
        let mut n = self.0.unsigned_abs();
        let mut frac = (n % 1_000_000_000) as u32;
        n /= 1_000_000_000;
        // Fraction digits, trailing zeros dropped (at least one digit).
        let mut digits = 9;
        while digits > 1 && frac.is_multiple_of(10) {
            frac /= 10;
            digits -= 1;
        }
        let mut end = buf.len();
        for _ in 0..digits {
            end -= 1;
            buf[end] = b'0' + (frac % 10) as u8;
            frac /= 10;
        }
        end -= 1;
        buf[end] = b'.';
        loop {
            end -= 1;
            buf[end] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        if self.0 < 0 {
            end -= 1;
            buf[end] = b'-';
        }
        std::str::from_utf8(&buf[end..]).expect("ASCII digits")
    }
}

/// The unit of a file's time column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeUnit {
    /// Seconds, unless the values plainly are not (then refused with the
    /// unit they look like: see [`looks_like`]).
    #[default]
    Auto,
    /// Seconds.
    S,
    /// Milliseconds.
    Ms,
    /// Microseconds.
    Us,
    /// Nanoseconds.
    Ns,
}

impl TimeUnit {
    /// The names `--time-unit` takes.
    pub const NAMES: [&'static str; 5] = ["auto", "s", "ms", "us", "ns"];

    /// The unit's name.
    pub fn name(self) -> &'static str {
        match self {
            TimeUnit::Auto => "auto",
            TimeUnit::S => "s",
            TimeUnit::Ms => "ms",
            TimeUnit::Us => "us",
            TimeUnit::Ns => "ns",
        }
    }

    /// The unit in words.
    pub fn words(self) -> &'static str {
        match self {
            TimeUnit::Auto | TimeUnit::S => "seconds",
            TimeUnit::Ms => "milliseconds",
            TimeUnit::Us => "microseconds",
            TimeUnit::Ns => "nanoseconds",
        }
    }

    /// Powers of ten from the unit to nanoseconds.
    fn exponent(self) -> i32 {
        match self {
            TimeUnit::Auto | TimeUnit::S => 9,
            TimeUnit::Ms => 6,
            TimeUnit::Us => 3,
            TimeUnit::Ns => 0,
        }
    }
}

impl std::str::FromStr for TimeUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "auto" => TimeUnit::Auto,
            "s" => TimeUnit::S,
            "ms" => TimeUnit::Ms,
            "us" | "µs" => TimeUnit::Us,
            "ns" => TimeUnit::Ns,
            _ => {
                return Err(format!(
                    "unknown time unit '{s}': expected {}",
                    TimeUnit::NAMES.join(", ")
                ));
            }
        })
    }
}

impl fmt::Display for TimeUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Parses a decimal number of `unit`s (`12`, `-0.5`, `1700000000.123456789`,
/// `1.5e-3`) exactly into nanoseconds, rounding digits below a nanosecond to
/// the nearest (ties to even). `None` if it is not a number or does not fit
/// ±292 years.
pub fn parse_stamp(field: &[u8], unit: TimeUnit) -> Option<Stamp> {
    let (negative, rest) = match field.split_first()? {
        (b'-', r) => (true, r),
        (b'+', r) => (false, r),
        _ => (false, field),
    };
    // Significant digits into a u128 (38 fit; more only round).
    let mut mantissa: u128 = 0;
    let mut kept = 0u32;
    let mut dropped_nonzero = false;
    let mut scale: i32 = 0; // value = mantissa · 10^scale (in `unit`s)
    let mut seen_digit = false;
    let mut seen_point = false;
    let mut i = 0;
    while i < rest.len() {
        let c = rest[i];
        match c {
            b'0'..=b'9' => {
                seen_digit = true;
                let d = u128::from(c - b'0');
                if kept < 37 {
                    if mantissa > 0 || d > 0 {
                        kept += 1;
                    }
                    mantissa = mantissa * 10 + d;
                    if seen_point {
                        scale -= 1;
                    }
                } else {
                    dropped_nonzero |= d > 0;
                    if !seen_point {
                        scale += 1;
                    }
                }
            }
            b'.' if !seen_point => seen_point = true,
            b'e' | b'E' if seen_digit => break,
            _ => return None,
        }
        i += 1;
    }
    if !seen_digit {
        return None;
    }
    if i < rest.len() {
        // The exponent.
        let exp = std::str::from_utf8(&rest[i + 1..])
            .ok()?
            .parse::<i32>()
            .ok()?;
        if exp.abs() > 400 {
            return (mantissa == 0).then_some(Stamp(0));
        }
        scale += exp;
    }
    let scale = scale + unit.exponent();
    let magnitude: u128 = if scale >= 0 {
        if mantissa == 0 {
            0
        } else {
            mantissa.checked_mul(10u128.checked_pow(scale.unsigned_abs())?)?
        }
    } else if scale < -38 {
        0
    } else {
        let div = 10u128.pow(scale.unsigned_abs());
        let (q, r) = (mantissa / div, mantissa % div);
        // Round half to even; digits dropped above break ties upwards.
        let twice = r * 2;
        let up = twice > div || (twice == div && (dropped_nonzero || q % 2 == 1));
        q + u128::from(up)
    };
    let v = i64::try_from(magnitude).ok()?;
    Some(Stamp(if negative { -v } else { v }))
}

/// What the times of a file look like, when read as seconds: the unit
/// whose magnitude they have, if not seconds. `first` is the first time,
/// `median_step` the median of the positive steps between rows; `steady`
/// says the file is a sensor log (encoders, motion capture, a motor log:
/// steps of milliseconds to a second), where the step betrays the unit;
/// a commands file may have steps of any length, so only the magnitude
/// counts there.
///
/// Magnitudes (SPEC §11): epoch seconds ~1.7·10⁹, ms ~1.7·10¹², µs
/// ~1.7·10¹⁵, ns ~1.7·10¹⁸. Steps: 30 Hz encoders 0.033 s = 33 ms =
/// 3.3·10⁴ µs = 3.3·10⁷ ns.
pub fn looks_like(first: f64, median_step: Option<f64>, steady: bool) -> TimeUnit {
    let a = first.abs();
    if a >= 1e17 {
        return TimeUnit::Ns;
    }
    if a >= 1e14 {
        return TimeUnit::Us;
    }
    if a >= 1e11 {
        return TimeUnit::Ms;
    }
    match median_step {
        Some(m) if steady && m > 2e6 => TimeUnit::Ns,
        Some(m) if steady && m > 2e3 => TimeUnit::Us,
        Some(m) if steady && m > 2.0 => TimeUnit::Ms,
        _ => TimeUnit::S,
    }
}

/// The median of the positive steps between consecutive `times`.
pub fn median_step(times: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    let mid = steps.len() / 2;
    let (_, m, _) = steps.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}
