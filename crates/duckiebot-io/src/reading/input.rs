//! Opening inputs: what a file is (by its first bytes), bounded lines, and
//! quotes of its content that stay short in a message.

use crate::error::InputError;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Opens a file for reading, naming it in the error; a folder is refused
/// with a plain message.
pub fn open(path: &Path) -> Result<File, InputError> {
    if path.is_dir() {
        return Err(InputError::at(
            path,
            None,
            None,
            "is a folder, expected a file",
        ));
    }
    File::open(path).map_err(|e| InputError::io(path, e))
}

/// Reads a small text file whole (a robot TOML, a calibration YAML),
/// refusing one over `limit` bytes before reading it: real ones are a few
/// hundred bytes, and parsers can take time quadratic in what they are
/// given.
pub fn read_small_text(path: &Path, limit: u64, what: &str) -> Result<String, InputError> {
    let file = open(path)?;
    let mut text = String::new();
    let read = file
        .take(limit + 1)
        .read_to_string(&mut text)
        .map_err(|e| match e.kind() {
            io::ErrorKind::InvalidData => InputError::at(path, None, None, "not UTF-8 text"),
            _ => InputError::io(path, e),
        })?;
    if read as u64 > limit {
        return Err(InputError::of(
            crate::error::ErrorKind::TooLarge {
                len: read as u64,
                limit,
            },
            path,
            format!("larger than {limit} bytes: not a {what} (real ones are a few hundred bytes)"),
        ));
    }
    // Some editors start UTF-8 files with a byte-order mark.
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_owned(),
        None => text,
    })
}

/// The largest record or decompressed chunk read from a bag or an MCAP
/// file, 256 MiB: far above any real one (a camera frame is tens of KB,
/// writers' chunks about 1 MB), so a corrupt length beyond it is an error
/// naming the length rather than an allocation that aborts the process
/// (found by the `mcap_file` fuzz target, issue 5; the same for bz2 and
/// lz4 bag chunks, issue 8).
pub const MAX_RECORD_BYTES: usize = 1 << 28;

/// The farthest a ground-truth position may lie from the origin, m (in
/// CSV files and in log messages alike).
pub const MAX_POSITION: f64 = 1e9;

/// The deepest nesting of brackets (`[`, `{`) in `text` outside quotes
/// and comments, and the deepest indentation of a line (in columns): what
/// makes YAML and TOML parsers slow. A flat settings file has 1 and a few.
pub fn nesting(text: &str) -> (usize, usize) {
    let (mut depth, mut deepest, mut indent) = (0usize, 0usize, 0usize);
    for line in text.lines() {
        let lead = line.len() - line.trim_start().len();
        indent = indent.max(lead);
        let mut quote: Option<char> = None;
        let mut escaped = false;
        for c in line.chars() {
            match quote {
                Some(q) => {
                    if escaped {
                        escaped = false;
                    } else if c == '\\' && q == '"' {
                        escaped = true;
                    } else if c == q {
                        quote = None;
                    }
                }
                None => match c {
                    '"' | '\'' => quote = Some(c),
                    '#' => break,
                    '[' | '{' => {
                        depth += 1;
                        deepest = deepest.max(depth);
                    }
                    ']' | '}' => depth = depth.saturating_sub(1),
                    _ => {}
                },
            }
        }
    }
    (deepest, indent)
}

/// Refuses a settings file nested deeper than `max_depth` brackets or
/// indented deeper than `max_indent` columns.
pub fn check_nesting(
    path: &Path,
    text: &str,
    max_depth: usize,
    max_indent: usize,
    what: &str,
) -> Result<(), InputError> {
    let (depth, indent) = nesting(text);
    if depth > max_depth || indent > max_indent {
        return Err(InputError::at(
            path,
            None,
            None,
            format!(
                "nested {depth} deep and indented {indent} columns: not a {what} (at most {max_depth} and {max_indent})"
            ),
        ));
    }
    Ok(())
}

/// What a file holds, told by its first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// A ROS 1 bag (`#ROSBAG V2.0`).
    Bag,
    /// An MCAP file (`\x89MCAP0\r\n`).
    Mcap,
    /// Anything else: read as CSV text.
    Text,
}

/// The format of `path` by its magic bytes (whatever its name says). A
/// pipe (`/dev/stdin`, `<(…)`) is not read ahead, which would consume what
/// the reader needs: it is CSV text (a bag or an MCAP file must be a file,
/// its reader seeks).
pub fn sniff(path: &Path) -> Result<Format, InputError> {
    let mut head = [0u8; 13];
    let mut file = open(path)?;
    if !file.metadata().is_ok_and(|m| m.is_file()) {
        return Ok(Format::Text);
    }
    let mut n = 0;
    while n < head.len() {
        match file.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(InputError::io(path, e)),
        }
    }
    let head = &head[..n];
    Ok(if head.starts_with(b"#ROSBAG V2.0") {
        Format::Bag
    } else if head.starts_with(b"\x89MCAP") {
        Format::Mcap
    } else {
        Format::Text
    })
}

/// The longest line a text input may have: 1 MiB. A real header or row is
/// under 200 bytes; without a bound, one 100 MB line of 50 M empty fields
/// made the CSV reader allocate 2.2 GB.
pub const MAX_LINE: usize = 1 << 20;

