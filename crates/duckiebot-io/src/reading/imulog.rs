//! IMU logs: CSV `t,gyro_z[,accel_x,accel_y,accel_z]` (or `rostopic echo
//! -p` of a `sensor_msgs/Imu` topic), streamed; a bag's or an MCAP file's
//! IMU topic held in memory; and the CSV written back (MODEL.md §12).

use crate::csvlog::CsvTable;
use crate::csvout::CsvOut;
use crate::error::InputError;
use crate::time::{Stamp, TimeUnit};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// One IMU sample as read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuRow {
    /// When.
    pub t: Stamp,
    /// Yaw rate, rad/s.
    pub gyro_z: f64,
    /// Linear acceleration (x, y, z), m/s², when logged.
    pub accel: Option<[f64; 3]>,
    /// The orientation's yaw, rad, when the message has one.
    pub yaw: Option<f64>,
}

/// The header of `imu.csv`, and with accelerations.
pub const IMU_HEADER: &str = "t,gyro_z";
/// See [`IMU_HEADER`].
pub const IMU_HEADER_ACCEL: &str = "t,gyro_z,accel_x,accel_y,accel_z";

/// Where IMU samples come from, in time order.
pub trait ImuSource {
    /// The next sample, `None` at the end.
    fn next_sample(&mut self) -> Result<Option<ImuRow>, InputError>;
    /// Position of the last sample (CSV line, or message number).
    fn line(&self) -> u64;
    /// The file.
    fn file(&self) -> &Path;
}

const GYRO: [&str; 2] = ["gyro_z", "field.angular_velocity.z"];
const ACCEL: [[&str; 2]; 3] = [
    ["accel_x", "field.linear_acceleration.x"],
    ["accel_y", "field.linear_acceleration.y"],
    ["accel_z", "field.linear_acceleration.z"],
];

/// A CSV IMU log, read row by row.
pub struct ImuCsv<R: Read> {
    table: CsvTable<R>,
    time: crate::csvlog::TimeColumn,
    gyro: usize,
    accel: Option<[usize; 3]>,
    last: Option<Stamp>,
}

impl ImuCsv<std::fs::File> {
    /// Opens `path` with times in `unit`.
    pub fn open(path: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        Self::new(crate::input::open(path)?, path, unit)
    }
}

impl<R: Read> ImuCsv<R> {
    /// Reads `input` (`file` names it in errors).
    pub fn new(input: R, file: &Path, unit: TimeUnit) -> Result<Self, InputError> {
        let mut table = CsvTable::new(input, file, "'t,gyro_z'")?;
        let Some((gyro, _)) = table.find_any(&GYRO) else {
            return Err(table.header_error(format!(
                "unknown header '{}': expected 't,gyro_z' (rad/s; optionally accel_x,accel_y,accel_z in m/s²) or a rostopic echo -p of a sensor_msgs/Imu topic",
                table.header_text()
            )));
        };
        // A sensor log: its step (1/rate) betrays a unit other than s.
        let Some(time) = table.time_column(unit, true)? else {
            return Err(table.header_error("the header has no column 't'"));
        };
        let accel = ACCEL
            .iter()
            .map(|names| table.find_any(names).map(|c| c.0))
            .collect::<Option<Vec<usize>>>()
            .map(|v| [v[0], v[1], v[2]]);
        Ok(Self {
            table,
            time,
            gyro,
            accel,
            last: None,
        })
    }
}

impl<R: Read> ImuSource for ImuCsv<R> {
    fn next_sample(&mut self) -> Result<Option<ImuRow>, InputError> {
        let table = &mut self.table;
        if !table.next()? {
            if self.last.is_none() {
                return Err(InputError::at(
                    table.file(),
                    None,
                    None,
                    "no rows: the IMU file has a header only",
                ));
            }
            return Ok(None);
        }
        let t = self.time.read(table)?;
        if let Some(last) = self.last.filter(|&last| t < last) {
            return Err(table.error(
                self.time.name,
                format!("time {t} is earlier than the previous row's {last}"),
            ));
        }
        self.last = Some(t);
        let gyro_z = table.number(self.gyro, "gyro_z")?;
        if let Err(e) = duckiebot::ImuSample::check(gyro_z, None) {
            return Err(table.error("gyro_z", e.to_string()));
        }
        let accel = match self.accel {
            Some(c) => Some([
                table.number(c[0], "accel_x")?,
                table.number(c[1], "accel_y")?,
                table.number(c[2], "accel_z")?,
            ]),
            None => None,
        };
        Ok(Some(ImuRow {
            t,
            gyro_z,
            accel,
            yaw: None,
        }))
    }
    fn line(&self) -> u64 {
        self.table.line()
    }
    fn file(&self) -> &Path {
        self.table.file()
    }
}

/// IMU samples already in memory (a log's topic), in time order.
pub struct ImuList {
    rows: Vec<ImuRow>,
    next: usize,
    file: PathBuf,
}

impl ImuList {
    /// Over `rows` from `file`.
    pub fn new(rows: Vec<ImuRow>, file: &Path) -> Self {
        Self {
            rows,
            next: 0,
            file: file.to_owned(),
        }
    }
}

impl ImuSource for ImuList {
    fn next_sample(&mut self) -> Result<Option<ImuRow>, InputError> {
        let row = self.rows.get(self.next).copied();
        self.next += 1;
        Ok(row)
    }
    fn line(&self) -> u64 {
        self.next as u64
    }
    fn file(&self) -> &Path {
        &self.file
    }
}

/// The header `imu.csv` has for `rows`: [`IMU_HEADER_ACCEL`] when every
/// row has accelerations, else [`IMU_HEADER`].
pub fn imu_header(rows: &[ImuRow]) -> &'static str {
    if !rows.is_empty() && rows.iter().all(|r| r.accel.is_some()) {
        IMU_HEADER_ACCEL
    } else {
        IMU_HEADER
    }
}

/// Writes `rows` under [`imu_header`]`(rows)`.
pub fn imu_rows<W: Write>(out: &mut CsvOut<W>, rows: &[ImuRow]) -> std::io::Result<()> {
    let accel = imu_header(rows) == IMU_HEADER_ACCEL;
    for r in rows {
        let row = out.stamp(r.t).float(r.gyro_z);
        if let (true, Some([x, y, z])) = (accel, r.accel) {
            row.float(x).float(y).float(z);
        }
        out.end()?;
    }
    Ok(())
}
