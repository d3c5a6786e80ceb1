//! Any input log, by its content (not its name): a ROS 1 bag, an MCAP file
//! or CSV text. The entry points the commands use.

use crate::csvlog::{CommandInput, EncoderCsv, EncoderRow, LogFormat, Truth, read_commands};
use crate::error::InputError;
use crate::log::{Selection, extract, is_log};
use crate::pipeline::{EncoderSource, EventList, WheelPair};
use crate::time::{Stamp, TimeUnit};
use duckiebot::{Command, Opt, Remedy};
use std::fs::File;
use std::path::{Path, PathBuf};

/// An encoder log of any kind, streamed.
pub enum Encoders {
    /// A CSV file (`t,left,right` or `t,wheel,ticks`).
    Csv(Box<EncoderCsv<File>>),
    /// Two one-wheel CSV files (left, right), merged by time.
    Wheels(Box<WheelPair<File>>),
    /// A bag's or MCAP file's encoder messages.
    Messages(EventList),
}

/// Opens the encoder log in `paths`: one CSV, bag or MCAP file, or two
/// one-wheel CSV files (left, then right), for a robot whose encoders have
/// `ticks` per revolution. Returns it with the warnings the reading gave
/// (header stamps replaced by receive times, messages that say another
/// resolution, …).
pub fn open_encoders(
    paths: &[PathBuf],
    sel: &Selection,
    unit: TimeUnit,
    ticks: u32,
) -> Result<(Encoders, Vec<String>), InputError> {
    match paths {
        [one] if is_log(one) => {
            let sel = Selection {
                only: crate::log::Only::Encoders,
                ..sel.clone()
            };
            let mut x = extract(one, &sel)?;
            x.warnings.extend(x.check_resolution(one, ticks));
            x.require_encoders(one)?;
            // (Moved, not copied: the extraction serves nothing else here.)
            let events = std::mem::take(&mut x.events);
            Ok((Encoders::Messages(EventList::new(events, one)), x.warnings))
        }
        [one] => Ok((
            Encoders::Csv(Box::new(EncoderCsv::open_with(one, unit)?.whole_log()?)),
            Vec::new(),
        )),
        [left, right] => {
            if same_file(left, right) {
                return Err(InputError::at(
                    right,
                    None,
                    None,
                    format!(
                        "is the same file as {}: give the left wheel's file and then the right wheel's",
                        left.display()
                    ),
                ));
            }
            for p in [left, right] {
                if is_log(p) {
                    return Err(InputError::at(
                        p,
                        None,
                        None,
                        "a bag or MCAP file holds both wheels: give it alone",
                    ));
                }
            }
            let pair = WheelPair::new(
                EncoderCsv::open_with(left, unit)?,
                EncoderCsv::open_with(right, unit)?,
            )?;
            Ok((Encoders::Wheels(Box::new(pair)), Vec::new()))
        }
        _ => Err(InputError::at(
            Path::new("-"),
            None,
            None,
            "an encoder log is one file, or two one-wheel files (left, right)",
        )),
    }
}

impl EncoderSource for Encoders {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        match self {
            Encoders::Csv(c) => c.next_row(),
            Encoders::Wheels(w) => w.next_row(),
            Encoders::Messages(m) => m.next_row(),
        }
    }
    fn line(&self) -> u64 {
        match self {
            Encoders::Csv(c) => c.line(),
            Encoders::Wheels(w) => w.line(),
            Encoders::Messages(m) => m.line(),
        }
    }
    fn file(&self) -> &Path {
        match self {
            Encoders::Csv(c) => c.file(),
            Encoders::Wheels(w) => w.file(),
            Encoders::Messages(m) => m.file(),
        }
    }
    fn format(&self) -> LogFormat {
        match self {
            Encoders::Csv(c) => c.format(),
            Encoders::Wheels(w) => w.format(),
            Encoders::Messages(m) => m.format(),
        }
    }
}

/// An IMU log: a CSV file streamed, or a bag's or MCAP file's IMU topic.
pub enum Imu {
    /// `t,gyro_z[,…]`.
    Csv(Box<crate::imulog::ImuCsv<File>>),
    /// Decoded messages.
    Messages(crate::imulog::ImuList),
}

