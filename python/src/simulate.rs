//! The simulator into arrays (MODEL.md §6, §10): the same loop as
//! `duckiebot simulate` (`duckiebot_io::simout::record`), its files
//! replaced by columns.

use crate::errors::{self, finite};
use crate::robot::Robot;
use duckiebot::{
    Command, Direction, EncoderBank, EncoderEvent, EncoderLog, GyroSim, Imperfections, ImuSample,
    Integrator, Schedule, Simulator, TruthSample,
};
use duckiebot_io::Stamp;
use duckiebot_io::simout::{SimSink, record};
use numpy::{IntoPyArray, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
        Ok(())
    }
    fn event(&mut self, t: Stamp, e: &EncoderEvent) -> std::io::Result<()> {
        self.events.0.push(t.0);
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

/// Runs a simulation; see the package's `simulate`.
#[pyfunction]
#[pyo3(signature = (robot, scenario = None, commands = None, model = "dynamic", integrator = "rk4", tolerance = 1e-9, dt = 0.005, duration = None, truth_rate = 100.0, seed = 1, encoder_rate = 30.0, quadrature = false, slip = (0.0, 0.0), slip_noise = 0.0, missed_pulse = 0.0, torque_disturbance = 0.0, open_loop = false, max_steps = 100_000_000, max_memory = 2_000_000_000))]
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
    model: &str,
    integrator: &str,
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
    let kind: duckiebot::ModelKind = crate::choice(model)?;
    let scenario: Option<duckiebot::Scenario> = scenario.map(crate::choice).transpose()?;
    if !(finite("tolerance", tolerance)? >= 1e-14 && tolerance <= 0.1) {
        return Err(errors::value(format!(
            "tolerance must lie in 1e-14..0.1, got {tolerance}"
        )));
    }
    let integrator = Integrator::of(crate::choice(integrator)?, tolerance);
    if finite("dt", dt)? <= 0.0 {
        return Err(errors::value(format!(
            "dt must be greater than zero, got {dt}"
        )));
    }
    if !(encoder_rate > 0.0 && encoder_rate <= 1e4) {
        return Err(errors::value(format!(
            "encoder_rate must be a number of Hz in (0, 10000], got {encoder_rate}"
        )));
    }
    if !(truth_rate > 0.0 && truth_rate.is_finite()) {
        return Err(errors::value(format!(
            "truth_rate must be a positive number of Hz, got {truth_rate}"
        )));
    }
    let flaws = Imperfections {
        slip: [finite("slip", slip.0)?, finite("slip", slip.1)?],
        slip_noise: finite("slip_noise", slip_noise)?,
        missed_pulse: finite("missed_pulse", missed_pulse)?,
        torque_disturbance: finite("torque_disturbance", torque_disturbance)?,
    };
    let mut schedule = match (&commands, scenario) {
        (Some(_), Some(_)) => {
            return Err(errors::value("give a scenario or commands, not both"));
        }
        (None, None) => return Err(errors::value("give a scenario or commands")),
        (Some((t, l, r)), None) => {
            let (t, l, r) = (t.as_slice()?, l.as_slice()?, r.as_slice()?);
            if l.len() != t.len() || r.len() != t.len() || t.is_empty() {
                return Err(errors::value(format!(
                    "commands are three arrays t, left, right of one length (at least one row), got {}, {}, {}",
                    t.len(),
                    l.len(),
                    r.len()
                )));
            }
            let mut rows = Vec::with_capacity(t.len());
            for (i, ((&t, &l), &r)) in t.iter().zip(l).zip(r).enumerate() {
                if !(t.is_finite() && l.is_finite() && r.is_finite()) {
                    return Err(errors::value(format!(
                        "commands:{i}: a value is not finite ({t}, {l}, {r})"
                    )));
                }
                if rows
                    .last()
                    .is_some_and(|&(prev, _): &(f64, Command)| t < prev)
                {
                    return Err(errors::value(format!(
                        "commands:{i}: field 't': time {t} is earlier than the previous row's"
                    )));
                }
                rows.push((t, Command::Duty(l, r)));
            }
            Some(Schedule::new(rows))
        }
        (None, Some(_)) => None,
    };
    let duration = match (duration, &schedule, scenario) {
        (Some(d), _, _) if finite("duration", d)? > 0.0 => d,
        (Some(d), _, _) => {
            return Err(errors::value(format!(
                "duration must be greater than zero, got {d}"
            )));
        }
        (None, Some(s), _) if s.last_time() > 0.0 => s.last_time(),
        (None, Some(_), _) => {
            return Err(errors::value(
                "the commands span no time (one row, or all at one instant): give duration",
            ));
        }
        (None, None, Some(s)) => s.duration(),
        (None, None, None) => unreachable!("checked above"),
    };
    let shown = duckiebot::Shown;
    if dt > duration {
        return Err(errors::value(format!(
            "dt {} s is longer than the run ({} s): nothing would be simulated",
            shown(dt),
            shown(duration)
        )));
    }
    let steps = (duration / dt).round();
    if steps > max_steps as f64 {
        return Err(errors::value(format!(
            "{} s in steps of {} s is {steps:.3e} steps, more than max_steps = {max_steps}",
            shown(duration),
            shown(dt)
        )));
    }
    // What the arrays will hold, before any work: 64 bytes per truth row,
    // 32 per encoder message, 16 per IMU sample.
    let plan = duckiebot::RunPlan::new(duration, dt, truth_rate, encoder_rate)
        .with_imu(params.imu.rate_hz);
    let bytes = 64.0 * plan.truth_rows + 32.0 * plan.events + 16.0 * plan.imu_rows;
    if bytes > max_memory as f64 {
        return Err(errors::value(format!(
            "this run would return about {:.3e} bytes of arrays ({:.3e} truth rows, {:.3e} encoder messages, {:.3e} IMU samples), more than max_memory = {max_memory}: shorten the run, or lower truth_rate or encoder_rate",
            bytes, plan.truth_rows, plan.events, plan.imu_rows
        )));
    }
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
    let mut sim = Simulator::new(&params, kind, integrator, flaws, seed).map_err(errors::value)?;
    let mut bank = EncoderBank::new(&params, &log, flaws.missed_pulse);
    let mut driver = scenario.map(|s| {
        if open_loop {
            s.open_loop_driver()
        } else {
            s.driver()
        }
    });
    let mut cols = Columns::default();
    let rec = py
        .detach(|| {
            let commands = |t: f64, truth: &TruthSample| -> Option<Command> {
                match (driver.as_mut(), schedule.as_mut()) {
                    (Some(d), _) => Some(d.command(t, &truth.pose)),
                    (None, Some(s)) => s.at(t),
                    (None, None) => None,
                }
            };
            record(
                &mut sim,
                &mut bank,
                duration,
                dt,
                commands,
                &mut cols,
                &mut GyroSim::new(&params.imu, 0.0, seed),
                &params,
                Stamp::default(),
                truth_rate,
                |_| {},
            )
        })
        .map_err(|e| errors::value(format!("the simulation failed: {e}")))?;
    let d = PyDict::new(py);
    let truth = PyDict::new(py);
    for (name, col) in [
        "t",
        "x",
        "y",
        "theta",
        "v",
        "omega",
        "omega_left",
        "omega_right",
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
    d.set_item("distance", rec.distance)?;
    d.set_item("duration", duration)?;
    Ok(d)
}

/// Many robots under one command schedule (MODEL.md §10): each robot's
/// final pose and twist; see the package's `simulate_batch`.
#[pyfunction]
#[pyo3(signature = (robots, commands, steps, model = "kinematic", integrator = "euler", tolerance = 1e-9, dt = 0.01, seed = 1, slip = (0.0, 0.0), slip_noise = 0.0))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    robots: Vec<Bound<'py, Robot>>,
    commands: (
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
        PyReadonlyArray1<'py, f64>,
    ),
    steps: u64,
    model: &str,
    integrator: &str,
    tolerance: f64,
    dt: f64,
    seed: u64,
    slip: (f64, f64),
    slip_noise: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let (t, l, r) = (
        commands.0.as_slice()?,
        commands.1.as_slice()?,
        commands.2.as_slice()?,
    );
    if l.len() != t.len() || r.len() != t.len() {
        return Err(errors::value(
            "commands: t, left and right differ in length",
        ));
    }
    // About 4 ns per robot-step here: 10^11 is several minutes.
    if (steps as f64) * (robots.len() as f64) > 1e11 {
        return Err(errors::value(format!(
            "{} robots x {steps} steps is more than 10^11 robot-steps (minutes of work): split the batch",
            robots.len()
        )));
    }
    if !(dt > 0.0 && dt.is_finite()) || (steps as f64) * dt > 1e9 {
        return Err(errors::value(format!(
            "dt must be a positive number of seconds (and steps x dt at most 10^9 s), got {}",
            duckiebot::Shown(dt)
        )));
    }
    if !(tolerance.is_finite() && (1e-14..=0.1).contains(&tolerance)) {
        return Err(errors::value(format!(
            "tolerance must lie in 1e-14..0.1, got {}",
            duckiebot::Shown(tolerance)
        )));
    }
    for i in 0..t.len() {
        if !(t[i].is_finite() && l[i].is_finite() && r[i].is_finite()) {
            return Err(errors::value(format!(
                "commands:{i}: a value is not finite ({}, {}, {})",
                t[i], l[i], r[i]
            )));
        }
        if i > 0 && t[i] < t[i - 1] {
            return Err(errors::value(format!(
                "commands:{i}: field 't': time {} is earlier than the previous row's {}",
                t[i],
                t[i - 1]
            )));
        }
    }
    let flaws = Imperfections {
        slip: [finite("slip", slip.0)?, finite("slip", slip.1)?],
        slip_noise: finite("slip_noise", slip_noise)?,
        ..Imperfections::default()
    };
    let spec = duckiebot::BatchSpec {
        model: crate::choice(model)?,
        integrator: Integrator::of(crate::choice(integrator)?, finite("tolerance", tolerance)?),
        dt: finite("dt", dt)?,
        steps,
        commands: t
            .iter()
            .zip(l.iter().zip(r))
            .map(|(&t, (&l, &r))| (t, Command::Duty(l, r)))
            .collect(),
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
        .map_err(errors::value)?;
    let d = PyDict::new(py);
    let col = |f: fn(&duckiebot::BatchResult) -> f64| results.iter().map(f).collect::<Vec<f64>>();
    d.set_item("x", col(|b| b.pose.x).into_pyarray(py))?;
    d.set_item("y", col(|b| b.pose.y).into_pyarray(py))?;
    d.set_item("theta", col(|b| b.pose.theta).into_pyarray(py))?;
    d.set_item("v", col(|b| b.twist.v).into_pyarray(py))?;
    d.set_item("omega", col(|b| b.twist.omega).into_pyarray(py))?;
    Ok(d)
}
