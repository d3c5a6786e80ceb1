//! A report on a log: the library's analysis (`duckiebot_report`) as its
//! document, and with `out` the page and its pictures written there, as
//! `duckiebot report` writes them.

use crate::errors::{self, Keywords};
use crate::robot::Robot;
use duckiebot_io::log::Selection;
use duckiebot_report::{ReportError, ReportInputs, ReportOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

fn report_error(e: ReportError) -> PyErr {
    match e {
        ReportError::Option(e) => errors::explained(e),
        ReportError::Input(e) => errors::input(e),
        ReportError::Pipeline(e) => errors::pipeline(e),
        ReportError::Output(e) => errors::output(e),
        ReportError::Logs(_) | ReportError::NoTruth => errors::value(e),
        ReportError::Plot(_) => pyo3::exceptions::PyRuntimeError::new_err(e.to_string()),
    }
}

/// The analysis of `log` (one path, or a left and a right CSV file) as its
/// document (docs/RESULTS.md), `report` (the page's path) when written;
/// see the package's `report`.
#[pyfunction]
#[pyo3(signature = (log, robot, truth = None, imu = None, calibrate = false, time_offset = None, max_offset = None, method = "exact", covariance = None, out = None, left_topic = None, right_topic = None, cmd_topic = None, truth_topic = None, imu_topic = None, use_receive_time = false, time_unit = "auto"))]
#[allow(clippy::too_many_arguments)]
pub fn report<'py>(
    py: Python<'py>,
    log: Vec<PathBuf>,
    robot: &Bound<'py, Robot>,
    truth: Option<PathBuf>,
    imu: Option<PathBuf>,
    calibrate: bool,
    time_offset: Option<f64>,
    max_offset: Option<f64>,
    method: &str,
    covariance: Option<(f64, f64)>,
    out: Option<PathBuf>,
    left_topic: Option<String>,
    right_topic: Option<String>,
    cmd_topic: Option<String>,
    truth_topic: Option<String>,
    imu_topic: Option<String>,
    use_receive_time: bool,
    time_unit: &str,
) -> PyResult<Bound<'py, PyDict>> {
    // (Opening a FIFO would wait for a writer, past Ctrl-C.)
    for p in log.iter().chain(&truth).chain(&imu) {
        errors::regular_input(p)?;
    }
    let mut inputs = ReportInputs {
        log,
        truth,
        imu,
        topics: Selection {
            left: left_topic,
            right: right_topic,
            cmd: cmd_topic,
            truth: truth_topic,
            imu: imu_topic,
            use_receive_time,
            ..Selection::default()
        },
        time_unit: crate::choice(time_unit)?,
        params: robot.borrow().params.clone(),
        options: ReportOptions {
            calibrate,
            time_offset,
            max_offset: max_offset.unwrap_or(duckiebot::options::defaults::MAX_OFFSET),
            method: crate::choice(method)?,
            covariance: covariance
                .map(|(k_right, k_left)| duckiebot::WheelNoise { k_right, k_left }),
        },
    };
    let (analysis, written) = errors::interruptible(py, || -> Result<_, Box<ReportError>> {
        // A bag or MCAP log's own truth, as the command takes it.
        inputs.find_own_truth()?;
        let analysis = duckiebot_report::analyse(&inputs, &mut |_| {})?;
        let written = match &out {
            Some(dir) => Some(analysis.render(&Keywords)?.write(dir)?),
            None => None,
        };
        Ok((analysis, written))
    })?
    .map_err(|e| report_error(*e))?;
    let d = crate::doc::document(py, &analysis.document(&Keywords))?;
    if let Some(index) = written {
        d.set_item("report", index)?;
    }
    Ok(d)
}
