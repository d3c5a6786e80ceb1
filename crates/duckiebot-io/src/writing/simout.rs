//! What a simulation writes: the truth (pose, twist and wheel speeds), the
//! encoders' messages and the IMU's, as CSV files in a folder or as one MCAP
//! file (feature `mcap`). The rows are written here only, for `simulate` and the
//! demo alike.

use crate::csvout::CsvOut;
use crate::output::{BackgroundWriter, Output, OutputError};
use crate::set::FileSet;
use crate::time::Stamp;
use duckiebot::{EncoderEvent, Pose2, TruthSample};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Columns of a simulation's `truth.csv`.
pub const TRUTH_HEADER: &str = "t,x,y,theta,v,omega,wheel_speed_left,wheel_speed_right";
/// Columns of an `encoders.csv` of encoder messages.
pub const EVENTS_HEADER: &str = "t,wheel,ticks";
/// A motor step test's log, as `calibrate motor` reads it: the left
/// wheel's command and speed (rad/s), and its current (A) in the models
/// that have one (the longer header).
pub const MOTOR_HEADER: [&str; 2] = ["t,command,speed", "t,command,speed,current"];
/// Columns of a pose CSV.
pub const POSE_HEADER: &str = "t,x,y,theta";

/// Bytes per truth row, per encoder message and per IMU sample, roughly
/// (for sizing a run before it starts): CSV, MCAP, and a bag (with a
/// command message per truth row at most).
const ROW_BYTES: [(f64, f64, f64); 3] = [
    (160.0, 32.0, 40.0),
    (260.0, 160.0, 330.0),
    (240.0, 120.0, 420.0),
];

/// The kinds of file a simulation writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimFormat {
    /// CSV files in a folder.
    Csv,
    /// One MCAP file.
    Mcap,
    /// One ROS 1 bag.
    Bag,
}

impl SimFormat {
    /// The format `out` names: `.mcap` and `.bag` (any case) are one
    /// file, anything else a folder of CSV files.
    pub fn of(out: &Path) -> Self {
        match out
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("mcap") => SimFormat::Mcap,
            Some("bag") => SimFormat::Bag,
            _ => SimFormat::Csv,
        }
    }
}

/// About how many bytes a run of `plan` writes in `format`.
pub fn estimated_bytes(plan: &duckiebot::RunPlan, format: SimFormat) -> f64 {
    let (truth, event, imu) = ROW_BYTES[format as usize];
    plan.truth_rows * truth + plan.events * event + plan.imu_rows * imu
}

/// One row of [`TRUTH_HEADER`].
pub fn truth_row<W: Write>(csv: &mut CsvOut<W>, t: Stamp, s: &TruthSample) -> io::Result<()> {
    csv.stamp(t)
        .float(s.pose.x)
        .float(s.pose.y)
        .float(s.pose.theta);
    csv.float(s.twist.v).float(s.twist.omega);
    csv.float(s.wheel_speeds.left).float(s.wheel_speeds.right);
    csv.end()
}

/// One row of [`MOTOR_HEADER`] (the current where the model has one).
pub fn motor_row<W: Write>(csv: &mut CsvOut<W>, t: Stamp, s: &TruthSample) -> io::Result<()> {
    csv.stamp(t).float(s.command[0]).float(s.wheel_speeds.left);
    if let Some(i) = s.current {
        csv.float(i[0]);
    }
    csv.end()
}

/// One row of [`EVENTS_HEADER`].
pub fn event_row<W: Write>(csv: &mut CsvOut<W>, t: Stamp, e: &EncoderEvent) -> io::Result<()> {
    csv.stamp(t).text(e.wheel.name()).int(e.count).end()
}

/// One row of [`POSE_HEADER`].
pub fn pose_row<W: Write>(csv: &mut CsvOut<W>, t: Stamp, q: &Pose2) -> io::Result<()> {
    csv.stamp(t).float(q.x).float(q.y).float(q.theta).end()
}

