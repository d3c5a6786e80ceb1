//! `LineLimit`'s record bound under the CSV readers: quoted fields over
//! many lines, `\r`-only line breaks, and reads cut anywhere (the quote
//! state carries across them).
//!
//! Input: a flags byte, a count byte and that many (at most 15) read
//! sizes, then the text. With flag 0x01 the text is `head NUL unit NUL
//! tail` and `unit` is repeated to about `MAX_LINE` bytes (flags 0x0e pick
//! the length, from 4 under to 3 over), so that records reach the bound.
//!
//! Checks: no panic; `LineLimit` refuses the stream exactly when a record
//! (as the `csv` crate splits them: a model of its state machine, itself
//! checked against `csv` on the record count) is longer than `MAX_LINE`;
//! `EncoderCsv` (read to the end or the first error) and `Truth` give the
//! same whatever the read sizes when no record is too long, and refuse
//! the file (never `Ok(None)` early) when one is.
#![no_main]
use duckiebot_io::input::{LineLimit, MAX_LINE};
use duckiebot_io::{EncoderCsv, Truth};
use libfuzzer_sys::fuzz_target;
use std::io::{self, Read};
use std::path::Path;

/// `data`, handed out `sizes[k] + 1` (times `scale`) bytes per read,
/// cycling; everything the caller asks for when `sizes` is empty.
struct Chunked<'a> {
    data: &'a [u8],
    sizes: &'a [u8],
    scale: usize,
    k: usize,
}

impl<'a> Chunked<'a> {
    fn new(data: &'a [u8], sizes: &'a [u8], scale: usize) -> Self {
        Self { data, sizes, scale, k: 0 }
    }
}

impl Read for Chunked<'_> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let want = if self.sizes.is_empty() {
            usize::MAX
        } else {
            (usize::from(self.sizes[self.k % self.sizes.len()]) + 1) * self.scale
        };
        self.k += 1;
        let n = want.min(buf.len()).min(self.data.len());
        buf[..n].copy_from_slice(&self.data[..n]);
        self.data = &self.data[n..];
        Ok(n)
    }
}

/// The longest record (bytes between line breaks outside quotes) and the
/// number of non-empty records, by the `csv` crate's rules: a quote opens
/// a field only as its first byte, `""` inside is an escaped quote, any of
/// `\r`, `\n` ends a record outside quotes, empty lines are skipped; a
/// UTF-8 byte-order mark that opens the stream is skipped when the first
/// read holds all of it (`first_read` bytes: csv-core strips it only
/// then).
fn model(stream: &[u8], first_read: usize) -> (usize, usize) {
    let stream = match stream.strip_prefix(b"\xEF\xBB\xBF") {
        Some(rest) if first_read >= 3 => rest,
        _ => stream,
    };
    #[derive(Clone, Copy, PartialEq)]
    enum S {
        FieldStart,
        Field,
        Quoted,
        QuoteInQuoted,
    }
    let (mut s, mut len, mut longest, mut records) = (S::FieldStart, 0usize, 0usize, 0usize);
    for &b in stream {
        if s == S::Quoted {
            if b == b'"' {
                s = S::QuoteInQuoted;
            }
            len += 1;
            continue;
        }
        if b == b'\n' || b == b'\r' {
            longest = longest.max(len);
            records += usize::from(len > 0);
            len = 0;
            s = S::FieldStart;
            continue;
        }
        len += 1;
        s = match (s, b) {
            (S::FieldStart | S::QuoteInQuoted, b'"') => S::Quoted,
            (_, b',') => S::FieldStart,
            _ => S::Field,
        };
    }
    longest = longest.max(len);
    records += usize::from(len > 0);
    (longest, records)
}

/// Every row of an encoder log (Debug text), then how it ended: `None` at
/// the end, or the error's message.
fn encoder_rows(input: impl Read) -> (Vec<String>, Option<String>) {
    let mut rows = Vec::new();
    let mut log = match EncoderCsv::from_reader(input, Path::new("fuzz.csv")) {
        Ok(log) => log,
        Err(e) => return (rows, Some(e.to_string())),
    };
    loop {
        match log.next_row() {
            Ok(Some(r)) => rows.push(format!("{r:?}")),
            Ok(None) => return (rows, None),
            Err(e) => return (rows, Some(e.to_string())),
        }
    }
}

