//! Every job's options, named once (MODEL.md §14).
//!
//! A front-end (the `duckiebot` command, the Python package, the ROS node)
//! spells an option its own way (`--max-gap`, `max_gap=`, `~max_gap`): the
//! library names it by an [`Opt`], checks its value against one
//! [`Allowed`] set (the limits of [`Opt::range`], documented once), and
//! when a job cannot go on offers a typed [`Remedy`]. Front-ends word
//! both with their [`Naming`]; the library's own `Display` uses the
//! option's [key](Opt::key) (`max_gap`).

use std::fmt;

/// An option of one of the jobs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum Opt {
    // Odometry (and the node's estimator).
    /// The pose step.
    Method,
    /// How one-wheel events are paired.
    Pairing,
    /// Longest one-wheel silence bridged by interpolation, s.
    MaxGap,
    /// Wheel noise k_r, k_l, m²/m.
    Covariance,
    /// Fastest wheel a change of count may need, rad/s.
    MaxWheelSpeed,
    /// How the gyro and the wheels are combined.
    Fusion,
    /// An IMU log for gyro-aided odometry.
    Imu,
    /// Gyro-aided odometry from the log's own IMU topic.
    Gyro,
    /// The unit of a CSV file's `t` column.
    TimeUnit,
    /// A log's topic of the left encoder.
    LeftTopic,
    /// A log's topic of the right encoder.
    RightTopic,
    /// A log's topic of wheel commands.
    CmdTopic,
    /// A log's topic of ground truth.
    TruthTopic,
    /// A log's IMU topic.
    ImuTopic,
    /// The largest output a job may write, bytes.
    MaxOutput,
    /// The largest arrays a job may return, bytes.
    MaxMemory,
    /// A silence after which a live stream has stopped, s.
    Timeout,
    /// How fast the robot may move unseen in a live silence, m/s.
    StaleSpeed,
    // Calibration and the report.
    /// Truth clock − encoder clock, s.
    TimeOffset,
    /// Half-width of the clock offset's search, s.
    MaxOffset,
    /// The tracked point in the body frame (forward, left), m.
    Marker,
    /// A window closes once the robot travelled this far, m.
    Travel,
    /// … or turned this much, rad.
    Turn,
    /// … or lasted this long, s.
    MaxWindow,
    /// UMBmark's square side, m.
    Side,
    /// Two-step: the straight run's length, m.
    Distance,
    /// Two-step: the straight run's lateral drift, m.
    Drift,
    /// Two-step: the spin's angle, rad.
    Angle,
    /// Gain-trim: the commanded speed, m/s.
    Speed,
    /// Gain-trim: the run's length in time, s; simulation: the run's.
    Duration,
    /// Gain-trim: the end point ahead, m.
    X,
    /// Gain-trim: the end point to the left, m.
    Y,
    /// Motor calibration: the commands are volts.
    Voltage,
    /// Gyro calibration: solve the baseline (the gyro's scale known).
    SolveBaseline,
    // Simulation.
    /// The simulated model.
    Model,
    /// Its integrator.
    Integrator,
    /// dopri5's tolerance.
    Tolerance,
    /// Time step, s.
    Dt,
    /// Truth rows per second.
    TruthRate,
    /// Encoder messages per second per wheel.
    EncoderRate,
    /// Most steps of a run.
    MaxSteps,
    /// What the commands' columns are.
    Input,
    /// Wheel slip fractions (left, right).
    Slip,
    /// σ of random slip per step.
    SlipNoise,
    /// Probability of a missed encoder pulse.
    MissedPulse,
    /// Steps of a batch simulation.
    Steps,
    /// Yaw disturbance torque, N·m.
    TorqueDisturbance,
    /// The true left wheel radius, m.
    WheelRadiusLeft,
    /// The true right wheel radius, m.
    WheelRadiusRight,
    /// The true baseline, m.
    Baseline,
    /// A scenario's commands sent whatever the robot does.
    OpenLoop,
    /// A built-in manoeuvre.
    Scenario,
    /// The robot (a preset or a file).
    Robot,
}

