//! Logs as arrays: what `duckiebot logs export` would write, without the
//! files (README, "File formats").

use crate::errors;
use duckiebot_io::log::{Selection, extract, is_log};
use duckiebot_io::{EncoderCsv, EncoderRow, Stamp, TimeUnit};
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Seconds (float64, absolute) and nanoseconds (int64, exact) of stamps.
fn times<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, stamps: &[Stamp]) -> PyResult<()> {
    let s: Vec<f64> = stamps.iter().map(|t| t.nanos() as f64 * 1e-9).collect();
    let ns: Vec<i64> = stamps.iter().map(|t| t.nanos()).collect();
    d.set_item("t", s.into_pyarray(py))?;
    d.set_item("t_ns", ns.into_pyarray(py))?;
    Ok(())
}

/// A dict of columns: times, then `cols` (name, values).
fn table<'py>(
    py: Python<'py>,
    stamps: &[Stamp],
    cols: Vec<(&str, Vec<f64>)>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    times(py, &d, stamps)?;
    for (name, v) in cols {
        d.set_item(name, v.into_pyarray(py))?;
    }
    Ok(d)
}

/// Reads a ROS 1 bag, an MCAP file or an encoder CSV into dicts of arrays;
/// see the package's `read_log`.
#[pyfunction]
#[pyo3(signature = (path, left_topic = None, right_topic = None, cmd_topic = None, truth_topic = None, imu_topic = None, use_receive_time = false, time_unit = "auto", kind = "auto"))]
#[allow(clippy::too_many_arguments)]
pub fn read_log<'py>(
    py: Python<'py>,
    path: PathBuf,
    left_topic: Option<String>,
    right_topic: Option<String>,
    cmd_topic: Option<String>,
    truth_topic: Option<String>,
    imu_topic: Option<String>,
    use_receive_time: bool,
    time_unit: &str,
    kind: &str,
) -> PyResult<Bound<'py, PyDict>> {
    errors::regular_input(&path)?;
    let out = PyDict::new(py);
    let unit: TimeUnit = crate::choice(time_unit)?;
    if !is_log(&path) {
        match kind {
            "encoders" => {}
            "truth" => return csv_truth(py, &path, unit, out),
            "imu" => return csv_imu(py, &path, unit, out),
            "auto" => {
                // The encoders' reader first; a header it does not know may
                // be a truth's or an IMU's.
                if let Err(e) = EncoderCsv::open_with(&path, unit) {
                    if !e.to_string().contains("header") {
                        return Err(errors::input(e));
                    }
                    return csv_truth(py, &path, unit, out.clone())
                        .or_else(|_| csv_imu(py, &path, unit, out))
                        .map_err(|_| errors::input(e));
                }
            }
            other => {
                return Err(errors::value(format!(
                    "unknown kind '{other}': expected one of auto, encoders, truth, imu"
                )));
            }
        }
        // An encoder CSV: paired counts or one row per message.
        let rows = errors::interruptible(
            py,
            || -> Result<Vec<EncoderRow>, duckiebot_io::InputError> {
                let mut csv = EncoderCsv::open_with(&path, unit)?;
                let mut rows = Vec::new();
                while let Some(r) = csv.next_row()? {
                    rows.push(r);
                }
                Ok(rows)
            },
        )?
        .map_err(errors::input)?;
        let paired = matches!(rows.first(), Some(EncoderRow::Paired { .. }));
        let mut stamps = Vec::with_capacity(rows.len());
        let (mut a, mut b) = (
            Vec::with_capacity(rows.len()),
            Vec::with_capacity(rows.len()),
        );
        for r in rows {
            match r {
                EncoderRow::Paired { t, left, right } => {
                    stamps.push(t);
                    a.push(left);
                    b.push(right);
                }
                EncoderRow::Event { t, wheel, ticks } => {
                    stamps.push(t);
                    a.push(wheel as i64);
                    b.push(ticks);
                }
            }
        }
        let enc = PyDict::new(py);
        times(py, &enc, &stamps)?;
        let (na, nb) = if paired {
            ("left", "right")
        } else {
            ("wheel", "ticks")
        };
        enc.set_item(na, a.into_pyarray(py))?;
        enc.set_item(nb, b.into_pyarray(py))?;
        out.set_item("encoders", enc)?;
        out.set_item("format", if paired { "paired" } else { "events" })?;
        for k in ["commands", "truth", "imu"] {
            out.set_item(k, py.None())?;
        }
        out.set_item("topics", PyDict::new(py))?;
        out.set_item("warnings", Vec::<String>::new())?;
        return Ok(out);
    }
    let sel = Selection {
        left: left_topic,
        right: right_topic,
        cmd: cmd_topic,
        truth: truth_topic,
        imu: imu_topic,
        use_receive_time,
        ..Selection::default()
    };
    let x = errors::interruptible(py, || extract(&path, &sel))?.map_err(errors::input)?;
    let stamps: Vec<Stamp> = x.events.iter().map(|e| e.t).collect();
    let enc = PyDict::new(py);
    times(py, &enc, &stamps)?;
    let wheel: Vec<i64> = x.events.iter().map(|e| e.wheel as i64).collect();
    let ticks: Vec<i64> = x.events.iter().map(|e| e.count).collect();
    enc.set_item("wheel", wheel.into_pyarray(py))?;
    enc.set_item("ticks", ticks.into_pyarray(py))?;
    out.set_item("encoders", enc)?;
    out.set_item("format", "events")?;
    let stamps: Vec<Stamp> = x.commands.iter().map(|c| c.t).collect();
    out.set_item(
        "commands",
        table(
            py,
            &stamps,
            vec![
                ("left", x.commands.iter().map(|c| c.duty.left).collect()),
                ("right", x.commands.iter().map(|c| c.duty.right).collect()),
            ],
        )?,
    )?;
    let stamps: Vec<Stamp> = x.truth.iter().map(|p| p.t).collect();
    out.set_item(
        "truth",
        table(
            py,
            &stamps,
            vec![
                ("x", x.truth.iter().map(|p| p.pose.x).collect()),
                ("y", x.truth.iter().map(|p| p.pose.y).collect()),
                ("theta", x.truth.iter().map(|p| p.pose.theta).collect()),
            ],
        )?,
    )?;
    let stamps: Vec<Stamp> = x.imu.iter().map(|r| r.t).collect();
    out.set_item(
        "imu",
        table(
            py,
            &stamps,
            vec![("gyro_z", x.imu.iter().map(|r| r.gyro_z).collect())],
        )?,
    )?;
    let topics = PyDict::new(py);
    for (role, topic) in x.topics.roles() {
        topics.set_item(role, topic)?;
    }
    out.set_item("topics", topics)?;
    let mut warnings = x.warnings;
    warnings.extend(x.truth_note.map(|n| format!("no truth: {n}")));
    warnings.extend(x.encoder_note.map(|n| format!("no encoders: {n}")));
    out.set_item("warnings", warnings)?;
    Ok(out)
}

