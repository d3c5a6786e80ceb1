//! The inputs of `duckiebot calibrate`: encoder logs as wheel angles, ground
//! truth as a track, UMBmark return errors.

use crate::csvlog::{EncoderCsv, EncoderRow, LogFormat, Truth, parse_f64};
use crate::error::InputError;
use duckiebot::calibration::{TruthTrack, WheelAngles, umbmark::ReturnError};
use duckiebot::{OdometryError, RobotParams};
use std::io::Read;
use std::path::Path;

/// An encoder log (either format) as both wheels' angles at common
/// instants; errors name the file, line and field.
pub fn read_wheel_angles<R: Read>(
    log: &mut EncoderCsv<R>,
    params: &RobotParams,
) -> Result<WheelAngles, InputError> {
    let file = log.file().to_owned();
    let (mut rows, mut lines) = (Vec::new(), Vec::new());
    while let Some(row) = log.next_row()? {
        rows.push(row);
        lines.push(log.line());
    }
    if rows.is_empty() {
        return Err(InputError::at(
            &file,
            None,
            None,
            "no rows: the log has a header only",
        ));
    }
    let refused = |(i, e): (usize, OdometryError)| {
        let field = match e {
            OdometryError::Count { wheel, .. } if log.format() == LogFormat::Paired => wheel,
            OdometryError::Count { .. } => "ticks",
            _ => "t",
        };
        InputError::at(&file, Some(lines[i]), Some(field), e.to_string())
    };
    match log.format() {
        LogFormat::Paired => WheelAngles::from_paired(
            params,
            rows.iter().map(|r| match *r {
                EncoderRow::Paired { t, left, right } => (t, left, right),
                EncoderRow::Event { .. } => unreachable!("a paired log yields paired rows"),
            }),
        )
        .map_err(refused),
        LogFormat::Events => WheelAngles::from_events(
            params,
            rows.iter().map(|r| match *r {
                EncoderRow::Event { t, wheel, ticks } => (t, wheel, ticks),
                EncoderRow::Paired { .. } => unreachable!("an event log yields events"),
            }),
        )
        .map_err(refused),
    }
}

impl Truth {
    /// The model crate's view of this truth.
    pub fn track(&self) -> TruthTrack {
        TruthTrack {
            t: self.t.clone(),
            x: self.x.clone(),
            y: self.y.clone(),
            theta: self.theta.clone(),
        }
    }
}

/// UMBmark return errors: header `direction,x,y`, `direction` `cw` or
/// `ccw`, x and y in metres (SPEC §9's convention).
pub fn read_return_errors(input: impl Read, file: &Path) -> Result<Vec<ReturnError>, InputError> {
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(input);
    let mut header = reader
        .byte_headers()
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?
        .clone();
    header.trim();
    let find = |n: &str| header.iter().position(|h| h == n.as_bytes());
    let (Some(cd), Some(cx), Some(cy)) = (find("direction"), find("x"), find("y")) else {
        return Err(InputError::at(
            file,
            Some(1),
            None,
            "unknown header: expected 'direction,x,y'",
        ));
    };
    let mut out = Vec::new();
    let mut record = csv::ByteRecord::new();
    while reader
        .read_byte_record(&mut record)
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?
    {
        let line = record.position().map(|p| p.line());
        let get = |c: usize| record.get(c).map(<[u8]>::trim_ascii).unwrap_or_default();
        let clockwise = match get(cd) {
            b"cw" => true,
            b"ccw" => false,
            other => {
                return Err(InputError::at(
                    file,
                    line,
                    Some("direction"),
                    format!(
                        "expected 'cw' or 'ccw', got '{}'",
                        String::from_utf8_lossy(other)
                    ),
                ));
            }
        };
        let num = |c: usize, name: &str| {
            parse_f64(get(c)).ok_or_else(|| {
                InputError::at(
                    file,
                    line,
                    Some(name),
                    format!(
                        "'{}' is not a finite number",
                        String::from_utf8_lossy(get(c))
                    ),
                )
            })
        };
        out.push(ReturnError {
            clockwise,
            x: num(cx, "x")?,
            y: num(cy, "y")?,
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

/// A motor step-response log: header `t,command,speed` (wheel speed,
/// rad/s) or `t,command,ticks` (cumulative, differentiated over the
/// neighbouring rows), optionally with `current` (A).
pub fn read_motor_log(
    input: impl Read,
    file: &Path,
    ticks_per_revolution: u32,
) -> Result<Vec<duckiebot::calibration::motor::MotorSample>, InputError> {
    use duckiebot::calibration::motor::MotorSample;
    let mut reader = csv::ReaderBuilder::new().flexible(true).from_reader(input);
    let mut header = reader
        .byte_headers()
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?
        .clone();
    header.trim();
    let find = |n: &str| header.iter().position(|h| h == n.as_bytes());
    let (Some(ct), Some(cc)) = (find("t"), find("command")) else {
        return Err(InputError::at(
            file,
            Some(1),
            None,
            "unknown header: expected 't,command,speed' or 't,command,ticks' (and optionally 'current')",
        ));
    };
    let (speed_col, ticks) = match (find("speed"), find("ticks")) {
        (Some(c), _) => (c, false),
        (None, Some(c)) => (c, true),
        _ => {
            return Err(InputError::at(
                file,
                Some(1),
                None,
                "the header has neither 'speed' nor 'ticks'",
            ));
        }
    };
    let cur = find("current");
    let mut rows: Vec<MotorSample> = Vec::new();
    let mut record = csv::ByteRecord::new();
    while reader
        .read_byte_record(&mut record)
        .map_err(|e| InputError::at(file, None, None, e.to_string()))?
    {
        let line = record.position().map(|p| p.line());
        let num = |c: usize, name: &str| {
            let f = record.get(c).map(<[u8]>::trim_ascii).unwrap_or_default();
            parse_f64(f).ok_or_else(|| {
                InputError::at(
                    file,
                    line,
                    Some(name),
                    format!("'{}' is not a finite number", String::from_utf8_lossy(f)),
                )
            })
        };
        let t = num(ct, "t")?;
        if let Some(prev) = rows.last().filter(|p| t <= p.t) {
            return Err(InputError::at(
                file,
                line,
                Some("t"),
                format!("time {t} does not come after the previous row's {}", prev.t),
            ));
        }
        rows.push(MotorSample {
            t,
            command: num(cc, "command")?,
            speed: num(speed_col, if ticks { "ticks" } else { "speed" })?,
            current: cur.map(|c| num(c, "current")).transpose()?,
        });
    }
    if rows.len() < 3 {
        return Err(InputError::at(
            file,
            None,
            None,
            "too few rows for a step response",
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
