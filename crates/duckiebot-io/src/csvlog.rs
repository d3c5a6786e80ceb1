//! The CSV formats the `duckiebot` command reads and writes.
//!
//! Encoder logs, told apart by their header (columns in any order; other
//! columns are ignored):
//! - `t,left,right`: cumulative tick counts of both wheels, one row per
//!   paired sample;
//! - `t,wheel,ticks`: one row per encoder message, `wheel` being `left` or
//!   `right`, `ticks` that wheel's cumulative count.
//!
//! Ground truth: `t,x,y[,theta]` (s, m, m, rad).
//!
//! Times are seconds; counts are integers. Every error names the file, the
//! line and the column.

use crate::error::InputError;
use duckiebot::{Pose2, Wheel};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Which encoder-log format a header announced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// `t,left,right`.
    Paired,
    /// `t,wheel,ticks`.
    Events,
}

/// One row of an encoder log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EncoderRow {
    /// Both wheels' cumulative counts at time `t` (s).
    Paired {
        /// s.
        t: f64,
        /// Left count, ticks.
        left: i64,
        /// Right count, ticks.
        right: i64,
    },
    /// One wheel's cumulative count at time `t` (s).
    Event {
        /// s.
        t: f64,
        /// Which wheel.
        wheel: Wheel,
        /// Count, ticks.
        ticks: i64,
    },
}

/// A streaming reader of an encoder log: one row in memory at a time.
pub struct EncoderCsv<R: Read> {
    reader: csv::Reader<R>,
    record: csv::ByteRecord,
    file: PathBuf,
    format: LogFormat,
    /// Column indices: t, then left/right or wheel/ticks.
    columns: [usize; 3],
    names: [&'static str; 3],
}

impl EncoderCsv<std::fs::File> {
    /// Opens `path` and reads its header.
    pub fn open(path: &Path) -> Result<Self, InputError> {
        Self::from_reader(crate::input::open(path)?, path)
    }
}

impl<R: Read> EncoderCsv<R> {
    /// Reads the header from `input`; `file` names it in errors.
    pub fn from_reader(input: R, file: &Path) -> Result<Self, InputError> {
        // Fields are trimmed as they are read (csv's own trimming copies
        // every record).
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .buffer_capacity(1 << 16)
            .from_reader(input);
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
                "empty file: expected a header 't,left,right' or 't,wheel,ticks'",
            ));
        }
        let find = |name: &str| header.iter().position(|h| h == name.as_bytes());
        let (format, names) = if find("left").is_some() && find("right").is_some() {
            (LogFormat::Paired, ["t", "left", "right"])
        } else if find("wheel").is_some() && find("ticks").is_some() {
            (LogFormat::Events, ["t", "wheel", "ticks"])
        } else {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                format!(
                    "unknown header '{}': expected 't,left,right' (paired counts) or 't,wheel,ticks' (encoder events)",
                    header.iter().map(lossy).collect::<Vec<_>>().join(",")
                ),
            ));
        };
        let mut columns = [0; 3];
        for (c, name) in columns.iter_mut().zip(names) {
            *c = find(name).ok_or_else(|| {
                InputError::at(
                    file,
                    Some(1),
                    None,
                    format!("the header has no column '{name}'"),
                )
            })?;
        }
        Ok(Self {
            reader,
            record: csv::ByteRecord::new(),
            file: file.to_owned(),
            format,
            columns,
            names,
        })
    }

    /// The format the header announced.
    pub fn format(&self) -> LogFormat {
        self.format
    }

    /// The file's name, for messages.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// The line of the row last read (1-based; the header is line 1).
    pub fn line(&self) -> u64 {
        self.record.position().map_or(0, |p| p.line())
    }

    /// The next row, `None` at the end of the file.
    #[inline]
    pub fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        if !self
            .reader
            .read_byte_record(&mut self.record)
            .map_err(|e| csv_error(&self.file, e))?
        {
            return Ok(None);
        }
        let t = self.float(0)?;
        Ok(Some(match self.format {
            LogFormat::Paired => EncoderRow::Paired {
                t,
                left: self.int(1)?,
                right: self.int(2)?,
            },
            LogFormat::Events => EncoderRow::Event {
                t,
                wheel: match self.field(1)? {
                    b"left" => Wheel::Left,
                    b"right" => Wheel::Right,
                    other => {
                        let other = String::from_utf8_lossy(other).into_owned();
                        return Err(
                            self.error(1, format!("expected 'left' or 'right', got '{other}'"))
                        );
                    }
                },
                ticks: self.int(2)?,
            },
        }))
    }

    #[inline]
    fn field(&self, k: usize) -> Result<&[u8], InputError> {
        self.record
            .get(self.columns[k])
            .map(<[u8]>::trim_ascii)
            .filter(|f| !f.is_empty())
            .ok_or_else(|| self.error(k, "missing value"))
    }

    fn float(&self, k: usize) -> Result<f64, InputError> {
        let field = self.field(k)?;
        parse_f64(field)
            .ok_or_else(|| self.error(k, format!("'{}' is not a finite number", lossy(field))))
    }

    #[inline]
    fn int(&self, k: usize) -> Result<i64, InputError> {
        let field = self.field(k)?;
        parse_i64(field).ok_or_else(|| {
            self.error(
                k,
                format!("'{}' is not a whole number of ticks", lossy(field)),
            )
        })
    }

    fn error(&self, k: usize, message: impl Into<String>) -> InputError {
        InputError::at(&self.file, Some(self.line()), Some(self.names[k]), message)
    }
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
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

