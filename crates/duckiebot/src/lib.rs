//! # duckiebot — the Duckiebot model
//!
//! Pure computation, no files and no printing (docs/MODEL.md in the repository is the reference for
//! every equation; each item cites its section).
//!
//! | module | what | MODEL.md |
//! |---|---|---|
//! | [`params`] | robot parameters, presets DB18…DB21J, validation | §8, §10 |
//! | [`pose`] | [`Pose2`], [`Twist2`], [`WheelSpeeds`], angle helpers | §1 |
//! | [`kinematics`] | wheel speeds ↔ twist, ICC, duty-cycle mapping | §2, §8 |
//! | [`integrate`] | pose steps: euler, euler-new-heading, midpoint, exact | §3 |
//! | [`encoder`] | the wheel-encoder sensor model, counter unwrapping | §4 |
//! | [`odometry`] | dead reckoning from ticks, covariance | §3–5 |
//! | [`motor`] | the DC motor and the motor driver | §7, §8 |
//! | [`dynamics`] | chassis dynamics, physical parameters, identified model | §6, §8 |
//! | [`sim`] | driving a path: the truth and the encoder events | §2–4 |
//!
//! ```
//! use duckiebot::*;
//! let p = RobotParams::db21m();
//! // The kinematics node's reference (its default k = 27): v = 0.41 m/s →
//! // duty 0.47752 on both wheels.
//! let u = DutyCycleMap::default().duty_from_twist(Twist2::new(0.41, 0.0)).duty;
//! assert!((u.right - 0.47752).abs() < 5e-6);
//! // The DB21M's own map (k = 18.868, its motors' 0.6 m/s at full duty).
//! let u = p.kinematics.duty_from_twist(Twist2::new(0.41, 0.0)).duty;
//! assert!((u.right - 0.41 / 0.0318 / 18.868).abs() < 1e-9);
//! // One revolution of both wheels, counted by the encoders, is 2πR straight ahead.
//! let mut odo = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), p.counter_bits);
//! odo.push(0.0, 0, 0).unwrap();
//! let s = odo.push(1.0, 135, 135).unwrap();
//! assert!((s.pose.x - 0.199805).abs() < 1e-6);
//! ```

pub mod calibration;
mod check;
pub mod choice;
pub mod dynamics;
pub mod encoder;
pub mod imu;
pub mod integrate;
pub mod kinematics;
pub mod motor;
pub mod odometry;
pub mod options;
pub mod params;
pub mod pose;
pub mod sim;
pub mod truth;
/// The hot paths `benches/` and `duckiebot bench` time (feature
/// `workload`): not part of the API.
#[cfg(feature = "workload")]
#[doc(hidden)]
pub mod workload;

pub use choice::{Choice, UnknownChoice, parse_choice};
pub use dynamics::{Chassis, IdentifiedModel, Physics, chassis_acceleration};
pub use encoder::{
    CountOutOfRange, CounterUnwrapper, Direction, Encoder, PerWheel, Wheel, wrap_count,
};
pub use imu::{BadSample, GyroSim, ImuParams, ImuSample};
pub use integrate::{
    Dopri5, HeadingIntegrator, INTEGRATORS, Integrator, IntegratorKind, OdeError, POSE_STEPS,
    PoseStep, euler_step, rk4_step,
};
pub use kinematics::{DutyCommand, DutyCycles, Icc, forward, icc, inverse, pose_rate, rim_speeds};
pub use motor::{DcMotor, MotorDriver};
pub use odometry::{
    CountsToTravel, Covariance3, Drain, EventOdometry, FUSIONS, FusedSample, Fusion, FusionInput,
    GyroConfig, GyroOdometry, MAX_PENDING, MAX_WHEEL_SPEED, MergeInputs, Odometry, OdometryError,
    OdometrySample, PAIRINGS, PairedCounts, PairedOdometry, Pairing, Refused, SlipInterval,
    SlipIntervals, TwistWindow, WheelNoise, merge_inputs, wheel_inputs,
};
pub use options::{Allowed, Explain, Naming, Opt, OptionError, Plain, Range, Remedy};
pub use params::{DutyCycleMap, PRESET_NAMES, ParamError, RobotParams};
pub use pose::{
    Pose2, Shown, Twist2, WheelSpeeds, sinc, wrap_angle, yaw_from_quaternion, yaw_of_quaternion,
};
pub use sim::{
    BatchError, BatchResult, BatchRobot, BatchSpec, Command, DtwState, EncoderBank, EncoderEvent,
    EncoderLog, Imperfections, MODELS, ModelKind, Output, PATH_NAMES, Path, Recording, RunPlan,
    SCENARIOS, Scenario, ScenarioDriver, Schedule, Segment, SimError, SimOptions, SimPlan,
    SimRefused, Simulator, TimeConstant, TruthRate, TruthSample, TruthSource, dead_reckon,
    encoder_events, run, simulate_batch, simulate_scenario, track_error,
};

/// The README's Rust examples, run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