/// The rest of a CSV log's dict: the roles it does not hold.
fn only<'py>(
    py: Python<'py>,
    out: Bound<'py, PyDict>,
    role: &str,
    table: Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    for k in ["encoders", "commands", "truth", "imu"] {
        out.set_item(k, py.None())?;
    }
    out.set_item(role, table)?;
    out.set_item("format", role)?;
    out.set_item("topics", PyDict::new(py))?;
    out.set_item("warnings", Vec::<String>::new())?;
    Ok(out)
}

/// A truth CSV (`t,x,y[,theta]`, quaternions, rostopic's names).
fn csv_truth<'py>(
    py: Python<'py>,
    path: &std::path::Path,
    unit: TimeUnit,
    out: Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let truth = duckiebot_io::Truth::read_with(path, unit).map_err(errors::input)?;
    let (t, x, y, theta) = truth.columns();
    let mut cols = vec![("x", x.to_vec()), ("y", y.to_vec())];
    if let Some(th) = theta {
        cols.push(("theta", th.to_vec()));
    }
    let table = table(py, t, cols)?;
    only(py, out, "truth", table)
}

/// An IMU CSV (`t,gyro_z[,…]`).
fn csv_imu<'py>(
    py: Python<'py>,
    path: &std::path::Path,
    unit: TimeUnit,
    out: Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    use duckiebot_io::imulog::ImuSource;
    let mut imu = duckiebot_io::imulog::ImuCsv::open(path, unit).map_err(errors::input)?;
    let (mut t, mut g) = (Vec::new(), Vec::new());
    while let Some(r) = imu.next_sample().map_err(errors::input)? {
        t.push(r.t);
        g.push(r.gyro_z);
    }
    let table = table(py, &t, vec![("gyro_z", g)])?;
    only(py, out, "imu", table)
}
