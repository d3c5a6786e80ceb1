//! Exact time stamps: `parse_stamp` in every unit; what parses prints as
//! seconds and reads back the same, and plain decimals agree with an
//! independent i128 computation.
#![no_main]
use duckiebot_io::time::parse_stamp;
use duckiebot_io::{Stamp, TimeUnit};
use libfuzzer_sys::fuzz_target;

/// Powers of ten from `unit` to nanoseconds.
fn exponent(unit: TimeUnit) -> u32 {
    match unit {
        TimeUnit::Auto | TimeUnit::S => 9,
        TimeUnit::Ms => 6,
        TimeUnit::Us => 3,
        TimeUnit::Ns => 0,
    }
}

/// `[+-]digits[.digits]` (either side of the point may be empty, not
/// both), at most 18 digits: nanoseconds by i128 arithmetic, rounded half
/// to even; `Some(None)` when it does not fit an i64, `None` when the
/// input is not of that shape.
fn reference(field: &[u8], unit: TimeUnit) -> Option<Option<Stamp>> {
    let (negative, rest) = match field.split_first()? {
        (b'-', r) => (true, r),
        (b'+', r) => (false, r),
        _ => (false, field),
    };
    let (int, frac) = match rest.iter().position(|&c| c == b'.') {
        Some(p) => (&rest[..p], &rest[p + 1..]),
        None => (rest, &rest[rest.len()..]),
    };
    let digits = int.len() + frac.len();
    if digits == 0 || digits > 18 || !int.iter().chain(frac).all(u8::is_ascii_digit) {
        return None;
    }
    let m: i128 = int
        .iter()
        .chain(frac)
        .fold(0, |m, &c| m * 10 + i128::from(c - b'0'));
    let shift = exponent(unit) as i64 - frac.len() as i64;
    let ns = if shift >= 0 {
        m * 10i128.pow(shift as u32)
    } else {
        let div = 10i128.pow((-shift) as u32);
        let (q, r) = (m / div, m % div);
        let up = 2 * r > div || (2 * r == div && q % 2 == 1);
        q + i128::from(up)
    };
    let ns = if negative { -ns } else { ns };
    // parse_stamp refuses a magnitude beyond i64::MAX (so also i64::MIN).
    Some((ns.abs() <= i128::from(i64::MAX)).then(|| Stamp::from_nanos(ns as i64)))
}

fuzz_target!(|data: &[u8]| {
    for unit in [TimeUnit::Auto, TimeUnit::S, TimeUnit::Ms, TimeUnit::Us, TimeUnit::Ns] {
        let parsed = parse_stamp(data, unit);
        if let Some(s) = parsed {
            let text = s.to_string();
            let back = parse_stamp(text.as_bytes(), TimeUnit::S);
            assert_eq!(back, Some(s), "{s:?} printed as '{text}' reads back as {back:?}");
        }
        if let Some(expected) = reference(data, unit) {
            assert_eq!(
                parsed,
                expected,
                "'{}' in {unit}: parse_stamp {parsed:?}, i128 {expected:?}",
                String::from_utf8_lossy(data)
            );
        }
    }
});
