//! The simulator (MODEL.md §2–8): a model of the robot driven by commands, the
//! truth it produces, and what the robot's own encoders report.
//!
//! - [`path`]: fixed paths of piecewise-constant wheel speeds with an exact
//!   truth (the kinematic reference);
//! - [`model`]: the `kinematic`, `pwm`, `dc-motor` and `dynamic` models;
//! - [`scenario`]: built-in manoeuvres, the UMBmark square among them;
//! - [`Simulator`]: integrates a model step by step; [`run`] drives it with
//!   a command source and streams truth samples and encoder events.

pub mod batch;
pub mod dtworld;
pub mod model;
mod options;
pub mod path;
mod plan;
pub mod scenario;
pub mod twin;

pub use batch::{BatchError, BatchResult, BatchRobot, BatchSpec, simulate_batch};
pub use dtworld::{DtwError, DtwState};
pub use model::{Command, Imperfections, MODELS, ModelKind, STATE_LEN, State, TimeConstant};
pub use options::{SimOptions, SimPlan, SimRefused, check_step};
pub use path::*;
pub use plan::{RunPlan, TruthRate};
pub use scenario::{SCENARIOS, Scenario, ScenarioDriver};
pub use twin::{MocapTwin, TwinRun};

use crate::encoder::{Encoder, Wheel, wrap_count};
use crate::integrate::{Dopri5, HeadingIntegrator, Integrator, OdeError, PoseStep, rk4_step};
use crate::params::{ParamError, RobotParams};
use crate::pose::{Pose2, Twist2, WheelSpeeds};
use model::{Actuation, Model, S0};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::collections::VecDeque;

