//! The CSV formats the `duckiebot` command reads.
//!
//! Encoder logs, told apart by their header (columns in any order; other
//! columns are ignored):
//! - `t,left,right`: cumulative tick counts of both wheels, one row per
//!   paired sample;
//! - `t,wheel,ticks`: one row per encoder message, `wheel` being `left` or
//!   `right`, `ticks` that wheel's cumulative count;
//! - one wheel's messages, `t,ticks` or what `rostopic echo -p` writes
//!   (`%time,field.header.seq,field.header.stamp,…,field.data`): two such
//!   files, one per wheel, make a log.
//!
//! Ground truth: `t,x,y[,theta]` (s, m, m, rad), the heading also as a
//! quaternion (`qx,qy,qz,qw`) or a rotation vector (`rx,ry,rz`); or a
//! `rostopic echo -p` of a `geometry_msgs/PoseStamped`, `nav_msgs/Odometry`
//! or `duckietown_msgs/Pose2DStamped`. Commands: `t,left,right`, `t,v,omega`
//! or a `rostopic echo -p` of `WheelsCmdStamped`.
//!
//! Times are kept exact ([`crate::time`]): `t` in seconds (or another unit
//! by [`TimeUnit`]; values that plainly are not seconds are refused with
//! the unit they look like), rostopic's `field.header.stamp` and `%time`
//! in nanoseconds. Counts are integers. Every error names the file, the
//! line and the column, and quotes at most 80 characters of it.

use crate::error::InputError;
use crate::input::{LineLimit, quote};
use crate::time::{Stamp, TimeUnit, looks_like, median_step, parse_stamp};
use duckiebot::{Opt, Pose2, Remedy, Wheel};
use std::collections::VecDeque;
use std::io::Read;
use std::path::{Path, PathBuf};

pub use crate::input::MAX_POSITION;

/// Rows read ahead to judge the unit of the time column.
const LOOKAHEAD: usize = 64;

/// A CSV file with a trimmed header and a few rows read ahead: what every
/// reader here shares.
pub(crate) struct CsvTable<R: Read> {
    reader: csv::Reader<LineLimit<R>>,
    header: csv::ByteRecord,
    ahead: VecDeque<csv::ByteRecord>,
    /// The current row.
    record: csv::ByteRecord,
    file: PathBuf,
}