impl Opt {
    /// Every option.
    pub const ALL: &'static [Opt] = &[
        Opt::Method,
        Opt::Pairing,
        Opt::MaxGap,
        Opt::Covariance,
        Opt::MaxWheelSpeed,
        Opt::Fusion,
        Opt::Imu,
        Opt::Gyro,
        Opt::TimeUnit,
        Opt::LeftTopic,
        Opt::RightTopic,
        Opt::CmdTopic,
        Opt::TruthTopic,
        Opt::ImuTopic,
        Opt::MaxOutput,
        Opt::MaxMemory,
        Opt::Timeout,
        Opt::StaleSpeed,
        Opt::TimeOffset,
        Opt::MaxOffset,
        Opt::Marker,
        Opt::Travel,
        Opt::Turn,
        Opt::MaxWindow,
        Opt::Side,
        Opt::Distance,
        Opt::Drift,
        Opt::Angle,
        Opt::Speed,
        Opt::Duration,
        Opt::X,
        Opt::Y,
        Opt::Voltage,
        Opt::SolveBaseline,
        Opt::Model,
        Opt::Integrator,
        Opt::Tolerance,
        Opt::Dt,
        Opt::TruthRate,
        Opt::EncoderRate,
        Opt::MaxSteps,
        Opt::Input,
        Opt::Slip,
        Opt::SlipNoise,
        Opt::MissedPulse,
        Opt::Steps,
        Opt::TorqueDisturbance,
        Opt::WheelRadiusLeft,
        Opt::WheelRadiusRight,
        Opt::Baseline,
        Opt::OpenLoop,
        Opt::Scenario,
        Opt::Robot,
    ];

    /// The option's name in snake case: what the Python package and the
    /// node's parameters call it, and the command's flag with `-` for `_`.
    pub const fn key(self) -> &'static str {
        match self {
            Opt::Method => "method",
            Opt::Pairing => "pairing",
            Opt::MaxGap => "max_gap",
            Opt::Covariance => "covariance",
            Opt::MaxWheelSpeed => "max_wheel_speed",
            Opt::Fusion => "fusion",
            Opt::Imu => "imu",
            Opt::Gyro => "gyro",
            Opt::TimeUnit => "time_unit",
            Opt::LeftTopic => "left_topic",
            Opt::RightTopic => "right_topic",
            Opt::CmdTopic => "cmd_topic",
            Opt::TruthTopic => "truth_topic",
            Opt::ImuTopic => "imu_topic",
            Opt::MaxOutput => "max_output",
            Opt::MaxMemory => "max_memory",
            Opt::Timeout => "timeout",
            Opt::StaleSpeed => "stale_speed",
            Opt::TimeOffset => "time_offset",
            Opt::MaxOffset => "max_offset",
            Opt::Marker => "marker",
            Opt::Travel => "travel",
            Opt::Turn => "turn",
            Opt::MaxWindow => "max_window",
            Opt::Side => "side",
            Opt::Distance => "distance",
            Opt::Drift => "drift",
            Opt::Angle => "angle",
            Opt::Speed => "speed",
            Opt::Duration => "duration",
            Opt::X => "x",
            Opt::Y => "y",
            Opt::Voltage => "voltage",
            Opt::SolveBaseline => "baseline",
            Opt::Model => "model",
            Opt::Integrator => "integrator",
            Opt::Tolerance => "tolerance",
            Opt::Dt => "dt",
            Opt::TruthRate => "truth_rate",
            Opt::EncoderRate => "encoder_rate",
            Opt::MaxSteps => "max_steps",
            Opt::Input => "input",
            Opt::Slip => "slip",
            Opt::SlipNoise => "slip_noise",
            Opt::MissedPulse => "missed_pulse",
            Opt::Steps => "steps",
            Opt::TorqueDisturbance => "torque_disturbance",
            Opt::WheelRadiusLeft => "wheel_radius_left",
            Opt::WheelRadiusRight => "wheel_radius_right",
            Opt::Baseline => "baseline",
            Opt::OpenLoop => "open_loop",
            Opt::Scenario => "scenario",
            Opt::Robot => "robot",
        }
    }

    /// The values a number option takes, when it is a number with limits:
    /// the one place the limits are written (the README's table of limits
    /// is checked against [`limits_table`]).
    pub const fn range(self) -> Option<Range> {
        use Range as R;
        Some(match self {
            Opt::MaxGap => R::closed(0.0, limits::MAX_GAP, "s"),
            Opt::Covariance => R::closed(0.0, 1.0, "m²/m"),
            Opt::MaxWheelSpeed => R::above(0.0, limits::MAX_WHEEL_SPEED_LIMIT, "rad/s"),
            Opt::Timeout => R::closed(limits::MIN_TIMEOUT, limits::MAX_TIMEOUT, "s"),
            Opt::StaleSpeed => R::closed(0.0, limits::MAX_STALE_SPEED, "m/s"),
            Opt::TimeOffset => R::closed(-limits::MAX_TIME_OFFSET, limits::MAX_TIME_OFFSET, "s"),
            Opt::MaxOffset => R::above(0.0, limits::MAX_OFFSET, "s"),
            Opt::Travel => R::above(0.0, 1e3, "m"),
            Opt::Turn => R::above(0.0, 1e3, "rad"),
            Opt::MaxWindow => R::closed(limits::MIN_WINDOW, 3600.0, "s"),
            Opt::Tolerance => R::closed(1e-14, 0.1, ""),
            Opt::Dt => R::above(0.0, 3600.0, "s"),
            Opt::Duration => R::above(0.0, 1e9, "s"),
            Opt::TruthRate => R::above(0.0, 1e9, "Hz"),
            Opt::EncoderRate => R::above(0.0, limits::MAX_ENCODER_RATE, "Hz"),
            Opt::Slip => R::below(0.0, 1.0, ""),
            Opt::SlipNoise => R::below(0.0, 1.0, ""),
            Opt::MissedPulse => R::below(0.0, 1.0, ""),
            Opt::TorqueDisturbance => R::closed(
                -limits::MAX_TORQUE_DISTURBANCE,
                limits::MAX_TORQUE_DISTURBANCE,
                "N·m",
            ),
            Opt::Baseline => R::closed(2e-3, 20.0, "m"),
            // A robot's lengths: 1 mm to 10 m (params' validation).
            Opt::WheelRadiusLeft | Opt::WheelRadiusRight => R::closed(1e-3, 10.0, "m"),
            _ => return None,
        })
    }

    /// `v` if it is in [`Opt::range`] (any finite number for an option
    /// without one), else the error naming the option.
    pub fn check(self, v: f64) -> Result<f64, OptionError> {
        let ok = match self.range() {
            Some(r) => r.contains(v),
            None => v.is_finite(),
        };
        if ok {
            Ok(v)
        } else {
            Err(OptionError::new(
                self,
                crate::Shown(v),
                self.range()
                    .map_or(Allowed::Words("a finite number"), Allowed::Range),
            ))
        }
    }

    /// [`Opt::check`] of an optional value.
    pub fn check_opt(self, v: Option<f64>) -> Result<Option<f64>, OptionError> {
        v.map(|v| self.check(v)).transpose()
    }
}

