//! The report's analysis (MODEL.md §4, §9.2, §11, §12): passes over a log,
//! each streamed (the streams' timing and the wheel speeds; the clock
//! offset to a truth and, when asked, the calibration; wheel odometry;
//! gyro-aided odometry with an IMU), gathered in one [`Analysis`]. What is
//! kept to draw is thinned to a few thousand points per line, whatever the
//! log's length.

mod document;
mod passes;
mod stream;
mod thin;

pub use document::{AnalysisDocument, MethodDocument, OffsetDocument, StreamDocument};
pub use stream::Stream;
pub use thin::{MAX_POINTS, Poses, Speeds, Thin};

use crate::ReportError;
use duckiebot::calibration::{Calibration, CalibrationError};
use duckiebot::{Opt, OptionError, RobotParams, WheelSpeeds};
use duckiebot_io::log::Selection;
use duckiebot_io::pipeline::GyroSummary;
use duckiebot_io::{InputError, OdometryConfig, OdometrySummary, Stamp, TimeUnit, Truth};
use passes::Sources;
use std::path::PathBuf;

/// What the analysis is asked for, beside its inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportOptions {
    /// Calibrate the wheels against the truth (least squares).
    pub calibrate: bool,
    /// The truth's clock less the encoders', s, when known (else found
    /// from the speeds).
    pub time_offset: Option<f64>,
    /// How far to search for that offset, s.
    pub max_offset: f64,
    /// The wheel odometry's pose step (MODEL.md §3).
    pub method: duckiebot::PoseStep,
    /// Wheel noise k_r, k_l (m): the wheel odometry's covariance (MODEL.md
    /// §5), drawn as its 2σ ellipses.
    pub covariance: Option<duckiebot::WheelNoise>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        Self {
            calibrate: false,
            time_offset: None,
            max_offset: duckiebot::options::defaults::MAX_OFFSET,
            method: duckiebot::options::defaults::METHOD,
            covariance: None,
        }
    }
}

/// The wheel odometry's name in a report and its document, by its step.
pub fn wheel_label(method: duckiebot::PoseStep) -> &'static str {
    use duckiebot::PoseStep as P;
    match method {
        P::Exact => "wheel odometry (exact)",
        P::Euler => "wheel odometry (euler)",
        P::EulerNewHeading => "wheel odometry (euler-new-heading)",
        P::Midpoint => "wheel odometry (midpoint)",
    }
}

impl ReportOptions {
    /// Each option within what it takes ([`Opt::range`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        if let Some(o) = self.time_offset {
            Opt::TimeOffset.check(o)?;
        }
        Opt::MaxOffset.check(self.max_offset)?;
        if let Some(n) = self.covariance {
            Opt::Covariance.check(n.k_right)?;
            Opt::Covariance.check(n.k_left)?;
        }
        Ok(())
    }
}

/// The logs a report reads.
#[derive(Debug, Clone)]
pub struct ReportInputs {
    /// The encoder log (CSV, bag or MCAP), or two one-wheel CSV files.
    pub log: Vec<PathBuf>,
    /// The ground truth (CSV `t,x,y[,theta]`, or a bag's or MCAP file's
    /// pose topic; the log itself for its own).
    pub truth: Option<PathBuf>,
    /// The IMU log: a file, or the log itself (its IMU topic).
    pub imu: Option<PathBuf>,
    /// The topics to read from bags and MCAP files (`None`: found by type
    /// and name).
    pub topics: Selection,
    /// The unit of CSV files' times.
    pub time_unit: TimeUnit,
    /// The robot.
    pub params: RobotParams,
    /// What is asked.
    pub options: ReportOptions,
}