impl<R: Read> CsvTable<R> {
    /// Reads the header of `input`; `file` names it in errors. `expected`
    /// says what an empty file should have held.
    pub(crate) fn new(input: R, file: &Path, expected: &str) -> Result<Self, InputError> {
        // Fields are trimmed as they are read (csv's own trimming copies
        // every record).
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .buffer_capacity(1 << 16)
            .from_reader(LineLimit::new(input));
        let mut header = reader
            .byte_headers()
            .map_err(|e| csv_error(file, e))?
            .clone();
        header.trim();
        if header.is_empty() || header.iter().all(|h| h.is_empty()) {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                format!("empty file: expected a header {expected}"),
            ));
        }
        let first = header.get(0).unwrap_or_default();
        // Text in UTF-16 (or UTF-32), as some editors and Windows tools
        // save it: its byte-order mark, or the NUL bytes of its ASCII.
        if first.starts_with(b"\xff\xfe")
            || first.starts_with(b"\xfe\xff")
            || header.iter().any(|h| h.contains(&0))
        {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                "the text is UTF-16 or UTF-32 (a byte-order mark or NUL bytes in the header): save it as UTF-8",
            ));
        }
        if first.starts_with(b"#ROSBAG") || first.starts_with(b"\x89MCAP") {
            let what = if first.starts_with(b"#ROSBAG") {
                "a ROS bag"
            } else {
                "an MCAP file"
            };
            // A regular file reached here because the command reads CSV
            // only; anything else was a pipe, which a bag reader cannot
            // seek in.
            let regular = std::fs::metadata(file).is_ok_and(|m| m.is_file());
            return Err(InputError::at(
                file,
                None,
                None,
                if regular {
                    format!(
                        "is {what}, where a CSV file with a header {expected} was expected (`duckiebot logs export` writes a log's topics as CSV)"
                    )
                } else {
                    format!("is {what} read through a pipe: save it to a file (its reader seeks)")
                },
            ));
        }
        // A column named twice: which one is meant cannot be told.
        let names: Vec<&[u8]> = header.iter().filter(|h| !h.is_empty()).collect();
        if let Some(dup) = names
            .iter()
            .enumerate()
            .find_map(|(i, a)| names[i + 1..].contains(a).then_some(a))
        {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                format!("the column '{}' appears twice in the header", quote(dup)),
            ));
        }
        Ok(Self {
            reader,
            header,
            ahead: VecDeque::new(),
            record: csv::ByteRecord::new(),
            file: file.to_owned(),
        })
    }

    /// An error about the header (line 1).
    pub(crate) fn header_error(&self, message: impl Into<String>) -> InputError {
        InputError::at(&self.file, Some(1), None, message)
    }

    pub(crate) fn find(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name.as_bytes())
    }

    /// The first of `names` in the header.
    pub(crate) fn find_any(&self, names: &[&'static str]) -> Option<(usize, &'static str)> {
        names.iter().find_map(|n| self.find(n).map(|c| (c, *n)))
    }

    /// The header, quoted for a message.
    pub(crate) fn header_text(&self) -> String {
        let joined: Vec<&[u8]> = self.header.iter().collect();
        quote(&joined.join(&b","[..]))
    }

    pub(crate) fn file(&self) -> &Path {
        &self.file
    }

    /// Reads up to `n` rows ahead (without consuming them).
    fn fill(&mut self, n: usize) -> Result<(), InputError> {
        while self.ahead.len() < n {
            let mut r = csv::ByteRecord::new();
            if !self
                .reader
                .read_byte_record(&mut r)
                .map_err(|e| csv_error(&self.file, e))?
            {
                break;
            }
            self.ahead.push_back(r);
        }
        Ok(())
    }

    /// The next row into [`CsvTable::get`]; `false` at the end.
    #[inline]
    pub(crate) fn next(&mut self) -> Result<bool, InputError> {
        if let Some(r) = self.ahead.pop_front() {
            self.record = r;
            return Ok(true);
        }
        self.reader
            .read_byte_record(&mut self.record)
            .map_err(|e| csv_error(&self.file, e))
    }

    /// The line of the current row (1-based; the header is line 1).
    pub(crate) fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    /// Field `col` of the current row, trimmed (empty when absent).
    #[inline]
    pub(crate) fn get(&self, col: usize) -> &[u8] {
        self.record
            .get(col)
            .map(<[u8]>::trim_ascii)
            .unwrap_or_default()
    }

    /// An error at the current row, in column `field`.
    pub(crate) fn error(&self, field: &str, message: impl Into<String>) -> InputError {
        InputError::at(&self.file, Some(self.line()), Some(field), message)
    }

    /// Field `col` as a finite number.
    pub(crate) fn number(&self, col: usize, name: &str) -> Result<f64, InputError> {
        let f = self.get(col);
        if f.is_empty() {
            return Err(self.error(name, "missing value"));
        }
        parse_f64(f)
            .ok_or_else(|| self.error(name, format!("'{}' is not a finite number", quote(f))))
    }

    /// Field `col` as a position, m: finite and within 10⁹ m (beyond, not
    /// a place on Earth: the differences the errors need would round away).
    pub(crate) fn position(&self, col: usize, name: &str) -> Result<f64, InputError> {
        let v = self.number(col, name)?;
        if v.abs() > MAX_POSITION {
            return Err(self.error(
                name,
                format!("{v:e} m is not a position (at most {MAX_POSITION:e} m from the origin)"),
            ));
        }
        Ok(v)
    }

    /// Resolves how the time column reads: `t` in `unit` (judged from
    /// the first rows when [`TimeUnit::Auto`]; `steady` as in
    /// [`looks_like`]), or rostopic's nanosecond stamps.
    pub(crate) fn time_column(
        &mut self,
        unit: TimeUnit,
        steady: bool,
    ) -> Result<Option<TimeColumn>, InputError> {
        if let Some(col) = self.find("t") {
            let unit = match unit {
                TimeUnit::Auto => self.judge_unit(col, steady)?,
                u => {
                    if steady {
                        self.check_given_unit(col, u)?;
                    }
                    u
                }
            };
            return Ok(Some(TimeColumn {
                col,
                unit,
                name: "t",
                fallback: None,
            }));
        }
        let stamp = self.find("field.header.stamp");
        let receive = self.find("%time");
        Ok(match (stamp, receive) {
            (Some(col), fallback) => Some(TimeColumn {
                col,
                unit: TimeUnit::Ns,
                name: "field.header.stamp",
                fallback,
            }),
            (None, Some(col)) => Some(TimeColumn {
                col,
                unit: TimeUnit::Ns,
                name: "%time",
                fallback: None,
            }),
            (None, None) => None,
        })
    }

    /// The first rows' times as numbers (in the file's own unit).
    fn first_times(&mut self, col: usize) -> Result<Vec<f64>, InputError> {
        self.fill(LOOKAHEAD)?;
        Ok(self
            .ahead
            .iter()
            .filter_map(|r| r.get(col).and_then(|f| parse_f64(f.trim_ascii())))
            .collect())
    }

    /// Seconds, or the refusal naming the unit the first rows look like.
    fn judge_unit(&mut self, col: usize, steady: bool) -> Result<TimeUnit, InputError> {
        let times = self.first_times(col)?;
        let Some(&first) = times.first() else {
            return Ok(TimeUnit::S);
        };
        let step = median_step(&times);
        let u = match looks_like(first, step, steady) {
            TimeUnit::S | TimeUnit::Auto => return Ok(TimeUnit::S),
            u => u,
        };
        let seen = format!(
            "the first is {first:e}{}",
            step.map_or(String::new(), |m| format!(
                ", the median step between rows {m:e}"
            ))
        );
        Err(if parse_stamp(format!("{first}").as_bytes(), u).is_none() {
            InputError::at(
                &self.file,
                None,
                Some("t"),
                format!(
                    "these times are beyond any clock ({seen}; ±292 years in {} at most)",
                    u.words()
                ),
            )
        } else {
            InputError::at(
                    &self.file,
                    None,
                    Some("t"),
                    format!(
                        "these times look like {} rather than seconds ({seen}): to read them so, or as seconds anyway",
                        u.words(),
                    ),
                )
                .with_remedies(&[
                    Remedy::Set(Opt::TimeUnit, u.name()),
                    Remedy::Set(Opt::TimeUnit, "s"),
                ])
        })
    }

    /// Refuses a unit given by the user that makes a sensor log's steps
    /// shorter than a microsecond: those times are in a larger unit.
    fn check_given_unit(&mut self, col: usize, unit: TimeUnit) -> Result<(), InputError> {
        if matches!(unit, TimeUnit::S | TimeUnit::Auto) {
            return Ok(());
        }
        let times = self.first_times(col)?;
        let scale = match unit {
            TimeUnit::Ms => 1e-3,
            TimeUnit::Us => 1e-6,
            _ => 1e-9,
        };
        match median_step(&times).map(|m| m * scale) {
            Some(step) if step < 1e-6 => Err(InputError::at(
                &self.file,
                None,
                Some("t"),
                format!(
                    "read as {} the median step between rows is {step:e} s: these times look like seconds",
                    unit.words()
                ),
            )
            .with_remedies(&[Remedy::Drop(Opt::TimeUnit)])),
            _ => Ok(()),
        }
    }
}

