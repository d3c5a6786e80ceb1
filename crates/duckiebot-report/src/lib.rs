//! # duckiebot-report — a report on a log
//!
//! The analysis of an encoder log (with a truth, an IMU, a calibration),
//! as a library call that returns a document: the same for `duckiebot
//! report` and the Python package's `report`. Then its pictures (SVG,
//! [`plot`]) and one self-contained HTML page (inline SVG, no network),
//! written as a set: the page and its pictures appear together, or none.
//!
//! | module | what |
//! |---|---|
//! | [`analysis`] | the passes over the log, [`Analysis`], its document |
//! | [`plot`] | the pictures: trajectories, quantities against time |
//! | [`html`] | the pieces of a page |

pub mod analysis;
pub mod html;
mod page;
pub mod plot;

pub use analysis::{Analysis, AnalysisDocument, Progress, ReportInputs, ReportOptions, analyse};
pub use page::Pictures;

use duckiebot::{Naming, OptionError};
use duckiebot_io::{InputError, OutputError, PipelineError};
use std::path::{Path, PathBuf};

/// Why a report was not made: bad input (exit 2), or a failure (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// An option out of its range.
    #[error(transparent)]
    Option(#[from] OptionError),
    /// A log is wrong.
    #[error(transparent)]
    Input(#[from] InputError),
    /// An odometry pass failed.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// Not one log, nor a left and a right one.
    #[error("a report reads one encoder log, or a left and a right one-wheel CSV file: {0} given")]
    Logs(usize),
    /// A calibration asked of a report with no ground truth.
    #[error("a calibration needs a ground truth: give one, or a bag or MCAP log that holds one")]
    NoTruth,
    /// Drawing failed.
    #[error("plotting: {0}")]
    Plot(String),
    /// Writing failed, or the folder cannot take the report.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A report drawn: its pictures (by file name) and its page.
pub struct Rendered {
    /// The pictures, SVG.
    pub pictures: Pictures,
    /// The page, the pictures inline.
    pub html: String,
}

/// The files a report writes in its folder.
pub const FILES: [&str; 7] = [
    "report.html",
    "trajectory.svg",
    "error.svg",
    "heading.svg",
    "wheels.svg",
    "timing.svg",
    "heading_error.svg",
];

impl Analysis {
    /// Its pictures and page, options in its advice spelled by `naming`.
    pub fn render(&self, naming: &dyn Naming) -> Result<Rendered, ReportError> {
        let page = page::Page::of(self, naming);
        let pictures = page.pictures().map_err(ReportError::Plot)?;
        let html = page.html(&pictures);
        Ok(Rendered { pictures, html })
    }
}

impl Rendered {
    /// Writes `report.html` and the pictures into `dir` (made if need be),
    /// all or none; the page's path.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, ReportError> {
        let names = self.pictures.iter().map(|(name, _)| *name);
        let mut set = duckiebot_io::FileSet::new(dir, "report", names.chain([FILES[0]]))?;
        for (name, svg) in &self.pictures {
            set.add(name, svg.as_bytes())?;
        }
        set.add(FILES[0], self.html.as_bytes())?;
        set.commit()?;
        Ok(dir.join(FILES[0]))
    }
}