/// Why a simulation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// The robot's parameters are invalid.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// A time step that is not a positive finite number.
    #[error("the time step must be a positive number of seconds, got {0}")]
    BadStep(f64),
    /// A command with a NaN or infinite value.
    #[error("a command value is not a finite number")]
    NonFiniteCommand,
    /// The adaptive integrator gave up.
    #[error(transparent)]
    Ode(#[from] OdeError),
    /// A probability or fraction outside [0, 1).
    #[error("{0} must lie in [0, 1)")]
    Fraction(&'static str),
    /// A start that the model cannot hold.
    #[error("the {0} model has no velocity state: it starts at rest")]
    MovingStart(&'static str),
    /// A start pose, twist or time that is not finite.
    #[error("the start's time, pose and twist must be finite numbers")]
    NonFiniteStart,
    /// Refused before the run (an option out of range, an unstable step).
    #[error(transparent)]
    Refused(#[from] SimRefused),
}

/// The truth at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    /// s.
    pub t: f64,
    /// Pose of A (θ unwrapped).
    pub pose: Pose2,
    /// Ground twist.
    pub twist: Twist2,
    /// Wheel speeds the encoders see, rad/s.
    pub wheel_speeds: WheelSpeeds,
    /// The last command given (left, right): duty cycles as given (volts
    /// for a voltage command), or the duty cycles a twist or wheel speeds
    /// became.
    pub command: [f64; 2],
    /// The motor currents (left, right), A, in the models that have them
    /// (`dc-motor`, `dynamic`).
    pub current: Option<[f64; 2]>,
}

/// A model of a robot, integrated step by step.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Model,
    integrator: Integrator,
    dopri: Dopri5,
    t: f64,
    /// Time is kept as t0 + n·dt while dt stays the same, so that it reads
    /// 1.5 after 300 steps of 5 ms rather than 1.5000000000000002.
    clock: (f64, u64, f64),
    state: State,
    /// The pose for the Euler scheme (cached heading rotation).
    heading: HeadingIntegrator,
    actuation: Actuation,
    /// With an actuation delay: the command last given, and each step's
    /// command stamped with the step's start (MODEL.md §8.4).
    given: Actuation,
    history: VecDeque<(f64, Actuation)>,
    /// The last command as given, for the truth (see [`TruthSample::command`]).
    commanded: [f64; 2],
    delay: f64,
    rng: Xoshiro256PlusPlus,
    slip_noise: Option<Normal<f64>>,
    /// The kinematic model's motion under the actuation in force (it depends
    /// on nothing else without slip noise); cleared when the command changes.
    kinematic_motion: Option<model::Motion>,
}

impl Simulator {
    /// A robot at rest at the origin. `seed` drives every random part.
    pub fn new(
        params: &RobotParams,
        kind: ModelKind,
        integrator: Integrator,
        flaws: Imperfections,
        seed: u64,
    ) -> Result<Self, SimError> {
        params.validate()?;
        for (name, v) in [
            ("slip (left)", flaws.slip[0]),
            ("slip (right)", flaws.slip[1]),
            ("missed-pulse probability", flaws.missed_pulse),
        ] {
            if !(0.0..1.0).contains(&v) {
                return Err(SimError::Fraction(name));
            }
        }
        if !(flaws.slip_noise >= 0.0 && flaws.slip_noise < 1.0) {
            return Err(SimError::Fraction("slip noise"));
        }
        if !flaws.torque_disturbance.is_finite() {
            return Err(SimError::NonFiniteCommand);
        }
        let model = Model::new(kind, params, flaws);
        let actuation = model.actuation(Command::STOP);
        let (atol, rtol) = match integrator {
            Integrator::Dopri5 { atol, rtol } => (atol, rtol),
            _ => (1e-9, 1e-7),
        };
        Ok(Self {
            delay: if kind == ModelKind::Pwm {
                params.physics.identified.delay
            } else {
                0.0
            },
            model,
            integrator,
            dopri: Dopri5::new(atol, rtol),
            t: 0.0,
            clock: (0.0, 0, 0.0),
            state: [0.0; STATE_LEN],
            heading: HeadingIntegrator::new(PoseStep::Exact, Pose2::default()),
            actuation,
            given: actuation,
            history: VecDeque::new(),
            commanded: [0.0; 2],
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            slip_noise: (flaws.slip_noise > 0.0)
                .then(|| Normal::new(0.0, flaws.slip_noise).expect("checked")),
            kinematic_motion: None,
        })
    }

    /// Starts the run over at time `t0`, at `pose`, moving at `twist`: the
    /// `pwm` and `dynamic` models' velocity states (their wheel currents at
    /// rest); the `kinematic` and `dc-motor` models have none and must start
    /// at rest. Wheel angles read zero; no command is given yet (with a
    /// delay, none is due before `t0` + delay). duckietown-world's initial
    /// condition (q0, v0) at t0.
    pub fn start_at(&mut self, t0: f64, pose: Pose2, twist: Twist2) -> Result<(), SimError> {
        let finite = [t0, pose.x, pose.y, pose.theta, twist.v, twist.omega];
        if !finite.iter().all(|v| v.is_finite()) {
            return Err(SimError::NonFiniteStart);
        }
        let mut state = [0.0; STATE_LEN];
        (state[0], state[1], state[2]) = (pose.x, pose.y, pose.theta);
        match self.model.kind {
            ModelKind::Pwm => (state[S0], state[S0 + 1]) = (twist.v, twist.omega),
            ModelKind::Dynamic => (state[S0 + 2], state[S0 + 3]) = (twist.v, twist.omega),
            kind if twist.v != 0.0 || twist.omega != 0.0 => {
                return Err(SimError::MovingStart(kind.name()));
            }
            _ => {}
        }
        self.state = state;
        self.heading = HeadingIntegrator::new(PoseStep::Exact, pose);
        self.t = t0;
        self.clock = (t0, 0, 0.0);
        self.history.clear();
        self.actuation = self.model.actuation(Command::STOP);
        self.given = self.actuation;
        self.commanded = [0.0; 2];
        self.kinematic_motion = None;
        Ok(())
    }

    /// The model in use.
    pub fn kind(&self) -> ModelKind {
        self.model.kind
    }

    /// Time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The full state (see [`model`]).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Wheel angles (left, right) the encoders see, rad.
    pub fn wheel_angles(&self) -> [f64; 2] {
        [self.state[3], self.state[4]]
    }

    /// The sign (±1, 0) of each wheel's command in force.
    pub fn command_signs(&self) -> [f64; 2] {
        let sign = |u: f64| {
            if u > 0.0 {
                1.0
            } else if u < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        [sign(self.actuation.duty[0]), sign(self.actuation.duty[1])]
    }

    /// Gives a new command; it takes effect after the model's actuation
    /// delay (`pwm` only), at a step boundary.
    pub fn command(&mut self, command: Command) -> Result<(), SimError> {
        if !command.is_finite() {
            return Err(SimError::NonFiniteCommand);
        }
        let a = self.model.actuation(command);
        self.commanded = match command {
            Command::Duty(l, r) | Command::Voltage(l, r) => [l, r],
            _ => a.duty,
        };
        if self.delay > 0.0 {
            self.given = a;
        } else {
            self.actuation = a;
            self.kinematic_motion = None;
        }
        Ok(())
    }

    /// Advances by `dt` seconds.
    pub fn step(&mut self, dt: f64) -> Result<(), SimError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(SimError::BadStep(dt));
        }
        if self.delay > 0.0 {
            self.delayed(dt);
        }
        let slip = match &self.slip_noise {
            Some(n) => [n.sample(&mut self.rng), n.sample(&mut self.rng)],
            None => [0.0; 2],
        };
        let (model, a) = (&self.model, &self.actuation);
        match self.integrator {
            Integrator::Euler => {
                // Velocities first, from the previous velocities; then the
                // exact pose step with the new ones held over dt.
                let s = &mut self.state;
                if model.kind != ModelKind::Kinematic {
                    let mut rates = [0.0; STATE_LEN];
                    let before = model.motion(s, a, slip);
                    model.model_rates(s, a, &before, &mut rates);
                    for i in S0..STATE_LEN {
                        s[i] += dt * rates[i];
                    }
                }
                let m = if model.kind == ModelKind::Kinematic && self.slip_noise.is_none() {
                    *self
                        .kinematic_motion
                        .get_or_insert_with(|| model.motion(s, a, slip))
                } else {
                    model.motion(s, a, slip)
                };
                self.heading.step(m.v * dt, m.omega * dt);
                let p = self.heading.pose();
                (s[0], s[1], s[2]) = (p.x, p.y, p.theta);
                s[3] += m.wheel_rate[0] * dt;
                s[4] += m.wheel_rate[1] * dt;
            }
            Integrator::Rk4 => {
                self.state = rk4_step(|y| model.derivative(y, a, slip), &self.state, dt);
            }
            Integrator::Dopri5 { .. } => {
                self.state =
                    self.dopri
                        .advance(|y| model.derivative(y, a, slip), &self.state, dt)?;
            }
        }
        if !self.state.iter().all(|v| v.is_finite()) {
            return Err(SimError::Ode(OdeError::NonFinite));
        }
        // (All inputs are checked finite, so only an unstable integration
        // gets here.)
        self.model
            .settle_currents(&mut self.state, &self.actuation, slip);
        let (t0, n, step) = self.clock;
        self.clock = if step == dt {
            (t0, n + 1, dt)
        } else {
            (self.t, 1, dt)
        };
        self.t = self.clock.0 + self.clock.1 as f64 * dt;
        Ok(())
    }

    /// duckietown-world's `ApplyDelay` (MODEL.md §8.4): the step from t to
    /// t + dt records the command given, stamped t, and integrates with the
    /// recorded command whose stamp is nearest to t + dt − delay (the later
    /// on a tie); before the first stamp, none (stopped). Stamps older than
    /// the one before the nearest are dropped: the times only grow.
    fn delayed(&mut self, dt: f64) {
        self.history.push_back((self.t, self.given));
        let due = self.t + dt - self.delay;
        let h = &self.history;
        let next = h.partition_point(|e| e.0 < due);
        let chosen = match next {
            0 if due < h[0].0 => None,
            0 => Some(0),
            // (A tie to within a billionth of a step is a tie: stamps a
            // half-step from `due` are the rule's point, not rounding's.)
            i if i == h.len() || due - h[i - 1].0 < h[i].0 - due - 1e-9 * dt => Some(i - 1),
            i => Some(i),
        };
        let a = match chosen {
            Some(i) => {
                self.history.drain(..i.saturating_sub(1));
                self.history[i.min(1)].1
            }
            None => self.model.actuation(Command::STOP),
        };
        if a != self.actuation {
            self.actuation = a;
            self.kinematic_motion = None;
        }
    }

    /// The truth now.
    pub fn sample(&self) -> TruthSample {
        let m = self.model.motion(&self.state, &self.actuation, [0.0; 2]);
        TruthSample {
            t: self.t,
            pose: Pose2::new(self.state[0], self.state[1], self.state[2]),
            twist: Twist2::new(m.v, m.omega),
            wheel_speeds: WheelSpeeds::new(m.wheel_rate[0], m.wheel_rate[1]),
            command: self.commanded,
            current: matches!(self.model.kind, ModelKind::DcMotor | ModelKind::Dynamic)
                .then(|| [self.state[model::S0], self.state[model::S0 + 1]]),
        }
    }
}

