//! Encoder log in, poses out: the streaming job behind `duckiebot odometry`.

use crate::csvlog::{EncoderCsv, EncoderRow, LogFormat, Truth};
use crate::csvout::CsvOut;
use crate::error::InputError;
use crate::imulog::ImuSource;
use crate::job::odometry::{JobSummary, OdometryJob, Refused, Stream, Take, Warning};
use crate::time::Stamp;
use duckiebot::options::defaults;
use duckiebot::{
    FusedSample, Odometry, OdometryError, OdometrySample, PairedOdometry, Pairing, Pose2, PoseStep,
    RobotParams, WheelNoise,
};
use duckiebot::{Opt, OptionError};
use std::io::{self, Read, Write};
use std::path::Path;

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
    /// Refuse count changes faster than this wheel speed, rad/s
    /// ([`duckiebot::MAX_WHEEL_SPEED`] for a Duckiebot; ∞ for none).
    pub max_wheel_speed: f64,
}

impl OdometryConfig {
    /// The defaults for a robot: the exact step, interpolation, gaps up to
    /// half a second, no covariance, wheels up to 100 rad/s.
    pub fn default_for(params: &RobotParams) -> Self {
        Self {
            params: params.clone(),
            method: defaults::METHOD,
            pairing: defaults::PAIRING,
            max_gap: defaults::MAX_GAP,
            noise: None,
            max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
        }
    }

    /// Each option within what it takes ([`Opt::range`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        Opt::MaxGap.check(self.max_gap)?;
        Opt::MaxWheelSpeed.check(self.max_wheel_speed)?;
        if let Some(n) = &self.noise {
            n.validate()?;
        }
        Ok(())
    }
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

pub use duckiebot::truth::ErrorSummary;

/// What a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometrySummary {
    /// Rows read (= rows written).
    pub rows: u64,
    /// Time span of the log.
    pub t_first: Stamp,
    /// The last row's time.
    pub t_last: Stamp,
    /// The last pose.
    pub final_pose: Pose2,
    /// Path length of the estimate, m.
    pub distance: f64,
    /// Against the truth, when given.
    pub error: Option<ErrorSummary>,
}

/// A pose as a document's `{x, y, theta}` (−0 written as 0).
#[derive(serde::Serialize)]
struct PoseDoc {
    x: f64,
    y: f64,
    theta: f64,
}

impl From<Pose2> for PoseDoc {
    fn from(p: Pose2) -> Self {
        Self {
            x: p.x + 0.0,
            y: p.y + 0.0,
            theta: p.theta + 0.0,
        }
    }
}

/// `rows`, `t_first`, `t_last` (exact decimal seconds, as text),
/// `duration` (s), `distance` (m), `final_pose` {x, y, theta}, and with a
/// truth `error` {compared, final, rms, max} (m).
impl serde::Serialize for OdometrySummary {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        #[derive(serde::Serialize)]
        struct Heading {
            #[serde(rename = "final")]
            final_error: f64,
            rms: f64,
            max: f64,
        }
        #[derive(serde::Serialize)]
        struct Error {
            compared: u64,
            #[serde(rename = "final")]
            final_error: f64,
            rms: f64,
            max: f64,
            #[serde(skip_serializing_if = "Option::is_none")]
            heading: Option<Heading>,
        }
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("rows", &self.rows)?;
        m.serialize_entry("t_first", &self.t_first.to_string())?;
        m.serialize_entry("t_last", &self.t_last.to_string())?;
        m.serialize_entry("duration", &self.t_last.seconds_since(self.t_first))?;
        m.serialize_entry("distance", &self.distance)?;
        m.serialize_entry("final_pose", &PoseDoc::from(self.final_pose))?;
        if let Some(e) = self.error {
            m.serialize_entry(
                "error",
                &Error {
                    compared: e.compared,
                    final_error: e.final_error,
                    rms: e.rms_error,
                    max: e.max_error,
                    heading: e.heading.map(|h| Heading {
                        final_error: h.final_error,
                        rms: h.rms_error,
                        max: h.max_error,
                    }),
                },
            )?;
        }
        m.end()
    }
}