/// Where a file's times are and how they read.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TimeColumn {
    col: usize,
    unit: TimeUnit,
    pub(crate) name: &'static str,
    /// rostopic's receive time, for header stamps left at zero.
    fallback: Option<usize>,
}

impl TimeColumn {
    /// The current row's stamp.
    #[inline]
    pub(crate) fn read<R: Read>(&self, table: &CsvTable<R>) -> Result<Stamp, InputError> {
        let f = table.get(self.col);
        if f.is_empty() {
            return Err(table.error(self.name, "missing value"));
        }
        let stamp = parse_stamp(f, self.unit).ok_or_else(|| {
            table.error(
                self.name,
                format!(
                    "'{}' is not a time in {} (a finite number within ±292 years)",
                    quote(f),
                    self.unit.words()
                ),
            )
        })?;
        if stamp.nanos() == 0
            && let Some(c) = self.fallback
        {
            // A header stamp never set: the recorder's receive time.
            return parse_stamp(table.get(c), TimeUnit::Ns)
                .ok_or_else(|| table.error("%time", "not a time in nanoseconds"));
        }
        Ok(stamp)
    }
}

/// Which encoder-log format a header announced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// `t,left,right`.
    Paired,
    /// `t,wheel,ticks`.
    Events,
    /// One wheel's messages (`t,ticks`, or rostopic's `field.data`): half
    /// a log, read with the other wheel's file.
    OneWheel,
}

/// One row of an encoder log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EncoderRow {
    /// Both wheels' cumulative counts at time `t`.
    Paired {
        /// Exact time.
        t: Stamp,
        /// Left count, ticks.
        left: i64,
        /// Right count, ticks.
        right: i64,
    },
    /// One wheel's cumulative count at time `t`.
    Event {
        /// Exact time.
        t: Stamp,
        /// Which wheel.
        wheel: Wheel,
        /// Count, ticks.
        ticks: i64,
    },
}

impl EncoderRow {
    /// The row's time.
    pub fn t(&self) -> Stamp {
        match *self {
            EncoderRow::Paired { t, .. } | EncoderRow::Event { t, .. } => t,
        }
    }
}

/// A streaming reader of an encoder log: a few rows in memory at a time.
pub struct EncoderCsv<R: Read> {
    table: CsvTable<R>,
    time: TimeColumn,
    format: LogFormat,
    /// Column indices after the time: left/right, wheel/ticks, or ticks.
    columns: [usize; 2],
    names: [&'static str; 2],
    /// The wheel of a one-wheel file.
    wheel: Wheel,
}

impl EncoderCsv<std::fs::File> {
    /// Opens `path` and reads its header; times in seconds unless they
    /// plainly are not.
    pub fn open(path: &Path) -> Result<Self, InputError> {
        Self::open_with(path, TimeUnit::Auto)
    }