/// The two encoders of a simulated robot, publishing as [`EncoderLog`]
/// says, with pulses lost at the model's missed-pulse probability.
#[derive(Debug, Clone)]
pub struct EncoderBank {
    encoders: [Encoder; 2],
    log: EncoderLog,
    /// Index of each wheel's next message and its time.
    next: [(u64, f64); 2],
    miss: f64,
    rng: Xoshiro256PlusPlus,
}

impl EncoderBank {
    /// Encoders for `params`' resolution, at wheel angles 0.
    pub fn new(params: &RobotParams, log: &EncoderLog, missed_pulse: f64) -> Self {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(log.seed);
        let enc = || {
            Encoder::new(
                params.ticks_per_revolution,
                log.direction,
                log.counter_bits,
                0.0,
            )
        };
        let mut bank = Self {
            encoders: [enc(), enc()],
            log: log.clone(),
            next: [(0, 0.0); 2],
            miss: missed_pulse,
            rng: Xoshiro256PlusPlus::seed_from_u64(rng.random()),
        };
        for w in 0..2 {
            bank.next[w] = (0, bank.publish_time(w, 0, &mut rng));
        }
        bank.rng = rng;
        bank
    }

    fn publish_time(&self, w: usize, k: u64, rng: &mut Xoshiro256PlusPlus) -> f64 {
        let period = 1.0 / self.log.rate_hz[w];
        let jitter = self.log.jitter.min(0.49 * period);
        let nominal = self.log.phase[w] + k as f64 * period;
        let j = if jitter > 0.0 {
            rng.random_range(-jitter..=jitter)
        } else {
            0.0
        };
        (nominal + j).max(0.0)
    }

