//! A small, fast CSV row writer (shortest round-trip floats by `zmij`).

use std::io::{self, Write};

/// Bytes gathered before they are handed to the writer.
const CAPACITY: usize = 1 << 16;

/// Writes CSV rows field by field into any [`Write`], through its own
/// buffer (so a `BufWriter` around `W` is not needed).
pub struct CsvOut<W: Write> {
    w: W,
    buf: Vec<u8>,
    /// Where the current row starts in `buf`.
    row_start: usize,
    floats: zmij::Buffer,
    ints: itoa::Buffer,
}

impl<W: Write> CsvOut<W> {
    /// Starts the file with `header` (without the newline).
    pub fn new(w: W, header: &str) -> io::Result<Self> {
        let mut buf = Vec::with_capacity(CAPACITY + 256);
        buf.extend_from_slice(header.as_bytes());
        buf.push(b'\n');
        let row_start = buf.len();
        Ok(Self {
            w,
            buf,
            row_start,
            floats: zmij::Buffer::new(),
            ints: itoa::Buffer::new(),
        })
    }

    #[inline]
    fn sep(&mut self) {
        if self.buf.len() > self.row_start {
            self.buf.push(b',');
        }
    }

    /// Appends a float field (shortest representation that reads back
    /// exactly).
    #[inline]
    pub fn float(&mut self, v: f64) -> &mut Self {
        self.sep();
        self.buf.extend_from_slice(self.floats.format(v).as_bytes());
        self
    }

    /// Appends a time stamp field: exact decimal seconds
    /// ([`crate::time::Stamp`]).
    #[inline]
    pub fn stamp(&mut self, t: crate::time::Stamp) -> &mut Self {
        self.sep();
        let mut b = [0u8; 32];
        let n = t.write_decimal(&mut b);
        self.buf.extend_from_slice(&b[..n]);
        self
    }

    /// Appends an integer field.
    #[inline]
    pub fn int(&mut self, v: i64) -> &mut Self {
        self.sep();
        self.buf.extend_from_slice(self.ints.format(v).as_bytes());
        self
    }

    /// Appends a text field (written as is: no quoting, for known words).
    pub fn text(&mut self, v: &str) -> &mut Self {
        self.sep();
        self.buf.extend_from_slice(v.as_bytes());
        self
    }

    /// Ends the row.
    #[inline]
    pub fn end(&mut self) -> io::Result<()> {
        self.buf.push(b'\n');
        self.row_start = self.buf.len();
        if self.buf.len() >= CAPACITY {
            self.w.write_all(&self.buf)?;
            self.buf.clear();
            self.row_start = 0;
        }
        Ok(())
    }

    /// Writes what is buffered, flushes and returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.w.write_all(&self.buf)?;
        self.w.flush()?;
        Ok(self.w)
    }
}