impl fmt::Display for Opt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

/// The defaults every front-end shares (the robot-dependent ones are in
/// each job's `default_for`).
pub mod defaults {
    /// The pose step.
    pub const METHOD: crate::PoseStep = crate::PoseStep::Exact;
    /// The seed of a simulation's random parts.
    pub const SEED: u64 = 1;
    /// How one-wheel events are paired.
    pub const PAIRING: crate::Pairing = crate::Pairing::Interpolate;
    /// How the gyro and the wheels are combined.
    pub const FUSION: crate::Fusion = crate::Fusion::Ekf;
    /// The longest one-wheel silence bridged by interpolation, s.
    pub const MAX_GAP: f64 = 0.5;
    /// A live stream's silence after which it has stopped, s.
    pub const TIMEOUT: f64 = 0.5;
    /// How fast the robot may move unseen in a live silence, m/s.
    pub const STALE_SPEED: f64 = 0.5;
    /// Half-width of the clock offset's search, s.
    pub const MAX_OFFSET: f64 = 2.0;
    /// A calibration window's travel, m.
    pub const TRAVEL: f64 = 0.15;
    /// … its turn, rad.
    pub const TURN: f64 = 0.5;
    /// … its longest duration, s.
    pub const MAX_WINDOW: f64 = 3.0;
    /// The simulated model.
    pub const MODEL: crate::ModelKind = crate::ModelKind::Dynamic;
    /// Its integrator.
    pub const INTEGRATOR: crate::IntegratorKind = crate::IntegratorKind::Rk4;
    /// The simulation's step, s.
    pub const DT: f64 = 0.005;
    /// dopri5's tolerance.
    pub const TOLERANCE: f64 = 1e-9;
    /// Truth rows per second.
    pub const TRUTH_RATE: f64 = 100.0;
    /// Encoder messages per second per wheel (a Duckiebot's).
    pub const ENCODER_RATE: f64 = 30.0;
    /// A batch simulation's model (the vectorised path).
    pub const BATCH_MODEL: crate::ModelKind = crate::ModelKind::Kinematic;
    /// … its integrator.
    pub const BATCH_INTEGRATOR: crate::IntegratorKind = crate::IntegratorKind::Euler;
    /// … its step, s.
    pub const BATCH_DT: f64 = 0.01;
    /// The largest `.bag` of estimates, bytes.
    pub const MAX_BAG_OUTPUT: u64 = 4 << 30;
}