/// Opens the IMU log at `path` (a bag or MCAP file's `sensor_msgs/Imu`
/// topic, found by type or named in `sel`; or a CSV file), with the
/// warnings of its extraction.
pub fn open_imu(
    path: &Path,
    sel: &Selection,
    unit: TimeUnit,
) -> Result<(Imu, Vec<String>), InputError> {
    if !is_log(path) {
        return Ok((
            Imu::Csv(Box::new(crate::imulog::ImuCsv::open(path, unit)?)),
            Vec::new(),
        ));
    }
    let sel = Selection {
        only: crate::log::Only::Imu,
        ..sel.clone()
    };
    let x = extract(path, &sel)?;
    Ok((imu_of(&x, path)?, x.warnings))
}

/// The encoder messages of a log already extracted from `path` (copied:
/// the extraction serves again).
pub fn encoders_of(x: &crate::log::Extract, path: &Path) -> Result<Encoders, InputError> {
    x.require_encoders(path)?;
    Ok(Encoders::Messages(EventList::new(x.events.clone(), path)))
}

/// The IMU messages of a log already extracted from `path` (copied), or why
/// there are none.
pub fn imu_of(x: &crate::log::Extract, path: &Path) -> Result<Imu, InputError> {
    if x.imu.is_empty() {
        return Err(match &x.topics.imu {
            Some(t) => InputError::at(
                path,
                None,
                None,
                format!("the IMU topic '{t}' has no messages"),
            ),
            None => InputError::at(path, None, None, "no sensor_msgs/Imu topic")
                .with_remedies(&[Remedy::Give(Opt::ImuTopic)]),
        });
    }
    Ok(Imu::Messages(crate::imulog::ImuList::new(
        x.imu.clone(),
        path,
    )))
}

impl crate::imulog::ImuSource for Imu {
    fn next_sample(&mut self) -> Result<Option<crate::imulog::ImuRow>, InputError> {
        match self {
            Imu::Csv(c) => c.next_sample(),
            Imu::Messages(m) => m.next_sample(),
        }
    }
    fn line(&self) -> u64 {
        match self {
            Imu::Csv(c) => c.line(),
            Imu::Messages(m) => m.line(),
        }
    }
    fn file(&self) -> &Path {
        match self {
            Imu::Csv(c) => c.file(),
            Imu::Messages(m) => m.file(),
        }
    }
}

/// Ground truth from a CSV file, or from a bag's or MCAP file's pose topic.
pub fn read_truth(
    path: &Path,
    sel: &Selection,
    unit: TimeUnit,
) -> Result<(Truth, Vec<String>), InputError> {
    if !is_log(path) {
        return Ok((Truth::read_with(path, unit)?, Vec::new()));
    }
    let x = extract(path, sel)?;
    match Truth::from_poses(path, x.truth.iter().map(|p| (p.t, p.pose)))? {
        Some(t) => Ok((t, x.warnings)),
        None => {
            let (facts, remedies) = x
                .truth_note
                .as_ref()
                .map_or(("the pose topic has no messages", &[][..]), |n| {
                    (n.facts.as_str(), &n.remedies[..])
                });
            Err(
                InputError::at(path, None, None, format!("no ground truth: {facts}"))
                    .with_remedies(remedies),
            )
        }
    }
}

/// Commands to drive a simulation with, held each until the next.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Seconds from the first command, and the command.
    pub rows: Vec<(f64, Command)>,
    /// The first command's stamp (the run's clock starts there).
    pub origin: Stamp,
    /// What the reading found that the user should know.
    pub warnings: Vec<String>,
}