    /// Sets the direction each encoder counts in (the driver's last command).
    pub fn command(&mut self, signs: [f64; 2]) {
        self.encoders[0].command(signs[0]);
        self.encoders[1].command(signs[1]);
    }

    /// The wheels turned linearly from `phi0` at `t0` to `phi1` at `t1`:
    /// emits the messages published in (t0, t1], in time order.
    pub fn advance(
        &mut self,
        t0: f64,
        phi0: [f64; 2],
        t1: f64,
        phi1: [f64; 2],
        mut emit: impl FnMut(EncoderEvent),
    ) {
        loop {
            let w = if self.next[0].1 <= self.next[1].1 {
                0
            } else {
                1
            };
            let (k, tp) = self.next[w];
            if tp > t1 {
                break;
            }
            let f = if t1 > t0 {
                ((tp - t0) / (t1 - t0)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            for (i, e) in self.encoders.iter_mut().enumerate() {
                e.update_lossy(phi0[i] + f * (phi1[i] - phi0[i]), self.miss, &mut self.rng);
            }
            let count = wrap_count(
                self.encoders[w].count() + self.log.initial_count[w],
                self.log.counter_bits,
            );
            emit(EncoderEvent {
                t_ns: (tp * 1e9).round() as i64,
                wheel: if w == 0 { Wheel::Left } else { Wheel::Right },
                count,
            });
            let mut rng = self.rng.clone();
            let next = self.publish_time(w, k + 1, &mut rng);
            self.rng = rng;
            self.next[w] = (k + 1, next.max(tp));
        }
        for (i, e) in self.encoders.iter_mut().enumerate() {
            e.update_lossy(phi1[i], self.miss, &mut self.rng);
        }
    }
}

/// Commands held each until the next (zero-order hold), as a commands
/// file gives them: times in seconds from the run's start, increasing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Schedule {
    rows: Vec<(f64, Command)>,
    next: usize,
}

impl Schedule {
    /// Over `rows` (time, command), in time order.
    pub fn new(rows: Vec<(f64, Command)>) -> Self {
        Self { rows, next: 0 }
    }

    /// The time of the last command, s (0 for none).
    pub fn last_time(&self) -> f64 {
        self.rows.last().map_or(0.0, |r| r.0)
    }