    /// Opens `path` with times in `unit`.
    pub fn open_with(path: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        Self::with_unit(crate::input::open(path)?, path, unit)
    }
}

const ENCODER_HEADERS: &str = "'t,left,right' (paired counts), 't,wheel,ticks' (encoder events) or one wheel's 't,ticks' / rostopic echo -p";

impl<R: Read> EncoderCsv<R> {
    /// Reads the header from `input`; `file` names it in errors.
    pub fn from_reader(input: R, file: &Path) -> Result<Self, InputError> {
        Self::with_unit(input, file, TimeUnit::Auto)
    }

    /// Reads the header from `input`, with times in `unit`.
    pub fn with_unit(input: R, file: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        let mut table = CsvTable::new(input, file, ENCODER_HEADERS)?;
        let (format, names) = if table.find("left").is_some() && table.find("right").is_some() {
            (LogFormat::Paired, ["left", "right"])
        } else if table.find("wheel").is_some() && table.find("ticks").is_some() {
            (LogFormat::Events, ["wheel", "ticks"])
        } else if let Some((_, name)) = table.find_any(&["ticks", "field.data", "field.count"]) {
            (LogFormat::OneWheel, [name, name])
        } else {
            return Err(table.header_error(format!(
                "unknown header '{}': expected {ENCODER_HEADERS}",
                table.header_text()
            )));
        };
        let Some(time) = table.time_column(unit, true)? else {
            return Err(table.header_error(
                "the header has no column 't' (or rostopic's 'field.header.stamp' or '%time')",
            ));
        };
        let mut columns = [0; 2];
        for (c, name) in columns.iter_mut().zip(names) {
            *c = table.find(name).expect("found above");
        }
        Ok(Self {
            table,
            time,
            format,
            columns,
            names,
            wheel: Wheel::Left,
        })
    }

    /// Refuses one wheel's file read alone.
    pub fn whole_log(self) -> Result<Self, InputError> {
        if self.format == LogFormat::OneWheel {
            return Err(InputError::at(
                self.file(),
                Some(1),
                None,
                "one wheel's messages only: give the left wheel's file and then the right wheel's",
            ));
        }
        Ok(self)
    }

    /// Reads a one-wheel file as `wheel`'s messages.
    pub fn for_wheel(mut self, wheel: Wheel) -> Self {
        self.wheel = wheel;
        self
    }

    /// The format the header announced.
    pub fn format(&self) -> LogFormat {
        self.format
    }

    /// The file's name, for messages.
    pub fn file(&self) -> &Path {
        self.table.file()
    }

    /// The line of the row last read (1-based; the header is line 1).
    pub fn line(&self) -> u64 {
        self.table.line()
    }

    /// The next row, `None` at the end of the file. Rows of a one-wheel
    /// file are events of the wheel given by [`EncoderCsv::for_wheel`].
    #[inline]
    pub fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        if !self.table.next()? {
            return Ok(None);
        }
        let t = self.time.read(&self.table)?;
        Ok(Some(match self.format {
            LogFormat::Paired => EncoderRow::Paired {
                t,
                left: self.int(0)?,
                right: self.int(1)?,
            },
            LogFormat::Events => EncoderRow::Event {
                t,
                wheel: match self.table.get(self.columns[0]) {
                    b"left" => Wheel::Left,
                    b"right" => Wheel::Right,
                    b"" => return Err(self.table.error("wheel", "missing value")),
                    other => {
                        return Err(self.table.error(
                            "wheel",
                            format!("expected 'left' or 'right', got '{}'", quote(other)),
                        ));
                    }
                },
                ticks: self.int(1)?,
            },
            LogFormat::OneWheel => EncoderRow::Event {
                t,
                wheel: self.wheel,
                ticks: self.int(1)?,
            },
        }))
    }

    #[inline]
    fn int(&self, k: usize) -> Result<i64, InputError> {
        let field = self.table.get(self.columns[k]);
        if field.is_empty() {
            return Err(self.table.error(self.names[k], "missing value"));
        }
        parse_i64(field).ok_or_else(|| {
            self.table.error(
                self.names[k],
                format!("'{}' is not a whole number of ticks", quote(field)),
            )
        })
    }
}

/// An `i64` from ASCII decimal digits with an optional sign, or `None`
/// (empty, another character, or overflow). Written out because it is the
/// hot path of every log and std's `str::parse` needs a UTF-8 check first.
#[inline]
pub fn parse_i64(field: &[u8]) -> Option<i64> {
    let (negative, digits) = match field.split_first()? {
        (b'-', rest) => (true, rest),
        (b'+', rest) => (false, rest),
        _ => (false, field),
    };
    if digits.is_empty() {
        return None;
    }
    // Accumulate negatively so that i64::MIN fits.
    let mut v: i64 = 0;
    for &c in digits {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            return None;
        }
        v = v.checked_mul(10)?.checked_sub(i64::from(d))?;
    }
    if negative { Some(v) } else { v.checked_neg() }
}