fn truth(input: impl Read) -> Result<String, String> {
    Truth::from_reader(input, Path::new("fuzz.csv"))
        .map(|t| format!("{} poses, {:?}", t.len(), t.span()))
        .map_err(|e| e.to_string())
}

fuzz_target!(|data: &[u8]| {
    let [flags, count, rest @ ..] = data else { return };
    let count = usize::from(count & 15).min(rest.len());
    let (sizes, text) = rest.split_at(count);
    let amplified = flags & 1 == 1;
    let built;
    let stream: &[u8] = if amplified {
        let mut parts = text.splitn(3, |&b| b == 0);
        let (head, unit, tail) = (
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
            parts.next().unwrap_or_default(),
        );
        if unit.is_empty() {
            return;
        }
        let len = MAX_LINE - 4 + usize::from((flags >> 1) & 7);
        let mut v = Vec::with_capacity(head.len() + len + tail.len());
        v.extend_from_slice(head);
        v.extend(unit.iter().copied().cycle().take(len));
        v.extend_from_slice(tail);
        built = v;
        &built
    } else {
        text
    };
    // Big streams in big reads (1 KiB steps), small ones byte by byte.
    let scale = if amplified { 1021 } else { 1 };

    // The first read of a Chunked reader (io::copy and the CSV reader ask
    // for at least 8 KiB).
    let first_read = match sizes.first() {
        Some(&s) => ((usize::from(s) + 1) * scale).min(stream.len()),
        None => stream.len(),
    };
    // A byte-order mark cut by the first read is content to csv-core, not
    // skipped: the readers then differ with the read sizes by design.
    let bom_cut = stream.starts_with(b"\xEF\xBB\xBF") && first_read < 3;

    // The model agrees with the csv crate on the records...
    let (_, records) = model(stream, stream.len());
    let mut csv = csv::ReaderBuilder::new()
        .flexible(true)
        .has_headers(false)
        .from_reader(stream);
    let mut record = csv::ByteRecord::new();
    let mut seen = 0usize;
    while csv.read_byte_record(&mut record).expect("csv reads bytes") {
        seen += 1;
    }
    assert_eq!(seen, records, "the model's record count is not the csv crate's");
    // The bound as the cut reads see the stream (the mark skipped or not).
    let (longest, _) = model(stream, first_read);
    let too_long = longest > MAX_LINE;

    // ... and LineLimit refuses exactly the streams with a record over the bound.
    let copied = io::copy(&mut LineLimit::new(Chunked::new(stream, sizes, scale)), &mut io::sink());
    match (&copied, too_long) {
        (Ok(n), false) => assert_eq!(*n as usize, stream.len()),
        (Err(_), true) => {}
        (Ok(_), true) => panic!("LineLimit let a record of {longest} bytes through (at most {MAX_LINE})"),
        (Err(e), false) => panic!("LineLimit refused a stream whose longest record is {longest} bytes: {e}"),
    }

    if bom_cut {
        return;
    }
    // The readers: the same whatever the read sizes, refused when too long.
    let whole = encoder_rows(Chunked::new(stream, &[], 1));
    let cut = encoder_rows(Chunked::new(stream, sizes, scale));
    if too_long {
        assert!(whole.1.is_some() && cut.1.is_some(), "a record over the bound read to the end");
        let common = whole.0.len().min(cut.0.len());
        assert_eq!(whole.0[..common], cut.0[..common], "rows differ with the read sizes");
    } else {
        assert_eq!(whole, cut, "the encoder reader differs with the read sizes");
    }
    let (t_whole, t_cut) = (
        truth(Chunked::new(stream, &[], 1)),
        truth(Chunked::new(stream, sizes, scale)),
    );
    if too_long {
        assert!(t_whole.is_err() && t_cut.is_err(), "truth over the bound read: {t_whole:?} {t_cut:?}");
    } else {
        assert_eq!(t_whole, t_cut, "the truth reader differs with the read sizes");
    }
});
