//! Errors that name the file, the line and the field.

use duckiebot::{Explain, Plain, Remedy};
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

/// What kind of problem an input has, for code that acts on it (the message
/// says it for people).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A value or a structure that is wrong (the default).
    Invalid,
    /// The file ends inside a record or message.
    Truncated,
    /// Bytes that do not follow the format: a bad record, chunk or checksum.
    Corrupt,
    /// A topic of another type than the one needed.
    WrongType {
        /// The type or types needed.
        expected: String,
        /// The topic's type.
        found: String,
    },
    /// A size beyond what the tool reads.
    TooLarge {
        /// The size, bytes (at least: a file is not read past its limit).
        len: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// Not a format the tool reads.
    UnknownFormat,
    /// Something needed is not there: a topic, a column, rows.
    Missing,
}

/// Something a reader found that is not an error by itself (why a log has
/// no ground truth), with what the user can do about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Note {
    /// What was found, naming no option.
    pub facts: String,
    /// What to do.
    pub remedies: Vec<Remedy>,
}

impl Note {
    /// A note of `facts`, offering `remedies`.
    pub fn new(facts: impl Into<String>, remedies: &[Remedy]) -> Self {
        Self {
            facts: facts.into(),
            remedies: remedies.to_vec(),
        }
    }
}

impl Explain for Note {
    fn facts(&self) -> String {
        self.facts.clone()
    }
    fn remedies(&self) -> &[Remedy] {
        &self.remedies
    }
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.explain(&Plain))
    }
}

/// A note is also the error inside an `io::Error` of a writer that refuses
/// to go on (a bag past its size limit): front-ends find it with
/// [`note_of`] and word its remedies.
impl std::error::Error for Note {}

/// The [`Note`] inside `e`, when a writer refused with one.
pub fn note_of(e: &std::io::Error) -> Option<&Note> {
    e.get_ref().and_then(|inner| inner.downcast_ref::<Note>())
}

/// A problem with what a user gave: the file, where in it, and what is wrong.
/// The CLI exits with code 2 on these.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{}", self.explain(&Plain))]
    Io {
        /// The file.
        file: PathBuf,
        /// The system's error.
        error: std::io::Error,
    },
    /// Something in the file's content is wrong.
    #[error("{}", self.explain(&Plain))]
    Content {
        /// Where.
        at: Location,
        /// What kind of problem (boxed: errors stay small on the success
        /// path's stack).
        kind: Box<ErrorKind>,
        /// What is wrong (naming no option: see `remedies`).
        message: String,
        /// What the user can do, for the front-end to word.
        remedies: Vec<Remedy>,
    },
}

/// `text` with its control characters but line breaks and tabs escaped
/// (`\u{1b}`): what a file, a path or a topic name holds must not reach a
/// terminal as commands. Applied to every message of an input's fault, and
/// by the command to everything it prints.
pub fn escaped(text: &str) -> std::borrow::Cow<'_, str> {
    let keep = |c: char| !c.is_control() || c == '\n' || c == '\t';
    if text.chars().all(keep) {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if keep(c) {
            out.push(c);
        } else {
            out.extend(c.escape_default());
        }
    }
    std::borrow::Cow::Owned(out)
}

impl Explain for InputError {
    fn facts(&self) -> String {
        let text = match self {
            InputError::Io { file, error } => format!("{}: {error}", file.display()),
            InputError::Content { at, message, .. } => format!("{at}: {message}"),
        };
        escaped(&text).into_owned()
    }
    fn remedies(&self) -> &[Remedy] {
        match self {
            InputError::Content { remedies, .. } => remedies,
            InputError::Io { .. } => &[],
        }
    }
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
            kind: Box::new(ErrorKind::Invalid),
            message: message.into(),
            remedies: Vec::new(),
        }
    }

    /// The same error, offering `remedies`.
    pub fn with_remedies(mut self, remedies: &[Remedy]) -> Self {
        if let InputError::Content { remedies: r, .. } = &mut self {
            r.extend_from_slice(remedies);
        }
        self
    }

    /// An error of `kind` at `file` (no line: a binary file's).
    pub fn of(kind: ErrorKind, file: &Path, message: impl Into<String>) -> Self {
        Self::at(file, None, None, message).with_kind(kind)
    }

    /// The same error, of `kind`.
    pub fn with_kind(mut self, kind: ErrorKind) -> Self {
        if let InputError::Content { kind: k, .. } = &mut self {
            **k = kind;
        }
        self
    }

    /// The kind of a content error; `None` for a file that could not be
    /// read (see the system's error).
    pub fn kind(&self) -> Option<&ErrorKind> {
        match self {
            InputError::Content { kind, .. } => Some(kind),
            InputError::Io { .. } => None,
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