/// Writes a CSV file by the rule of [`crate::output`]: it appears whole
/// when `rows` has written every row, or not at all.
pub fn write_csv(
    path: &Path,
    header: &str,
    rows: impl FnOnce(&mut CsvOut<Output>) -> io::Result<()>,
) -> Result<(), OutputError> {
    let failed = |e| OutputError::io(path, e);
    let mut out = CsvOut::new(Output::create(path)?, header).map_err(failed)?;
    rows(&mut out).map_err(failed)?;
    out.finish().map_err(failed)?.commit()
}

/// A CSV file written as a run streams (through a writer thread) that
/// appears only when committed.
pub struct StreamedCsv {
    path: PathBuf,
    csv: CsvOut<BackgroundWriter<Output>>,
}

impl StreamedCsv {
    /// Starts the member `name` of `set` with `header`.
    pub fn create(set: &mut FileSet, name: &str, header: &str) -> Result<Self, OutputError> {
        let file = set.create(name)?;
        let path = file.path().to_owned();
        let csv = CsvOut::new(BackgroundWriter::new(file), header)
            .map_err(|e| OutputError::io(&path, e))?;
        Ok(Self { path, csv })
    }

    /// Writes the rest and hands the file to `set`, for its commit.
    pub fn stage(self, set: &mut FileSet) -> Result<(), OutputError> {
        let path = self.path;
        let out = self
            .csv
            .finish()
            .and_then(BackgroundWriter::finish)
            .map_err(|e| OutputError::io(&path, e))?;
        set.stage(out)
    }
}

/// Where a run's truth and encoder messages go: `truth.csv` and
/// `encoders.csv` in a folder, or one MCAP file for Foxglove (truth as
/// `foxglove.PoseInFrame` on `/duckiebot/truth`, and the ticks). One per
/// run: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
pub enum SimOutputs {
    /// Two CSV files.
    Csv {
        /// The folder.
        set: FileSet,
        /// `truth.csv`.
        truth: StreamedCsv,
        /// `encoders.csv`.
        events: StreamedCsv,
        /// `motor.csv`, for a motor step test.
        motor: Option<StreamedCsv>,
        /// `imu.csv`.
        imu: StreamedCsv,
    },
    /// One MCAP file.
    #[cfg(feature = "mcap")]
    Mcap(crate::mcapout::McapPoses),
    /// One ROS 1 bag.
    #[cfg(feature = "rosbag")]
    Bag(crate::bagout::SimBag),
}

/// Where [`record`] puts a run: files ([`SimOutputs`]), or memory (the
/// Python package's arrays).
pub trait SimSink {
    /// One truth sample, at `t`.
    fn truth(&mut self, t: Stamp, s: &TruthSample) -> io::Result<()>;
    /// One encoder message, at `t`.
    fn event(&mut self, t: Stamp, e: &EncoderEvent) -> io::Result<()>;
    /// One IMU sample, at `t`.
    fn imu(&mut self, t: Stamp, s: &duckiebot::ImuSample) -> io::Result<()>;
}

impl SimSink for SimOutputs {
    fn truth(&mut self, t: Stamp, s: &TruthSample) -> io::Result<()> {
        SimOutputs::truth(self, t, s)
    }
    fn event(&mut self, t: Stamp, e: &EncoderEvent) -> io::Result<()> {
        SimOutputs::event(self, t, e)
    }
    fn imu(&mut self, t: Stamp, s: &duckiebot::ImuSample) -> io::Result<()> {
        SimOutputs::imu(self, t, s)
    }
}

impl SimOutputs {
    /// `truth.csv`, `encoders.csv` and `imu.csv` in the folder `dir`, a
    /// set ([`FileSet`]) with the files `more` the caller adds at the
    /// commit, and `motor.csv` at the truth's rows if `motor` says so
    /// (`Some(true)`: with the current column).
    pub fn csv(dir: &Path, motor: Option<bool>, more: &[&str]) -> Result<Self, OutputError> {
        let mut names = vec!["truth.csv", "encoders.csv", "imu.csv"];
        names.extend(motor.map(|_| "motor.csv"));
        names.extend(more);
        let mut set = FileSet::new(dir, "simulate", names)?;
        Ok(SimOutputs::Csv {
            truth: StreamedCsv::create(&mut set, "truth.csv", TRUTH_HEADER)?,
            events: StreamedCsv::create(&mut set, "encoders.csv", EVENTS_HEADER)?,
            imu: StreamedCsv::create(&mut set, "imu.csv", crate::imulog::IMU_HEADER)?,
            motor: motor
                .map(|current| {
                    StreamedCsv::create(&mut set, "motor.csv", MOTOR_HEADER[usize::from(current)])
                })
                .transpose()?,
            set,
        })
    }

