//! Odometry over arrays (MODEL.md §3–§5): the same job as `duckiebot
//! odometry` (`duckiebot_io::run_odometry`), fed from numpy arrays instead
//! of a file, so its numbers are the command's. Errors name the sample by
//! its index: `arrays:INDEX: ...`.

use crate::errors;
use crate::robot::Robot;
use duckiebot::{Covariance3, OdometrySample, Wheel, WheelNoise};
use duckiebot_io::pipeline::{GyroDocument, OdometryDocument, PoseSink, Tally};
use duckiebot_io::{EncoderRow, EncoderSource, LogFormat, OdometryConfig, Stamp, run_odometry};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// Rows from arrays (copies: the job runs without the GIL), as a file's
/// would be read: times in seconds, and left and right counts (paired) or
/// wheel (0, 1) and count (events).
pub(crate) struct Arrays {
    t: Vec<f64>,
    a: Vec<i64>,
    b: Vec<i64>,
    at: usize,
    format: LogFormat,
    file: PathBuf,
}

impl Arrays {
    /// The columns `names` (t, then the two counts' names) of one length.
    pub(crate) fn new(
        t: &[f64],
        a: &[i64],
        b: &[i64],
        names: [&str; 3],
        format: LogFormat,
    ) -> PyResult<Self> {
        same_length(names, t, a, b)?;
        Ok(Self {
            t: t.to_vec(),
            a: a.to_vec(),
            b: b.to_vec(),
            at: 0,
            format,
            file: PathBuf::from("arrays"),
        })
    }

    fn bad(&self, i: usize, field: &str, message: String) -> duckiebot_io::InputError {
        duckiebot_io::InputError::at(&self.file, Some(i as u64), Some(field), message)
    }
}

impl EncoderSource for Arrays {
    #[inline]
    fn next_row(&mut self) -> Result<Option<EncoderRow>, duckiebot_io::InputError> {
        let i = self.at;
        let Some(&secs) = self.t.get(i) else {
            return Ok(None);
        };
        self.at += 1;
        let t = Stamp::from_secs_f64(secs)
            .ok_or_else(|| self.bad(i, "t", format!("{secs} is not a time in seconds")))?;
        let (a, b) = (self.a[i], self.b[i]);
        Ok(Some(match self.format {
            LogFormat::Paired => EncoderRow::Paired {
                t,
                left: a,
                right: b,
            },
            _ => EncoderRow::Event {
                t,
                wheel: match a {
                    0 => Wheel::Left,
                    1 => Wheel::Right,
                    other => {
                        return Err(self.bad(
                            i,
                            "wheel",
                            format!("{other} is neither 0 (left) nor 1 (right)"),
                        ));
                    }
                },
                ticks: b,
            },
        }))
    }
    fn line(&self) -> u64 {
        // The index of the row last read.
        self.at.saturating_sub(1) as u64
    }
    fn file(&self) -> &Path {
        &self.file
    }
    fn format(&self) -> LogFormat {
        self.format
    }
}

/// `ValueError` unless the three columns `names` have one length.
fn same_length(names: [&str; 3], t: &[f64], a: &[i64], b: &[i64]) -> PyResult<()> {
    if a.len() != t.len() || b.len() != t.len() {
        let [nt, na, nb] = names;
        return Err(errors::value(format!(
            "{nt}, {na} and {nb} differ in length ({}, {}, {})",
            t.len(),
            a.len(),
            b.len()
        )));
    }
    Ok(())
}

/// The estimates, column by column.
#[derive(Default)]
struct Columns {
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    /// var_x, var_y, var_theta, cov_xy, cov_xtheta, cov_ytheta.
    cov: [Vec<f64>; 6],
    /// Gyro-aided: the bias as estimated (rad/s) and the slip flag.
    bias: Vec<f64>,
    slip: Vec<bool>,
}

