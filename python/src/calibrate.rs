//! Calibrations (MODEL.md §9) from files or arrays: the same estimators as
//! `duckiebot calibrate`, read the same way.

use crate::errors;
use crate::odometry::Arrays;
use crate::robot::Robot;
use duckiebot::calibration::{
    Calibration, gain_trim, gyro, least_squares, motor, two_step, umbmark,
};
use duckiebot::options::defaults;
use duckiebot::{ImuSample, RobotParams};
use duckiebot_io::log::Selection;
use duckiebot_io::{LogFormat, Stamp, TimeUnit, Truth};
use numpy::PyReadonlyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// An encoder log given as a path, or as arrays: a dict with `t` and
/// `left`, `right` (paired) or `wheel`, `ticks` (one row per message).
#[derive(FromPyObject)]
pub enum EncodersArg<'py> {
    /// A file (CSV, bag or MCAP).
    Path(PathBuf),
    /// Columns.
    Columns(Bound<'py, PyDict>),
}

/// A column of a dict, as `dtype` ("float64" or "int64", matching `T`).
fn column<'py, T: numpy::Element + Copy>(
    d: &Bound<'py, PyDict>,
    key: &str,
    dtype: &str,
) -> PyResult<Option<Vec<T>>> {
    match d.get_item(key)? {
        None => Ok(None),
        Some(v) => {
            // The package's one rule for arrays given (masked, complex).
            let v = d
                .py()
                .import("duckiebot")?
                .call_method1("_plain", (key, v))?;
            let np = d.py().import("numpy")?;
            let arr = np.call_method1("ascontiguousarray", (v, dtype))?;
            let arr: PyReadonlyArray1<'py, T> = arr.extract()?;
            Ok(Some(arr.as_slice()?.to_vec()))
        }
    }
}

fn need<T>(v: Option<T>, what: &str) -> PyResult<T> {
    v.ok_or_else(|| errors::value(format!("missing column '{what}'")))
}

/// The wheel angles of an encoder log and its first stamp; a file's
/// warnings given as Python warnings, its reading interruptible.
fn angles(
    py: Python<'_>,
    encoders: &EncodersArg<'_>,
    params: &RobotParams,
    sel: &Selection,
    unit: TimeUnit,
) -> PyResult<(duckiebot::calibration::WheelAngles, Stamp)> {
    match encoders {
        EncodersArg::Path(p) => {
            errors::regular_input(p)?;
            let (angles, warnings) = errors::interruptible(py, || {
                let (mut log, warnings) = duckiebot_io::logfile::open_encoders(
                    std::slice::from_ref(p),
                    sel,
                    unit,
                    params.ticks_per_revolution,
                )?;
                duckiebot_io::read_wheel_angles(&mut log, params).map(|a| (a, warnings))
            })?
            .map_err(errors::input)?;
            errors::warn_all(py, warnings)?;
            Ok(angles)
        }
        EncodersArg::Columns(d) => {
            let t: Vec<f64> = need(column(d, "t", "float64")?, "t")?;
            let mut src = match (
                column::<i64>(d, "left", "int64")?,
                column::<i64>(d, "right", "int64")?,
            ) {
                (Some(l), Some(r)) => {
                    Arrays::new(&t, &l, &r, ["t", "left", "right"], LogFormat::Paired)?
                }
                _ => Arrays::new(
                    &t,
                    &need(column(d, "wheel", "int64")?, "wheel")?,
                    &need(column(d, "ticks", "int64")?, "ticks")?,
                    ["t", "wheel", "ticks"],
                    LogFormat::Events,
                )?,
            };
            duckiebot_io::read_wheel_angles(&mut src, params).map_err(errors::input)
        }
    }
}

/// Stamps of seconds, each finite, or `ValueError` naming the row.
fn stamps(file: &str, t: &[f64]) -> PyResult<Vec<Stamp>> {
    t.iter()
        .enumerate()
        .map(|(i, &s)| {
            Stamp::from_secs_f64(s).ok_or_else(|| {
                errors::value(format!(
                    "{file}:{i}: field 't': {s} is not a time in seconds"
                ))
            })
        })
        .collect()
}

