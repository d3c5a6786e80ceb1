//! The CLI's errors as Python exceptions: bad input `ValueError`, a file
//! that cannot be read or written `OSError`, with the CLI's message.

use duckiebot_io::{InputError, OutputError, PipelineError};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::{PyErr, PyResult};

/// `ValueError` with `e`'s message (its command-line flags named as this
/// package's arguments).
pub fn value(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(pythonic(&e.to_string()))
}

/// The library's messages name the command's flags (`--time-offset`): here
/// they are arguments (`time_offset`).
pub fn pythonic(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(i) = rest.find("--") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 2..];
        let n = after
            .find(|c: char| !(c.is_ascii_lowercase() || c == '-'))
            .unwrap_or(after.len());
        if n == 0 {
            out.push_str("--");
        } else {
            out.push_str(&after[..n].replace('-', "_"));
        }
        rest = &after[n..];
    }
    out.push_str(rest);
    out
}

/// Refuses a path that names a FIFO or a socket: opening it would wait for
/// a writer, with no way to interrupt it from Python.
pub fn regular_input(path: &std::path::Path) -> PyResult<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if let Ok(m) = std::fs::metadata(path) {
            let ft = m.file_type();
            if ft.is_fifo() || ft.is_socket() {
                return Err(value(format!(
                    "{}: is a FIFO or a socket, not a file: save the data to a file first",
                    path.display()
                )));
            }
        }
    }
    Ok(())
}

/// A file that could not be read is `OSError`; anything wrong in what it
/// holds is `ValueError`.
pub fn input(e: InputError) -> PyErr {
    match e {
        InputError::Io { .. } => PyOSError::new_err(pythonic(&e.to_string())),
        _ => value(e),
    }
}

/// An output refused before anything was written (a folder, an input) is
/// `ValueError`; a failed write is `OSError`.
pub fn output(e: OutputError) -> PyErr {
    match e {
        OutputError::Refused { .. } => value(e),
        OutputError::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

/// A failed job.
pub fn pipeline(e: PipelineError) -> PyErr {
    match e {
        PipelineError::Input(e) => input(e),
        PipelineError::Output(e) => PyOSError::new_err(e.to_string()),
    }
}

/// `v`, or `ValueError` naming it when it is not finite.
pub fn finite(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(value(format!("{name} must be a finite number, got {v}")))
    }
}
