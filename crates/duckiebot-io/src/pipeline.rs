//! Encoder log in, poses out: the streaming job behind `duckiebot odometry`.

use crate::csvlog::{EncoderCsv, EncoderRow, LogFormat, Truth};
use crate::csvout::CsvOut;
use crate::error::InputError;
use duckiebot::{
    EventOdometry, Odometry, OdometryError, OdometrySample, PairedOdometry, Pairing, Pose2,
    PoseStep, RobotParams, WheelNoise,
};
use std::io::{self, Read, Write};

/// How to run the odometry.
#[derive(Debug, Clone)]
pub struct OdometryConfig {
    /// The robot (already validated).
    pub params: RobotParams,
    /// Pose step.
    pub method: PoseStep,
    /// How separate wheel events are paired.
    pub pairing: Pairing,
    /// Longest silence of one wheel bridged by interpolation, s.
    pub max_gap: f64,
    /// Propagate the covariance with this noise model.
    pub noise: Option<WheelNoise>,
}

/// The header of the pose CSV, with or without covariance columns.
pub fn pose_header(covariance: bool) -> &'static str {
    if covariance {
        "t,x,y,theta,var_x,var_y,var_theta"
    } else {
        "t,x,y,theta"
    }
}

/// Errors of the job: bad input (exit 2) or a failed write (exit 1).
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The input is wrong.
    #[error(transparent)]
    Input(#[from] InputError),
    /// Writing the output failed.
    #[error("writing the output: {0}")]
    Output(#[from] io::Error),
}

/// Position error of the estimate against the ground truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSummary {
    /// Estimates that fell inside the truth's time span.
    pub compared: u64,
    /// Error of the last compared estimate, m.
    pub final_error: f64,
    /// RMS over the compared estimates, m.
    pub rms_error: f64,
    /// Largest, m.
    pub max_error: f64,
}

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometrySummary {
    /// Rows read (= rows written).
    pub rows: u64,
    /// Time span of the log, s.
    pub t_first: f64,
    /// s.
    pub t_last: f64,
    /// The last pose.
    pub final_pose: Pose2,
    /// Path length of the estimate, m.
    pub distance: f64,
    /// Against the truth, when given.
    pub error: Option<ErrorSummary>,
}

/// Accumulates the summary and writes each estimate.
/// Where the estimates go: a CSV file, or another format (MCAP).
pub trait PoseSink {
    /// Writes one estimate (and its covariance, when propagated).
    fn pose(
        &mut self,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> io::Result<()>;
}

impl<W: Write> PoseSink for CsvOut<W> {
    /// One row `t,x,y,theta[,var_x,var_y,var_theta]`.
    #[inline]
    fn pose(
        &mut self,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> io::Result<()> {
        let r = self
            .float(s.t)
            .float(s.pose.x)
            .float(s.pose.y)
            .float(s.pose.theta);
        if let Some(c) = covariance {
            r.float(c[0][0]).float(c[1][1]).float(c[2][2]);
        }
        self.end()
    }
}

struct Sink<'a, O: PoseSink> {
    out: &'a mut O,
    truth: Option<(&'a Truth, Option<Pose2>)>,
    rows: u64,
    t_first: f64,
    last: Option<OdometrySample>,
    distance: f64,
    errors: (u64, f64, f64, f64),
    failed: Option<io::Error>,
}

impl<O: PoseSink> Sink<'_, O> {
    #[inline]
    fn take(&mut self, s: OdometrySample, covariance: Option<duckiebot::Covariance3>) {
        if let Some(prev) = self.last {
            self.distance += s.pose.distance(&prev.pose);
        } else {
            self.t_first = s.t;
        }
        self.last = Some(s);
        self.rows += 1;
        if let Some((truth, frame)) = &mut self.truth {
            // Compare in the truth's frame: the estimate starts where the
            // truth is at the log's first timestamp.
            // (Or where it starts, if the log starts first.)
            let origin = *frame
                .get_or_insert_with(|| truth.pose_at(s.t).unwrap_or_else(|| truth.first_pose()));
            if let Some(real) = truth.pose_at(s.t) {
                let e = origin.compose(&s.pose).distance(&real);
                let (n, sum, max, _) = self.errors;
                self.errors = (n + 1, sum + e * e, max.max(e), e);
            }
        }
        if let Err(e) = self.out.pose(&s, covariance) {
            self.failed.get_or_insert(e);
        }
    }