/// The commands of a commands CSV (its columns read as `input` says) or
/// of a bag's or MCAP file's wheel-command topic (duty cycles).
pub fn read_schedule(
    path: &Path,
    sel: &Selection,
    input: CommandInput,
    unit: TimeUnit,
) -> Result<Schedule, InputError> {
    let (rows, warnings) = if is_log(path) {
        let x = extract(path, sel)?;
        if x.commands.is_empty() {
            return Err(InputError::at(
                path,
                None,
                None,
                "no duckietown_msgs/WheelsCmdStamped messages",
            )
            .with_remedies(&[Remedy::Give(Opt::CmdTopic)]));
        }
        let rows: Vec<(Stamp, Command)> = x
            .commands
            .iter()
            .map(|c| (c.t, Command::Duty(c.duty.left, c.duty.right)))
            .collect();
        (rows, x.warnings)
    } else {
        let rows = read_commands(crate::input::open(path)?, path, input, unit)?;
        (rows, Vec::new())
    };
    let origin = rows.first().map_or_else(Stamp::default, |r| r.0);
    Ok(Schedule {
        rows: rows
            .into_iter()
            .map(|(t, c)| (t.seconds_since(origin), c))
            .collect(),
        origin,
        warnings,
    })
}

/// Whether two paths name one file (device and inode on Unix).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
    }
}

/// An IMU log's samples in seconds from `origin` (the encoder log's first
/// stamp), at most [`duckiebot::options::limits::MAX_IMU_SAMPLES`]
/// (a calibration holds them all), and what the reading found.
pub fn imu_samples(
    path: &Path,
    sel: &Selection,
    unit: TimeUnit,
    origin: Stamp,
) -> Result<(Vec<duckiebot::ImuSample>, Vec<String>), InputError> {
    use crate::imulog::ImuSource;
    use duckiebot::options::limits::MAX_IMU_SAMPLES;
    let (mut imu, warnings) = open_imu(path, sel, unit)?;
    let mut out = Vec::new();
    while let Some(r) = imu.next_sample()? {
        if out.len() >= MAX_IMU_SAMPLES {
            return Err(InputError::at(
                path,
                None,
                None,
                format!(
                    "more than {MAX_IMU_SAMPLES} IMU samples (a day at 100 Hz): calibrate on a shorter stretch of the log"
                ),
            )
            .with_kind(crate::error::ErrorKind::TooLarge {
                len: out.len() as u64,
                limit: MAX_IMU_SAMPLES as u64,
            }));
        }
        out.push(duckiebot::ImuSample {
            t: r.t.seconds_since(origin),
            gyro_z: r.gyro_z,
            accel: r.accel,
        });
    }
    Ok((out, warnings))
}

/// The truth's clock against the encoder logs' `paths` (one log, or a left
/// and a right CSV file), by the rule of every comparison with a truth
/// ([`crate::ClockOffset`]): `given`, or found from a whole read of the
/// logs within ±`max` s. A log that is not a regular file (a pipe) is read
/// once, by the run: its offset is not found, and the truth is compared as
/// stamped. A failure to find it is explained with `naming`'s options.
#[allow(clippy::too_many_arguments)]
pub fn truth_clock_of_logs(
    paths: &[PathBuf],
    sel: &Selection,
    unit: TimeUnit,
    truth: &Truth,
    params: &duckiebot::RobotParams,
    given: Option<f64>,
    max: f64,
    naming: &dyn duckiebot::Naming,
) -> Result<crate::ClockOffset, InputError> {
    use crate::ClockOffset;
    use duckiebot::Explain;
    if let Some(value) = given {
        return Ok(ClockOffset::Found { value, given: true });
    }
    if let Some(pipe) = paths
        .iter()
        .find(|p| !std::fs::metadata(p).is_ok_and(|m| m.is_file()))
    {
        return Ok(ClockOffset::Failed {
            error: format!("{} is not a regular file, read once", pipe.display()),
        });
    }
    let found = match paths {
        [one] if !is_log(one) => {
            let file = crate::input::open(one)?;
            let mut log = EncoderCsv::with_unit(file, one, unit)?.whole_log()?;
            crate::truth_clock_offset(&mut log, truth, params, max)?
        }
        _ => {
            let (mut log, _) = open_encoders(paths, sel, unit, params.ticks_per_revolution)?;
            crate::truth_clock_offset(&mut log, truth, params, max)?
        }
    };
    Ok(match found {
        Ok(value) => ClockOffset::Found {
            value,
            given: false,
        },
        Err(e) => ClockOffset::Failed {
            error: e.explain(naming),
        },
    })
}
