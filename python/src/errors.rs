//! The CLI's errors as Python exceptions: bad input `ValueError`, a file
//! that cannot be read or written `OSError`, with the CLI's message.

use duckiebot_io::{InputError, OutputError, PipelineError};
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyValueError};

/// `ValueError` with `e`'s message.
pub fn value(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A file that could not be read is `OSError`; anything wrong in what it
/// holds is `ValueError`.
pub fn input(e: InputError) -> PyErr {
    match e {
        InputError::Io { .. } => PyOSError::new_err(e.to_string()),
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