/// A finite f64 from ASCII, or `None` (NaN and infinities are refused).
#[inline]
pub fn parse_f64(field: &[u8]) -> Option<f64> {
    std::str::from_utf8(field)
        .ok()?
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

pub(crate) fn csv_error(file: &Path, e: csv::Error) -> InputError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::InvalidData => {
            InputError::at(file, line, None, io.to_string())
        }
        csv::ErrorKind::Io(io) => InputError::io(file, io),
        csv::ErrorKind::Utf8 { err, .. } => {
            InputError::at(file, line, None, format!("not UTF-8: {err}"))
        }
        other => InputError::at(file, line, None, quote(format!("{other:?}").as_bytes())),
    }
}

/// Ground truth read whole: strictly time-ordered poses, heading optional.
#[derive(Debug, Clone)]
pub struct Truth {
    /// Where it was read from (a file, a topic's log, `-` for arrays), for
    /// messages about the whole truth.
    pub(crate) file: PathBuf,
    /// The rows' stamps, exact.
    pub(crate) t: Vec<Stamp>,
    /// The poses, their times in seconds from the first stamp: the
    /// model's one trajectory type ([`duckiebot::truth::Trajectory`]).
    pub(crate) poses: duckiebot::truth::Trajectory,
}

/// A truth's columns as read, before they become a [`Truth`].
struct Columns {
    t: Vec<Stamp>,
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Option<Vec<f64>>,
}

/// Why [`Columns::push`] refused a row.
enum BadRow {
    /// Earlier than the last row's stamp (given), or the last's with another
    /// pose.
    Time(Stamp),
    /// Not a position (the field, the value): not finite or beyond
    /// [`MAX_POSITION`].
    Position(&'static str, f64),
    /// Not a heading: not finite, or beyond 10⁶ rad (an unwrapped heading
    /// turns at most a few thousand times in a log; beyond, its sine is
    /// rounding).
    Heading(f64),
}

impl BadRow {
    /// The field at fault and why, for a message.
    fn explain(&self, t: Stamp) -> (&'static str, String) {
        match *self {
            BadRow::Time(last) if t < last => (
                "t",
                format!("time {t} does not come after the previous row's {last}"),
            ),
            BadRow::Time(_) => (
                "t",
                format!("time {t} is the previous row's, with another pose"),
            ),
            BadRow::Position(field, v) => (
                field,
                format!(
                    "{v:e} m is not a position (finite, at most {MAX_POSITION:e} m from the origin)"
                ),
            ),
            BadRow::Heading(th) => (
                "theta",
                format!("{th:e} rad is not a heading (finite, at most 1e6 rad unwrapped)"),
            ),
        }
    }
}

impl Columns {
    /// Adds a row. A repeat of the last (its stamp and its pose: a message
    /// recorded twice) is left out (`false`); a stamp earlier than the
    /// last, or the last's with another pose, a position or a heading that
    /// is none, are refused. The one rule of a truth's rows, from a file,
    /// arrays or a topic.
    fn push(&mut self, t: Stamp, x: f64, y: f64, theta: Option<f64>) -> Result<bool, BadRow> {
        for (field, v) in [("x", x), ("y", y)] {
            if !(v.is_finite() && v.abs() <= MAX_POSITION) {
                return Err(BadRow::Position(field, v));
            }
        }
        if let Some(th) = theta
            && !(th.is_finite() && th.abs() <= 1e6)
        {
            return Err(BadRow::Heading(th));
        }
        if let Some(&last) = self.t.last() {
            let repeat = t == last
                && self.x.last() == Some(&x)
                && self.y.last() == Some(&y)
                && self.theta.as_ref().map(|th| th.last().copied()) == theta.map(Some);
            if repeat {
                return Ok(false);
            }
            if t <= last {
                return Err(BadRow::Time(last));
            }
        }
        self.t.push(t);
        self.x.push(x);
        self.y.push(y);
        if let (Some(th), Some(v)) = (self.theta.as_mut(), theta) {
            th.push(v);
        }
        Ok(true)
    }
}

impl Columns {
    /// The truth of these rows, read from `file`.
    fn into_truth(self, file: &Path) -> Truth {
        let c = self;
        let first = c.t.first().copied().unwrap_or_default();
        let seconds = c.t.iter().map(|t| t.seconds_since(first)).collect();
        Truth {
            file: file.to_owned(),
            t: c.t,
            poses: duckiebot::truth::Trajectory {
                t: seconds,
                x: c.x,
                y: c.y,
                theta: c.theta,
            },
        }
    }
}

/// A truth's columns: times, x, y and the headings when it has them.
pub type TruthColumns<'a> = (&'a [Stamp], &'a [f64], &'a [f64], Option<&'a [f64]>);

/// Column names of the truth, plain and as `rostopic echo -p` writes them
/// for PoseStamped, Odometry and Pose2DStamped.
const X: [&str; 4] = [
    "x",
    "field.pose.position.x",
    "field.pose.pose.position.x",
    "field.x",
];
const Y: [&str; 4] = [
    "y",
    "field.pose.position.y",
    "field.pose.pose.position.y",
    "field.y",
];
const THETA: [&str; 2] = ["theta", "field.theta"];
const QUATERNION: [[&str; 4]; 3] = [
    ["qx", "qy", "qz", "qw"],
    [
        "field.pose.orientation.x",
        "field.pose.orientation.y",
        "field.pose.orientation.z",
        "field.pose.orientation.w",
    ],
    [
        "field.pose.pose.orientation.x",
        "field.pose.pose.orientation.y",
        "field.pose.pose.orientation.z",
        "field.pose.pose.orientation.w",
    ],
];

/// How a truth file gives the heading.
#[derive(Debug, Clone, Copy)]
enum Heading {
    None,
    Theta(usize),
    /// Columns x, y (absent for a planar quaternion), z, w.
    Quaternion([Option<usize>; 4], [&'static str; 4]),
    /// A rotation vector rx, ry, rz (axis times angle, rad).
    RotationVector([Option<usize>; 3]),
}

impl Heading {
    /// The column a heading refused is named by.
    fn name(&self) -> &'static str {
        match self {
            Heading::Quaternion(_, names) => names[3],
            Heading::RotationVector(_) => "rz",
            _ => "theta",
        }
    }
}

impl Truth {
    /// Reads `path` (times in seconds unless they plainly are not).
    pub fn read(path: &Path) -> Result<Self, InputError> {
        Self::read_with(path, TimeUnit::Auto)
    }