/// A truth given as a path or as a dict `t, x, y[, theta]`.
fn truth(
    py: Python<'_>,
    arg: &EncodersArg<'_>,
    sel: &Selection,
    unit: TimeUnit,
) -> PyResult<Truth> {
    match arg {
        EncodersArg::Path(p) => {
            errors::regular_input(p)?;
            let (truth, warnings) =
                errors::interruptible(py, || duckiebot_io::logfile::read_truth(p, sel, unit))?
                    .map_err(errors::input)?;
            errors::warn_all(py, warnings)?;
            Ok(truth)
        }
        EncodersArg::Columns(d) => {
            let t: Vec<f64> = need(column(d, "t", "float64")?, "t")?;
            Truth::from_columns(
                Path::new("truth"),
                stamps("truth", &t)?,
                need(column(d, "x", "float64")?, "x")?,
                need(column(d, "y", "float64")?, "y")?,
                column(d, "theta", "float64")?,
            )
            .map_err(errors::input)
        }
    }
}

/// Estimates (exact stamps and poses) against a truth, as `duckiebot
/// odometry --truth` compares them: the truth moved onto the estimates'
/// clock by the offset given, or found from the encoder log `log` (the
/// command's rule); with neither, compared as stamped. The summary's
/// document (`rows`, …, `error`) and `clock_offset`.
#[pyfunction]
#[pyo3(signature = (t_ns, x, y, theta, truth_log, robot, log = None, time_offset = None, max_offset = None, truth_topic = None, time_unit = "auto"))]
#[allow(clippy::too_many_arguments)]
pub fn compare<'py>(
    py: Python<'py>,
    t_ns: PyReadonlyArray1<'py, i64>,
    x: PyReadonlyArray1<'py, f64>,
    y: PyReadonlyArray1<'py, f64>,
    theta: PyReadonlyArray1<'py, f64>,
    truth_log: EncodersArg<'py>,
    robot: &Bound<'py, Robot>,
    log: Option<PathBuf>,
    time_offset: Option<f64>,
    max_offset: Option<f64>,
    truth_topic: Option<String>,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    use duckiebot::Opt;
    let (t_ns, x, y, theta) = (
        t_ns.as_slice()?,
        x.as_slice()?,
        y.as_slice()?,
        theta.as_slice()?,
    );
    if [x.len(), y.len(), theta.len()]
        .iter()
        .any(|&n| n != t_ns.len())
    {
        return Err(errors::value(format!(
            "t_ns, x, y and theta must be as long: {}, {}, {} and {}",
            t_ns.len(),
            x.len(),
            y.len(),
            theta.len()
        )));
    }
    let max_offset = max_offset.unwrap_or(defaults::MAX_OFFSET);
    Opt::MaxOffset
        .check(max_offset)
        .map_err(errors::explained)?;
    Opt::TimeOffset
        .check_opt(time_offset)
        .map_err(errors::explained)?;
    let params = robot.borrow().params.clone();
    let sel = Selection {
        truth: truth_topic,
        ..Selection::default()
    };
    let unit = crate::choice(time_unit)?;
    let truth = truth(py, &truth_log, &sel, unit)?;
    let offset = match (&log, time_offset) {
        (_, Some(value)) => duckiebot_io::ClockOffset::Found { value, given: true },
        (Some(log), None) => {
            errors::regular_input(log)?;
            let logs = [log.clone()];
            errors::interruptible(py, || {
                duckiebot_io::logfile::truth_clock_of_logs(
                    &logs,
                    &Selection::default(),
                    unit,
                    &truth,
                    &params,
                    None,
                    max_offset,
                    &crate::errors::Keywords,
                )
            })?
            .map_err(errors::input)?
        }
        (None, None) => duckiebot_io::ClockOffset::Failed {
            error: "no encoder log to find it from: give log= or time_offset=".into(),
        },
    };
    let moved = match offset.value() {
        0.0 => truth,
        o => truth.shifted(o),
    };
    let estimates = t_ns
        .iter()
        .zip(x.iter().zip(y.iter().zip(theta)))
        .map(|(&t, (&x, (&y, &th)))| (Stamp::from_nanos(t), duckiebot::Pose2::new(x, y, th)));
    let summary = duckiebot_io::pipeline::compare_with_truth(&moved, estimates)
        .map_err(errors::input)?
        .ok_or_else(|| errors::value("no estimates to compare"))?;
    let d = crate::doc::document(py, &summary)?;
    d.set_item("clock_offset", crate::doc::document(py, &offset)?)?;
    Ok(d)
}