/// What a report found (see the module's documentation).
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The encoder log.
    pub log: PathBuf,
    /// The robot.
    pub params: RobotParams,
    /// The log's first stamp: the pictures' times are seconds from it.
    pub origin: Stamp,
    /// The truth on the encoders' clock (moved by the offset).
    pub truth: Option<Truth>,
    /// Wheel odometry (exact steps, interpolated pairing).
    pub wheels: (Poses, OdometrySummary),
    /// With a calibration: the calibrated robot's wheel odometry.
    pub calibrated: Option<(Poses, OdometrySummary)>,
    /// The calibration, or why it failed; none when not asked.
    pub calibration: Option<Result<Calibration, CalibrationError>>,
    /// Gyro-aided odometry (the EKF), with an IMU.
    pub gyro: Option<(Poses, OdometrySummary, GyroSummary)>,
    /// Each stream's timing.
    pub streams: Vec<Stream>,
    /// Each wheel's speed from its ticks, rad/s.
    pub speeds: Speeds,
    /// The log's wheel commands as the wheel speeds they ask for.
    pub commands: Vec<(f64, WheelSpeeds)>,
    /// The truth's clock less the encoders', s, or why it was not found;
    /// none without a truth.
    pub offset: Option<Result<f64, CalibrationError>>,
    /// Whether the offset was given rather than found.
    pub offset_given: bool,
    /// The wheel odometry's pose step.
    pub method: duckiebot::PoseStep,
    /// What the user should know (the log's notes, the gyro's).
    pub warnings: Vec<String>,
}