fn csv_error(file: &Path, e: csv::Error) -> InputError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(io) => InputError::io(file, io),
        csv::ErrorKind::Utf8 { err, .. } => {
            InputError::at(file, line, None, format!("not UTF-8: {err}"))
        }
        other => InputError::at(file, line, None, format!("{other:?}")),
    }
}

/// Ground truth read whole: strictly time-ordered poses, heading optional.
#[derive(Debug, Clone)]
pub struct Truth {
    pub(crate) t: Vec<f64>,
    pub(crate) x: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) theta: Option<Vec<f64>>,
}

impl Truth {
    /// Reads `t,x,y[,theta]` from `path`.
    pub fn read(path: &Path) -> Result<Self, InputError> {
        Self::from_reader(crate::input::open(path)?, path)
    }

    /// Reads `t,x,y[,theta]` from `input`; `file` names it in errors.
    pub fn from_reader(input: impl Read, file: &Path) -> Result<Self, InputError> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(input);
        let header = reader.headers().map_err(|e| csv_error(file, e))?.clone();
        let find = |name: &str| header.iter().position(|h| h == name);
        let (Some(ct), Some(cx), Some(cy)) = (find("t"), find("x"), find("y")) else {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                format!(
                    "unknown header '{}': expected 't,x,y' or 't,x,y,theta'",
                    header.iter().collect::<Vec<_>>().join(",")
                ),
            ));
        };
        // Heading as `theta` (any wrapping), or as a unit quaternion
        // (qx, qy, qz, qw; qx, qy may be absent for a planar one).
        let ctheta = find("theta");
        let quaternion = match (find("qz"), find("qw")) {
            (Some(z), Some(w)) if ctheta.is_none() => Some((find("qx"), find("qy"), z, w)),
            _ => None,
        };
        // Or as a rotation vector (rx, ry, rz: axis times angle, rad).
        let rotation_vector = match find("rz") {
            Some(z) if ctheta.is_none() && quaternion.is_none() => {
                Some((find("rx"), find("ry"), z))
            }
            _ => None,
        };
        let mut truth = Truth {
            t: Vec::new(),
            x: Vec::new(),
            y: Vec::new(),
            theta: (ctheta.is_some() || quaternion.is_some() || rotation_vector.is_some())
                .then(Vec::new),
        };
        let mut record = csv::ByteRecord::new();
        while reader
            .read_byte_record(&mut record)
            .map_err(|e| csv_error(file, e))?
        {
            let line = record.position().map(|p| p.line());
            let get = |c: usize, name: &str| -> Result<f64, InputError> {
                let f = record.get(c).unwrap_or_default();
                parse_f64(f).ok_or_else(|| {
                    InputError::at(
                        file,
                        line,
                        Some(name),
                        format!("'{}' is not a finite number", lossy(f)),
                    )
                })
            };
            let t = get(ct, "t")?;
            if let Some(&last) = truth.t.last().filter(|&&last| t <= last) {
                return Err(InputError::at(
                    file,
                    line,
                    Some("t"),
                    format!("time {t} does not come after the previous row's {last}"),
                ));
            }
            truth.t.push(t);
            truth.x.push(get(cx, "x")?);
            truth.y.push(get(cy, "y")?);
            if let (Some(c), Some(th)) = (ctheta, truth.theta.as_mut()) {
                th.push(get(c, "theta")?);
            }
            if let (Some((qx, qy, qz, qw)), Some(th)) = (quaternion, truth.theta.as_mut()) {
                let (x, y) = (
                    qx.map_or(Ok(0.0), |c| get(c, "qx"))?,
                    qy.map_or(Ok(0.0), |c| get(c, "qy"))?,
                );
                let (z, w) = (get(qz, "qz")?, get(qw, "qw")?);
                // Yaw of the rotation (z up).
                th.push(duckiebot::yaw_from_quaternion(x, y, z, w));
            }
            if let (Some((rx, ry, rz)), Some(th)) = (rotation_vector, truth.theta.as_mut()) {
                let v = [
                    rx.map_or(Ok(0.0), |c| get(c, "rx"))?,
                    ry.map_or(Ok(0.0), |c| get(c, "ry"))?,
                    get(rz, "rz")?,
                ];
                let angle = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let (s, c) = (0.5 * angle).sin_cos();
                let k = if angle > 0.0 { s / angle } else { 0.5 };
                th.push(duckiebot::yaw_from_quaternion(
                    k * v[0],
                    k * v[1],
                    k * v[2],
                    c,
                ));
            }
        }
        if truth.t.is_empty() {
            return Err(InputError::at(
                file,
                None,
                None,
                "no rows: the truth file has a header only",
            ));
        }
        Ok(truth)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Never true: a [`Truth`] has at least one row.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The first row's pose (heading 0 when the file gives none).
    pub fn first_pose(&self) -> Pose2 {
        Pose2::new(
            self.x[0],
            self.y[0],
            self.theta.as_ref().map_or(0.0, |th| th[0]),
        )
    }

    /// Whether the file gave a heading.
    pub fn has_heading(&self) -> bool {
        self.theta.is_some()
    }

    /// The pose at time `t`, linearly interpolated between rows (heading
    /// along the shorter way round; 0 when the file gives none), or `None`
    /// outside the file's time span.
    pub fn pose_at(&self, t: f64) -> Option<Pose2> {
        let (first, last) = (*self.t.first()?, *self.t.last()?);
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
            (t - self.t[i]) / (self.t[j] - self.t[i])
        };
        let lerp = |v: &[f64]| v[i] + w * (v[j] - v[i]);
        let theta = self
            .theta
            .as_ref()
            .map_or(0.0, |th| th[i] + w * duckiebot::wrap_angle(th[j] - th[i]));
        Some(Pose2::new(lerp(&self.x), lerp(&self.y), theta))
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

