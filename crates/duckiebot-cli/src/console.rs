//! Standard output and standard error without panics: `println!` panics
//! when the write fails (exit 101 on a closed pipe or a full disk). Here a
//! closed pipe ends the run quietly (exit 0) and any other failed write is
//! exit 1.

use crate::CliError;
use std::fmt;
use std::io::Write;

/// What standard output holds back (see [`hold_stdout`]).
static HELD: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

/// Writes to standard output (or holds it back, see [`hold_stdout`]).
pub fn out(args: fmt::Arguments<'_>) -> Result<(), CliError> {
    if let Some(held) = HELD.lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
        use std::fmt::Write as _;
        let _ = held.write_fmt(args);
        // (Escaped when it is written out.)
        return Ok(());
    }
    let text = args.to_string();
    std::io::stdout()
        .lock()
        .write_all(duckiebot_io::error::escaped(&text).as_bytes())
        .map_err(|e| CliError::output_of("standard output", e))
}

/// Holds standard output back until [`release_stdout`]: for a command
/// whose files are its work and whose text only tells of it (`demo`), so
/// that a reader that goes away early (`| head`) cannot end the run before
/// the files are written.
pub fn hold_stdout() {
    *HELD.lock().unwrap_or_else(|e| e.into_inner()) = Some(String::new());
}

/// Writes what was held back, and stops holding.
pub fn release_stdout() -> Result<(), CliError> {
    let held = HELD.lock().unwrap_or_else(|e| e.into_inner()).take();
    match held {
        Some(text) => out(format_args!("{text}")),
        None => Ok(()),
    }
}

/// Writes to standard error.
pub fn err(args: fmt::Arguments<'_>) -> Result<(), CliError> {
    let text = args.to_string();
    std::io::stderr()
        .lock()
        .write_all(duckiebot_io::error::escaped(&text).as_bytes())
        .map_err(|e| CliError::output_of("standard error", e))
}

/// `println!` that returns `Result<(), CliError>`.
#[macro_export]
macro_rules! outln {
    () => { $crate::console::out(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::console::out(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `eprintln!` that returns `Result<(), CliError>`.
#[macro_export]
macro_rules! errln {
    ($($arg:tt)*) => { $crate::console::err(format_args!("{}\n", format_args!($($arg)*))) };
}

/// Prints what reading the logs found worth saying, one warning a line.
/// Each of `notes` on standard error, as `note: …` (what was loaded).
pub fn notes(notes: &[String]) -> Result<(), CliError> {
    for n in notes {
        err(format_args!("note: {n}\n"))?;
    }
    Ok(())
}

/// Each of `warnings` on standard error.
pub fn warnings<W: std::fmt::Display>(
    warnings: impl IntoIterator<Item = W>,
) -> Result<(), CliError> {
    for w in warnings {
        err(format_args!("warning: {w}\n"))?;
    }
    Ok(())
}

/// `v` with each float rounded to 12 significant digits: arithmetic's last
/// bits (0.4099999999999999 for 0.41 through a product and a quotient) are
/// not part of any quantity the tool reports; integers stay as they are.
pub fn tidy_json(v: &mut serde_json::Value) {
    use serde_json::Value;
    match v {
        Value::Number(n) if n.is_f64() => {
            if let Some(x) = n.as_f64()
                && let Ok(r) = format!("{x:.11e}").parse::<f64>()
                && let Some(m) = serde_json::Number::from_f64(r + 0.0)
            {
                *n = m;
            }
        }
        Value::Array(a) => a.iter_mut().for_each(tidy_json),
        Value::Object(o) => o.values_mut().for_each(tidy_json),
        _ => {}
    }
}

/// Prints `v` as one line of JSON on standard output, tidied
/// ([`tidy_json`]).
pub fn json_out(mut v: serde_json::Value) -> Result<(), CliError> {
    tidy_json(&mut v);
    out(format_args!("{v}\n"))
}