/// The document of an odometry run (docs/RESULTS.md): what `duckiebot
/// odometry --json` prints and the Python package's `odometry` returns
/// beside its arrays. `log`, the [`OdometrySummary`]'s keys, and with an
/// IMU `gyro` {fusion, imu_samples, bias, bias_stderr, slips [{t0, t1,
/// turn}], more_slips, warnings}.
#[derive(serde::Serialize)]
pub struct OdometryDocument<'a> {
    /// The log: its path, or `arrays`.
    pub log: String,
    /// The run.
    #[serde(flatten)]
    pub summary: &'a OdometrySummary,
    /// The truth's clock against the encoders', with a truth.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub clock_offset: Option<&'a crate::ClockOffset>,
    /// The gyro's part, when gyro-aided.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gyro: Option<GyroDocument<'a>>,
}

/// The gyro's part of an [`OdometryDocument`].
pub struct GyroDocument<'a> {
    /// How the gyro and the wheels were combined.
    pub fusion: duckiebot::Fusion,
    /// What the gyro-aided run found.
    pub summary: &'a GyroSummary,
}

impl serde::Serialize for GyroDocument<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        #[derive(serde::Serialize)]
        struct Slip {
            t0: String,
            t1: String,
            turn: f64,
        }
        let g = self.summary;
        let slips: Vec<Slip> = g
            .slips
            .iter()
            .map(|(a, b, turn)| Slip {
                t0: a.to_string(),
                t1: b.to_string(),
                turn: *turn,
            })
            .collect();
        let mut m = s.serialize_map(Some(7))?;
        m.serialize_entry("fusion", self.fusion.name())?;
        m.serialize_entry("imu_samples", &g.imu_samples)?;
        m.serialize_entry("bias", &g.bias.0)?;
        m.serialize_entry("bias_stderr", &g.bias.1)?;
        m.serialize_entry("slips", &slips)?;
        m.serialize_entry("more_slips", &g.more_slips)?;
        let warnings: Vec<String> = g.warnings.iter().map(ToString::to_string).collect();
        m.serialize_entry("warnings", &warnings)?;
        m.end()
    }
}

/// Where the estimates go: a CSV file, or another format (MCAP).
pub trait PoseSink {
    /// Writes one estimate at the exact time `t` of its input row (and its
    /// covariance, when propagated).
    fn pose(
        &mut self,
        t: Stamp,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> io::Result<()>;

    /// Writes one gyro-aided estimate; by default as a pose with its
    /// covariance.
    fn fused(&mut self, t: Stamp, s: &FusedSample) -> io::Result<()> {
        let sample = OdometrySample {
            t: s.t,
            pose: s.pose,
        };
        self.pose(t, &sample, Some(s.covariance))
    }
}

/// The header of gyro-aided odometry's CSV.
pub const FUSED_HEADER: &str = "t,x,y,theta,var_x,var_y,var_theta,gyro_bias,slip";

impl<W: Write> CsvOut<W> {
    /// One row of [`FUSED_HEADER`].
    pub fn fused_row(&mut self, t: Stamp, s: &FusedSample) -> io::Result<()> {
        let c = &s.covariance;
        self.stamp(t)
            .float(s.pose.x)
            .float(s.pose.y)
            .float(s.pose.theta)
            .float(c[(0, 0)])
            .float(c[(1, 1)])
            .float(c[(2, 2)])
            .float(s.bias.0)
            .int(i64::from(s.slip));
        self.end()
    }
}

impl<W: Write> PoseSink for CsvOut<W> {
    fn fused(&mut self, t: Stamp, s: &FusedSample) -> io::Result<()> {
        self.fused_row(t, s)
    }

