//! Stopping long work from outside it: a caller that can be interrupted
//! (the Python package, on Ctrl-C) runs the work under a [`Token`]
//! ([`Token::run`]); the long loops — reading a CSV file, a bag, an MCAP
//! file, the odometry driver's blocks — call [`check`], which fails with
//! [`Cancelled`] once the token is cancelled, so the work ends within a
//! block of its reading or computing.
//!
//! The token is the running thread's: work on other threads, or with no
//! token, never stops this way.

use std::cell::RefCell;
use std::io;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    static CURRENT: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// A cancellation flag shared between the work and whoever may stop it.
#[derive(Debug, Clone, Default)]
pub struct Token(Arc<AtomicBool>);

impl Token {
    /// A token not cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the work under this token to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Runs `work` on this thread under this token.
    pub fn run<R>(&self, work: impl FnOnce() -> R) -> R {
        let previous = CURRENT.with(|c| c.replace(Some(self.0.clone())));
        let out = work();
        CURRENT.with(|c| *c.borrow_mut() = previous);
        out
    }
}

/// The error of work stopped by its token.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("interrupted")]
pub struct Cancelled;

/// Fails once the running thread's token is cancelled.
#[inline]
pub fn check() -> Result<(), Cancelled> {
    let cancelled = CURRENT.with(|c| {
        c.borrow()
            .as_ref()
            .is_some_and(|t| t.load(Ordering::Relaxed))
    });
    if cancelled { Err(Cancelled) } else { Ok(()) }
}

/// [`check`] as an I/O error, for readers and writers (of kind `Other`:
/// `Interrupted` is retried by `read_exact` and its kin).
#[inline]
pub fn check_io() -> io::Result<()> {
    check().map_err(io::Error::other)
}
