//! Time stamps that lose nothing (MODEL.md §11).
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
pub struct Stamp(i64);

/// A time ROS 1 cannot hold: its `time` is whole seconds from 0 to 2³² − 1
/// (1970 to 2106) and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("time {0} s cannot be a ROS 1 time (whole seconds from 0 to 4294967295)")]
pub struct NotRos1(pub Stamp);

/// A writer's refusal of a time its format cannot hold (`InvalidInput`:
/// the input's fault, not the disk's); the same for a bag and an MCAP
/// file, whose log times are ROS 1's range too.
impl From<NotRos1> for std::io::Error {
    fn from(e: NotRos1) -> Self {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, e)
    }
}

impl Stamp {
    /// `ns` nanoseconds since the clock's zero.
    pub const fn from_nanos(ns: i64) -> Self {
        Stamp(ns)
    }

    /// Nanoseconds since the clock's zero.
    pub const fn nanos(self) -> i64 {
        self.0
    }

    /// A ROS 1 `time` as a message or a bag record holds it: exact, and
    /// total (nanoseconds past a second, which a malformed message may
    /// hold, carry into the seconds: 2³² s and 2³² ns fit in an i64).
    pub const fn from_ros1(secs: u32, nsecs: u32) -> Self {
        Stamp(secs as i64 * 1_000_000_000 + nsecs as i64)
    }

    /// The ROS 1 `time` (secs, nsecs) of this stamp, or [`NotRos1`] when
    /// it is before 1970 or after 2106: the one rule of every writer of
    /// ROS 1 times (a bag, the node's messages).
    pub fn to_ros1(self) -> Result<(u32, u32), NotRos1> {
        let (sec, nsec) = (
            self.0.div_euclid(1_000_000_000),
            self.0.rem_euclid(1_000_000_000),
        );
        match u32::try_from(sec) {
            Ok(sec) => Ok((sec, nsec as u32)),
            Err(_) => Err(NotRos1(self)),
        }
    }

    /// From seconds (a simulator's clock), rounded to the nanosecond;
    /// `None` if not finite or beyond ±292 years.
    pub fn from_secs_f64(t: f64) -> Option<Self> {
        let ns = (t * 1e9).round();
        (ns.is_finite() && ns.abs() < 9.2e18).then_some(Stamp(ns as i64))
    }