    /// One row `t,x,y,theta[,var_x,var_y,var_theta]`.
    #[inline]
    fn pose(
        &mut self,
        t: Stamp,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> io::Result<()> {
        let r = self
            .stamp(t)
            .float(s.pose.x)
            .float(s.pose.y)
            .float(s.pose.theta);
        if let Some(c) = covariance {
            r.float(c[(0, 0)]).float(c[(1, 1)]).float(c[(2, 2)]);
        }
        self.end()
    }
}

/// A run's summary, estimate by estimate: rows, span, distance, the last
/// pose and, against a truth, the position errors (compared in the truth's
/// frame from the truth's pose at the log's first stamp).
pub struct Tally<'a> {
    truth: Option<(&'a Truth, Option<Pose2>)>,
    rows: u64,
    t_first: Stamp,
    t_last: Stamp,
    last: Option<OdometrySample>,
    distance: f64,
    errors: duckiebot::truth::Errors,
}

impl<'a> Tally<'a> {
    /// An empty tally, against `truth` if given.
    pub fn new(truth: Option<&'a Truth>) -> Self {
        Tally {
            truth: truth.map(|t| (t, None)),
            rows: 0,
            t_first: Stamp::default(),
            t_last: Stamp::default(),
            last: None,
            distance: 0.0,
            errors: duckiebot::truth::Errors::default(),
        }
    }

    /// Estimates counted so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Counts the estimate for the input row stamped `t`.
    #[inline]
    pub fn account(&mut self, t: Stamp, s: OdometrySample) {
        if let Some(prev) = self.last {
            self.distance += s.pose.distance(&prev.pose);
        } else {
            self.t_first = t;
        }
        self.t_last = t;
        self.last = Some(s);
        self.rows += 1;
        if let Some((truth, frame)) = &mut self.truth {
            // Compare in the truth's frame: the estimate starts where the
            // truth is at the log's first timestamp.
            // (Or where it starts, if the log starts first.)
            let origin = *frame
                .get_or_insert_with(|| truth.pose_at(t).unwrap_or_else(|| truth.first_pose()));
            if let Some(real) = truth.pose_at(t) {
                let estimate = origin.compose(&s.pose);
                let d = estimate.distance(&real);
                self.errors
                    .travel(s.t, (estimate.x, estimate.y), (real.x, real.y));
                if truth.has_heading() {
                    self.errors.push_pose(d, estimate.theta - real.theta);
                } else {
                    self.errors.push(d);
                }
            }
        }
    }

    /// Refuses a truth whose travel is far from the estimate's: in other
    /// units, or of another run ([`duckiebot::truth::check_scale`]), naming
    /// its file.
    pub fn check_truth(&self) -> Result<(), InputError> {
        match self.truth {
            Some((truth, _)) => self
                .errors
                .check_scale()
                .map_err(|e| InputError::at(&truth.file, None, None, e.to_string())),
            None => Ok(()),
        }
    }

    /// The summary (`None` before any estimate).
    pub fn summary(&self) -> Option<OdometrySummary> {
        let last = self.last?;
        Some(OdometrySummary {
            rows: self.rows,
            t_first: self.t_first,
            t_last: self.t_last,
            final_pose: last.pose,
            distance: self.distance,
            error: self.truth.map(|_| self.errors.summary()),
        })
    }
}

/// The errors of `estimates` (each its stamp and pose, in the order they
/// were made) against `truth` (on their clock: moved by its
/// [`crate::ClockOffset`] first), counted as `odometry --truth` counts
/// them: in the truth's frame from its pose at the first estimate, a truth
/// in other units refused. `None` for no estimate.
pub fn compare_with_truth(
    truth: &Truth,
    estimates: impl IntoIterator<Item = (Stamp, Pose2)>,
) -> Result<Option<OdometrySummary>, InputError> {
    let mut tally = Tally::new(Some(truth));
    let mut first = None;
    for (t, pose) in estimates {
        let origin = *first.get_or_insert(t);
        tally.account(
            t,
            OdometrySample {
                t: t.seconds_since(origin),
                pose,
            },
        );
    }
    tally.check_truth()?;
    Ok(tally.summary())
}

impl<O: PoseSink + ?Sized> Take for Sink<'_, O> {
    #[inline]
    fn wheels(&mut self, t: Stamp, s: OdometrySample, covariance: Option<duckiebot::Covariance3>) {
        self.take(t, s, covariance)
    }
    fn fused(&mut self, t: Stamp, s: &FusedSample) {
        self.take_fused(t, s)
    }
}

/// Accumulates the summary and writes each estimate.
struct Sink<'a, O: PoseSink + ?Sized> {
    out: &'a mut O,
    tally: Tally<'a>,
    failed: Option<io::Error>,
}