    /// Reads `path` with times in `unit`.
    pub fn read_with(path: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        Self::with_unit(crate::input::open(path)?, path, unit)
    }

    /// Reads `input`; `file` names it in errors.
    pub fn from_reader(input: impl Read, file: &Path) -> Result<Self, InputError> {
        Self::with_unit(input, file, TimeUnit::Auto)
    }

    /// Reads `input` with times in `unit`.
    pub fn with_unit(input: impl Read, file: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        let mut table = CsvTable::new(input, file, "'t,x,y' or 't,x,y,theta'")?;
        let (time, Some((cx, _)), Some((cy, _))) = (
            table.time_column(unit, true)?,
            table.find_any(&X),
            table.find_any(&Y),
        ) else {
            return Err(table.header_error(
                format!(
                    "unknown header '{}': expected 't,x,y' or 't,x,y,theta' (or qx,qy,qz,qw; or a rostopic echo -p of a pose)",
                    table.header_text()
                ),
            ));
        };
        let Some(time) = time else {
            return Err(table.header_error("the header has no column 't'"));
        };
        let heading = if let Some((c, _)) = table.find_any(&THETA) {
            Heading::Theta(c)
        } else if let Some(names) = QUATERNION
            .iter()
            .find(|n| table.find(n[2]).is_some() && table.find(n[3]).is_some())
        {
            Heading::Quaternion(names.map(|n| table.find(n)), *names)
        } else if table.find("rz").is_some() {
            Heading::RotationVector(["rx", "ry", "rz"].map(|n| table.find(n)))
        } else {
            Heading::None
        };
        let mut truth = Columns {
            t: Vec::new(),
            x: Vec::new(),
            y: Vec::new(),
            theta: (!matches!(heading, Heading::None)).then(Vec::new),
        };
        while table.next()? {
            let t = time.read(&table)?;
            if let Some(&last) = truth.t.last().filter(|&&last| t < last) {
                return Err(table.error(
                    time.name,
                    format!("time {t} does not come after the previous row's {last}"),
                ));
            }
            let (x, y) = (table.position(cx, "x")?, table.position(cy, "y")?);
            let optional =
                |c: Option<usize>, name: &str| c.map_or(Ok(0.0), |c| table.number(c, name));
            let theta = match heading {
                Heading::None => None,
                Heading::Theta(c) => Some(table.number(c, "theta")?),
                Heading::Quaternion(cols, names) => Some({
                    let q = [
                        optional(cols[0], names[0])?,
                        optional(cols[1], names[1])?,
                        optional(cols[2], names[2])?,
                        optional(cols[3], names[3])?,
                    ];
                    duckiebot::yaw_of_quaternion(q[0], q[1], q[2], q[3]).ok_or_else(|| {
                        table.error(
                            names[3],
                            "a zero or non-finite quaternion is no rotation: the orientation is missing",
                        )
                    })?
                }),
                Heading::RotationVector(cols) => Some({
                    let v = [
                        optional(cols[0], "rx")?,
                        optional(cols[1], "ry")?,
                        optional(cols[2], "rz")?,
                    ];
                    let angle = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    let (s, c) = (0.5 * angle).sin_cos();
                    let k = if angle > 0.0 { s / angle } else { 0.5 };
                    duckiebot::yaw_from_quaternion(k * v[0], k * v[1], k * v[2], c)
                }),
            };
            truth.push(t, x, y, theta).map_err(|bad| {
                let (field, why) = bad.explain(t);
                let field = match field {
                    "t" => time.name,
                    "theta" => heading.name(),
                    other => other,
                };
                table.error(field, why)
            })?;
        }
        if truth.t.is_empty() {
            return Err(InputError::at(
                file,
                None,
                None,
                "no rows: the truth file has a header only",
            ));
        }
        Ok(truth.into_truth(file))
    }

