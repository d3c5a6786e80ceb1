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
    let mut v = toml::Value::try_from(params).expect("robot parameters serialise");
    tidy(&mut v);
    toml::to_string(&v).expect("robot parameters serialise")
}

/// Every float of `v` to 12 significant digits.
fn tidy(v: &mut toml::Value) {
    match v {
        toml::Value::Float(x) => {
            if let Ok(r) = format!("{:.11e}", *x).parse::<f64>() {
                *x = r + 0.0;
            }
        }
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| tidy(v)),
        toml::Value::Array(a) => a.iter_mut().for_each(tidy),
        _ => {}
    }
}