impl<'a, O: PoseSink + ?Sized> Sink<'a, O> {
    fn new(out: &'a mut O, truth: Option<&'a Truth>) -> Self {
        Sink {
            out,
            tally: Tally::new(truth),
            failed: None,
        }
    }

    /// Takes the estimate for the input row stamped `t`.
    #[inline]
    fn take(&mut self, t: Stamp, s: OdometrySample, covariance: Option<duckiebot::Covariance3>) {
        self.account(t, s);
        if let Err(e) = self.out.pose(t, &s, covariance) {
            self.failed.get_or_insert(e);
        }
    }

    #[inline]
    fn account(&mut self, t: Stamp, s: OdometrySample) {
        self.tally.account(t, s);
    }

    /// Takes a gyro-aided estimate for the input row stamped `t`.
    fn take_fused(&mut self, t: Stamp, s: &FusedSample) {
        self.account(
            t,
            OdometrySample {
                t: s.t,
                pose: s.pose,
            },
        );
        if let Err(e) = self.out.fused(t, s) {
            self.failed.get_or_insert(e);
        }
    }

    /// Takes every estimate `job` has ready.
    fn drain(&mut self, job: &mut OdometryJob) {
        job.drain_into(self)
    }

    fn summary(self) -> Result<OdometrySummary, PipelineError> {
        if let Some(e) = self.failed {
            return Err(e.into());
        }
        Ok(self.tally.summary().expect("at least one row"))
    }
}

