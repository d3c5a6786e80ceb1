//! The simulator into arrays (MODEL.md §6, §10): the same loop as
//! `duckiebot simulate` (`duckiebot_io::simout::record`), its files
//! replaced by columns.

use crate::errors;
use crate::robot::Robot;
use duckiebot::options::{defaults, limits};
use duckiebot::{
    Command, Direction, EncoderBank, EncoderEvent, EncoderLog, GyroSim, Imperfections, ImuSample,
    Integrator, Schedule, Simulator, TruthSample,
};
use duckiebot::{Opt, SimOptions, SimRefused};
use duckiebot_io::Stamp;
use duckiebot_io::simout::{RecordError, SimSink, record};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::ops::ControlFlow;

/// The run, column by column.
#[derive(Default)]
struct Columns {
    truth: [Vec<f64>; 8],
    events: (Vec<i64>, Vec<i64>, Vec<i64>),
    imu: (Vec<f64>, Vec<f64>),
}

impl SimSink for Columns {
    fn truth(&mut self, _t: Stamp, s: &TruthSample) -> std::io::Result<()> {
        let row = [
            s.t,
            s.pose.x,
            s.pose.y,
            s.pose.theta,
            s.twist.v,
            s.twist.omega,
            s.wheel_speeds.left,
            s.wheel_speeds.right,
        ];
        for (col, v) in self.truth.iter_mut().zip(row) {
            col.push(v);
        }
        // Ctrl-C: the run stops here (see errors::interruptible).
        duckiebot_io::cancel::check_io()
    }
    fn event(&mut self, t: Stamp, e: &EncoderEvent) -> std::io::Result<()> {
        self.events.0.push(t.nanos());
        self.events.1.push(e.wheel as i64);
        self.events.2.push(e.count);
        Ok(())
    }
    fn imu(&mut self, _t: Stamp, s: &ImuSample) -> std::io::Result<()> {
        self.imu.0.push(s.t);
        self.imu.1.push(s.gyro_z);
        Ok(())
    }
}

/// Commands `(t, left, right)` as rows from the first stamp (epoch stamps
/// included, as the command reads a commands file: each after the one
/// before), and that stamp.
fn command_rows(t: &[f64], l: &[f64], r: &[f64]) -> PyResult<(Vec<(f64, Command)>, Stamp)> {
    if l.len() != t.len() || r.len() != t.len() || t.is_empty() {
        return Err(errors::value(format!(
            "commands are three arrays t, left, right of one length (at least one row), got {}, {}, {}",
            t.len(),
            l.len(),
            r.len()
        )));
    }
    let stamp = |i: usize, t: f64| {
        Stamp::from_secs_f64(t).ok_or_else(|| {
            errors::value(format!(
                "commands:{i}: field 't': {} is not a time in seconds (a finite number within ±292 years)",
                duckiebot::Shown(t)
            ))
        })
    };
    let origin = stamp(0, t[0])?;
    let mut rows: Vec<(f64, Command)> = Vec::with_capacity(t.len());
    let mut previous: Option<Stamp> = None;
    for (i, ((&t, &l), &r)) in t.iter().zip(l).zip(r).enumerate() {
        let at = stamp(i, t)?;
        for (field, v) in [("left", l), ("right", r)] {
            if !v.is_finite() {
                return Err(errors::value(format!(
                    "commands:{i}: field '{field}': {v} is not a finite number"
                )));
            }
        }
        if let Some(p) = previous.filter(|&p| at <= p) {
            return Err(errors::value(format!(
                "commands:{i}: field 't': time {at} does not come after the previous row's {p}"
            )));
        }
        previous = Some(at);
        rows.push((at.seconds_since(origin), Command::Duty(l, r)));
    }
    Ok((rows, origin))
}