    fn summary(self) -> Result<OdometrySummary, PipelineError> {
        if let Some(e) = self.failed {
            return Err(e.into());
        }
        let last = self.last.expect("at least one row");
        let (n, sum, max, final_error) = self.errors;
        Ok(OdometrySummary {
            rows: self.rows,
            t_first: self.t_first,
            t_last: last.t,
            final_pose: last.pose,
            distance: self.distance,
            error: self.truth.map(|_| ErrorSummary {
                compared: n,
                final_error,
                rms_error: if n > 0 {
                    (sum / n as f64).sqrt()
                } else {
                    f64::NAN
                },
                max_error: max,
            }),
        })
    }
}

/// Where encoder rows come from: a CSV file, or messages already decoded.
pub trait EncoderSource {
    /// The next row, `None` at the end.
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError>;
    /// Position of the last row (CSV line, or message number), for errors.
    fn line(&self) -> u64;
    /// The input's name.
    fn file(&self) -> &std::path::Path;
    /// Which format the rows have.
    fn format(&self) -> LogFormat;
}

impl<R: Read> EncoderSource for EncoderCsv<R> {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        EncoderCsv::next_row(self)
    }
    fn line(&self) -> u64 {
        EncoderCsv::line(self)
    }
    fn file(&self) -> &std::path::Path {
        EncoderCsv::file(self)
    }
    fn format(&self) -> LogFormat {
        EncoderCsv::format(self)
    }
}

/// Encoder events already in memory (from a bag), in time order.
pub struct EventList {
    /// (t, wheel, raw count).
    pub events: Vec<(f64, duckiebot::Wheel, i64)>,
    /// The file they came from.
    pub file: std::path::PathBuf,
    next: usize,
}

impl EventList {
    /// Over `events` from `file`.
    pub fn new(events: Vec<(f64, duckiebot::Wheel, i64)>, file: &std::path::Path) -> Self {
        Self {
            events,
            file: file.to_owned(),
            next: 0,
        }
    }
}

impl EncoderSource for EventList {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        let row = self
            .events
            .get(self.next)
            .map(|&(t, wheel, ticks)| EncoderRow::Event { t, wheel, ticks });
        self.next += 1;
        Ok(row)
    }
    fn line(&self) -> u64 {
        self.next as u64
    }
    fn file(&self) -> &std::path::Path {
        &self.file
    }
    fn format(&self) -> LogFormat {
        LogFormat::Events
    }
}

/// Rows per block handed to [`PairedOdometry::push_all`].
const BLOCK: usize = 4096;

/// Reads `log` to the end, writing one pose row per input row to `out`
/// (streaming: memory does not grow with the file).
pub fn run_odometry<S: EncoderSource, O: PoseSink>(
    log: &mut S,
    out: &mut O,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<OdometrySummary, PipelineError> {
    let p = &config.params;
    let mut odometry = Odometry::new(p, config.method);
    if let Some(noise) = config.noise {
        odometry = odometry.with_noise(noise);
    }
    let mut sink = Sink {
        out,
        truth: truth.map(|t| (t, None)),
        rows: 0,
        t_first: 0.0,
        last: None,
        distance: 0.0,
        errors: (0, 0.0, 0.0, f64::NAN),
        failed: None,
    };
    let file = log.file().to_owned();
    let format = log.format();
    let refused = |line: u64, e: OdometryError| {
        let field = match (&e, format) {
            (OdometryError::Count { wheel, .. }, LogFormat::Paired) => wheel,
            (OdometryError::Count { .. }, LogFormat::Events) => "ticks",
            _ => "t",
        };
        PipelineError::Input(InputError::at(
            &file,
            Some(line),
            Some(field),
            e.to_string(),
        ))
    };
    match format {
        LogFormat::Paired => {
            let mut odo = PairedOdometry::new(odometry, p.counter_bits);
            let mut block = Vec::with_capacity(BLOCK);
            let mut lines = Vec::with_capacity(BLOCK);
            loop {
                block.clear();
                lines.clear();
                while block.len() < BLOCK {
                    match log.next_row()? {
                        Some(EncoderRow::Paired { t, left, right }) => {
                            block.push((t, left, right));
                            lines.push(log.line());
                        }
                        Some(EncoderRow::Event { .. }) => {
                            unreachable!("a paired log yields paired rows")
                        }
                        None => break,
                    }
                }
                if config.noise.is_some() {
                    for (&(t, l, r), &line) in block.iter().zip(&lines) {
                        let s = odo.push(t, l, r).map_err(|e| refused(line, e))?;
                        sink.take(s, odo.odometry().covariance());
                    }
                } else {
                    odo.push_all(block.iter().copied(), |s| sink.take(s, None))
                        .map_err(|(i, e)| refused(lines[i], e))?;
                }
                // A failed write ends the job at once.
                if block.len() < BLOCK || sink.failed.is_some() {
                    break;
                }
            }
        }
        LogFormat::Events => {
            let mut odo =
                EventOdometry::new(odometry, config.pairing, p.counter_bits, config.max_gap);
            while let Some(row) = log.next_row()? {
                let EncoderRow::Event { t, wheel, ticks } = row else {
                    unreachable!("an event log yields events")
                };
                odo.push(t, wheel, ticks)
                    .map_err(|e| refused(log.line(), e))?;
                while let Some(s) = odo.pop_ready() {
                    sink.take(s, odo.odometry().covariance());
                }
                if sink.failed.is_some() {
                    break;
                }
            }
            odo.finish();
            while let Some(s) = odo.pop_ready() {
                sink.take(s, odo.odometry().covariance());
            }
        }
    }
    if sink.rows == 0 {
        return Err(InputError::at(&file, None, None, "no rows: the log has a header only").into());
    }
    sink.summary()
}
