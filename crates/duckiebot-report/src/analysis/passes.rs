//! The passes over the log, each streamed: the streams' timing and the
//! wheel speeds; the clock offset to the truth and, when asked, the
//! calibration; wheel odometry; gyro-aided odometry.

use super::ReportInputs;
use super::stream::Stream;
use super::thin::{Poses, Speeds};
use crate::ReportError;
use duckiebot::Wheel;
use duckiebot::calibration::{Calibration, CalibrationError, least_squares};
use duckiebot_io::imulog::ImuSource;
use duckiebot_io::logfile::{Encoders, Imu, encoders_of, imu_of, open_encoders, open_imu};
use duckiebot_io::pipeline::{GyroSummary, run_gyro_odometry};
use duckiebot_io::{
    EncoderRow, EncoderSource, InputError, OdometryConfig, OdometrySummary, Stamp, Truth,
    run_odometry,
};
use std::path::Path;

/// The report's inputs for each pass: a CSV file read again (streamed); a
/// bag or MCAP file decoded once, its messages handed to every pass.
pub(super) struct Sources<'a> {
    inputs: &'a ReportInputs,
    /// The encoder log's extraction, when it is a bag or MCAP file.
    pub(super) log: Option<duckiebot_io::log::Extract>,
}

impl ReportInputs {
    /// The topics to read from the encoder log ([`Selection::for_log`]).
    fn selection_for_log(&self) -> duckiebot_io::log::Selection {
        self.topics
            .for_log(&self.log[0], self.truth.as_deref(), self.imu.as_deref())
    }
}

impl<'a> Sources<'a> {
    /// (A bag's or an MCAP file's warnings are the extraction's.)
    pub(super) fn new(inputs: &'a ReportInputs) -> Result<Self, ReportError> {
        let log = match inputs.log.as_slice() {
            [one] if duckiebot_io::log::is_log(one) => {
                let sel = inputs.selection_for_log();
                let mut x = duckiebot_io::log::extract(one, &sel)?;
                x.warnings
                    .extend(x.check_resolution(one, inputs.params.ticks_per_revolution));
                Some(x)
            }
            _ => None,
        };
        Ok(Self { inputs, log })
    }

    /// (A CSV file's opening says nothing: its warnings are a log's.)
    pub(super) fn encoders(&self) -> Result<Encoders, ReportError> {
        let a = self.inputs;
        Ok(match &self.log {
            Some(x) => encoders_of(x, &a.log[0])?,
            None => {
                open_encoders(
                    &a.log,
                    &a.selection_for_log(),
                    a.time_unit,
                    a.params.ticks_per_revolution,
                )?
                .0
            }
        })
    }

    /// The IMU log at `path`: the encoder log's own topic, or a file.
    pub(super) fn imu(&self, path: &Path) -> Result<Imu, ReportError> {
        let a = self.inputs;
        Ok(match &self.log {
            Some(x) if path == a.log[0] => imu_of(x, path)?,
            _ => open_imu(path, &a.topics, a.time_unit)?.0,
        })
    }
}

/// Pass 1: the streams' timing and each wheel's speed from its ticks.
pub(super) fn timing(
    log: &mut impl EncoderSource,
    params: &duckiebot::RobotParams,
) -> Result<(Stamp, Vec<Stream>, Speeds), ReportError> {
    let alpha = std::f64::consts::TAU / f64::from(params.ticks_per_revolution);
    let mut streams = vec![Stream::new("left encoder"), Stream::new("right encoder")];
    let mut speeds: Speeds = Default::default();
    let mut last: [Option<(Stamp, i64)>; 2] = [None, None];
    let mut origin = None;
    let paired = log.format() == duckiebot_io::LogFormat::Paired;
    if paired {
        streams = vec![Stream::new("encoders (paired)")];
    }
    let mut speed = |w: usize, t: Stamp, n: i64, origin: Stamp| {
        if let Some((pt, pn)) = last[w] {
            let dt = t.seconds_since(pt);
            if dt > 0.0 {
                speeds[w].push((t.seconds_since(origin), (n - pn) as f64 * alpha / dt));
            }
        }
        last[w] = Some((t, n));
    };
    while let Some(row) = log.next_row()? {
        let t = row.t();
        let o = *origin.get_or_insert(t);
        match row {
            EncoderRow::Paired { left, right, .. } => {
                streams[0].push(t, left.wrapping_add(right), o);
                speed(0, t, left, o);
                speed(1, t, right, o);
            }
            EncoderRow::Event { wheel, ticks, .. } => {
                let w = usize::from(wheel == Wheel::Right);
                streams[w].push(t, ticks, o);
                speed(w, t, ticks, o);
            }
        }
    }
    let origin = origin.ok_or_else(|| {
        InputError::at(log.file(), None, None, "no rows: the log has a header only")
    })?;
    Ok((origin, streams, speeds))
}

