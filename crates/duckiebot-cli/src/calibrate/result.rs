//! A calibration's result: the robot's TOML and Duckietown's YAML written
//! (each checked to load back), and the report or the JSON document.

use super::args::CalibrateArgs;
use crate::CliError;
use duckiebot::RobotParams;
use duckiebot::calibration::Calibration;
use duckiebot_io::{calibration_yaml, robot_toml_known, write_file};
use std::path::Path;

/// Writes the files and the report of `c`.
pub(super) fn report_calibration(
    args: &CalibrateArgs,
    robot: &RobotParams,
    c: Calibration,
) -> Result<(), CliError> {
    let robot = robot.clone();
    // Only what `--robot` and `--calibration` will load back is written.
    // Estimates to their precision (the half axle is half the baseline).
    let mut known: Vec<(f64, f64)> = Vec::new();
    for e in &c.estimates {
        if let Some(s) = e.stderr {
            known.push((e.value, s));
            if e.param == duckiebot::calibration::Param::Baseline {
                known.push((0.5 * e.value, 0.5 * s));
            }
        }
    }
    let toml = robot_toml_known(&c.params, &known);
    let yaml = calibration_yaml(&c.duckietown_map());
    duckiebot_io::parse_robot(&toml, Path::new("the calibrated robot"))?;
    duckiebot_io::apply_calibration(&robot, &yaml, Path::new("the calibration YAML"))?;
    if let Some(path) = &args.out {
        write_file(path, toml.as_bytes())?;
    }
    if let Some(path) = &args.duckietown {
        write_file(path, yaml.as_bytes())?;
        crate::console::warnings(duckiebot_io::yaml::yaml_losses(&c.params))?;
    }
    if args.json {
        crate::console::json_out(serde_json::to_value(&c).expect("a calibration serializes"))
    } else {
        report(&c, args)
    }
}

fn report(c: &Calibration, args: &CalibrateArgs) -> Result<(), CliError> {
    // Standard output may hold the TOML or YAML: the report goes beside it.
    let to_stderr = args.file_on_stdout();
    let line = |text: std::fmt::Arguments<'_>| {
        if to_stderr {
            crate::console::err(format_args!("{text}\n"))
        } else {
            crate::console::out(format_args!("{text}\n"))
        }
    };
    line(format_args!(
        "{} calibration of {}:",
        c.method, c.params.name
    ))?;
    for e in &c.estimates {
        match e.stderr {
            Some(s) => line(format_args!(
                "  {:<20} {:>12.6} ± {:.6} {}  (3σ: {:.6} – {:.6})",
                e.key(),
                e.value,
                s,
                e.unit,
                e.value - 3.0 * s,
                e.value + 3.0 * s
            )),
            None => line(format_args!(
                "  {:<20} {:>12.6} {}",
                e.key(),
                e.value,
                e.unit
            )),
        }?;
    }
    if let Some((before, after)) = c.residual {
        // "what it is, unit": the unit beside each number.
        let (what, unit) = c
            .residual_unit
            .rsplit_once(", ")
            .unwrap_or((c.residual_unit, ""));
        line(format_args!(
            "  residual ({what}): {before:.6} {unit} before, {after:.6} {unit} after"
        ))?;
    }
    for n in &c.notes {
        line(format_args!("  note: {n}"))?;
    }
    for p in args.out.iter().chain(&args.duckietown) {
        if !duckiebot_io::output::is_stdout(p) {
            line(format_args!("wrote {}", p.display()))?;
        }
    }
    Ok(())
}
