//! A small, fast CSV row writer (shortest round-trip floats by `ryu`).

use std::io::{self, Write};

/// Writes CSV rows field by field into any [`Write`].
pub struct CsvOut<W: Write> {
    w: W,
    row: Vec<u8>,
    floats: ryu::Buffer,
    ints: itoa::Buffer,
}

impl<W: Write> CsvOut<W> {
    /// Starts the file with `header` (without the newline).
    pub fn new(mut w: W, header: &str) -> io::Result<Self> {
        w.write_all(header.as_bytes())?;
        w.write_all(b"\n")?;
        Ok(Self {
            w,
            row: Vec::with_capacity(128),
            floats: ryu::Buffer::new(),
            ints: itoa::Buffer::new(),
        })
    }

    fn sep(&mut self) {
        if !self.row.is_empty() {
            self.row.push(b',');
        }
    }

    /// Appends a float field (shortest representation that reads back
    /// exactly).
    #[inline]
    pub fn float(&mut self, v: f64) -> &mut Self {
        self.sep();
        self.row.extend_from_slice(self.floats.format(v).as_bytes());
        self
    }

    /// Appends an integer field.
    #[inline]
    pub fn int(&mut self, v: i64) -> &mut Self {
        self.sep();
        self.row.extend_from_slice(self.ints.format(v).as_bytes());
        self
    }

    /// Appends a text field (written as is: no quoting, for known words).
    pub fn text(&mut self, v: &str) -> &mut Self {
        self.sep();
        self.row.extend_from_slice(v.as_bytes());
        self
    }

    /// Ends the row.
    #[inline]
    pub fn end(&mut self) -> io::Result<()> {
        self.row.push(b'\n');
        let r = self.w.write_all(&self.row);
        self.row.clear();
        r
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.w.flush()?;
        Ok(self.w)
    }
}