    /// Seconds since the clock's zero (an `f64`: epoch seconds resolve
    /// only 0.24 µs; differences are [`Stamp::seconds_since`]'s).
    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 / 1e9
    }

    /// Seconds from `origin` to `self`: the integer difference first, then
    /// one rounding (a division, so that 33 333 333 ns reads 0.033333333).
    #[inline]
    pub fn seconds_since(self, origin: Stamp) -> f64 {
        // (The i64 difference when it fits: i128 → f64 is a library call.)
        match self.0.checked_sub(origin.0) {
            Some(ns) => ns as f64 / 1e9,
            None => (i128::from(self.0) - i128::from(origin.0)) as f64 / 1e9,
        }
    }

    /// `self` plus `dt` seconds, rounded to the nanosecond (saturating).
    pub fn plus_seconds(self, dt: f64) -> Self {
        let ns = (dt * 1e9).round();
        Stamp(self.0.saturating_add(ns.clamp(-9.2e18, 9.2e18) as i64))
    }

    /// Writes decimal seconds into `buf` (no allocation) and returns them.
    pub fn format<'a>(&self, buf: &'a mut [u8; 32]) -> &'a str {
        let n = self.write_decimal(buf);
        std::str::from_utf8(&buf[..n]).expect("ASCII digits")
    }

    /// Writes decimal seconds into `buf` and returns their length: the CSV
    /// writers' hot path.
    #[inline]
    pub fn write_decimal(&self, buf: &mut [u8; 32]) -> usize {
        let n = self.0.unsigned_abs();
        let (whole, frac) = (n / 1_000_000_000, (n % 1_000_000_000) as u32);
        let mut len = 0;
        if self.0 < 0 {
            buf[0] = b'-';
            len = 1;
        }
        let mut ints = itoa::Buffer::new();
        let w = ints.format(whole).as_bytes();
        buf[len..len + w.len()].copy_from_slice(w);
        len += w.len();
        buf[len] = b'.';
        len += 1;
        // Nine fraction digits, two at a time, then trailing zeros dropped
        // (at least one digit stays).
        let mut f = frac;
        for k in (0..4).rev() {
            let pair = (f % 100) as usize;
            f /= 100;
            buf[len + 1 + 2 * k..len + 3 + 2 * k]
                .copy_from_slice(&DIGIT_PAIRS[2 * pair..2 * pair + 2]);
        }
        buf[len] = b'0' + f as u8;
        let mut end = len + 9;
        while end > len + 1 && buf[end - 1] == b'0' {
            end -= 1;
        }
        end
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

/// "00", "01", …, "99".
const DIGIT_PAIRS: &[u8; 200] = b"0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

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

/// Every [`TimeUnit`], `auto` first.
pub const TIME_UNITS: [TimeUnit; 5] = [
    TimeUnit::Auto,
    TimeUnit::S,
    TimeUnit::Ms,
    TimeUnit::Us,
    TimeUnit::Ns,
];

duckiebot::choice!(TimeUnit, "time unit", TIME_UNITS, [
    Auto => "auto",
    S => "s",
    Ms => "ms",
    Us => "us" | "µs",
    Ns => "ns",
]);

impl TimeUnit {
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

/// Parses a decimal number of `unit`s (`12`, `-0.5`, `1700000000.123456789`,
/// `1.5e-3`) exactly into nanoseconds, rounding digits below a nanosecond to
/// the nearest (ties to even). `None` if it is not a number or does not fit
/// ±292 years.
#[inline]
pub fn parse_stamp(field: &[u8], unit: TimeUnit) -> Option<Stamp> {
    match parse_plain(field, unit) {
        Plain::Done(s) => s,
        Plain::NotPlain => parse_general(field, unit),
    }
}

/// What the fast path made of a field.
enum Plain {
    /// Its answer (`None`: not a number).
    Done(Option<Stamp>),
    /// An exponent or too many digits: the general path decides.
    NotPlain,
}

/// The common case in 64-bit integers: `[sign]digits[.digits]` with at most
/// 18 whole digits (every log's times), about 4 instructions a digit.
#[inline]
fn parse_plain(field: &[u8], unit: TimeUnit) -> Plain {
    let (negative, rest) = match field.split_first() {
        Some((b'-', r)) => (true, r),
        Some((b'+', r)) => (false, r),
        Some(_) => (false, field),
        None => return Plain::Done(None),
    };
    let scale = unit.exponent() as usize;
    let mut i = 0;
    let mut whole: u64 = 0;
    while i < rest.len() && rest[i].is_ascii_digit() {
        if i == 18 {
            return Plain::NotPlain;
        }
        whole = whole * 10 + u64::from(rest[i] - b'0');
        i += 1;
    }
    let whole_digits = i;
    let (mut frac, mut kept) = (0u64, 0usize);
    let (mut first_dropped, mut sticky) = (0u8, false);
    let mut frac_digits = 0;
    if i < rest.len() && rest[i] == b'.' {
        i += 1;
        while i < rest.len() && rest[i].is_ascii_digit() {
            let d = rest[i] - b'0';
            if kept < scale {
                frac = frac * 10 + u64::from(d);
                kept += 1;
            } else if frac_digits == scale {
                first_dropped = d;
            } else {
                sticky |= d != 0;
            }
            frac_digits += 1;
            i += 1;
        }
    }
    if i != rest.len() {
        // An exponent (or junk: the general path refuses it).
        return Plain::NotPlain;
    }
    if whole_digits + frac_digits == 0 {
        return Plain::Done(None);
    }
    frac *= POW10[scale - kept];
    let Some(mut ns) = whole
        .checked_mul(POW10[scale])
        .and_then(|w| w.checked_add(frac))
    else {
        return Plain::NotPlain;
    };
    // Round half to even on the digits below a nanosecond.
    if first_dropped > 5 || (first_dropped == 5 && (sticky || ns % 2 == 1)) {
        ns += 1;
    }
    Plain::Done(
        i64::try_from(ns)
            .ok()
            .map(|v| Stamp(if negative { -v } else { v })),
    )
}

const POW10: [u64; 10] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
];

/// Any decimal, exponents and long digit strings included (u128).
fn parse_general(field: &[u8], unit: TimeUnit) -> Option<Stamp> {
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
        // The exponent, saturated: beyond ±400 the value is 0 or too large
        // whatever the digits (found by fuzzing: `1e-2147483648` overflowed).
        let digits = &rest[i + 1..];
        let (negative_exp, digits) = match digits.split_first() {
            Some((b'-', d)) => (true, d),
            Some((b'+', d)) => (false, d),
            _ => (false, digits),
        };
        if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
            return None;
        }
        let magnitude = digits
            .iter()
            .fold(0i32, |e, &d| (e * 10 + i32::from(d - b'0')).min(10_000));
        if magnitude > 400 {
            return if negative_exp || mantissa == 0 {
                Some(Stamp(0))
            } else {
                None
            };
        }
        scale += if negative_exp { -magnitude } else { magnitude };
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
/// Magnitudes (MODEL.md §11): epoch seconds ~1.7·10⁹, ms ~1.7·10¹², µs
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

/// The median of the positive steps between consecutive `times` (the
/// lower one of an even count: one long jump among few rows is not the
/// typical step).
pub fn median_step(times: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    let mid = (steps.len() - 1) / 2;
    let (_, m, _) = steps.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ros_1_time_converts_both_ways_exactly_and_refuses_what_it_cannot_hold() {
        let t = Stamp::from_ros1(1_700_000_000, 123_456_789);
        assert_eq!(t.nanos(), 1_700_000_000_123_456_789);
        assert_eq!(t.to_ros1(), Ok((1_700_000_000, 123_456_789)));
        // The ends of ROS 1's range, and past them.
        let last = Stamp::from_ros1(u32::MAX, 999_999_999);
        assert_eq!(last.to_ros1(), Ok((u32::MAX, 999_999_999)));
        assert_eq!(
            Stamp::from_nanos(last.nanos() + 1).to_ros1(),
            Err(NotRos1(Stamp::from_nanos(last.nanos() + 1)))
        );
        assert!(Stamp::from_nanos(-1).to_ros1().is_err());
        assert_eq!(Stamp::default().to_ros1(), Ok((0, 0)));
        // Nanoseconds past a second (a malformed message) carry over.
        assert_eq!(
            Stamp::from_ros1(1, u32::MAX).nanos(),
            1_000_000_000 + u32::MAX as i64
        );
        assert_eq!(
            Stamp::from_ros1(u32::MAX, u32::MAX).to_ros1(),
            Err(NotRos1(Stamp::from_ros1(u32::MAX, u32::MAX)))
        );
    }

    /// The fast path agrees with the general one wherever it answers.
    #[test]
    fn plain_and_general_parsing_agree() {
        let mut seed: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let units = [TimeUnit::S, TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns];
        for _ in 0..200_000 {
            let r = next();
            let whole = (r >> 8) % [1, 10, 1_000_000, 10_000_000_000][(r % 4) as usize];
            let digits = (next() % 22) as usize;
            let mut text = String::new();
            if r & 16 != 0 {
                text.push('-');
            }
            text += &whole.to_string();
            if digits > 0 {
                text.push('.');
                let mut d = next();
                for _ in 0..digits {
                    text.push((b'0' + (d % 10) as u8) as char);
                    d = (d / 10) ^ (next() % 7);
                }
            }
            for unit in units {
                let plain = match parse_plain(text.as_bytes(), unit) {
                    Plain::Done(s) => s,
                    Plain::NotPlain => continue,
                };
                assert_eq!(plain, parse_general(text.as_bytes(), unit), "{text} {unit}");
            }
        }
        // Ties round to even, digits below them break ties upwards.
        for (text, ns) in [
            ("1e-2147483648", 0),
            ("1e-401", 0),
            ("0e999999999999", 0),
            ("0.0000000005", 0),
            ("0.0000000015", 2),
            ("0.00000000050001", 1),
            ("1.9999999995", 2_000_000_000),
            ("-0.0000000025", -2),
        ] {
            assert_eq!(
                parse_stamp(text.as_bytes(), TimeUnit::S),
                Some(Stamp(ns)),
                "{text}"
            );
        }
        let mut b = [0u8; 32];
        for (ns, text) in [
            (0, "0.0"),
            (-500_000_000, "-0.5"),
            (1_700_000_000_123_456_789, "1700000000.123456789"),
            (10_000_000, "0.01"),
            (i64::MIN + 1, "-9223372036.854775807"),
        ] {
            assert_eq!(Stamp(ns).format(&mut b), text);
        }
    }
}