/// Where encoder rows come from: a CSV file, two one-wheel files, or
/// messages already decoded.
pub trait EncoderSource {
    /// The next row, `None` at the end.
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError>;
    /// Position of the last row (CSV line, or message number), for errors.
    fn line(&self) -> u64;
    /// The file of the last row.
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

/// Refuses a row of another kind than its source's format says (a paired
/// row from an event log, or the reverse): an [`EncoderSource`] written
/// outside this crate can yield one.
pub(crate) fn check_row(log: &impl EncoderSource, row: &EncoderRow) -> Result<(), InputError> {
    let paired = matches!(row, EncoderRow::Paired { .. });
    if paired == (log.format() == LogFormat::Paired) {
        Ok(())
    } else {
        Err(mixed_row(log, paired))
    }
}

/// The error of [`check_row`].
fn mixed_row(log: &impl EncoderSource, paired: bool) -> InputError {
    InputError::at(
        log.file(),
        Some(log.line()),
        None,
        format!(
            "a {} row in a log read as {:?}",
            if paired { "paired" } else { "one-wheel" },
            log.format()
        ),
    )
}

/// Encoder events already in memory (from a bag), in time order.
pub struct EventList {
    /// (t, wheel, raw count).
    pub events: Vec<crate::log::Tick>,
    /// The file they came from.
    pub file: std::path::PathBuf,
    next: usize,
}

impl EventList {
    /// Over `events` from `file`.
    pub fn new(events: Vec<crate::log::Tick>, file: &std::path::Path) -> Self {
        Self {
            events,
            file: file.to_owned(),
            next: 0,
        }
    }
}

impl EncoderSource for EventList {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        let row = self.events.get(self.next).map(|e| EncoderRow::Event {
            t: e.t,
            wheel: e.wheel,
            ticks: e.count,
        });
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

/// The most two one-wheel files' first stamps may differ, s.
const MAX_START_APART: f64 = 60.0;

/// Two one-wheel files (`rostopic echo -p` of each encoder topic) read as
/// one event log: merged by time as they stream (ties: left first).
pub struct WheelPair<R: Read> {
    sides: [EncoderCsv<R>; 2],
    /// Each side's next row and its line.
    heads: [Option<(EncoderRow, u64)>; 2],
    /// The side and line of the row last returned.
    last: (usize, u64),
}

impl<R: Read> WheelPair<R> {
    /// Over the left and the right wheel's files (each of format
    /// [`LogFormat::OneWheel`]).
    pub fn new(left: EncoderCsv<R>, right: EncoderCsv<R>) -> Result<Self, InputError> {
        let mut sides = [
            left.for_wheel(duckiebot::Wheel::Left),
            right.for_wheel(duckiebot::Wheel::Right),
        ];
        for s in &sides {
            if s.format() != LogFormat::OneWheel {
                return Err(InputError::at(
                    s.file(),
                    Some(1),
                    None,
                    "two encoder files are one wheel each: this one's header is a whole log (give it alone)",
                ));
            }
        }
        let mut heads = [None, None];
        for (h, side) in heads.iter_mut().zip(&mut sides) {
            *h = side.next_row()?.map(|r| (r, side.line()));
        }
        // Two files of one robot's run start within a minute of each other;
        // otherwise they are on different clocks, or of different runs.
        if let (Some((l, _)), Some((r, _))) = (&heads[0], &heads[1]) {
            let apart = r.t().seconds_since(l.t()).abs();
            if apart > MAX_START_APART {
                return Err(InputError::at(
                    sides[1].file(),
                    None,
                    Some("t"),
                    format!(
                        "starts at {} s, {apart:.3} s from the left wheel's file ({} s at {}): the two files are on different clocks or of different runs",
                        r.t(),
                        l.t(),
                        sides[0].file().display()
                    ),
                ));
            }
        }
        Ok(Self {
            sides,
            heads,
            last: (0, 0),
        })
    }
}

impl<R: Read> EncoderSource for WheelPair<R> {
    fn next_row(&mut self) -> Result<Option<EncoderRow>, InputError> {
        let k = match (&self.heads[0], &self.heads[1]) {
            (None, None) => return Ok(None),
            (Some(_), None) => 0,
            (None, Some(_)) => 1,
            (Some(a), Some(b)) => usize::from(b.0.t() < a.0.t()),
        };
        let (row, line) = self.heads[k].take().expect("chosen above");
        self.last = (k, line);
        let side = &mut self.sides[k];
        self.heads[k] = side.next_row()?.map(|r| (r, side.line()));
        Ok(Some(row))
    }
    fn line(&self) -> u64 {
        self.last.1
    }
    fn file(&self) -> &std::path::Path {
        self.sides[self.last.0].file()
    }
    fn format(&self) -> LogFormat {
        LogFormat::Events
    }
}

/// A sample the model refused, as an error at `line` of `file` naming
/// the column: the wheel's count (`left`/`right` in a paired log, `ticks`
/// in an event log) or the time.
pub(crate) fn refused(
    file: &std::path::Path,
    line: u64,
    format: LogFormat,
    error: OdometryError,
) -> InputError {
    let r = Refused::Model {
        error,
        paired: format == LogFormat::Paired,
    };
    InputError::at(file, Some(line), r.field(), r.to_string()).with_remedies(r.remedies())
}

/// The odometry `config` asks for, propagating the covariance with `noise`.
fn odometry_of(config: &OdometryConfig, noise: Option<duckiebot::WheelNoise>) -> Odometry {
    let odometry =
        Odometry::new(&config.params, config.method).with_max_wheel_speed(config.max_wheel_speed);
    match noise {
        Some(noise) => odometry.with_noise(noise),
        None => odometry,
    }
}

/// Paired counts in memory (the Python package's arrays) as the rows
/// [`paired_odometry`] takes: times in seconds from the first row's, each
/// stamped to the nanosecond and checked as a file's `t` column is (finite,
/// never earlier than the row before), so that the numbers are those of
/// [`run_odometry`] on a `t,left,right` file of these rows. `file` names
/// them in errors, each row by its index.
pub fn paired_rows(
    t: &[f64],
    left: &[i64],
    right: &[i64],
    file: &Path,
) -> Result<Vec<(f64, i64, i64)>, InputError> {
    let bad = |i: usize, m: String| InputError::at(file, Some(i as u64), Some("t"), m);
    if left.len() != t.len() || right.len() != t.len() {
        return Err(InputError::at(
            file,
            None,
            None,
            format!(
                "t, left and right differ in length ({}, {}, {})",
                t.len(),
                left.len(),
                right.len()
            ),
        ));
    }
    let mut rows = Vec::with_capacity(t.len());
    let (mut origin, mut previous) = (Stamp::default(), None::<Stamp>);
    for (i, ((&s, &l), &r)) in t.iter().zip(left).zip(right).enumerate() {
        let stamp = Stamp::from_secs_f64(s)
            .ok_or_else(|| bad(i, format!("{s} is not a time in seconds")))?;
        match previous {
            Some(prev) if stamp < prev => {
                return Err(bad(
                    i,
                    format!("time {stamp} is earlier than the previous row's {prev}"),
                ));
            }
            None => origin = stamp,
            _ => {}
        }
        previous = Some(stamp);
        rows.push((stamp.seconds_since(origin), l, r));
    }
    Ok(rows)
}

/// Wheel odometry of [`paired_rows`]' rows, one estimate per row to
/// `each` in order, without the covariance (`config.noise` is not used):
/// [`run_odometry`]'s numbers without its file, summary or sink.
pub fn paired_odometry(
    rows: Vec<(f64, i64, i64)>,
    config: &OdometryConfig,
    file: &Path,
    each: impl FnMut(OdometrySample),
) -> Result<(), InputError> {
    PairedOdometry::new(odometry_of(config, None), config.params.counter_bits)
        .push_all(rows, each)
        .map_err(|(i, e)| refused(file, i as u64, LogFormat::Paired, e))
}

/// Inputs pushed between two drains of the job's estimates into the sink:
/// a wheels-only job's pose steps are taken together; a gyro-aided job's
/// estimates wait in a queue, kept short.
const BLOCK: usize = 4096;
const GYRO_BLOCK: usize = 64;

/// Reads `log` to the end, writing one pose row per input row to `out`
/// (streaming: memory does not grow with the file). Times are taken from
/// the first row's stamp, exactly ([`Stamp::seconds_since`]); each output
/// row carries its input row's stamp. A driver of [`OdometryJob`].
pub fn run_odometry<S: EncoderSource, O: PoseSink + ?Sized>(
    log: &mut S,
    out: &mut O,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<OdometrySummary, PipelineError> {
    let job = OdometryJob::new(config.clone(), None);
    drive(job, log, None::<&mut NoImu>, out, truth).map(|(s, _)| s)
}

/// The most slip stretches a run keeps to report (the rest are counted).
pub const MAX_SLIPS: usize = 10_000;

/// What gyro-aided odometry found beside the poses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GyroSummary {
    /// The stretches set aside as slip (the first [`MAX_SLIPS`]), on the
    /// log's clock.
    pub slips: Vec<(Stamp, Stamp, f64)>,
    /// Stretches beyond those kept.
    pub more_slips: u64,
    /// IMU samples read.
    pub imu_samples: u64,
    /// The bias at the end and its standard deviation, rad/s.
    pub bias: (f64, f64),
    /// What the user should know (IMU samples before the encoders, a
    /// silent IMU, …).
    pub warnings: Vec<Warning>,
}

/// The most two logs of one run may start apart, s (as [`WheelPair`]'s
/// two files).
pub const MAX_IMU_APART: f64 = 60.0;

/// The most IMU samples that may wait for the encoders (one wheel silent
/// for as long as `--max-gap` allows, at the IMU's rate).
pub const MAX_GYRO_WAITING: usize = 1_000_000;

/// Gyro-aided odometry (MODEL.md §12): `log`'s wheels and `imu`'s yaw
/// rates, merged by time (both on the robot's clock), through
/// [`duckiebot::GyroOdometry`]; one estimate per encoder row, as
/// [`run_odometry`] writes, each with the gyro's bias and whether it lies
/// in slip. Streaming: memory stays flat however long the logs. A driver
/// of [`OdometryJob`].
pub fn run_gyro_odometry<S: EncoderSource, I: ImuSource, O: PoseSink + ?Sized>(
    log: &mut S,
    imu: &mut I,
    out: &mut O,
    config: &OdometryConfig,
    fusion: duckiebot::Fusion,
    truth: Option<&Truth>,
) -> Result<(OdometrySummary, GyroSummary), PipelineError> {
    let job = OdometryJob::new(config.clone(), Some(fusion));
    let (summary, job) = drive(job, log, Some(imu), out, truth)?;
    Ok((summary, job.gyro.unwrap_or_default()))
}

/// The IMU source of a wheels-only run: none.
enum NoImu {}

impl ImuSource for NoImu {
    fn next_sample(&mut self) -> Result<Option<crate::imulog::ImuRow>, InputError> {
        match *self {}
    }
    fn line(&self) -> u64 {
        match *self {}
    }
    fn file(&self) -> &Path {
        match *self {}
    }
}

/// Feeds `job` what it wants from `log` and `imu` to their ends, every
/// estimate to `out`; a refusal named at its file and line.
fn drive<S: EncoderSource, I: ImuSource, O: PoseSink + ?Sized>(
    mut job: OdometryJob,
    log: &mut S,
    mut imu: Option<&mut I>,
    out: &mut O,
    truth: Option<&Truth>,
) -> Result<(OdometrySummary, JobSummary), PipelineError> {
    let mut sink = Sink::new(out, truth);
    let named = |e: Refused, log: &S, imu: &Option<&mut I>| -> PipelineError {
        let (file, line) = match (e.stream(), imu) {
            (Stream::Imu, Some(imu)) => (imu.file(), imu.line()),
            _ => (log.file(), log.line()),
        };
        InputError::at(file, e.at_input().then_some(line), e.field(), e.to_string())
            .with_remedies(e.remedies())
            .into()
    };
    let block = if job.gyro_aided() { GYRO_BLOCK } else { BLOCK };
    let mut read = |job: &mut OdometryJob, sink: &mut Sink<'_, O>| -> Result<(), PipelineError> {
        let mut since = 0;
        // Every `block` inputs, the estimates so far to the sink; true once
        // a write has failed (which ends the job at once).
        let mut failed = |job: &mut OdometryJob, sink: &mut Sink<'_, O>| {
            since += 1;
            if since < block {
                return false;
            }
            since = 0;
            sink.drain(job);
            // (Stopped from outside: as a failed write, the run ends.)
            if let Err(e) = crate::cancel::check_io() {
                sink.failed.get_or_insert(e);
            }
            sink.failed.is_some()
        };
        if imu.is_none() {
            // Wheels only: the rows, one after the other (what the job
            // wants is always the next).
            while let Some(r) = log.next_row()? {
                job.push(r.into()).map_err(|e| named(e, log, &imu))?;
                if failed(job, sink) {
                    return Ok(());
                }
            }
            return job.end(Stream::Encoders).map_err(|e| named(e, log, &imu));
        }
        while let Some(stream) = job.wants() {
            let pushed = match (stream, &mut imu) {
                (Stream::Imu, Some(imu)) => match imu.next_sample()? {
                    Some(s) => job.push(s.into()),
                    None => job.end(Stream::Imu),
                },
                _ => match log.next_row()? {
                    Some(r) => job.push(r.into()),
                    None => job.end(Stream::Encoders),
                },
            };
            pushed.map_err(|e| named(e, log, &imu))?;
            if failed(job, sink) {
                break;
            }
        }
        Ok(())
    };
    let result = read(&mut job, &mut sink);
    // What was read before an error is written, as it always was.
    sink.drain(&mut job);
    result?;
    if sink.failed.is_some() {
        return Err(sink.summary().expect_err("a failed write"));
    }
    let summary = job.finish().map_err(|e| named(e, log, &imu))?;
    sink.drain(&mut job);
    sink.tally.check_truth()?;
    Ok((sink.summary()?, summary))
}
