//! Numbers with units on the command line: sizes (`2GB`), lengths
//! (`150cm`), angles (`360deg`). A number alone is in the base unit
//! (bytes, metres, radians). And the names of a [`Choice`].

use duckiebot::Choice;

/// Splits `text` into a finite number and the unit after it.
fn split(text: &str) -> Result<(f64, &str), String> {
    let t = text.trim();
    // The number: digits, a point, a sign, and an exponent only where a
    // digit follows it ("1e3m" is 1000 m; "1EB" is one exabyte).
    let b = t.as_bytes();
    let mut end = 0;
    while end < b.len() {
        let c = b[end];
        let exponent = matches!(c, b'e' | b'E')
            && end > 0
            && match b.get(end + 1) {
                Some(b'+' | b'-') => b.get(end + 2).is_some_and(u8::is_ascii_digit),
                Some(d) => d.is_ascii_digit(),
                None => false,
            };
        if !(c.is_ascii_digit() || matches!(c, b'.' | b'-' | b'+') || exponent) {
            break;
        }
        end += if exponent && matches!(b.get(end + 1), Some(b'+' | b'-')) {
            2
        } else {
            1
        };
    }
    let (num, unit) = t.split_at(end);
    let v: f64 = num
        .parse()
        .map_err(|_| format!("'{text}' is not a number (with an optional unit)"))?;
    if !v.is_finite() {
        return Err(format!("'{text}' is not a finite number"));
    }
    Ok((v, unit.trim()))
}

fn with_units(text: &str, units: &[(&str, f64)], what: &str) -> Result<f64, String> {
    let (v, unit) = split(text)?;
    let factor = units
        .iter()
        .find(|(u, _)| u.eq_ignore_ascii_case(unit))
        .map(|(_, f)| *f)
        .ok_or_else(|| {
            format!(
                "unknown unit '{unit}' in '{text}': {what} takes {}",
                units
                    .iter()
                    .map(|(u, _)| if u.is_empty() { "no unit" } else { u })
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
    Ok(v * factor)
}

/// A size in bytes: `2000000`, `500MB`, `2GB`, `1GiB`.
pub fn parse_size(text: &str) -> Result<u64, String> {
    const UNITS: [(&str, f64); 11] = [
        ("", 1.0),
        ("B", 1.0),
        ("kB", 1e3),
        ("MB", 1e6),
        ("GB", 1e9),
        ("TB", 1e12),
        ("PB", 1e15),
        ("EB", 1e18),
        ("KiB", 1024.0),
        ("MiB", 1048576.0),
        ("GiB", 1073741824.0),
    ];
    let v = with_units(text, &UNITS, "a size")?;
    if !(0.0..=1.8e19).contains(&v) {
        return Err(format!("'{text}' is not a size in bytes"));
    }
    Ok(v as u64)
}

/// A length in metres: `1.5`, `150cm`, `1500mm`, `1.5m`.
pub fn parse_length(text: &str) -> Result<f64, String> {
    with_units(
        text,
        &[("", 1.0), ("m", 1.0), ("cm", 0.01), ("mm", 0.001)],
        "a length",
    )
}

/// An angle in radians: `6.2832`, `6.2832rad`, `360deg`, `1turn`.
pub fn parse_angle(text: &str) -> Result<f64, String> {
    with_units(
        text,
        &[
            ("", 1.0),
            ("rad", 1.0),
            ("deg", std::f64::consts::PI / 180.0),
            ("°", std::f64::consts::PI / 180.0),
            ("turn", std::f64::consts::TAU),
            ("turns", std::f64::consts::TAU),
        ],
        "an angle",
    )
}

/// The value parser of a flag that takes one of a [`Choice`]'s names:
/// `--help` lists them and a wrong one is refused with the list.
pub fn choice<T: Choice>() -> ChoiceParser<T> {
    ChoiceParser(std::marker::PhantomData)
}

/// See [`choice`].
#[derive(Clone)]
pub struct ChoiceParser<T>(std::marker::PhantomData<fn() -> T>);

impl<T: Choice> clap::builder::TypedValueParser for ChoiceParser<T> {
    type Value = T;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<T, clap::Error> {
        // clap's own parser of a `FromStr` type: its message names the flag.
        let parse = |s: &str| duckiebot::parse_choice::<T>(s);
        parse.parse_ref(cmd, arg, value)
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(
            T::ALL
                .iter()
                .map(|c| clap::builder::PossibleValue::new(c.name())),
        ))
    }
}

/// `v` with `decimals` decimals for people: a value that rounds to zero
/// reads "0.0000", never "-0.0000".
pub struct Fixed(pub f64, pub usize);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = format!("{:.*}", self.1, self.0);
        match s.strip_prefix('-') {
            Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => f.write_str(rest),
            _ => f.write_str(&s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Fixed;

    /// Numbers for people: no "-0.0000", and no arithmetic noise in JSON
    /// (0.41 stays 0.41), integers untouched.
    #[test]
    fn numbers_for_people_have_no_minus_zero_and_no_arithmetic_noise() {
        assert_eq!(Fixed(-0.00001, 4).to_string(), "0.0000");
        assert_eq!(Fixed(-0.0001, 4).to_string(), "-0.0001");
        assert_eq!(Fixed(-0.0, 2).to_string(), "0.00");
        let mut v = serde_json::json!({"v": 0.4099999999999999, "n": 9007199254740993u64, "a": [0.8586000000000005, -1e-300]});
        crate::console::tidy_json(&mut v);
        assert_eq!(
            v.to_string(),
            r#"{"a":[0.8586,-1e-300],"n":9007199254740993,"v":0.41}"#
        );
    }
}
