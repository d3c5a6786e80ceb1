//! What a simulation writes: the truth (pose, twist and wheel speeds) and
//! the encoders' messages, as two CSV files in a folder or as one MCAP file
//! (feature `mcap`). The rows are written here only, for `simulate` and the
//! demo alike.

use crate::csvout::CsvOut;
use crate::output::{BackgroundWriter, Output, OutputError};
use crate::time::Stamp;
use duckiebot::{EncoderEvent, Pose2, TruthSample};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Columns of a simulation's `truth.csv`.
pub const TRUTH_HEADER: &str = "t,x,y,theta,v,omega,wheel_speed_left,wheel_speed_right";
/// Columns of an `encoders.csv` of encoder messages.
pub const EVENTS_HEADER: &str = "t,wheel,ticks";
/// Columns of a pose CSV.
pub const POSE_HEADER: &str = "t,x,y,theta";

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
    /// Starts `path` with `header`.
    pub fn create(path: PathBuf, header: &str) -> Result<Self, OutputError> {
        let file = Output::create(&path)?;
        let csv = CsvOut::new(BackgroundWriter::new(file), header)
            .map_err(|e| OutputError::io(&path, e))?;
        Ok(Self { path, csv })
    }

    /// Writes the rest and renames the file over its target.
    pub fn commit(self) -> Result<(), OutputError> {
        let path = self.path;
        self.csv
            .finish()
            .and_then(BackgroundWriter::finish)
            .map_err(|e| OutputError::io(&path, e))?
            .commit()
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
        /// `truth.csv`.
        truth: StreamedCsv,
        /// `encoders.csv`.
        events: StreamedCsv,
    },
    /// One MCAP file.
    #[cfg(feature = "mcap")]
    Mcap(crate::mcapout::McapPoses),
}

impl SimOutputs {
    /// `truth.csv` and `encoders.csv` in the folder `dir` (created if
    /// missing).
    pub fn csv(dir: &Path) -> Result<Self, OutputError> {
        crate::output::prepare_dir(dir)?;
        Ok(SimOutputs::Csv {
            truth: StreamedCsv::create(dir.join("truth.csv"), TRUTH_HEADER)?,
            events: StreamedCsv::create(dir.join("encoders.csv"), EVENTS_HEADER)?,
        })
    }

    /// One MCAP file, ticks of encoders of `resolution` ticks per turn.
    #[cfg(feature = "mcap")]
    pub fn mcap(path: &Path, resolution: u32) -> Result<Self, OutputError> {
        Ok(SimOutputs::Mcap(crate::mcapout::McapPoses::create(
            path,
            "/duckiebot/truth",
            resolution,
        )?))
    }

    /// One truth sample, at `t`.
    pub fn truth(&mut self, t: Stamp, s: &TruthSample) -> io::Result<()> {
        match self {
            SimOutputs::Csv { truth, .. } => truth_row(&mut truth.csv, t, s),
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => {
                use crate::pipeline::PoseSink;
                let sample = duckiebot::OdometrySample {
                    t: s.t,
                    pose: s.pose,
                };
                m.pose(t, &sample, None)
            }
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
        }
    }

    /// Finishes every file: each appears whole.
    pub fn commit(self) -> Result<(), OutputError> {
        match self {
            SimOutputs::Csv { truth, events } => {
                truth.commit()?;
                events.commit()
            }
            #[cfg(feature = "mcap")]
            SimOutputs::Mcap(m) => m.commit(),
        }
    }
}