    /// One MCAP file for robot `names`, ticks of encoders of `resolution`
    /// ticks per turn.
    #[cfg(feature = "mcap")]
    pub fn mcap(
        path: &Path,
        names: &crate::names::Names,
        resolution: u32,
    ) -> Result<Self, OutputError> {
        Ok(SimOutputs::Mcap(crate::mcapout::McapPoses::create(
            path,
            names,
            (&names.truth(), "world"),
            resolution,
        )?))
    }

    /// One ROS 1 bag for robot `names` ([`crate::bagout::SimBag`]).
    #[cfg(feature = "rosbag")]
    pub fn bag(
        path: &Path,
        names: &crate::names::Names,
        resolution: u32,
        duty: bool,
        max_bytes: u64,
    ) -> Result<Self, OutputError> {
        Ok(SimOutputs::Bag(crate::bagout::SimBag::create(
            path, names, resolution, duty, max_bytes,
        )?))
    }

    /// One truth sample, at `t`.
    pub fn truth(&mut self, t: Stamp, s: &TruthSample) -> io::Result<()> {
        match self {
            SimOutputs::Csv { truth, motor, .. } => {
                truth_row(&mut truth.csv, t, s)?;
                match motor {
                    Some(m) => motor_row(&mut m.csv, t, s),
                    None => Ok(()),
                }
            }
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => {
                use crate::pipeline::PoseSink;
                let sample = duckiebot::OdometrySample {
                    t: s.t,
                    pose: s.pose,
                };
                m.pose(t, &sample, None)
            }
            #[cfg(feature = "rosbag")]
            SimOutputs::Bag(b) => b.truth(t, s),
        }
    }

    /// One encoder message, at `t`.
    pub fn event(&mut self, t: Stamp, e: &EncoderEvent) -> io::Result<()> {
        match self {
            SimOutputs::Csv { events, .. } => event_row(&mut events.csv, t, e),
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => m.tick(crate::log::Tick {
                t,
                wheel: e.wheel,
                count: e.count,
            }),
            #[cfg(feature = "rosbag")]
            SimOutputs::Bag(b) => b.event(t, e),
        }
    }

    /// One IMU sample, at `t`.
    pub fn imu(&mut self, t: Stamp, s: &duckiebot::ImuSample) -> io::Result<()> {
        match self {
            SimOutputs::Csv { imu, .. } => {
                imu.csv.stamp(t).float(s.gyro_z);
                imu.csv.end()
            }
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => m.imu(t, s.gyro_z),
            #[cfg(feature = "rosbag")]
            SimOutputs::Bag(b) => b.imu(t, s),
        }
    }

    /// Finishes every file: each appears whole, and only once every one has
    /// been written out (a write that fails at the end, a full device
    /// among them, replaces none). A folder's set also takes the files
    /// `more` (name, contents), planned by [`SimOutputs::csv`].
    pub fn commit(self, more: &[(&str, &[u8])]) -> Result<(), OutputError> {
        match self {
            SimOutputs::Csv {
                mut set,
                truth,
                events,
                motor,
                imu,
            } => {
                truth.stage(&mut set)?;
                events.stage(&mut set)?;
                imu.stage(&mut set)?;
                motor.map(|m| m.stage(&mut set)).transpose()?;
                for (name, contents) in more {
                    set.add(name, contents)?;
                }
                set.commit().map(|_| ())
            }
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => m.commit(),
            #[cfg(feature = "rosbag")]
            SimOutputs::Bag(b) => b.commit(),
        }
    }
}

/// What [`record`] kept of a run besides its files.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The last truth sample.
    pub end: TruthSample,
    /// Length of the true path, m.
    pub distance: f64,
    /// The true path thinned to about 4000 points and its end, for a
    /// picture.
    pub path: Vec<(f64, f64)>,
    /// At the same instants: time (s), forward speed (m/s), yaw rate
    /// (rad/s) and heading (rad) of the truth.
    pub motion: Vec<(f64, f64, f64, f64)>,
    /// The odometry of the encoders' messages (for the robot `record` was
    /// given), thinned alike: time, x, y.
    pub odometry: Vec<(f64, f64, f64)>,
}

