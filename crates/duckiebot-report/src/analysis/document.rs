//! The analysis as a document (docs/RESULTS.md): what `duckiebot report
//! --json` prints and the Python package's `report` returns.

use super::Analysis;
use duckiebot::calibration::Calibration;
use duckiebot::{Explain, Naming};
use duckiebot_io::OdometrySummary;
use duckiebot_io::pipeline::GyroDocument;
use serde::Serialize;

/// One stream's timing: `name`, `count`, `first` and `last` (exact
/// decimal seconds, as text), `rate` (Hz), `gaps` (steps over 0.25 s),
/// `longest_gap` (the longest step between two messages, s: `logs info`'s
/// max gap), `duplicates`, `back_steps`.
#[derive(Debug, Clone, Serialize)]
pub struct StreamDocument {
    /// The stream.
    pub name: String,
    /// Messages.
    pub count: u64,
    /// The first and last stamps.
    pub first: Option<String>,
    /// (See `first`.)
    pub last: Option<String>,
    /// Messages per second.
    pub rate: f64,
    /// Steps longer than a quarter second.
    pub gaps: u64,
    /// The longest step between two messages, s (`logs info`'s max gap).
    pub longest_gap: f64,
    /// Messages sent twice.
    pub duplicates: u64,
    /// Messages stamped before the one before.
    pub back_steps: u64,
}

/// One method's run: `method` and the odometry document's keys.
#[derive(Serialize)]
pub struct MethodDocument<'a> {
    /// How the poses were estimated.
    pub method: &'static str,
    /// The run.
    #[serde(flatten)]
    pub summary: &'a OdometrySummary,
}

/// The clock offset to the truth, as every comparison puts it.
pub use duckiebot_io::ClockOffset as OffsetDocument;

/// The document: `log`, `origin`, `streams`, `methods` (wheel odometry,
/// calibrated, gyro-aided), with a truth `clock_offset`, when asked
/// `calibration` (the calibration's document, or `{error}`), with an IMU
/// `gyro`, and `warnings`.
#[derive(Serialize)]
pub struct AnalysisDocument<'a> {
    /// The encoder log.
    pub log: String,
    /// Its first stamp.
    pub origin: String,
    /// Each stream's timing.
    pub streams: Vec<StreamDocument>,
    /// Each method's run.
    pub methods: Vec<MethodDocument<'a>>,
    /// The truth's clock against the encoders'.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_offset: Option<OffsetDocument>,
    /// The calibration, or why it failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationDocument<'a>>,
    /// The gyro's part.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gyro: Option<GyroDocument<'a>>,
    /// What the user should know.
    pub warnings: Vec<String>,
}

/// A calibration, or why it failed.
#[derive(Serialize)]
#[serde(untagged)]
pub enum CalibrationDocument<'a> {
    /// Found.
    Found(&'a Calibration),
    /// Not found.
    Failed {
        /// Why.
        error: String,
    },
}

impl Analysis {
    /// The methods run: label and (poses, summary).
    pub fn methods(&self) -> Vec<(&'static str, &super::Poses, &OdometrySummary)> {
        let mut v = vec![(
            super::wheel_label(self.method),
            &self.wheels.0,
            &self.wheels.1,
        )];
        if let Some((p, s)) = &self.calibrated {
            v.push(("wheel odometry, calibrated", p, s));
        }
        if let Some((p, s, _)) = &self.gyro {
            v.push(("gyro-aided (ekf)", p, s));
        }
        v
    }

    /// The document, errors' options spelled by `naming`.
    pub fn document(&self, naming: &dyn Naming) -> AnalysisDocument<'_> {
        let streams = self
            .streams
            .iter()
            .map(|s| {
                let st = &s.stats;
                StreamDocument {
                    name: s.name.clone(),
                    count: st.count,
                    first: st.span.map(|(a, _)| a.to_string()),
                    last: st.span.map(|(_, b)| b.to_string()),
                    rate: st.rate(),
                    gaps: st.gaps,
                    longest_gap: st.longest_step,
                    duplicates: st.duplicates,
                    back_steps: st.back_steps,
                }
            })
            .collect();
        let methods = self
            .methods()
            .into_iter()
            .map(|(method, _, summary)| MethodDocument { method, summary })
            .collect();
        let clock_offset = self.offset.as_ref().map(|o| match o {
            Ok(value) => OffsetDocument::Found {
                value: *value,
                given: self.offset_given,
            },
            Err(e) => OffsetDocument::Failed {
                error: e.explain(naming),
            },
        });
        let calibration = self.calibration.as_ref().map(|c| match c {
            Ok(c) => CalibrationDocument::Found(c),
            Err(e) => CalibrationDocument::Failed {
                error: e.explain(naming),
            },
        });
        AnalysisDocument {
            log: self.log.display().to_string(),
            origin: self.origin.to_string(),
            streams,
            methods,
            clock_offset,
            calibration,
            gyro: self.gyro.as_ref().map(|(_, _, g)| GyroDocument {
                fusion: duckiebot::options::defaults::FUSION,
                summary: g,
            }),
            warnings: self.warnings.clone(),
        }
    }
}