/// A reader that fails on a record longer than [`MAX_LINE`] bytes, before
/// the CSV parser buffers it. A record ends at a line break (`\n`, `\r`
/// or both: files from old Macs end their lines with `\r` alone) outside
/// quotes; a quoted field that runs over many lines is one record, and
/// counts as such.
pub struct LineLimit<R> {
    inner: R,
    /// Bytes since the last record's end.
    run: usize,
    /// Inside a quoted field.
    quoted: bool,
    /// Line breaks seen, and where the current record started (for the
    /// message).
    lines: u64,
    record_line: u64,
    /// The last byte read was `\r` (so that `\r\n` is one line break).
    after_cr: bool,
    /// The last byte read, and where in this buffer a quoted field last
    /// closed (`usize::MAX`: on the last byte of the one before).
    prev: u8,
    closed_at: Option<usize>,
    /// Bytes read so far, the first three, and whether they are a UTF-8
    /// byte-order mark (which the CSV reader skips: a record starts after).
    read: u64,
    head: [u8; 3],
    bom: bool,
}

impl<R: Read> LineLimit<R> {
    /// Over `inner`.
    pub fn new(inner: R) -> Self {
        Self {
            inner,
            run: 0,
            quoted: false,
            lines: 0,
            record_line: 1,
            after_cr: false,
            prev: b'\n',
            closed_at: None,
            read: 0,
            head: [0; 3],
            bom: false,
        }
    }
}

impl<R: Read> Read for LineLimit<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        crate::cancel::check_io()?;
        let mut n = self.inner.read(buf)?;
        // The CSV reader looks for a byte-order mark in its first read
        // only, and takes a mark that arrives alone (a pipe's first write)
        // for the whole input: the first read returns more than three
        // bytes, or the input's end.
        if self.read == 0 {
            while n > 0 && n < 4.min(buf.len()) {
                match self.inner.read(&mut buf[n..]) {
                    Ok(0) => break,
                    Ok(k) => n += k,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e),
                }
            }
        }
        // The file's first three bytes, however the reads split them.
        for (k, &b) in buf[..n].iter().enumerate() {
            let pos = self.read + k as u64;
            if pos >= 3 {
                break;
            }
            self.head[pos as usize] = b;
            if pos == 2 {
                self.bom = self.head == *b"\xEF\xBB\xBF";
            }
        }
        let mut start = 0;
        for at in memchr::memchr3_iter(b'\n', b'\r', b'"', &buf[..n]) {
            let byte = buf[at];
            let crlf = byte == b'\n'
                && if at == 0 {
                    self.after_cr
                } else {
                    buf[at - 1] == b'\r'
                };
            if byte == b'"' {
                // A quote opens a field only at its start (as the CSV
                // reader has it; `""` inside one is an escaped quote).
                let prev = if at == 0 { self.prev } else { buf[at - 1] };
                let closed_here = self.closed_at == Some(at.wrapping_sub(1));
                // After a UTF-8 byte-order mark that opens the file (the CSV
                // reader skips it): a record's start too.
                let after_bom = self.bom && self.read + at as u64 == 3;
                if self.quoted {
                    self.quoted = false;
                    self.closed_at = Some(at);
                } else if matches!(prev, b',' | b'\n' | b'\r')
                    || closed_here
                    || after_bom
                    || self.run + at == start
                {
                    self.quoted = true;
                }
                continue;
            }
            if !crlf {
                self.lines += 1;
            }
            if self.quoted {
                continue;
            }
            if self.run + (at - start) > MAX_LINE {
                return Err(self.too_long());
            }
            self.run = 0;
            self.record_line = self.lines + 1;
            start = at + 1;
        }
        self.read += n as u64;
        if n > 0 {
            self.after_cr = buf[n - 1] == b'\r';
            self.prev = buf[n - 1];
            // A quote that closed on the last byte may be escaped by the
            // next buffer's first.
            self.closed_at = (self.closed_at == Some(n - 1)).then_some(usize::MAX);
        }
        self.run += n - start;
        if self.run > MAX_LINE {
            return Err(self.too_long());
        }
        Ok(n)
    }
}

impl<R> LineLimit<R> {
    fn too_long(&self) -> io::Error {
        let what = if self.quoted {
            "a quoted field from line"
        } else {
            "line"
        };
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{what} {} is longer than {} MiB: not a CSV log",
                self.record_line,
                MAX_LINE >> 20
            ),
        )
    }
}

/// At most this many characters of a file's content are quoted in a
/// message.
pub const QUOTE_CHARS: usize = 80;

/// Up to [`QUOTE_CHARS`] characters of `bytes` (lossy UTF-8, cut at a
/// character, control characters escaped so that a terminal does not obey
/// them), with `…` and the full length when cut.
pub fn quote(bytes: &[u8]) -> String {
    let head = &bytes[..bytes.len().min(4 * QUOTE_CHARS)];
    // A character cut by the byte limit is dropped, not shown as U+FFFD.
    let head = match std::str::from_utf8(head) {
        Err(e) if e.error_len().is_none() => &head[..e.valid_up_to()],
        _ => head,
    };
    let text = String::from_utf8_lossy(head);
    let mut out = String::new();
    let mut shown = 0;
    for c in text.chars() {
        if shown == QUOTE_CHARS {
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
        shown += 1;
    }
    if shown < text.chars().count() || head.len() < bytes.len() {
        out += &format!("… ({} bytes)", bytes.len());
    }
    out
}