impl PoseSink for Columns {
    #[inline]
    fn pose(
        &mut self,
        _t: Stamp,
        s: &OdometrySample,
        covariance: Option<Covariance3>,
    ) -> std::io::Result<()> {
        self.x.push(s.pose.x);
        self.y.push(s.pose.y);
        self.theta.push(s.pose.theta);
        if let Some(c) = covariance {
            for (k, (i, j)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
                .into_iter()
                .enumerate()
            {
                self.cov[k].push(c[(i, j)]);
            }
        }
        Ok(())
    }

    fn fused(&mut self, t: Stamp, s: &duckiebot::FusedSample) -> std::io::Result<()> {
        let sample = OdometrySample {
            t: s.t,
            pose: s.pose,
        };
        self.bias.push(s.bias.0);
        self.slip.push(s.slip);
        self.pose(t, &sample, Some(s.covariance))
    }
}

/// An IMU's samples (times on the encoders' clock, s; rad/s), for
/// gyro-aided odometry with `fusion`.
pub(crate) type GyroInput = (duckiebot_io::imulog::ImuList, duckiebot::Fusion);

/// The IMU arrays as a gyro input, or `ValueError`.
fn gyro_input(
    imu: Option<(PyReadonlyArray1<'_, f64>, PyReadonlyArray1<'_, f64>)>,
    fusion: Option<&str>,
) -> PyResult<Option<GyroInput>> {
    let fusion = fusion.map_or(Ok(duckiebot::options::defaults::FUSION), crate::choice)?;
    let Some((t, g)) = imu else {
        return Ok(None);
    };
    let (t, g) = (t.as_slice()?, g.as_slice()?);
    if t.is_empty() {
        return Err(errors::value("imu: no samples"));
    }
    if t.len() != g.len() {
        return Err(errors::value(format!(
            "imu: t and gyro_z differ in length ({}, {})",
            t.len(),
            g.len()
        )));
    }
    let mut rows = Vec::with_capacity(t.len());
    for (i, (&s, &gyro_z)) in t.iter().zip(g).enumerate() {
        let t = Stamp::from_secs_f64(s).ok_or_else(|| {
            errors::value(format!("imu:{i}: field 't': {s} is not a time in seconds"))
        })?;
        if let Err(e) = duckiebot::ImuSample::check(gyro_z, None) {
            return Err(errors::value(format!("imu:{i}: field 'gyro_z': {e}")));
        }
        if rows
            .last()
            .is_some_and(|r: &duckiebot_io::imulog::ImuRow| t < r.t)
        {
            return Err(errors::value(format!(
                "imu:{i}: field 't': time {s} is earlier than the previous sample's"
            )));
        }
        rows.push(duckiebot_io::imulog::ImuRow {
            t,
            gyro_z,
            accel: None,
            yaw: None,
        });
    }
    Ok(Some((
        duckiebot_io::imulog::ImuList::new(rows, Path::new("imu")),
        fusion,
    )))
}

/// The settings: the given ones over the library's defaults, checked by
/// the library's rules.
fn config(
    robot: &Robot,
    method: Option<&str>,
    pairing: Option<&str>,
    max_gap: Option<f64>,
    covariance: Option<(f64, f64)>,
    max_wheel_speed: Option<f64>,
) -> PyResult<OdometryConfig> {
    let d = OdometryConfig::default_for(&robot.params);
    let c = OdometryConfig {
        method: method.map_or(Ok(d.method), crate::choice)?,
        pairing: pairing.map_or(Ok(d.pairing), crate::choice)?,
        max_gap: max_gap.unwrap_or(d.max_gap),
        noise: covariance.map(|(k_right, k_left)| WheelNoise { k_right, k_left }),
        max_wheel_speed: max_wheel_speed.unwrap_or(d.max_wheel_speed),
        ..d
    };
    c.validate().map_err(errors::explained)?;
    Ok(c)
}

/// Runs the job with the GIL released and gives the columns as a dict of
/// arrays (`t` is the input's times).
fn run<'py>(
    py: Python<'py>,
    mut source: Arrays,
    config: OdometryConfig,
    gyro: Option<GyroInput>,
) -> PyResult<Bound<'py, PyDict>> {
    let covariance = config.noise.is_some() || gyro.is_some();
    let (t, cols, summary, gyro) =
        errors::interruptible(py, move || -> Result<_, duckiebot_io::PipelineError> {
            let mut cols = Columns::default();
            let n = source.t.len();
            cols.x.reserve(n);
            cols.y.reserve(n);
            cols.theta.reserve(n);
            let (summary, gyro) = match gyro {
                Some((mut imu, fusion)) => {
                    let (s, g) = duckiebot_io::pipeline::run_gyro_odometry(
                        &mut source,
                        &mut imu,
                        &mut cols,
                        &config,
                        fusion,
                        None,
                    )?;
                    (s, Some((fusion, g)))
                }
                None => (run_odometry(&mut source, &mut cols, &config, None)?, None),
            };
            Ok((source.t, cols, summary, gyro))
        })?
        .map_err(errors::pipeline)?;
    let doc = OdometryDocument {
        clock_offset: None,
        log: "arrays".into(),
        summary: &summary,
        gyro: gyro.as_ref().map(|(fusion, g)| GyroDocument {
            fusion: *fusion,
            summary: g,
        }),
    };
    let d = crate::doc::document(py, &doc)?;
    d.set_item("t", t.into_pyarray(py))?;
    d.set_item("x", cols.x.into_pyarray(py))?;
    d.set_item("y", cols.y.into_pyarray(py))?;
    d.set_item("theta", cols.theta.into_pyarray(py))?;
    if covariance {
        let [vx, vy, vt, cxy, cxt, cyt] = cols.cov;
        for (k, v) in [
            ("var_x", vx),
            ("var_y", vy),
            ("var_theta", vt),
            ("cov_xy", cxy),
            ("cov_xtheta", cxt),
            ("cov_ytheta", cyt),
        ] {
            d.set_item(k, v.into_pyarray(py))?;
        }
    }
    if gyro.is_some() {
        d.set_item("gyro_bias", cols.bias.into_pyarray(py))?;
        d.set_item("slip", numpy::PyArray1::from_vec(py, cols.slip))?;
    }
    Ok(d)
}