/// Pass 1 (with an IMU): the IMU stream's timing.
pub(super) fn imu_timing(
    sources: &Sources,
    path: &Path,
    origin: Stamp,
) -> Result<Stream, ReportError> {
    let mut imu = sources.imu(path)?;
    let mut s = Stream::new("IMU");
    while let Some(r) = imu.next_sample()? {
        s.push(r.t, 0, origin);
    }
    Ok(s)
}

/// A stream of `stamps` (commands, truth): its timing.
pub(super) fn stamps_timing(
    name: &str,
    stamps: impl Iterator<Item = Stamp>,
    origin: Stamp,
) -> Stream {
    let mut s = Stream::new(name);
    for t in stamps {
        s.push(t, 0, origin);
    }
    s
}

/// What a pass looked for: found, or why not; none when not looked for.
type Found<T> = Option<Result<T, CalibrationError>>;

/// The truth's clock against the encoders', as calibration finds it (or as
/// given), and when asked the calibration: each, or why it failed.
pub(super) fn offset_and_calibration(
    inputs: &ReportInputs,
    truth: Option<&Truth>,
    sources: &Sources,
) -> Result<(Found<f64>, Found<Calibration>), ReportError> {
    let Some(t) = truth else {
        return Ok((None, None));
    };
    let params = &inputs.params;
    let o = &inputs.options;
    let (angles, first) = match duckiebot_io::read_wheel_angles(&mut sources.encoders()?, params) {
        Ok(a) => a,
        // Too long a log for them: the rest of the report stands, their
        // sections say why.
        Err(e)
            if matches!(
                e.kind(),
                Some(duckiebot_io::error::ErrorKind::TooLarge { .. })
            ) =>
        {
            let why = || CalibrationError::TooMuchWork {
                why: e.to_string(),
                remedies: Vec::new(),
            };
            let offset = o.time_offset.ok_or_else(why);
            return Ok((Some(offset), o.calibrate.then(|| Err(why()))));
        }
        Err(e) => return Err(e.into()),
    };
    let opt = least_squares::Options {
        offset: o.time_offset,
        max_offset: o.max_offset,
        ..least_squares::Options::default()
    };
    let offset = t.clock_offset(params, &angles, first, opt.offset, opt.max_offset);
    // A calibration that fails leaves the rest of the report: its section
    // says why.
    let calibration = o
        .calibrate
        .then(|| t.least_squares(params, &angles, first, &opt));
    Ok((Some(offset), calibration))
}

/// Pass 2: wheel odometry by `config`.
pub(super) fn odometry(
    sources: &Sources,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<(Poses, OdometrySummary), ReportError> {
    let mut poses = Poses::default();
    let s = run_odometry(&mut sources.encoders()?, &mut poses, config, truth)?;
    Ok((poses, s))
}

/// Pass 3: gyro-aided odometry (the EKF), the IMU log at `path`.
pub(super) fn gyro_odometry(
    sources: &Sources,
    path: &Path,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<(Poses, OdometrySummary, GyroSummary), ReportError> {
    let (mut log, mut imu) = (sources.encoders()?, sources.imu(path)?);
    let mut poses = Poses::default();
    let (s, g) = run_gyro_odometry(
        &mut log,
        &mut imu,
        &mut poses,
        config,
        duckiebot::options::defaults::FUSION,
        truth,
    )?;
    Ok((poses, s, g))
}
