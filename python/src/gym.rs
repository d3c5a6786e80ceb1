//! A drop-in for duckietown-world's DB18 platform dynamics (MODEL.md
//! §8.4), which gym-duckietown integrates: `DB18Dynamics(delay)` is
//! `get_DB18_nominal(delay)`, its `initialize(c0, t0, seed)` gives a state
//! whose `integrate(dt, commands)` gives the next and whose
//! `TSE2_from_state()` gives the pose and body twist as 3×3 matrices.

use crate::errors;
use duckiebot::{DtwState, IdentifiedModel};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;

/// `get_DB18_nominal(delay)`: the DB18's identified velocity model (u1 = 5,
/// w1 = 4, α_u = 1.5, α_w = 15), its commands applied `delay` s late as
/// duckietown-world's `ApplyDelay` applies them.
#[pyclass(module = "duckiebot._duckiebot", name = "DB18Dynamics", frozen)]
pub struct Dynamics {
    p: IdentifiedModel,
}

#[pymethods]
impl Dynamics {
    #[new]
    #[pyo3(signature = (delay = 0.15))]
    fn new(delay: f64) -> PyResult<Self> {
        if !(delay.is_finite() && (0.0..=10.0).contains(&delay)) {
            return Err(errors::value(format!(
                "delay must be a number of seconds from 0 to 10, got {delay}"
            )));
        }
        Ok(Self {
            p: IdentifiedModel {
                delay,
                ..IdentifiedModel::default()
            },
        })
    }

    /// The actuation delay, s.
    #[getter]
    fn delay(&self) -> f64 {
        self.p.delay
    }

    /// A state at `t0` from `c0 = (q0, v0)`: the pose as a 3×3 SE(2)
    /// matrix and the body twist as a 3×3 se(2) matrix (its lateral speed
    /// is dropped, as duckietown-world drops it). `seed` is not used (the
    /// model has no noise).
    #[pyo3(signature = (c0, t0 = 0.0, seed = None))]
    fn initialize(
        &self,
        c0: (PyReadonlyArray2<'_, f64>, PyReadonlyArray2<'_, f64>),
        t0: f64,
        seed: Option<Bound<'_, PyAny>>,
    ) -> PyResult<State> {
        let _ = seed;
        let (q, v) = (c0.0.as_array(), c0.1.as_array());
        if q.shape() != [3, 3] || v.shape() != [3, 3] {
            return Err(errors::value(format!(
                "c0 is (q0, v0), two 3x3 matrices, got shapes {:?} and {:?}",
                q.shape(),
                v.shape()
            )));
        }
        let (c, s) = (q[[0, 0]], q[[1, 0]]);
        let s = DtwState::checked(t0, q[[0, 2]], q[[1, 2]], (c, s), v[[0, 2]], v[[1, 0]])
            .map_err(|e| errors::value(e.to_string()))?;
        Ok(State { p: self.p, s })
    }

    fn __repr__(&self) -> String {
        format!("DB18Dynamics(delay={})", self.p.delay)
    }
}

/// One state of the DB18 dynamics (immutable: `integrate` gives a new one).
#[pyclass(module = "duckiebot._duckiebot", name = "DB18State", frozen)]
pub struct State {
    p: IdentifiedModel,
    s: DtwState,
}

/// (left, right) duty cycles from a `PWMCommands`-like object (attributes
/// `motor_left`, `motor_right`) or a pair.
fn duty(commands: &Bound<'_, PyAny>) -> PyResult<[f64; 2]> {
    let pair = match (
        commands.getattr(pyo3::intern!(commands.py(), "motor_left")),
        commands.getattr(pyo3::intern!(commands.py(), "motor_right")),
    ) {
        (Ok(l), Ok(r)) => (l.extract::<f64>()?, r.extract::<f64>()?),
        _ => commands.extract::<(f64, f64)>().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(
                "commands must have motor_left and motor_right (PWMCommands), or be a pair (left, right)",
            )
        })?,
    };
    Ok([pair.0, pair.1])
}

#[pymethods]
impl State {
    /// The state `dt` s later, with `commands` given now.
    fn integrate(&self, dt: f64, commands: &Bound<'_, PyAny>) -> PyResult<State> {
        let s = self
            .s
            .try_integrate(&self.p, dt, duty(commands)?)
            .map_err(|e| errors::value(e.to_string()))?;
        Ok(State { p: self.p, s })
    }

    /// (q, v): the pose as a 3×3 SE(2) matrix, the body twist as a 3×3
    /// se(2) matrix (new arrays each call).
    #[allow(non_snake_case)]
    fn TSE2_from_state<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let s = &self.s;
        let (c, sn) = s.rotation;
        let q =
            PyArray1::from_slice(py, &[c, -sn, s.x, sn, c, s.y, 0.0, 0.0, 1.0]).reshape([3, 3])?;
        let v = PyArray1::from_slice(py, &[0.0, -s.omega, s.v, s.omega, 0.0, 0.0, 0.0, 0.0, 0.0])
            .reshape([3, 3])?;
        Ok((q.into_any(), v.into_any()))
    }

    /// The clock, s.
    #[getter]
    fn t(&self) -> f64 {
        self.s.t
    }

    /// (x, y, θ): m, m, rad in (−π, π].
    #[getter]
    fn pose(&self) -> (f64, f64, f64) {
        (self.s.x, self.s.y, self.s.theta())
    }

    /// (v, ω): forward speed m/s, yaw rate rad/s.
    #[getter]
    fn velocity(&self) -> (f64, f64) {
        (self.s.v, self.s.omega)
    }

    fn __repr__(&self) -> String {
        let (x, y, th) = self.pose();
        format!(
            "DB18State(t={}, x={x}, y={y}, theta={th}, v={}, omega={})",
            self.s.t, self.s.v, self.s.omega
        )
    }
}