/// What [`analyse`] tells as it goes: for a progress bar and the user.
#[derive(Debug)]
pub enum Progress<'a> {
    /// A pass begins ([`ReportInputs::passes`] of them).
    Pass(&'static str),
    /// Something the user should know (also in [`Analysis::warnings`]).
    Warning(&'a str),
    /// The calibration asked for failed (the report goes on without it).
    NotCalibrated(&'a CalibrationError),
}

impl ReportInputs {
    /// With no truth given, the log's own ground-truth topic, when it is a
    /// bag or an MCAP file that holds one (by the readers' rule,
    /// [`duckiebot_io::log::own_truth_topic`]): the truth is then the log
    /// itself, and its topic is returned for the front-end to say. As
    /// `--gyro` takes the log's own IMU, but without being asked: a log
    /// that carries its motion capture is compared with it.
    pub fn find_own_truth(&mut self) -> Result<Option<String>, ReportError> {
        let [log] = self.log.as_slice() else {
            return Ok(None);
        };
        if self.truth.is_some() || !duckiebot_io::log::is_log(log) {
            return Ok(None);
        }
        let topic = match &self.topics.truth {
            Some(named) => Some(named.clone()),
            None => duckiebot_io::log::own_truth_topic(log)?,
        };
        if let Some(t) = &topic {
            self.truth = Some(log.clone());
            self.topics.truth = Some(t.clone());
        }
        Ok(topic)
    }

    /// The passes [`analyse`] makes: the timing, wheel odometry, and with
    /// an IMU gyro-aided odometry.
    pub fn passes(&self) -> usize {
        2 + usize::from(self.imu.is_some())
    }
}

/// The analysis of `inputs`, telling `progress` as it goes.
pub fn analyse(
    inputs: &ReportInputs,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Analysis, ReportError> {
    inputs.options.validate()?;
    if inputs.options.calibrate && inputs.truth.is_none() {
        return Err(ReportError::NoTruth);
    }
    if !(1..=2).contains(&inputs.log.len()) {
        return Err(ReportError::Logs(inputs.log.len()));
    }
    // The logs are read in several passes (a pipe gives one): each must
    // be a file.
    for path in inputs.log.iter().chain(&inputs.imu) {
        if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) && path.exists() {
            return Err(InputError::at(
                path,
                None,
                None,
                "a report reads its logs several times, and this is not a regular file (a pipe or a device): save it to a file first",
            )
            .into());
        }
    }
    if let Some(imu) = &inputs.imu
        && *imu == inputs.log[0]
        && !duckiebot_io::log::is_log(imu)
    {
        return Err(InputError::at(
            imu,
            None,
            None,
            "the IMU topic of the log itself needs a bag or MCAP file, and this is neither",
        )
        .with_remedies(&[duckiebot::Remedy::Give(Opt::Imu)])
        .into());
    }
    let params = &inputs.params;
    progress(Progress::Pass("timing and wheel speeds"));
    let mut warnings: Vec<String> = Vec::new();
    let mut warn = |w: String, progress: &mut dyn FnMut(Progress<'_>)| {
        progress(Progress::Warning(&w));
        warnings.push(w);
    };
    let truth = match &inputs.truth {
        Some(path) => {
            let (t, w) = duckiebot_io::logfile::read_truth(path, &inputs.topics, inputs.time_unit)?;
            w.into_iter().for_each(|w| warn(w, progress));
            Some(t)
        }
        None => None,
    };
    let sources = Sources::new(inputs)?;
    if let Some(x) = &sources.log {
        x.warnings.iter().for_each(|w| warn(w.clone(), progress));
    }
    // Pass 1: timing and wheel speeds.
    let (origin, mut streams, speeds) = passes::timing(&mut sources.encoders()?, params)?;
    // A log's wheel commands, as the wheel speeds the duty mapping asks for.
    let commands = sources.log.as_ref().map_or(Vec::new(), |x| {
        x.commands
            .iter()
            .map(|c| {
                let w = params.kinematics.wheel_speeds_from_duty(c.duty);
                (c.t.seconds_since(origin), w)
            })
            .collect()
    });
    if let Some(path) = &inputs.imu {
        streams.push(passes::imu_timing(&sources, path, origin)?);
    }
    // The log's wheel commands and the truth, timed too (as given: the
    // truth on its own clock).
    if let Some(x) = sources.log.as_ref().filter(|x| !x.commands.is_empty()) {
        streams.push(passes::stamps_timing(
            "wheel commands",
            x.commands.iter().map(|c| c.t),
            origin,
        ));
    }
    if let Some(t) = &truth {
        streams.push(passes::stamps_timing(
            "truth",
            t.stamps().iter().copied(),
            origin,
        ));
    }
    progress(Progress::Pass("wheel odometry"));
    // The truth's clock against the encoders', as calibration finds it.
    let (offset, calibration) = passes::offset_and_calibration(inputs, truth.as_ref(), &sources)?;
    if let Some(Err(e)) = &calibration {
        progress(Progress::NotCalibrated(e));
    }
    // The truth on the encoders' clock, by the offset given or found.
    let truth = match (truth, &offset) {
        (Some(t), Some(Ok(o))) if *o != 0.0 => Some(t.shifted(*o)),
        (t, _) => t,
    };
    // Pass 2: wheel odometry, by the step and with the noise asked.
    let with_options = |p: &RobotParams| OdometryConfig {
        method: inputs.options.method,
        noise: inputs.options.covariance,
        ..OdometryConfig::default_for(p)
    };
    let config = with_options(params);
    let wheels = passes::odometry(&sources, &config, truth.as_ref())?;
    // With the calibrated robot.
    let calibrated = match &calibration {
        Some(Ok(c)) => {
            let config = with_options(&c.params);
            Some(passes::odometry(&sources, &config, truth.as_ref())?)
        }
        _ => None,
    };
    // Pass 3: gyro-aided.
    let gyro = match &inputs.imu {
        Some(path) => {
            progress(Progress::Pass("gyro-aided odometry"));
            let g = passes::gyro_odometry(&sources, path, &config, truth.as_ref())?;
            g.2.warnings
                .iter()
                .for_each(|w| warn(w.to_string(), progress));
            Some(g)
        }
        None => None,
    };
    Ok(Analysis {
        log: inputs.log[0].clone(),
        params: params.clone(),
        origin,
        truth,
        wheels,
        calibrated,
        calibration,
        gyro,
        streams,
        speeds,
        commands,
        offset,
        offset_given: inputs.options.time_offset.is_some(),
        method: inputs.options.method,
        warnings,
    })
}