/// A calibration as its document (docs/RESULTS.md), `robot` a [`Robot`].
fn result<'py>(py: Python<'py>, c: Calibration) -> PyResult<Bound<'py, PyDict>> {
    let d = crate::doc::document(py, &c)?;
    d.set_item("robot", Robot { params: c.params }.into_pyobject(py)?)?;
    Ok(d)
}

/// Least squares against a ground truth (MODEL.md §9.2); see the package.
#[pyfunction]
#[pyo3(signature = (encoders, truth_log, robot, time_offset = None, max_offset = None, marker = None, travel = None, turn = None, max_window = None, time_unit = "auto"))]
#[allow(clippy::too_many_arguments)]
pub fn least_squares_calibration<'py>(
    py: Python<'py>,
    encoders: EncodersArg<'py>,
    truth_log: EncodersArg<'py>,
    robot: &Bound<'py, Robot>,
    time_offset: Option<f64>,
    max_offset: Option<f64>,
    marker: Option<(f64, f64)>,
    travel: Option<f64>,
    turn: Option<f64>,
    max_window: Option<f64>,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let opt = least_squares::Options {
        offset: time_offset,
        max_offset: max_offset.unwrap_or(defaults::MAX_OFFSET),
        marker,
        travel: travel.unwrap_or(defaults::TRAVEL),
        turn: turn.unwrap_or(defaults::TURN),
        max_window: max_window.unwrap_or(defaults::MAX_WINDOW),
        ..least_squares::Options::default()
    };
    opt.validate().map_err(errors::explained)?;
    let params = robot.borrow().params.clone();
    let sel = Selection::default();
    let unit = crate::choice(time_unit)?;
    let (angles, origin) = angles(py, &encoders, &params, &sel, unit)?;
    let truth = truth(py, &truth_log, &sel, unit)?;
    let c = py
        .detach(|| truth.least_squares(&params, &angles, origin, &opt))
        .map_err(errors::explained)?;
    result(py, c)
}

/// An IMU log as samples in seconds from `origin`.
fn imu_samples(
    py: Python<'_>,
    arg: &EncodersArg<'_>,
    origin: Stamp,
    unit: TimeUnit,
) -> PyResult<Vec<ImuSample>> {
    let rows: Vec<(Stamp, f64)> = match arg {
        EncodersArg::Path(p) => {
            errors::regular_input(p)?;
            let (samples, warnings) = errors::interruptible(py, || {
                duckiebot_io::logfile::imu_samples(p, &Selection::default(), unit, origin)
            })?
            .map_err(errors::input)?;
            errors::warn_all(py, warnings)?;
            return Ok(samples);
        }
        EncodersArg::Columns(d) => {
            let t: Vec<f64> = need(column(d, "t", "float64")?, "t")?;
            let g: Vec<f64> = need(column(d, "gyro_z", "float64")?, "gyro_z")?;
            if g.len() != t.len() {
                return Err(errors::value("imu: t and gyro_z differ in length"));
            }
            stamps("imu", &t)?.into_iter().zip(g).collect()
        }
    };
    Ok(rows
        .into_iter()
        .map(|(t, gyro_z)| ImuSample {
            t: t.seconds_since(origin),
            gyro_z,
            accel: None,
        })
        .collect())
}

/// The gyro's bias, scale and sign, or the baseline (MODEL.md §9.7).
#[pyfunction]
#[pyo3(signature = (encoders, imu, robot, baseline = false, time_unit = "auto"))]
pub fn gyro_calibration<'py>(
    py: Python<'py>,
    encoders: EncodersArg<'py>,
    imu: EncodersArg<'py>,
    robot: &Bound<'py, Robot>,
    baseline: bool,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let params = robot.borrow().params.clone();
    let unit = crate::choice(time_unit)?;
    let (angles, origin) = angles(py, &encoders, &params, &Selection::default(), unit)?;
    let samples = imu_samples(py, &imu, origin, unit)?;
    let opt = gyro::Options {
        solve: if baseline {
            gyro::Solve::Baseline
        } else {
            gyro::Solve::Scale
        },
        ..gyro::Options::default()
    };
    let c = py
        .detach(|| gyro::calibrate(&params, &angles, &samples, &opt))
        .map_err(errors::explained)?;
    result(py, c)
}