    /// The command that takes over at or before `t` since the last call
    /// (`None`: keep the one in force; before the first row the robot is at
    /// rest). Calls must come in time order.
    ///
    /// ```
    /// use duckiebot::{Command, Schedule};
    /// let mut s = Schedule::new(vec![(0.0, Command::Duty(0.5, 0.5)), (1.0, Command::STOP)]);
    /// assert_eq!(s.at(0.0), Some(Command::Duty(0.5, 0.5)));
    /// assert_eq!(s.at(0.5), None); // held
    /// assert_eq!(s.at(1.0), Some(Command::STOP));
    /// ```
    pub fn at(&mut self, t: f64) -> Option<Command> {
        let mut c = None;
        while self.next < self.rows.len() && self.rows[self.next].0 <= t + 1e-12 {
            c = Some(self.rows[self.next].1);
            self.next += 1;
        }
        c
    }
}

/// What [`run`] streams out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    /// The truth after each step (and at t = 0).
    Truth(TruthSample),
    /// An encoder message.
    Encoder(EncoderEvent),
}

/// Runs `sim` for `duration` seconds in steps of `dt`, asking `commands`
/// for the command before each step (`None` keeps the last one; `Break`
/// ends the run there: a manoeuvre that is over), and streams the truth
/// and the encoders' messages to `out`, which may end the run (`Break`: a
/// write that failed, a caller's Ctrl-C) after the step it is in.
pub fn run(
    sim: &mut Simulator,
    encoders: &mut EncoderBank,
    duration: f64,
    dt: f64,
    mut commands: impl FnMut(f64, &TruthSample) -> std::ops::ControlFlow<(), Option<Command>>,
    mut out: impl FnMut(Output) -> std::ops::ControlFlow<()>,
) -> Result<(), SimError> {
    if !(dt > 0.0 && dt.is_finite()) {
        return Err(SimError::BadStep(dt));
    }
    let steps = (duration / dt).round().max(0.0) as u64;
    let mut truth = sim.sample();
    if out(Output::Truth(truth)).is_break() {
        return Ok(());
    }
    for _ in 0..steps {
        match commands(truth.t, &truth) {
            std::ops::ControlFlow::Break(()) => return Ok(()),
            std::ops::ControlFlow::Continue(Some(c)) => sim.command(c)?,
            std::ops::ControlFlow::Continue(None) => {}
        }
        let (t0, phi0) = (sim.time(), sim.wheel_angles());
        // The direction in force over this step (after any delayed command).
        sim.step(dt)?;
        encoders.command(sim.command_signs());
        let mut stop = false;
        encoders.advance(t0, phi0, sim.time(), sim.wheel_angles(), |e| {
            stop |= out(Output::Encoder(e)).is_break();
        });
        truth = sim.sample();
        if out(Output::Truth(truth)).is_break() || stop {
            return Ok(());
        }
    }
    Ok(())
}

/// What [`simulate_scenario`] returns: the truth after every step and the
/// encoders' messages.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// From t = 0, one per step.
    pub truth: Vec<TruthSample>,
    /// In time order.
    pub events: Vec<EncoderEvent>,
    /// The step, s.
    pub dt: f64,
}

impl Recording {
    /// Length of the true path, m.
    pub fn distance(&self) -> f64 {
        self.truth
            .windows(2)
            .map(|w| w[1].pose.distance(&w[0].pose))
            .sum()
    }
}

impl TruthSource for Recording {
    /// The truth at the step nearest `t` (the last one after the run).
    fn pose_at(&self, t: f64) -> Pose2 {
        let i = ((t / self.dt).round() as usize).min(self.truth.len().saturating_sub(1));
        self.truth.get(i).map_or_else(Pose2::default, |x| x.pose)
    }
}

/// Runs a built-in scenario in memory (for long runs, stream with [`run`]).
#[allow(clippy::too_many_arguments)]
pub fn simulate_scenario(
    params: &RobotParams,
    kind: ModelKind,
    integrator: Integrator,
    scenario: Scenario,
    dt: f64,
    log: &EncoderLog,
    flaws: Imperfections,
    seed: u64,
) -> Result<Recording, SimError> {
    let mut sim = Simulator::new(params, kind, integrator, flaws, seed)?;
    let mut bank = EncoderBank::new(params, log, flaws.missed_pulse);
    let mut driver = scenario.driver_on(kind, params, false, None);
    let mut rec = Recording {
        dt,
        ..Recording::default()
    };
    run(
        &mut sim,
        &mut bank,
        scenario.duration(),
        dt,
        |t, x| driver.step(t, &x.pose),
        |o| {
            match o {
                Output::Truth(x) => rec.truth.push(x),
                Output::Encoder(e) => rec.events.push(e),
            }
            std::ops::ControlFlow::Continue(())
        },
    )?;
    Ok(rec)
}
