//! Kinematics over arrays (MODEL.md §2, §8): each function takes two
//! float64 arrays of one length and gives two.

use crate::errors;
use crate::robot::Robot;
use duckiebot::{DutyCycles, Twist2, WheelSpeeds};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;

type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// `f` over the pairs (a[i], b[i]).
fn map2<'py>(
    py: Python<'py>,
    a: PyReadonlyArray1<'py, f64>,
    b: PyReadonlyArray1<'py, f64>,
    f: impl Fn(f64, f64) -> (f64, f64),
) -> PyResult<Pair<'py>> {
    let (a, b) = (a.as_slice()?, b.as_slice()?);
    if a.len() != b.len() {
        return Err(errors::value(format!(
            "the two arrays differ in length ({} and {})",
            a.len(),
            b.len()
        )));
    }
    if let Some(i) = a
        .iter()
        .zip(b)
        .position(|(p, q)| !(p.is_finite() && q.is_finite()))
    {
        return Err(errors::value(format!(
            "arrays:{i}: ({}, {}) is not a pair of finite numbers",
            a[i], b[i]
        )));
    }
    let (mut x, mut y) = (Vec::with_capacity(a.len()), Vec::with_capacity(a.len()));
    for (&p, &q) in a.iter().zip(b) {
        let (u, v) = f(p, q);
        x.push(u);
        y.push(v);
    }
    Ok((x.into_pyarray(py), y.into_pyarray(py)))
}

/// Wheel speeds (rad/s) → body twist (v m/s, ω rad/s), MODEL.md §2.
#[pyfunction]
pub fn forward<'py>(
    py: Python<'py>,
    robot: PyRef<'py, Robot>,
    wheel_speed_left: PyReadonlyArray1<'py, f64>,
    wheel_speed_right: PyReadonlyArray1<'py, f64>,
) -> PyResult<Pair<'py>> {
    let p = &robot.params;
    map2(py, wheel_speed_left, wheel_speed_right, |l, r| {
        let t = duckiebot::forward(p, WheelSpeeds::new(l, r));
        (t.v, t.omega)
    })
}

/// Body twist (v m/s, ω rad/s) → wheel speeds (rad/s), MODEL.md §2.
#[pyfunction]
pub fn inverse<'py>(
    py: Python<'py>,
    robot: PyRef<'py, Robot>,
    v: PyReadonlyArray1<'py, f64>,
    omega: PyReadonlyArray1<'py, f64>,
) -> PyResult<Pair<'py>> {
    let p = &robot.params;
    map2(py, v, omega, |v, w| {
        let s = duckiebot::inverse(p, Twist2::new(v, w));
        (s.left, s.right)
    })
}

/// Duckietown's mapping: body twist → the duty cycles sent (left, right),
/// clamped as the node does (MODEL.md §8).
#[pyfunction]
pub fn duty_from_twist<'py>(
    py: Python<'py>,
    robot: PyRef<'py, Robot>,
    v: PyReadonlyArray1<'py, f64>,
    omega: PyReadonlyArray1<'py, f64>,
) -> PyResult<Pair<'py>> {
    let map = robot.params.kinematics;
    map2(py, v, omega, |v, w| {
        let d = map.duty_from_twist(Twist2::new(v, w)).duty;
        (d.left, d.right)
    })
}

/// Duty cycles → the wheel speeds (rad/s) the mapping assumes they give
/// (MODEL.md §8).
#[pyfunction]
pub fn wheel_speeds_from_duty<'py>(
    py: Python<'py>,
    robot: PyRef<'py, Robot>,
    duty_left: PyReadonlyArray1<'py, f64>,
    duty_right: PyReadonlyArray1<'py, f64>,
) -> PyResult<Pair<'py>> {
    let map = robot.params.kinematics;
    map2(py, duty_left, duty_right, |l, r| {
        let s = map.wheel_speeds_from_duty(DutyCycles { left: l, right: r });
        (s.left, s.right)
    })
}