/// Why [`record`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The simulation failed (diverged, a bad command).
    #[error(transparent)]
    Sim(#[from] duckiebot::SimError),
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] io::Error),
}

/// Runs `sim` ([`duckiebot::run`]) for `duration` s in steps of `dt`,
/// writing into `outputs` the truth `truth_rate` times a second
/// ([`duckiebot::TruthRate`]), every encoder message and every sample of
/// `gyro` (fed the true heading at each step), stamped from `origin`; `progress(step)` now and then. The outputs are not
/// committed: that is the caller's, once the run is known good.
#[allow(clippy::too_many_arguments)]
pub fn record(
    sim: &mut duckiebot::Simulator,
    bank: &mut duckiebot::EncoderBank,
    duration: f64,
    dt: f64,
    commands: impl FnMut(f64, &TruthSample) -> std::ops::ControlFlow<(), Option<duckiebot::Command>>,
    outputs: &mut impl SimSink,
    gyro: &mut duckiebot::GyroSim,
    believed: &duckiebot::RobotParams,
    origin: Stamp,
    truth_rate: f64,
    mut progress: impl FnMut(u64),
) -> Result<RunRecord, RecordError> {
    use duckiebot::Output as Out;
    let steps = (duration / dt).round().max(0.0) as u64;
    let every = (steps / 4000).max(1);
    let mut rows = duckiebot::TruthRate::new(truth_rate);
    let (mut n, mut distance, mut last) = (0u64, 0.0, None::<TruthSample>);
    let mut path = Vec::new();
    let mut motion = Vec::new();
    let mut odometry = Vec::new();
    let mut reckon = duckiebot::EventOdometry::for_robot(believed);
    let (mut estimates, mut odometry_refused) = (0u64, false);
    let every_event = (steps / 4000).max(1);
    let mut failed: Option<io::Error> = None;
    use std::ops::ControlFlow;
    duckiebot::run(sim, bank, duration, dt, commands, |o| {
        match o {
            Out::Truth(s) => {
                gyro.feed(s.t, s.pose.theta, |g| {
                    if let Err(e) = outputs.imu(origin.plus_seconds(g.t), &g) {
                        failed.get_or_insert(e);
                    }
                });
                if let Some(prev) = last {
                    distance += s.pose.distance(&prev.pose);
                }
                if n % every == 0 {
                    path.push((s.pose.x, s.pose.y));
                    motion.push((s.t, s.twist.v, s.twist.omega, s.pose.theta));
                    progress(n);
                }
                n += 1;
                if rows.keep(s.t, n > steps)
                    && let Err(e) = outputs.truth(origin.plus_seconds(s.t), &s)
                {
                    failed.get_or_insert(e);
                }
                last = Some(s);
            }
            Out::Encoder(e) => {
                if let Err(e) =
                    outputs.event(Stamp::from_nanos(origin.nanos().saturating_add(e.t_ns)), &e)
                {
                    failed.get_or_insert(e);
                }
                // (A refused message — a counter the robot file cannot hold —
                // ends the picture's odometry, not the run.)
                if !odometry_refused {
                    odometry_refused = reckon.push(e.t(), e.wheel, e.count).is_err();
                    while let Some(est) = reckon.pop_ready() {
                        if estimates % every_event == 0 {
                            odometry.push((est.t, est.pose.x, est.pose.y));
                        }
                        estimates += 1;
                    }
                }
            }
        }
        // A failed write ends the run (a full disk, a caller's Ctrl-C).
        if failed.is_some() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    if let Some(e) = failed {
        return Err(e.into());
    }
    // `run` always gives the first sample.
    let end = last.unwrap_or_else(|| sim.sample());
    path.push((end.pose.x, end.pose.y));
    reckon.finish();
    while let Some(est) = reckon.pop_ready() {
        odometry.push((est.t, est.pose.x, est.pose.y));
    }
    Ok(RunRecord {
        end,
        distance,
        path,
        motion,
        odometry,
    })
}