    /// From columns (the Python package's arrays): times increasing (a
    /// row repeating the one before left out), positions finite, headings
    /// (when given) finite and within ±10⁶ rad, as a file's rows must be;
    /// `file` names them in errors, each row by its index.
    pub fn from_columns(
        file: &Path,
        t: Vec<Stamp>,
        x: Vec<f64>,
        y: Vec<f64>,
        theta: Option<Vec<f64>>,
    ) -> Result<Self, InputError> {
        let at =
            |i: usize, field: &str, m: String| InputError::at(file, Some(i as u64), Some(field), m);
        if t.is_empty() {
            return Err(InputError::at(
                file,
                None,
                None,
                "no rows: the truth is empty",
            ));
        }
        if x.len() != t.len()
            || y.len() != t.len()
            || theta.as_ref().is_some_and(|h| h.len() != t.len())
        {
            return Err(InputError::at(
                file,
                None,
                None,
                "t, x, y (and theta) differ in length",
            ));
        }
        let mut rows = Columns {
            t: Vec::with_capacity(t.len()),
            x: Vec::with_capacity(t.len()),
            y: Vec::with_capacity(t.len()),
            theta: theta.as_ref().map(|_| Vec::with_capacity(t.len())),
        };
        for i in 0..t.len() {
            let heading = theta.as_ref().map(|h| h[i]);
            rows.push(t[i], x[i], y[i], heading).map_err(|bad| {
                let (field, why) = bad.explain(t[i]);
                at(i, field, why)
            })?;
        }
        Ok(rows.into_truth(file))
    }

    /// From poses already decoded (a bag's or an MCAP file's pose topic,
    /// `file`), in time order, by the rule of a file's rows (a message
    /// recorded twice left out, two poses at one stamp refused, naming the
    /// message); `None` if there are none.
    pub fn from_poses(
        file: &Path,
        poses: impl IntoIterator<Item = (Stamp, Pose2)>,
    ) -> Result<Option<Self>, InputError> {
        let mut c = Columns {
            t: Vec::new(),
            x: Vec::new(),
            y: Vec::new(),
            theta: Some(Vec::new()),
        };
        for (k, (t, p)) in poses.into_iter().enumerate() {
            c.push(t, p.x, p.y, Some(p.theta)).map_err(|bad| {
                let (field, why) = match bad {
                    BadRow::Time(last) => (
                        "t",
                        format!(
                            "two poses at the stamp {last} (the pose topic repeats a stamp with another pose)"
                        ),
                    ),
                    other => other.explain(t),
                };
                InputError::at(file, Some(k as u64 + 1), Some(field), why)
            })?;
        }
        Ok((!c.t.is_empty()).then(|| c.into_truth(file)))
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// The rows, column by column: times, x, y and (when the log has them)
    /// headings.
    pub fn columns(&self) -> TruthColumns<'_> {
        let p = &self.poses;
        (&self.t, &p.x, &p.y, p.theta.as_deref())
    }

    /// The truth on a clock `offset` s behind its own (the encoders' clock,
    /// when the truth's runs `offset` s ahead of it): every time moved by
    /// −`offset` (rounded to the nanosecond, saturating).
    pub fn shifted(&self, offset: f64) -> Self {
        let by = Stamp::default().plus_seconds(offset).nanos();
        Self {
            t: self
                .t
                .iter()
                .map(|s| Stamp::from_nanos(s.nanos().saturating_sub(by)))
                .collect(),
            ..self.clone()
        }
    }

    /// Never true: a [`Truth`] has at least one row.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The first and last time.
    pub fn span(&self) -> (Stamp, Stamp) {
        (self.t[0], self.t[self.t.len() - 1])
    }

