//! `Robot`: a Duckiebot's parameters (MODEL.md §1, §8): a preset, a robot
//! TOML, or Duckietown's calibration YAML applied to one.

use crate::errors;
use duckiebot::RobotParams;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use std::path::PathBuf;

/// A Duckiebot: wheel radii, baseline, encoders, the duty mapping, the
/// motors and chassis, the IMU. Presets `DB21M` (the default), `DB21J`,
/// `DB19`, `DB18`; `Robot.load("cal.toml")` for a file.
#[pyclass(module = "duckiebot._duckiebot", name = "Robot", eq)]
#[derive(Clone, PartialEq)]
pub struct Robot {
    pub params: RobotParams,
}

impl Robot {
    /// Changes a copy by `f`, and keeps it if it validates.
    fn set(&mut self, f: impl FnOnce(&mut RobotParams)) -> PyResult<()> {
        let mut p = self.params.clone();
        f(&mut p);
        p.validate().map_err(errors::value)?;
        self.params = p;
        Ok(())
    }
}

#[pymethods]
impl Robot {
    /// The preset `name` (case-insensitive; default DB21M).
    #[new]
    #[pyo3(signature = (preset = "DB21M"))]
    fn new(preset: &str) -> PyResult<Self> {
        Self::preset(preset)
    }