/// The limits every front-end shares.
pub mod limits {
    /// The longest silence a wheel may be bridged over, s: beyond a minute
    /// a wheel is stopped, not silent.
    pub const MAX_GAP: f64 = 60.0;
    /// The fastest a wheel may turn by default between two counts, rad/s:
    /// five times a Duckiebot's top speed (faster is a counter reset).
    pub const MAX_WHEEL_SPEED: f64 = 100.0;
    /// The largest `max_wheel_speed` one may give, rad/s.
    pub const MAX_WHEEL_SPEED_LIMIT: f64 = 1e6;
    /// The largest rate a gyro sample may show, rad/s: a MEMS gyro's range
    /// is ±2000 °/s (35 rad/s); beyond 100 the rates are not in rad/s (or
    /// the message is corrupt).
    pub const MAX_GYRO_RATE: f64 = 100.0;
    /// The longest live-stream timeout, s.
    pub const MAX_TIMEOUT: f64 = 60.0;
    /// The shortest, s: a millisecond (a shorter one is no silence).
    pub const MIN_TIMEOUT: f64 = 1e-3;
    /// The fastest the robot may move unseen in a live silence, m/s.
    pub const MAX_STALE_SPEED: f64 = 100.0;
    /// The largest clock offset one may give, s (a clock from 1970 against
    /// one from zero is 1.7·10⁹ s).
    pub const MAX_TIME_OFFSET: f64 = 1e10;
    /// The widest search for a clock offset, s.
    pub const MAX_OFFSET: f64 = 60.0;
    /// The shortest calibration window, s: a third of an encoder period at
    /// 30 Hz.
    pub const MIN_WINDOW: f64 = 0.01;
    /// The fastest simulated encoder, Hz.
    pub const MAX_ENCODER_RATE: f64 = 1e4;
    /// The largest simulated yaw disturbance torque, N·m (a Duckiebot's
    /// motors give about 0.1 N·m at the wheel).
    pub const MAX_TORQUE_DISTURBANCE: f64 = 10.0;
    /// The default most steps of a simulation: about 15 s of the dynamic
    /// model on RK4 here.
    pub const MAX_STEPS: u64 = 100_000_000;
    /// The default largest simulation output, bytes.
    pub const MAX_SIM_OUTPUT: u64 = 2_000_000_000;
    /// The default largest arrays a simulation returns, bytes.
    pub const MAX_SIM_MEMORY: u64 = 2_000_000_000;
    /// The most IMU samples a calibration reads (a day at 100 Hz; about
    /// 1 GB in memory with the encoder log's angles).
    pub const MAX_IMU_SAMPLES: usize = 10_000_000;
    /// The most robot-steps of one batch simulation.
    pub const MAX_BATCH_WORK: f64 = 1e11;
}

