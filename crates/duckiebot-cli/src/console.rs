//! Standard output and standard error without panics: `println!` panics
//! when the write fails (exit 101 on a closed pipe or a full disk). Here a
//! closed pipe ends the run quietly (exit 0) and any other failed write is
//! exit 1.

use crate::CliError;
use std::fmt;
use std::io::Write;

/// Writes to standard output.
pub fn out(args: fmt::Arguments<'_>) -> Result<(), CliError> {
    std::io::stdout()
        .lock()
        .write_fmt(args)
        .map_err(|e| CliError::output_of("standard output", e))
}

/// Writes to standard error.
pub fn err(args: fmt::Arguments<'_>) -> Result<(), CliError> {
    std::io::stderr()
        .lock()
        .write_fmt(args)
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
pub fn warnings(warnings: Vec<String>) -> Result<(), CliError> {
    for w in warnings {
        err(format_args!("warning: {w}\n"))?;
    }
    Ok(())
}