/// UMBmark (MODEL.md §9.1) from return errors: `directions` "cw"/"ccw",
/// `x`, `y` (m) of each run, a square of `side` m.
#[pyfunction]
pub fn umbmark_calibration<'py>(
    py: Python<'py>,
    directions: Vec<String>,
    x: Vec<f64>,
    y: Vec<f64>,
    side: f64,
    robot: &Bound<'py, Robot>,
) -> PyResult<Bound<'py, PyDict>> {
    if x.len() != directions.len() || y.len() != directions.len() {
        return Err(errors::value("directions, x and y differ in length"));
    }
    let mut text = String::from("direction,x,y\n");
    for ((d, x), y) in directions.iter().zip(&x).zip(&y) {
        text += &format!("{d},{x:?},{y:?}\n");
    }
    let runs = duckiebot_io::read_return_errors(text.as_bytes(), Path::new("return errors"))
        .map_err(errors::input)?;
    let c = umbmark::calibrate(&robot.borrow().params, &runs, side).map_err(errors::explained)?;
    result(py, c)
}

/// The motor's slope, offset, time constant and dead band from a motor log
/// (`duckiebot simulate --scenario motor-step` writes one; MODEL.md §9.4),
/// its commands duty cycles or (`voltage`) volts.
#[pyfunction]
#[pyo3(signature = (path, robot, voltage = false, time_unit = "auto"))]
pub fn motor_calibration<'py>(
    py: Python<'py>,
    path: PathBuf,
    robot: &Bound<'py, Robot>,
    voltage: bool,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    errors::regular_input(&path)?;
    let command = if voltage {
        duckiebot_io::MotorCommand::Voltage
    } else {
        duckiebot_io::MotorCommand::Duty
    };
    let params = robot.borrow().params.clone();
    let unit = crate::choice(time_unit)?;
    let samples = errors::interruptible(py, || {
        let input = duckiebot_io::input::open(&path)?;
        duckiebot_io::read_motor_log(input, &path, &params, command, unit)
    })?
    .map_err(errors::input)?;
    let c = py
        .detach(|| motor::calibrate(&params, &samples, voltage))
        .map_err(errors::explained)?;
    result(py, c)
}

/// The two experiments (MODEL.md §9): a straight run of a measured
/// `distance` (and sideways `drift`) and a spin of a measured `angle`.
#[pyfunction]
#[pyo3(signature = (straight, spin, distance, angle, robot, drift = None, time_unit = "auto"))]
#[allow(clippy::too_many_arguments)]
pub fn two_step_calibration<'py>(
    py: Python<'py>,
    straight: EncodersArg<'py>,
    spin: EncodersArg<'py>,
    distance: f64,
    angle: f64,
    robot: &Bound<'py, Robot>,
    drift: Option<f64>,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let params = robot.borrow().params.clone();
    let sel = Selection::default();
    let m = two_step::Measured {
        distance,
        drift,
        angle,
    };
    m.validate().map_err(errors::explained)?;
    let unit = crate::choice(time_unit)?;
    let (a, _) = angles(py, &straight, &params, &sel, unit)?;
    let (b, _) = angles(py, &spin, &params, &sel, unit)?;
    let c = two_step::calibrate(&params, &a, &b, &m).map_err(errors::explained)?;
    result(py, c)
}

/// Duckietown's gain and trim from one straight run at `speed` m/s for
/// `duration` s that ended `x` m ahead and `y` m to the left (MODEL.md §9).
#[pyfunction]
pub fn gain_trim_calibration<'py>(
    py: Python<'py>,
    speed: f64,
    duration: f64,
    x: f64,
    y: f64,
    robot: &Bound<'py, Robot>,
) -> PyResult<Bound<'py, PyDict>> {
    let run = gain_trim::Run {
        speed,
        duration,
        x,
        y,
    };
    let c = gain_trim::calibrate(&robot.borrow().params, &run).map_err(errors::explained)?;
    result(py, c)
}
