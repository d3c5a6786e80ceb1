//! The inputs of `duckiebot calibrate`: encoder logs as wheel angles, ground
//! truth as a track, UMBmark return errors, motor step logs.

use crate::csvlog::{CsvTable, EncoderRow, LogFormat, Truth};
use crate::error::InputError;
use crate::input::quote;
use crate::pipeline::EncoderSource;
use crate::time::{Stamp, TimeUnit};
use duckiebot::calibration::{WheelAngles, umbmark::ReturnError};
use duckiebot::truth::Trajectory;
use duckiebot::{OdometryError, RobotParams};
use std::io::Read;
use std::path::Path;

/// The longest log a calibration reads, s
/// ([`duckiebot::calibration::least_squares::MAX_SPAN`]).
pub const MAX_SPAN: f64 = duckiebot::calibration::least_squares::MAX_SPAN;

/// An encoder log (any format: CSV, a bag's or MCAP file's messages, two
/// one-wheel files) as both wheels' angles at common instants, in seconds
/// from the log's first stamp, which is returned with them. Errors name
/// the file, line and field; a log longer than [`MAX_SPAN`] is refused
/// at its first row beyond.
pub fn read_wheel_angles(
    log: &mut impl EncoderSource,
    params: &RobotParams,
) -> Result<(WheelAngles, Stamp), InputError> {
    // Each row's file (by index: one or two files) and line, for errors.
    let (mut rows, mut lines, mut files) =
        (Vec::new(), Vec::new(), Vec::<std::path::PathBuf>::new());
    let format = log.format();
    let mut first = None;
    while let Some(row) = log.next_row()? {
        crate::pipeline::check_row(log, &row)?;
        // Bounded as it is read: a log longer than a calibration takes is
        // refused at the row that makes it so, not once it is all loaded.
        let t0 = *first.get_or_insert(row.t());
        if row.t().seconds_since(t0) > MAX_SPAN {
            return Err(InputError::at(
                log.file(),
                Some(log.line()),
                Some("t"),
                format!(
                    "the log runs on past {MAX_SPAN:.0} s, more than one calibration takes (cut it into parts)"
                ),
            )
            .with_kind(crate::error::ErrorKind::TooLarge {
                len: row.t().seconds_since(t0) as u64,
                limit: MAX_SPAN as u64,
            }));
        }
        rows.push(row);
        let k = match files.iter().position(|f| f == log.file()) {
            Some(k) => k,
            None => {
                files.push(log.file().to_owned());
                files.len() - 1
            }
        };
        lines.push((k, log.line()));
    }
    let Some(origin) = rows.first().map(EncoderRow::t) else {
        return Err(InputError::at(
            log.file(),
            None,
            None,
            "no rows: the log has a header only",
        ));
    };
    let refused = |(i, e): (usize, OdometryError)| {
        let (k, line) = lines[i];
        crate::pipeline::refused(&files[k], line, format, e)
    };
    let secs = |t: Stamp| t.seconds_since(origin);
    let angles = match format {
        LogFormat::Paired => WheelAngles::from_paired(
            params,
            rows.iter().filter_map(|r| match *r {
                EncoderRow::Paired { t, left, right } => Some((secs(t), left, right)),
                EncoderRow::Event { .. } => None, // not in a paired log: check_row
            }),
        ),
        LogFormat::Events | LogFormat::OneWheel => WheelAngles::from_events(
            params,
            rows.iter().filter_map(|r| match *r {
                EncoderRow::Event { t, wheel, ticks } => Some((secs(t), wheel, ticks)),
                EncoderRow::Paired { .. } => None, // not in an event log: check_row
            }),
        ),
    }
    .map_err(refused)?;
    Ok((angles, origin))
}

/// A truth's clock against the encoders' (MODEL.md §9.2), as every
/// comparison with a truth puts it (`odometry --truth`, `report`): the
/// offset given, or found by cross-correlating the wheels' speeds with the
/// truth's ([`duckiebot::calibration::least_squares::correlate_offset`])
/// within ±max, or why it was not found (then the truth is
/// compared as stamped). Serialized as `{value, given}` or `{error}`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum ClockOffset {
    /// Found or given: the truth's clock less the encoders', s.
    Found {
        /// s.
        value: f64,
        /// Given rather than found.
        given: bool,
    },
    /// Not found.
    Failed {
        /// Why.
        error: String,
    },
}