/// Runs a simulation; see the package's `simulate`.
#[pyfunction]
#[pyo3(signature = (robot, scenario = None, commands = None, model = None, integrator = None, tolerance = defaults::TOLERANCE, dt = defaults::DT, duration = None, truth_rate = defaults::TRUTH_RATE, seed = defaults::SEED, encoder_rate = defaults::ENCODER_RATE, quadrature = false, slip = (0.0, 0.0), slip_noise = 0.0, missed_pulse = 0.0, torque_disturbance = 0.0, open_loop = false, max_steps = limits::MAX_STEPS, max_memory = limits::MAX_SIM_MEMORY))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    robot: &Bound<'py, Robot>,
    scenario: Option<&str>,
    commands: Option<(
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
    )>,
    model: Option<&str>,
    integrator: Option<&str>,
    tolerance: f64,
    dt: f64,
    duration: Option<f64>,
    truth_rate: f64,
    seed: u64,
    encoder_rate: f64,
    quadrature: bool,
    slip: (f64, f64),
    slip_noise: f64,
    missed_pulse: f64,
    torque_disturbance: f64,
    open_loop: bool,
    max_steps: u64,
    max_memory: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let params = robot.borrow().params.clone();
    let scenario: Option<duckiebot::Scenario> = scenario.map(crate::choice).transpose()?;
    let options = SimOptions {
        model: model.map_or(Ok(defaults::MODEL), crate::choice)?,
        integrator: integrator.map_or(Ok(defaults::INTEGRATOR), crate::choice)?,
        tolerance,
        dt,
        duration,
        truth_rate,
        encoder_rate,
        flaws: Imperfections {
            slip: [slip.0, slip.1],
            slip_noise,
            missed_pulse,
            torque_disturbance,
        },
        max_steps,
    };
    options.validate().map_err(errors::explained)?;
    let (mut schedule, origin) = match (&commands, scenario) {
        (Some(_), Some(_)) => {
            return Err(errors::value("give a scenario or commands, not both"));
        }
        (None, None) => return Err(errors::value("give a scenario or commands")),
        (Some((t, l, r)), None) => {
            let (rows, origin) = command_rows(t.as_slice()?, l.as_slice()?, r.as_slice()?)?;
            (Some(Schedule::new(rows)), origin)
        }
        (None, Some(_)) => (None, Stamp::default()),
    };
    let span = match (&schedule, scenario) {
        (Some(s), _) => s.last_time(),
        (None, Some(s)) => s.duration(),
        (None, None) => unreachable!("checked above"),
    };
    let plan = options.plan(&params, span).map_err(errors::explained)?;
    plan.check_size(plan.rows.array_bytes(), max_memory, Opt::MaxMemory)
        .map_err(errors::explained)?;
    let duration = plan.duration;
    let log = EncoderLog {
        rate_hz: [encoder_rate; 2],
        direction: if quadrature {
            Direction::Quadrature
        } else {
            Direction::LastCommand
        },
        seed,
        ..EncoderLog::default()
    };
    let mut sim = Simulator::new(&params, options.model, plan.integrator, options.flaws, seed)
        .map_err(errors::value)?;
    let mut bank = EncoderBank::new(&params, &log, options.flaws.missed_pulse);
    let mut driver =
        scenario.map(|s| s.driver_on(options.model, &params, open_loop, options.duration));
    let mut cols = Columns::default();
    let rec = errors::interruptible(py, || {
        let commands = |t: f64, truth: &TruthSample| -> ControlFlow<(), Option<Command>> {
            match (driver.as_mut(), schedule.as_mut()) {
                (Some(d), _) => d.step(t, &truth.pose),
                (None, Some(s)) => ControlFlow::Continue(s.at(t)),
                (None, None) => ControlFlow::Continue(None),
            }
        };
        record(
            &mut sim,
            &mut bank,
            duration,
            options.dt,
            commands,
            &mut cols,
            &mut GyroSim::new(&params.imu, 0.0, seed),
            &params,
            Stamp::default(),
            options.truth_rate,
            |_| {},
        )
    })?
    .map_err(|e| match e {
        RecordError::Sim(e) => errors::explained(plan.diverged(&options, &params, sim.time(), &e)),
        RecordError::Write(e) => errors::value(format!("the simulation failed: {e}")),
    })?;
    let laps = driver.as_ref().map(|d| d.laps());
    let summary = plan.summary(&options, rec.end.pose, rec.distance, rec.end.t, laps);
    let d = crate::doc::document(py, &summary)?;
    // The run's clock starts at the first command's stamp.
    d.set_item("origin", origin.as_secs_f64())?;
    let truth = PyDict::new(py);
    for (name, col) in [
        "t",
        "x",
        "y",
        "theta",
        "v",
        "omega",
        "wheel_speed_left",
        "wheel_speed_right",
    ]
    .into_iter()
    .zip(cols.truth)
    {
        truth.set_item(name, col.into_pyarray(py))?;
    }
    d.set_item("truth", truth)?;
    let enc = PyDict::new(py);
    let t: Vec<f64> = cols.events.0.iter().map(|&ns| ns as f64 * 1e-9).collect();
    enc.set_item("t", t.into_pyarray(py))?;
    enc.set_item("t_ns", cols.events.0.into_pyarray(py))?;
    enc.set_item("wheel", cols.events.1.into_pyarray(py))?;
    enc.set_item("ticks", cols.events.2.into_pyarray(py))?;
    d.set_item("encoders", enc)?;
    let imu = PyDict::new(py);
    imu.set_item("t", cols.imu.0.into_pyarray(py))?;
    imu.set_item("gyro_z", cols.imu.1.into_pyarray(py))?;
    d.set_item("imu", imu)?;
    Ok(d)
}