    /// The preset `name` (case-insensitive): DB21M, DB21J, DB19, DB18.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        RobotParams::preset(name)
            .map(|params| Self { params })
            .ok_or_else(|| {
                errors::value(format!(
                    "unknown robot preset '{name}': expected one of {}",
                    duckiebot::PRESET_NAMES.join(", ")
                ))
            })
    }

    /// A robot TOML file (as `duckiebot params` or `calibrate` write), or a
    /// preset's name.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        errors::regular_input(&path)?;
        let spec = path.to_string_lossy();
        duckiebot_io::load_robot(&spec)
            .map(|params| Self { params })
            .map_err(errors::input)
    }

    /// A robot from the text of a robot TOML file.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        duckiebot_io::parse_robot(text, std::path::Path::new("<string>"))
            .map(|params| Self { params })
            .map_err(errors::input)
    }

    /// `base` (a preset name or a Robot; default DB21M) with Duckietown's
    /// kinematics calibration YAML at `path` applied (gain, trim, baseline,
    /// radius, k, limit).
    #[staticmethod]
    #[pyo3(signature = (path, base = None))]
    fn from_duckietown_yaml(path: PathBuf, base: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        errors::regular_input(&path)?;
        let base = match base {
            None => RobotParams::db21m(),
            Some(b) => match b.cast::<Robot>() {
                Ok(r) => r.borrow().params.clone(),
                Err(_) => Self::preset(&b.extract::<String>()?)?.params,
            },
        };
        duckiebot_io::read_calibration(&base, &path)
            .map(|params| Self { params })
            .map_err(errors::input)
    }

    /// The robot `robot` (a preset's name or a robot TOML file; default
    /// DB21M) with a Duckiebot's calibration folder applied, as the
    /// command's `--calibration-dir` and the node's `~calibration_dir`
    /// apply it: `kinematics/<veh>.yaml` and `encoder/{left,right}/<veh>.yaml`
    /// (their `resolution`) when they exist; `veh` else `$VEHICLE_NAME`,
    /// else duckiebot.
    #[staticmethod]
    #[pyo3(signature = (dir, veh = None, robot = "DB21M"))]
    fn from_calibration_dir(dir: PathBuf, veh: Option<&str>, robot: &str) -> PyResult<Self> {
        let names = duckiebot_io::names::Names::given_or_env(veh).map_err(errors::value)?;
        duckiebot_io::load_robot_with(robot, None, Some(&dir), names.veh())
            .map(|l| Self { params: l.params })
            .map_err(errors::input)
    }

    /// The robot TOML text (numbers to 12 significant digits).
    fn to_toml(&self) -> String {
        duckiebot_io::robot_toml(&self.params)
    }

    /// Writes the robot TOML to the regular file `path`: whole or not at
    /// all (a temporary file renamed over it), its missing folders made; a
    /// folder, a FIFO, a device or `-` is refused.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        if path.as_os_str() == "-" || std::fs::metadata(&path).is_ok_and(|m| !m.is_file()) {
            return Err(errors::value(format!(
                "{}: is not a regular file: give a file name (./- for a file named -)",
                path.display()
            )));
        }
        duckiebot_io::write_file(&path, self.to_toml().as_bytes()).map_err(errors::output)
    }

    /// Every parameter as nested dicts (SI units), as the TOML has them.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.params).map_err(errors::value)?;
        py.import("json")?.call_method1("loads", (json,))
    }

    /// Preset or file name.
    #[getter]
    fn name(&self) -> &str {
        &self.params.name
    }
    #[setter]
    fn set_name(&mut self, v: String) -> PyResult<()> {
        self.set(|p| p.name = v)
    }

    /// Left wheel radius R_l, m.
    #[getter]
    fn wheel_radius_left(&self) -> f64 {
        self.params.wheel_radius_left
    }
    #[setter]
    fn set_wheel_radius_left(&mut self, v: f64) -> PyResult<()> {
        let v = duckiebot::Opt::WheelRadiusLeft
            .check(v)
            .map_err(errors::explained)?;
        self.set(|p| p.wheel_radius_left = v)
    }

    /// Right wheel radius R_r, m.
    #[getter]
    fn wheel_radius_right(&self) -> f64 {
        self.params.wheel_radius_right
    }
    #[setter]
    fn set_wheel_radius_right(&mut self, v: f64) -> PyResult<()> {
        let v = duckiebot::Opt::WheelRadiusRight
            .check(v)
            .map_err(errors::explained)?;
        self.set(|p| p.wheel_radius_right = v)
    }

    /// Half the axle, L (wheel to centre), m.
    #[getter]
    fn half_axle(&self) -> f64 {
        self.params.half_axle
    }
    #[setter]
    fn set_half_axle(&mut self, v: f64) -> PyResult<()> {
        self.set(|p| p.half_axle = v)
    }

    /// The baseline 2L (wheel to wheel), m.
    #[getter]
    fn baseline(&self) -> f64 {
        self.params.baseline()
    }
    #[setter]
    fn set_baseline(&mut self, v: f64) -> PyResult<()> {
        let v = duckiebot::Opt::Baseline
            .check(v)
            .map_err(errors::explained)?;
        self.set(|p| p.half_axle = 0.5 * v)
    }

    /// Encoder ticks per wheel revolution.
    #[getter]
    fn ticks_per_revolution(&self) -> u32 {
        self.params.ticks_per_revolution
    }
    #[setter]
    fn set_ticks_per_revolution(&mut self, v: u32) -> PyResult<()> {
        self.set(|p| p.ticks_per_revolution = v)
    }

    /// Bits of the encoder counter (it wraps beyond them).
    #[getter]
    fn counter_bits(&self) -> u32 {
        self.params.counter_bits
    }
    #[setter]
    fn set_counter_bits(&mut self, v: u32) -> PyResult<()> {
        self.set(|p| p.counter_bits = v)
    }

    /// Duckietown's gain (duty mapping, MODEL.md §8).
    #[getter]
    fn gain(&self) -> f64 {
        self.params.kinematics.gain
    }
    #[setter]
    fn set_gain(&mut self, v: f64) -> PyResult<()> {
        self.set(|p| p.kinematics.gain = v)
    }

    /// Duckietown's trim.
    #[getter]
    fn trim(&self) -> f64 {
        self.params.kinematics.trim
    }
    #[setter]
    fn set_trim(&mut self, v: f64) -> PyResult<()> {
        self.set(|p| p.kinematics.trim = v)
    }

    /// Duckietown's motor constant k.
    #[getter]
    fn k(&self) -> f64 {
        self.params.kinematics.k
    }
    #[setter]
    fn set_k(&mut self, v: f64) -> PyResult<()> {
        self.set(|p| p.kinematics.k = v)
    }

    /// Duckietown's duty limit.
    #[getter]
    fn limit(&self) -> f64 {
        self.params.kinematics.limit
    }
    #[setter]
    fn set_limit(&mut self, v: f64) -> PyResult<()> {
        self.set(|p| p.kinematics.limit = v)
    }

    /// Metres per tick of each wheel (left, right).
    #[getter]
    fn metres_per_tick(&self) -> (f64, f64) {
        self.params.metres_per_tick()
    }

    /// A copy.
    fn copy(&self) -> Self {
        self.clone()
    }

    fn __copy__(&self) -> Self {
        self.clone()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    fn __repr__(&self) -> String {
        let p = &self.params;
        format!(
            "Robot(name={:?}, wheel_radius_left={}, wheel_radius_right={}, baseline={}, ticks_per_revolution={})",
            p.name,
            p.wheel_radius_left,
            p.wheel_radius_right,
            p.baseline(),
            p.ticks_per_revolution
        )
    }

    /// Pickled as its parameters' JSON (every digit kept): Dask and
    /// multiprocessing send robots to other processes.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let json = serde_json::to_string(&slf.borrow().params).map_err(errors::value)?;
        let from_json = slf.get_type().getattr("_from_json")?;
        PyTuple::new(
            py,
            [from_json.into_any(), PyTuple::new(py, [json])?.into_any()],
        )
    }

    /// (For pickling.)
    #[staticmethod]
    fn _from_json(json: &str) -> PyResult<Self> {
        let params: RobotParams = serde_json::from_str(json).map_err(errors::value)?;
        params.validate().map_err(errors::value)?;
        Ok(Self { params })
    }
}
