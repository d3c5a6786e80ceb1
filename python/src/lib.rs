//! `duckiebot._duckiebot`: the Python package's compiled half (issue 13).
//! The package `duckiebot` (python/duckiebot/__init__.py) wraps it with
//! array handling, pandas and Dask helpers; everything here takes and gives
//! contiguous float64 / int64 numpy arrays and runs the same code as the
//! `duckiebot` command (the same numbers, the same messages).
//!
//! Errors: bad input is `ValueError`, a file that cannot be read or written
//! `OSError`; the message is the CLI's. Long work runs with the GIL
//! released.

use pyo3::prelude::*;

mod calibrate;
mod doc;
mod errors;
mod gym;
mod kinematics;
mod logs;
mod odometry;
mod report;
mod robot;
mod simulate;

#[pymodule]
fn _duckiebot(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // NumPy's C API now, not at the first array a call returns: a Ctrl-C
    // pending then would surface as a panic.
    let _ = numpy::PyArray1::<f64>::zeros(m.py(), 0, false);
    m.add_class::<robot::Robot>()?;
    m.add_class::<gym::Dynamics>()?;
    m.add_class::<gym::State>()?;
    m.add_function(wrap_pyfunction!(kinematics::forward, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::inverse, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::duty_from_twist, m)?)?;
    m.add_function(wrap_pyfunction!(kinematics::wheel_speeds_from_duty, m)?)?;
    m.add_function(wrap_pyfunction!(odometry::odometry_paired, m)?)?;
    m.add_function(wrap_pyfunction!(odometry::odometry_events, m)?)?;
    m.add_function(wrap_pyfunction!(logs::read_log, m)?)?;
    m.add_function(wrap_pyfunction!(report::report, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::least_squares_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::compare, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::gyro_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::umbmark_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::motor_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::two_step_calibration, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate::gain_trim_calibration, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("PRESETS", duckiebot::PRESET_NAMES.to_vec())?;
    m.add("METHODS", names::<duckiebot::PoseStep>())?;
    m.add("PAIRINGS", names::<duckiebot::Pairing>())?;
    m.add("SCENARIOS", names::<duckiebot::Scenario>())?;
    m.add("MODELS", names::<duckiebot::ModelKind>())?;
    m.add("INTEGRATORS", names::<duckiebot::IntegratorKind>())?;
    m.add("DEFAULTS", defaults(m.py())?)?;
    Ok(())
}

/// The library's defaults by keyword: the package's signatures take theirs
/// from here (one place for every front-end).
fn defaults(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use duckiebot::options::{defaults as d, limits as l};
    let out = pyo3::types::PyDict::new(py);
    for (k, v) in [
        ("method", d::METHOD.name()),
        ("pairing", d::PAIRING.name()),
        ("fusion", d::FUSION.name()),
        ("model", d::MODEL.name()),
        ("integrator", d::INTEGRATOR.name()),
        ("batch_model", d::BATCH_MODEL.name()),
        ("batch_integrator", d::BATCH_INTEGRATOR.name()),
    ] {
        out.set_item(k, v)?;
    }
    for (k, v) in [
        ("max_gap", d::MAX_GAP),
        ("max_wheel_speed", l::MAX_WHEEL_SPEED),
        ("max_offset", d::MAX_OFFSET),
        ("travel", d::TRAVEL),
        ("turn", d::TURN),
        ("max_window", d::MAX_WINDOW),
        ("tolerance", d::TOLERANCE),
        ("dt", d::DT),
        ("truth_rate", d::TRUTH_RATE),
        ("encoder_rate", d::ENCODER_RATE),
        ("batch_dt", d::BATCH_DT),
    ] {
        out.set_item(k, v)?;
    }
    out.set_item("max_steps", l::MAX_STEPS)?;
    out.set_item("seed", d::SEED)?;
    out.set_item("max_memory", l::MAX_SIM_MEMORY)?;
    Ok(out)
}

use duckiebot::choice::names;

/// A choice by name, or `ValueError` naming the keyword and the names.
fn choice<T: duckiebot::Choice>(text: &str) -> PyResult<T> {
    duckiebot::parse_choice(text).map_err(|e| errors::explained(duckiebot::OptionError::from(e)))
}
