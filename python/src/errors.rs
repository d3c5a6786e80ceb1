//! The library's errors as Python exceptions: bad input `ValueError`, a
//! file that cannot be read or written `OSError`, the library's facts with
//! its remedies worded with this package's keywords ([`Keywords`]).

use duckiebot::{Explain, Naming, Opt};
use duckiebot_io::{InputError, OutputError, PipelineError};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::{PyErr, PyResult};

/// The package's spelling of an option: its keyword argument, `max_gap=`.
pub struct Keywords;

impl Naming for Keywords {
    fn name(&self, opt: Opt) -> String {
        format!("{}=", opt.key())
    }
    fn assign(&self, opt: Opt, value: &str) -> String {
        format!("{}={value:?}", opt.key())
    }
}

/// `ValueError` with `e`'s message (for errors that name no option).
pub fn value(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `ValueError` with the library's facts, its remedies worded with this
/// package's keywords.
pub fn explained(e: impl Explain) -> PyErr {
    PyValueError::new_err(e.explain(&Keywords))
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
        InputError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => explained(e),
    }
}

/// An output refused before anything was written (a folder, an input) is
/// `ValueError`; a failed write is `OSError`.
pub fn output(e: OutputError) -> PyErr {
    match e {
        OutputError::Refused { .. } => value(e),
        _ if e.is_refused_input() => value(e),
        OutputError::Io { .. } => PyOSError::new_err(e.to_string()),
    }
}

/// Each of a reading's warnings as a Python `UserWarning` (what the
/// command prints on standard error), pointing at the line that called
/// the package function.
pub fn warn_all(py: pyo3::Python<'_>, warnings: Vec<String>) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in warnings {
        // (A message cannot hold NUL: escaped ones are shown as such.)
        let text = std::ffi::CString::new(w.replace('\0', "\\0")).expect("no NUL left");
        pyo3::PyErr::warn(py, &category, &text, 2)?;
    }
    Ok(())
}

/// A failed job.
pub fn pipeline(e: PipelineError) -> PyErr {
    match e {
        PipelineError::Input(e) => input(e),
        PipelineError::Output(e) => match duckiebot_io::error::note_of(&e) {
            Some(note) => PyOSError::new_err(note.explain(&Keywords)),
            None => PyOSError::new_err(e.to_string()),
        },
    }
}

/// Runs `work` without the GIL, on a thread of its own under a
/// cancellation token (`duckiebot_io::cancel`), looking for signals every
/// 0.1 s meanwhile: Ctrl-C cancels the token, the work stops at its next
/// check (within a block of its reading or computing), and the signal's
/// exception (KeyboardInterrupt) is raised.
pub fn interruptible<T: Send>(
    py: pyo3::Python<'_>,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    use std::sync::{Condvar, Mutex};
    let token = duckiebot_io::cancel::Token::new();
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|scope| {
        let worker = {
            let (token, done) = (token.clone(), &done);
            scope.spawn(move || {
                let out = token.run(work);
                *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
                done.1.notify_all();
                out
            })
        };
        loop {
            let finished = py.detach(|| {
                let guard = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (guard, _) = done
                    .1
                    .wait_timeout_while(guard, std::time::Duration::from_millis(100), |d| !*d)
                    .unwrap_or_else(|e| e.into_inner());
                *guard
            });
            if finished {
                break;
            }
            if let Err(signal) = py.check_signals() {
                token.cancel();
                let _ = py.detach(|| worker.join());
                return Err(signal);
            }
        }
        match py.detach(|| worker.join()) {
            Ok(out) => Ok(out),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