/// Many robots under one command schedule (MODEL.md §10): each robot's
/// final pose and twist; see the package's `simulate_batch`.
#[pyfunction]
#[pyo3(signature = (robots, commands, steps = None, duration = None, model = None, integrator = None, tolerance = defaults::TOLERANCE, dt = defaults::BATCH_DT, seed = defaults::SEED, slip = (0.0, 0.0), slip_noise = 0.0))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    robots: Vec<Bound<'py, Robot>>,
    commands: (
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
    ),
    steps: Option<u64>,
    duration: Option<f64>,
    model: Option<&str>,
    integrator: Option<&str>,
    tolerance: f64,
    dt: f64,
    seed: u64,
    slip: (f64, f64),
    slip_noise: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let (rows, _origin) = command_rows(
        commands.0.as_slice()?,
        commands.1.as_slice()?,
        commands.2.as_slice()?,
    )?;
    // The tolerance as a single run takes it, whatever the integrator.
    Opt::Tolerance.check(tolerance).map_err(errors::explained)?;
    // The steps of a duration as a single run counts them, once the
    // library took the duration and the step.
    let steps = match (steps, duration) {
        (Some(n), None) => n,
        (None, Some(d)) => {
            Opt::Duration.check(d).map_err(errors::explained)?;
            Opt::Dt.check(dt).map_err(errors::explained)?;
            if dt > d {
                return Err(errors::explained(SimRefused::StepLongerThanRun {
                    dt,
                    duration: d,
                }));
            }
            (d / dt).round() as u64
        }
        _ => return Err(errors::value("give steps or duration")),
    };
    let flaws = Imperfections {
        slip: [slip.0, slip.1],
        slip_noise,
        ..Imperfections::default()
    };
    let spec = duckiebot::BatchSpec {
        model: model.map_or(Ok(defaults::BATCH_MODEL), crate::choice)?,
        integrator: Integrator::of(
            integrator.map_or(Ok(defaults::BATCH_INTEGRATOR), crate::choice)?,
            tolerance,
        ),
        dt,
        steps,
        commands: rows,
        seed,
    };
    let robots: Vec<duckiebot::BatchRobot> = robots
        .iter()
        .map(|r| duckiebot::BatchRobot {
            params: r.borrow().params.clone(),
            flaws,
        })
        .collect();
    let results = py
        .detach(|| duckiebot::simulate_batch(&robots, &spec))
        .map_err(|e| match &e.error {
            duckiebot::SimError::Refused(r) => errors::value(format!(
                "{}{}",
                e.index.map_or(String::new(), |i| format!("robot {i}: ")),
                duckiebot::Explain::explain(r, &errors::Keywords)
            )),
            _ => errors::value(e),
        })?;
    let d = PyDict::new(py);
    let col = |f: fn(&duckiebot::BatchResult) -> f64| results.iter().map(f).collect::<Vec<f64>>();
    d.set_item("x", col(|b| b.pose.x).into_pyarray(py))?;
    d.set_item("y", col(|b| b.pose.y).into_pyarray(py))?;
    d.set_item("theta", col(|b| b.pose.theta).into_pyarray(py))?;
    d.set_item("v", col(|b| b.twist.v).into_pyarray(py))?;
    d.set_item("omega", col(|b| b.twist.omega).into_pyarray(py))?;
    Ok(d)
}