/// Reads a commands file: `t,left,right` (read as `input` says) or
/// `t,v,omega` (a twist), each row held until the next (zero-order hold).
/// Times must increase strictly; every value must be there and finite.
pub fn read_commands(
    input: impl Read,
    file: &Path,
    kind: CommandInput,
) -> Result<Vec<(f64, duckiebot::Command)>, InputError> {
    use duckiebot::{Command, Twist2};
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(input);
    let mut header = reader
        .byte_headers()
        .map_err(|e| csv_error(file, e))?
        .clone();
    header.trim();
    let find = |name: &str| header.iter().position(|h| h == name.as_bytes());
    let (names, kind) = match (find("left"), find("right"), find("v"), find("omega")) {
        (Some(_), Some(_), _, _) if kind != CommandInput::Twist => (["t", "left", "right"], kind),
        (_, _, Some(_), Some(_)) => (["t", "v", "omega"], CommandInput::Twist),
        _ => {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                format!(
                    "unknown header '{}': expected 't,left,right' (with --input duty, voltage or wheel-speed) or 't,v,omega' (a twist)",
                    header.iter().map(lossy).collect::<Vec<_>>().join(",")
                ),
            ));
        }
    };
    let columns: Vec<usize> = names
        .iter()
        .map(|n| {
            find(n).ok_or_else(|| {
                InputError::at(
                    file,
                    Some(1),
                    None,
                    format!("the header has no column '{n}'"),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    let mut out: Vec<(f64, Command)> = Vec::new();
    let mut record = csv::ByteRecord::new();
    while reader
        .read_byte_record(&mut record)
        .map_err(|e| csv_error(file, e))?
    {
        let line = record.position().map(|p| p.line());
        let mut v = [0.0; 3];
        for (k, (&c, name)) in columns.iter().zip(names).enumerate() {
            let field = record.get(c).map(<[u8]>::trim_ascii).unwrap_or_default();
            if field.is_empty() {
                return Err(InputError::at(
                    file,
                    line,
                    Some(name),
                    "missing value (a gap in the commands)",
                ));
            }
            v[k] = parse_f64(field).ok_or_else(|| {
                InputError::at(
                    file,
                    line,
                    Some(name),
                    format!("'{}' is not a finite number", lossy(field)),
                )
            })?;
        }
        if let Some(&(last, _)) = out.last().filter(|(last, _)| v[0] <= *last) {
            return Err(InputError::at(
                file,
                line,
                Some("t"),
                format!(
                    "time {} does not come after the previous row's {last}",
                    v[0]
                ),
            ));
        }
        let command = match kind {
            CommandInput::Duty => Command::Duty(v[1], v[2]),
            CommandInput::Voltage => Command::Voltage(v[1], v[2]),
            CommandInput::WheelSpeed => Command::WheelSpeed(v[1], v[2]),
            CommandInput::Twist => Command::Twist(Twist2::new(v[1], v[2])),
        };
        out.push((v[0], command));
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