/// A number's allowed range, each end open or closed, with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is outside.
    pub min_open: bool,
    /// Whether `max` itself is outside.
    pub max_open: bool,
    /// The unit, for messages.
    pub unit: &'static str,
}

impl Range {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min,
            max,
            min_open: false,
            max_open: false,
            unit,
        }
    }
    /// `(min, max]`.
    pub const fn above(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            min_open: true,
            ..Self::closed(min, max, unit)
        }
    }
    /// `[min, max)`.
    pub const fn below(min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            max_open: true,
            ..Self::closed(min, max, unit)
        }
    }
    /// Whether `v` is inside (never NaN).
    pub fn contains(&self, v: f64) -> bool {
        (if self.min_open {
            v > self.min
        } else {
            v >= self.min
        }) && (if self.max_open {
            v < self.max
        } else {
            v <= self.max
        })
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (lo, hi) = (crate::Shown(self.min), crate::Shown(self.max));
        match (self.min_open, self.max_open) {
            (false, false) => write!(f, "from {lo} to {hi}")?,
            (true, false) => write!(f, "above {lo} and at most {hi}")?,
            (false, true) => write!(f, "from {lo} and below {hi}")?,
            (true, true) => write!(f, "above {lo} and below {hi}")?,
        }
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// What an option takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Allowed {
    /// A number in a range.
    Range(Range),
    /// One of these names.
    OneOf(String),
    /// Said in words.
    Words(&'static str),
}

impl fmt::Display for Allowed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Allowed::Range(r) => write!(f, "a number {r}"),
            Allowed::OneOf(names) => write!(f, "one of {names}"),
            Allowed::Words(w) => f.write_str(w),
        }
    }
}

/// An option given a value it does not take.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.render(&Plain))]
pub struct OptionError {
    /// The option.
    pub option: Opt,
    /// The value given, as shown.
    pub value: String,
    /// What it takes.
    pub allowed: Allowed,
}

impl OptionError {
    /// `option` was given `value`, and takes `allowed`.
    pub fn new(option: Opt, value: impl fmt::Display, allowed: Allowed) -> Self {
        Self {
            option,
            value: value.to_string(),
            allowed,
        }
    }

    /// The message, the option spelled by `naming`.
    pub fn render(&self, naming: &dyn Naming) -> String {
        format!(
            "{} takes {}, got {}",
            naming.name(self.option),
            self.allowed,
            self.value
        )
    }
}

impl From<crate::UnknownChoice> for OptionError {
    fn from(e: crate::UnknownChoice) -> Self {
        let option = match e.what {
            "method" => Opt::Method,
            "pairing" => Opt::Pairing,
            "fusion" => Opt::Fusion,
            "model" => Opt::Model,
            "integrator" => Opt::Integrator,
            "time unit" => Opt::TimeUnit,
            "command input" => Opt::Input,
            "scenario" => Opt::Scenario,
            _ => Opt::Robot,
        };
        Self {
            option,
            value: format!("'{}'", e.given),
            allowed: Allowed::OneOf(e.expected),
        }
    }
}

