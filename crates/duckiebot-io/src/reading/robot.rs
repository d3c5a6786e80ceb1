//! Robot parameters as TOML, and the `--robot NAME|FILE` lookup.

use crate::error::InputError;
use duckiebot::{PRESET_NAMES, RobotParams};
use std::path::Path;

/// A preset by name, or a TOML file (as `duckiebot params` prints it).
pub fn load_robot(spec: &str) -> Result<RobotParams, InputError> {
    if let Some(p) = RobotParams::preset(spec) {
        return Ok(p);
    }
    let path = Path::new(spec);
    if !path.exists() && !spec.ends_with(".toml") {
        return Err(InputError::at(
            path,
            None,
            None,
            format!(
                "no such robot: expected a preset ({}) or a TOML file",
                PRESET_NAMES.join(", ")
            ),
        ));
    }
    let text = crate::input::read_small_text(path, MAX_ROBOT_BYTES, "robot file")?;
    parse_robot(&text, path)
}

/// The largest robot file read: 256 KiB (real ones are about 1.5 KB).
pub const MAX_ROBOT_BYTES: u64 = 256 << 10;

/// Parses and validates robot TOML; `file` names it in errors.
pub fn parse_robot(text: &str, file: &Path) -> Result<RobotParams, InputError> {
    crate::input::check_nesting(file, text, 8, 64, "robot file")?;
    let p: RobotParams = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].lines().count().max(1) as u64);
        InputError::at(file, line, None, e.message().to_owned())
    })?;
    p.validate()
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?;
    Ok(p)
}

/// The TOML text for `params`, loadable by [`load_robot`]. Numbers carry 12
/// significant digits: a value from a closed form or a fit is known far less
/// well, and its last bits (0.0000011789999869566077 for 1.179·10⁻⁶) are
/// arithmetic, not the robot.
pub fn robot_toml(params: &RobotParams) -> String {
    robot_toml_known(params, &[])
}

/// [`robot_toml`], where a value that is one of `known`'s (value,
/// standard error) pairs (a calibration's estimates) is written to its
/// precision: rounded at the hundredth of its standard error
/// ([`round_to_precision`]), so that a fitted radius reads `0.0318634`
/// rather than `0.0318634127845` when it is known to ±2·10⁻⁵.
pub fn robot_toml_known(params: &RobotParams, known: &[(f64, f64)]) -> String {
    let mut v = toml::Value::try_from(params).expect("robot parameters serialise");
    tidy(&mut v, known);
    toml::to_string(&v).expect("robot parameters serialise")
}

/// `value` rounded at the decade of `stderr`/100 (its last digit then
/// moves the value by at most 1/200 of its uncertainty), and to 12
/// significant digits at most; unchanged but for the 12 digits when
/// `stderr` is not a positive number.
pub fn round_to_precision(value: f64, stderr: f64) -> f64 {
    let twelve = |x: f64| format!("{x:.11e}").parse::<f64>().map_or(x, |r| r + 0.0);
    if !(stderr > 0.0 && stderr.is_finite() && value.is_finite()) {
        return twelve(value);
    }
    let decade = stderr.log10().floor() as i32 - 2;
    let rounded = if decade < 0 {
        let decimals = (-decade) as usize;
        format!("{value:.decimals$}")
            .parse::<f64>()
            .unwrap_or(value)
    } else {
        let step = 10f64.powi(decade);
        (value / step).round() * step
    };
    // Never more digits than twelve, never a "-0".
    twelve(rounded)
}

/// Every float of `v` to 12 significant digits, or to its precision when
/// it is one of `known`'s values.
fn tidy(v: &mut toml::Value, known: &[(f64, f64)]) {
    match v {
        toml::Value::Float(x) => {
            let stderr = known.iter().find(|(k, _)| k == x).map_or(0.0, |k| k.1);
            *x = round_to_precision(*x, stderr);
        }
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| tidy(v, known)),
        toml::Value::Array(a) => a.iter_mut().for_each(|v| tidy(v, known)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::round_to_precision;

    #[test]
    fn values_round_at_the_hundredth_of_their_standard_error() {
        assert_eq!(round_to_precision(0.0318634127845, 2.1e-5), 0.0318634);
        assert_eq!(round_to_precision(12345.678, 3.0), 12345.68);
        assert_eq!(round_to_precision(1234567.0, 25000.0), 1234600.0);
        assert_eq!(round_to_precision(-0.0000412, 1e-3), -0.00004);
        // Nothing left but zero: zero, not "-0".
        let z = round_to_precision(-0.000001, 1e-2);
        assert!(z == 0.0 && z.is_sign_positive());
        // No standard error: 12 significant digits.
        assert_eq!(round_to_precision(0.1 + 0.2, 0.0), 0.3);
        assert_eq!(round_to_precision(1.0 / 3.0, f64::NAN), 0.333333333333);
    }
}