impl ClockOffset {
    /// The offset to move the truth by: 0 when it was not found.
    pub fn value(&self) -> f64 {
        match self {
            Self::Found { value, .. } => *value,
            Self::Failed { .. } => 0.0,
        }
    }
}

impl ClockOffset {
    /// What a comparison says of the clocks, the offset's option spelled by
    /// `naming`: e.g. "its clock 0.900 s ahead of the encoders' (found from
    /// the speeds; --time-offset sets it)".
    pub fn said(&self, naming: &dyn duckiebot::Naming) -> String {
        let side = |v: f64| if v < 0.0 { "behind" } else { "ahead of" };
        let option = naming.name(duckiebot::Opt::TimeOffset);
        match self {
            Self::Found { value, given: true } => format!(
                "its clock {:.3} s {} the encoders' (given with {option})",
                value.abs(),
                side(*value)
            ),
            Self::Found {
                value,
                given: false,
            } => format!(
                "its clock {:.3} s {} the encoders' (found from the speeds; {option} sets it)",
                value.abs(),
                side(*value)
            ),
            Self::Failed { error } => {
                format!("its clock offset not found, so compared as stamped: {error}")
            }
        }
    }
}

/// [`Truth::clock_offset`] of `log`, read whole for it (a log too long
/// for the search is an offset not found, not an error).
pub fn truth_clock_offset(
    log: &mut impl EncoderSource,
    truth: &Truth,
    params: &RobotParams,
    max: f64,
) -> Result<Result<f64, duckiebot::calibration::CalibrationError>, InputError> {
    match read_wheel_angles(log, params) {
        Ok((angles, origin)) => Ok(truth.clock_offset(params, &angles, origin, None, max)),
        Err(e) if matches!(e.kind(), Some(crate::error::ErrorKind::TooLarge { .. })) => {
            Ok(Err(duckiebot::calibration::CalibrationError::TooMuchWork {
                why: e.to_string(),
                remedies: Vec::new(),
            }))
        }
        Err(e) => Err(e),
    }
}

impl Truth {
    /// This truth's clock less the encoders' (s): `given`, or found by
    /// cross-correlating the speeds of `angles` (from `origin`, the encoder
    /// log's first stamp) with the truth's within ±`max` s. The one rule of
    /// every comparison with a truth; see [`ClockOffset`].
    pub fn clock_offset(
        &self,
        params: &RobotParams,
        angles: &WheelAngles,
        origin: Stamp,
        given: Option<f64>,
        max: f64,
    ) -> Result<f64, duckiebot::calibration::CalibrationError> {
        match given {
            Some(o) => Ok(o),
            None => duckiebot::calibration::least_squares::correlate_offset(
                angles,
                &self.track(origin),
                params,
                max,
            )
            .map_err(|e| e.naming_truth(&self.file.display().to_string())),
        }
    }

    /// The model crate's view of this truth, times in seconds from
    /// `origin` (the encoder log's first stamp: one time base for both).
    pub fn track(&self, origin: Stamp) -> Trajectory {
        Trajectory {
            t: self.t.iter().map(|t| t.seconds_since(origin)).collect(),
            ..self.poses.clone()
        }
    }

    /// Least squares ([`duckiebot::calibration::least_squares::calibrate`])
    /// against this truth, times from `origin` (the encoder log's first
    /// stamp); a truth at fault is named by its file.
    pub fn least_squares(
        &self,
        nominal: &duckiebot::RobotParams,
        angles: &WheelAngles,
        origin: Stamp,
        opt: &duckiebot::calibration::least_squares::Options,
    ) -> Result<duckiebot::calibration::Calibration, duckiebot::calibration::CalibrationError> {
        duckiebot::calibration::least_squares::calibrate(nominal, angles, &self.track(origin), opt)
            .map_err(|e| e.naming_truth(&self.file.display().to_string()))
    }
}