/// Paired cumulative ticks (both wheels read at each t) → poses; see the
/// package's `odometry`.
#[pyfunction]
#[pyo3(signature = (t, left, right, robot, method = None, pairing = None, max_gap = None, covariance = None, max_wheel_speed = None, imu = None, fusion = None))]
#[allow(clippy::too_many_arguments)]
pub fn odometry_paired<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    left: PyReadonlyArray1<'py, i64>,
    right: PyReadonlyArray1<'py, i64>,
    robot: &Bound<'py, Robot>,
    method: Option<&str>,
    pairing: Option<&str>,
    max_gap: Option<f64>,
    covariance: Option<(f64, f64)>,
    max_wheel_speed: Option<f64>,
    imu: Option<(PyReadonlyArray1<'py, f64>, PyReadonlyArray1<'py, f64>)>,
    fusion: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let gyro = gyro_input(imu, fusion)?;
    let (t, left, right) = (t.as_slice()?, left.as_slice()?, right.as_slice()?);
    let names = ["t", "left", "right"];
    same_length(names, t, left, right)?;
    // (Pairing and the gap are checked as the command checks them, though
    // paired counts need neither.)
    let config = config(
        &robot.borrow(),
        method,
        pairing,
        max_gap,
        covariance,
        max_wheel_speed,
    )?;
    if t.is_empty() {
        return Err(errors::value("arrays: no rows: the log is empty"));
    }
    if config.noise.is_none() && gyro.is_none() {
        // The hot path: the rows copied once, then the steps without the GIL.
        let file = Path::new("arrays");
        let rows =
            duckiebot_io::pipeline::paired_rows(t, left, right, file).map_err(errors::input)?;
        let n = rows.len();
        let stamps: Vec<Stamp> = t
            .iter()
            .map(|&s| Stamp::from_secs_f64(s).unwrap_or_default())
            .collect();
        let (x, y, theta, summary) = errors::interruptible(py, move || {
            let (mut x, mut y, mut theta) = (
                Vec::with_capacity(n),
                Vec::with_capacity(n),
                Vec::with_capacity(n),
            );
            let mut tally = Tally::new(None);
            duckiebot_io::pipeline::paired_odometry(rows, &config, file, |s| {
                tally.account(stamps.get(x.len()).copied().unwrap_or_default(), s);
                x.push(s.pose.x);
                y.push(s.pose.y);
                theta.push(s.pose.theta);
            })
            .map(|()| (x, y, theta, tally.summary()))
        })?
        .map_err(errors::input)?;
        let summary = summary.expect("at least one row");
        let doc = OdometryDocument {
            clock_offset: None,
            log: "arrays".into(),
            summary: &summary,
            gyro: None,
        };
        let d = crate::doc::document(py, &doc)?;
        d.set_item("t", numpy::PyArray1::from_slice(py, t))?;
        d.set_item("x", x.into_pyarray(py))?;
        d.set_item("y", y.into_pyarray(py))?;
        d.set_item("theta", theta.into_pyarray(py))?;
        return Ok(d);
    }
    run(
        py,
        Arrays::new(t, left, right, names, LogFormat::Paired)?,
        config,
        gyro,
    )
}

/// One row per encoder message (`wheel` 0 left, 1 right) → one pose per
/// message; see the package's `odometry`.
#[pyfunction]
#[pyo3(signature = (t, wheel, ticks, robot, method = None, pairing = None, max_gap = None, covariance = None, max_wheel_speed = None, imu = None, fusion = None))]
#[allow(clippy::too_many_arguments)]
pub fn odometry_events<'py>(
    py: Python<'py>,
    t: PyReadonlyArray1<'py, f64>,
    wheel: PyReadonlyArray1<'py, i64>,
    ticks: PyReadonlyArray1<'py, i64>,
    robot: &Bound<'py, Robot>,
    method: Option<&str>,
    pairing: Option<&str>,
    max_gap: Option<f64>,
    covariance: Option<(f64, f64)>,
    max_wheel_speed: Option<f64>,
    imu: Option<(PyReadonlyArray1<'py, f64>, PyReadonlyArray1<'py, f64>)>,
    fusion: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let gyro = gyro_input(imu, fusion)?;
    let (t, wheel, ticks) = (t.as_slice()?, wheel.as_slice()?, ticks.as_slice()?);
    let names = ["t", "wheel", "ticks"];
    same_length(names, t, wheel, ticks)?;
    let config = config(
        &robot.borrow(),
        method,
        pairing,
        max_gap,
        covariance,
        max_wheel_speed,
    )?;
    run(
        py,
        Arrays::new(t, wheel, ticks, names, LogFormat::Events)?,
        config,
        gyro,
    )
}
