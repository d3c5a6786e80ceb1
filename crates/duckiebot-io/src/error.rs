//! Errors that name the file, the line and the field.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in an input a problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// The file (or `-` for standard input).
    pub file: PathBuf,
    /// 1-based line, when known.
    pub line: Option<u64>,
    /// The column's header name, when known.
    pub field: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(field) = &self.field {
            write!(f, ": field '{field}'")?;
        }
        Ok(())
    }
}

/// A problem with what a user gave: the file, where in it, and what is wrong.
/// The CLI exits with code 2 on these.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{file}: {error}", file = .file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The system's error.
        error: std::io::Error,
    },
    /// Something in the file's content is wrong.
    #[error("{at}: {message}")]
    Content {
        /// Where.
        at: Location,
        /// What is wrong.
        message: String,
    },
}

impl InputError {
    /// An error at `file`, optionally a line and a field.
    pub fn at(
        file: &Path,
        line: Option<u64>,
        field: Option<&str>,
        message: impl Into<String>,
    ) -> Self {
        InputError::Content {
            at: Location {
                file: file.to_owned(),
                line,
                field: field.map(str::to_owned),
            },
            message: message.into(),
        }
    }

    /// A read or open error of `file`.
    pub fn io(file: &Path, error: std::io::Error) -> Self {
        InputError::Io {
            file: file.to_owned(),
            error,
        }
    }
}