/// UMBmark return errors: header `direction,x,y`, `direction` `cw` or
/// `ccw`, x and y in metres (MODEL.md §9's convention).
pub fn read_return_errors(input: impl Read, file: &Path) -> Result<Vec<ReturnError>, InputError> {
    let mut table = CsvTable::new(input, file, "'direction,x,y'")?;
    let (Some(cd), Some(cx), Some(cy)) =
        (table.find("direction"), table.find("x"), table.find("y"))
    else {
        return Err(table.header_error(format!(
            "unknown header '{}': expected 'direction,x,y'",
            table.header_text()
        )));
    };
    let mut out = Vec::new();
    while table.next()? {
        let clockwise = match table.get(cd) {
            b"cw" => true,
            b"ccw" => false,
            other => {
                return Err(table.error(
                    "direction",
                    format!("expected 'cw' or 'ccw', got '{}'", quote(other)),
                ));
            }
        };
        out.push(ReturnError {
            clockwise,
            x: table.number(cx, "x")?,
            y: table.number(cy, "y")?,
        });
    }
    if out.is_empty() {
        return Err(InputError::at(
            file,
            None,
            None,
            "no rows: the file has a header only",
        ));
    }
    Ok(out)
}

/// What a motor log's commands are.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorCommand {
    /// Duty cycles, |u| ≤ 1.
    Duty,
    /// Volts.
    Voltage,
}

/// A motor step-response log: header `t,command,speed` (wheel speed,
/// rad/s) or `t,command,ticks` (cumulative, unwrapped at the robot's
/// counter width and differentiated over the neighbouring rows),
/// optionally with `current` (A). Duty-cycle commands must lie in [−1, 1].
pub fn read_motor_log(
    input: impl Read,
    file: &Path,
    params: &duckiebot::RobotParams,
    command: MotorCommand,
    unit: TimeUnit,
) -> Result<Vec<duckiebot::calibration::motor::MotorSample>, InputError> {
    let ticks_per_revolution = params.ticks_per_revolution;
    use duckiebot::calibration::motor::MotorSample;
    let mut table = CsvTable::new(input, file, "'t,command,speed' or 't,command,ticks'")?;
    let unknown = |table: &CsvTable<_>| {
        table.header_error(
            format!(
                "unknown header '{}': expected 't,command,speed' or 't,command,ticks' (and optionally 'current')",
                table.header_text()
            ),
        )
    };
    let Some(cc) = table.find("command") else {
        return Err(unknown(&table));
    };
    let Some(time) = table.time_column(unit, true)? else {
        return Err(unknown(&table));
    };
    let (speed_col, ticks) = match (table.find("speed"), table.find("ticks")) {
        (Some(c), _) => (c, false),
        (None, Some(c)) => (c, true),
        _ => return Err(unknown(&table)),
    };
    let cur = table.find("current");
    let mut stamps: Vec<Stamp> = Vec::new();
    let mut rows: Vec<MotorSample> = Vec::new();
    let mut counter = duckiebot::CounterUnwrapper::new(params.counter_bits);
    while table.next()? {
        let t = time.read(&table)?;
        if let Some(&prev) = stamps.last().filter(|&&p| t <= p) {
            return Err(table.error(
                "t",
                format!("time {t} does not come after the previous row's {prev}"),
            ));
        }
        stamps.push(t);
        let u = table.number(cc, "command")?;
        if command == MotorCommand::Duty && u.abs() > 1.0 {
            return Err(table
                .error(
                    "command",
                    format!("{u} is not a duty cycle (|u| ≤ 1): are the commands volts?"),
                )
                .with_remedies(&[duckiebot::Remedy::Give(duckiebot::Opt::Voltage)]));
        }
        let speed = if ticks {
            let f = table.get(speed_col);
            let raw = crate::csvlog::parse_i64(f).ok_or_else(|| {
                table.error(
                    "ticks",
                    format!("'{}' is not a whole number of ticks", quote(f)),
                )
            })?;
            counter
                .push(raw)
                .map_err(|e| table.error("ticks", e.to_string()))? as f64
        } else {
            table.number(speed_col, "speed")?
        };
        rows.push(MotorSample {
            t: t.seconds_since(stamps[0]),
            command: u,
            speed,
            current: cur.map(|c| table.number(c, "current")).transpose()?,
        });
    }
    if rows.len() < 3 {
        return Err(InputError::at(
            file,
            None,
            None,
            format!(
                "{} rows: too few for a step response (at least 3)",
                rows.len()
            ),
        ));
    }
    if ticks {
        let alpha = std::f64::consts::TAU / f64::from(ticks_per_revolution);
        let counts: Vec<f64> = rows.iter().map(|r| r.speed).collect();
        for k in 0..rows.len() {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(rows.len() - 1));
            rows[k].speed = alpha * (counts[b] - counts[a]) / (rows[b].t - rows[a].t);
        }
    }
    Ok(rows)
}