    /// The first row's pose (heading 0 when the file gives none).
    pub fn first_pose(&self) -> Pose2 {
        self.poses.pose_between(0, 0, 0.0)
    }

    /// The stamps of its samples, in order.
    pub fn stamps(&self) -> &[Stamp] {
        &self.t
    }

    /// Whether the file gave a heading.
    pub fn has_heading(&self) -> bool {
        self.poses.theta.is_some()
    }

    /// The pose at time `t`, linearly interpolated between rows (heading
    /// along the shorter way round; 0 when the file gives none), or `None`
    /// outside the file's time span.
    pub fn pose_at(&self, t: Stamp) -> Option<Pose2> {
        let (first, last) = self.span();
        if !(first..=last).contains(&t) {
            return None;
        }
        let i = self
            .t
            .partition_point(|&ti| ti <= t)
            .saturating_sub(1)
            .min(self.t.len() - 1);
        let j = (i + 1).min(self.t.len() - 1);
        let w = if j == i {
            0.0
        } else {
            t.seconds_since(self.t[i]) / self.t[j].seconds_since(self.t[i])
        };
        Some(self.poses.pose_between(i, j, w))
    }
}

/// How the columns of a `t,left,right` commands file are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandInput {
    /// Duty cycles in [−1, 1].
    Duty,
    /// Motor voltages, V.
    Voltage,
    /// Wheel speeds, rad/s.
    WheelSpeed,
    /// `t,v,omega`: a twist for Duckietown's kinematics node.
    Twist,
}

/// Every [`CommandInput`].
pub const COMMAND_INPUTS: [CommandInput; 4] = [
    CommandInput::Duty,
    CommandInput::Voltage,
    CommandInput::WheelSpeed,
    CommandInput::Twist,
];

duckiebot::choice!(CommandInput, "command input", COMMAND_INPUTS, [
    Duty => "duty",
    Voltage => "voltage",
    WheelSpeed => "wheel-speed",
    Twist => "twist",
]);

/// Reads a commands file: `t,left,right` (read as `input` says),
/// `t,v,omega` (a twist), or rostopic's `field.vel_left,field.vel_right`
/// (duty cycles), each row held until the next (zero-order hold). Times
/// must increase strictly; every value must be there and finite.
pub fn read_commands(
    input: impl Read,
    file: &Path,
    kind: CommandInput,
    unit: TimeUnit,
) -> Result<Vec<(Stamp, duckiebot::Command)>, InputError> {
    use duckiebot::{Command, Twist2};
    let mut table = CsvTable::new(input, file, "'t,left,right' or 't,v,omega'")?;
    let pair = |a: &str, b: &str| table.find(a).zip(table.find(b));
    if kind == CommandInput::Twist
        && pair("v", "omega").is_none()
        && pair("left", "right").is_some()
    {
        return Err(table
            .header_error(
                "a twist is read from 't,v,omega', and this file has 't,left,right' (duty cycles, voltages or wheel speeds)",
            )
            .with_remedies(&[Remedy::Check(Opt::Input)]));
    }
    let (columns, names, kind) = match (
        pair("left", "right"),
        pair("v", "omega"),
        pair("field.vel_left", "field.vel_right"),
    ) {
        (Some(c), _, _) if kind != CommandInput::Twist => (c, ["left", "right"], kind),
        (_, Some(c), _) => (c, ["v", "omega"], CommandInput::Twist),
        (_, _, Some(c)) => (c, ["field.vel_left", "field.vel_right"], CommandInput::Duty),
        _ => {
            return Err(table.header_error(
                format!(
                    "unknown header '{}': expected 't,left,right' (duty cycles, voltages or wheel speeds) or 't,v,omega' (a twist)",
                    table.header_text()
                ),
            ));
        }
    };
    let Some(time) = table.time_column(unit, false)? else {
        return Err(table.header_error("the header has no column 't'"));
    };
    let mut out: Vec<(Stamp, Command)> = Vec::new();
    while table.next()? {
        let t = time.read(&table)?;
        if let Some(&(last, _)) = out.last().filter(|(last, _)| t <= *last) {
            return Err(table.error(
                time.name,
                format!("time {t} does not come after the previous row's {last}"),
            ));
        }
        let (a, b) = (
            table.number(columns.0, names[0])?,
            table.number(columns.1, names[1])?,
        );
        let command = match kind {
            CommandInput::Duty => Command::Duty(a, b),
            CommandInput::Voltage => Command::Voltage(a, b),
            CommandInput::WheelSpeed => Command::WheelSpeed(a, b),
            CommandInput::Twist => Command::Twist(Twist2::new(a, b)),
        };
        out.push((t, command));
    }
    if out.is_empty() {
        return Err(InputError::at(
            file,
            None,
            None,
            "no rows: the commands file has a header only",
        ));
    }
    Ok(out)
}