/// How a front-end spells an option.
pub trait Naming {
    /// `opt` as the user writes it.
    fn name(&self, opt: Opt) -> String;
    /// `opt` given `value`, as the user writes it (`--time-unit ms`).
    fn assign(&self, opt: Opt, value: &str) -> String {
        format!("{} {value}", self.name(opt))
    }
}

/// The library's own spelling: the option's key.
#[derive(Debug, Clone, Copy, Default)]
pub struct Plain;

impl Naming for Plain {
    fn name(&self, opt: Opt) -> String {
        opt.key().to_owned()
    }
}

/// What a user can do about an error: typed, so that each front-end words
/// it with its own names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Remedy {
    /// Give this option (its value could not be found from the data).
    Give(Opt),
    /// Give a larger value of this option.
    Raise(Opt),
    /// Give a smaller value of this option.
    Lower(Opt),
    /// Leave this option out.
    Drop(Opt),
    /// Give this option this value (`--time-unit ms`).
    Set(Opt, &'static str),
    /// Check the value given to this option.
    Check(Opt),
}

impl Remedy {
    /// The remedy in words, options spelled by `naming`.
    pub fn render(&self, naming: &dyn Naming) -> String {
        match *self {
            Remedy::Give(o) => format!("give {}", naming.name(o)),
            Remedy::Raise(o) => format!("raise {}", naming.name(o)),
            Remedy::Lower(o) => format!("lower {}", naming.name(o)),
            Remedy::Drop(o) => format!("drop {}", naming.name(o)),
            Remedy::Set(o, v) => format!("give {}", naming.assign(o, v)),
            Remedy::Check(o) => format!("check {}", naming.name(o)),
        }
    }

    /// Several remedies as one clause: `give A, or raise B`; the same
    /// verb for two options in a row once (`check A and B`).
    pub fn render_all(remedies: &[Remedy], naming: &dyn Naming) -> String {
        let mut out = String::new();
        for (i, r) in remedies.iter().enumerate() {
            let joined = match (i.checked_sub(1).map(|j| remedies[j]), *r) {
                (Some(Remedy::Check(_)), Remedy::Check(o))
                | (Some(Remedy::Give(_)), Remedy::Give(o)) => Some(o),
                _ => None,
            };
            match joined {
                Some(o) => out.push_str(&format!(" and {}", naming.name(o))),
                None if i == 0 => out.push_str(&r.render(naming)),
                None => out.push_str(&format!(", or {}", r.render(naming))),
            }
        }
        out
    }
}

/// An error's facts and the remedies it offers, for a front-end to word
/// with its own names (the error's `Display` is [`Explain::explain`] with
/// [`Plain`]).
pub trait Explain {
    /// What is wrong, naming no option.
    fn facts(&self) -> String;
    /// The remedies offered (none by default).
    fn remedies(&self) -> &[Remedy] {
        &[]
    }
    /// The option given a value it does not take, when that is the error.
    fn option(&self) -> Option<&OptionError> {
        None
    }
    /// The whole message with options spelled by `naming`.
    fn explain(&self, naming: &dyn Naming) -> String {
        if let Some(e) = self.option() {
            return e.render(naming);
        }
        let facts = self.facts();
        match self.remedies() {
            [] => facts,
            r => format!("{facts}: {}", Remedy::render_all(r, naming)),
        }
    }
}

impl Explain for OptionError {
    fn facts(&self) -> String {
        self.render(&Plain)
    }
    fn option(&self) -> Option<&OptionError> {
        Some(self)
    }
}

/// The rows of the README's table of option limits, in markdown: one per
/// option that has a [range](Opt::range).
pub fn limits_table() -> String {
    let mut s = String::from("| option | takes |\n|---|---|\n");
    for o in Opt::ALL {
        if let Some(r) = o.range() {
            s.push_str(&format!("| `{}` | {r} |\n", o.key()));
        }
    }
    s
}
