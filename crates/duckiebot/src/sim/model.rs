//! The four models of the robot, from what the driver is given to how the
//! robot moves (MODEL.md §2, §6–8), on one state layout.
//!
//! State (SI units): `[x, y, θ, φ_l, φ_r, s0, s1, s2, s3]` — the pose of A,
//! the wheel angles the encoders see, and up to four model states:
//!
//! | model | s0 | s1 | s2 | s3 |
//! |---|---|---|---|---|
//! | `kinematic` | – | – | – | – |
//! | `pwm` | v (m/s) | ω (rad/s) | – | – |
//! | `dc-motor` | i_l (A) | i_r (A) | φ̇_l (rad/s) | φ̇_r (rad/s) |
//! | `dynamic` | i_l (A) | i_r (A) | v (m/s) | ω (rad/s) |

use crate::params::RobotParams;
use crate::pose::Twist2;

/// Length of the state vector.
pub const STATE_LEN: usize = 9;
/// The state vector; see the module documentation.
pub type State = [f64; STATE_LEN];
/// Index of the first model state (s0).
pub const S0: usize = 5;

/// Which model of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// Duty cycles (or wheel speeds) take effect at once ("In practice",
    /// MODEL.md §8): φ̇ = k·u per wheel, with the driver's dead band and |u| ≤ 1.
    Kinematic,
    /// Duckietown's identified velocity model (MODEL.md §8), with its actuation
    /// delay.
    Pwm,
    /// Each wheel driven by its DC motor from voltage (MODEL.md §7); the robot's
    /// speeds follow the wheels (no chassis inertia).
    DcMotor,
    /// Voltage → current → wheel torque → chassis dynamics with mass, yaw
    /// inertia, centre-of-mass offset and wheel inertia (MODEL.md §6, §7).
    Dynamic,
}

/// Every [`ModelKind`].
pub const MODELS: [ModelKind; 4] = [
    ModelKind::Kinematic,
    ModelKind::Pwm,
    ModelKind::DcMotor,
    ModelKind::Dynamic,
];

crate::choice!(ModelKind, "model", MODELS, [
    Kinematic => "kinematic",
    Pwm => "pwm",
    DcMotor => "dc-motor",
    Dynamic => "dynamic",
]);

/// A command to the robot, held until the next one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Duty cycles (left, right) in [−1, 1], as the wheels driver takes them.
    Duty(f64, f64),
    /// Motor voltages (left, right), V.
    Voltage(f64, f64),
    /// Wheel speeds (left, right), rad/s.
    WheelSpeed(f64, f64),
    /// A body twist, passed through Duckietown's kinematics node first.
    Twist(Twist2),
}

impl Command {
    /// At rest.
    pub const STOP: Command = Command::Duty(0.0, 0.0);

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        match *self {
            Command::Duty(a, b) | Command::Voltage(a, b) | Command::WheelSpeed(a, b) => {
                a.is_finite() && b.is_finite()
            }
            Command::Twist(t) => t.v.is_finite() && t.omega.is_finite(),
        }
    }
}

/// The flaws of a real robot that calibration and error models exist for;
/// all random parts are seeded.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Imperfections {
    /// Fraction of each wheel's rim speed (left, right) lost to slip: the
    /// ground moves (1 − s)·R φ̇ while the encoder sees φ̇.
    pub slip: [f64; 2],
    /// Standard deviation of a random extra slip fraction drawn each step.
    pub slip_noise: f64,
    /// Probability that the encoder misses a pulse.
    pub missed_pulse: f64,
    /// A constant yaw disturbance torque τ_d on the chassis (`dynamic`), N·m.
    pub torque_disturbance: f64,
}

/// What the model is driven by, resolved once per command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Actuation {
    /// Duty cycles after the driver's clamp and dead band.
    pub duty: [f64; 2],
    /// Motor voltages, V.
    pub voltage: [f64; 2],
    /// Wheel speeds of the kinematic model, rad/s.
    pub wheel_speed: [f64; 2],
}

/// Ground twist and the wheel-angle rates the encoders see.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Motion {
    pub v: f64,
    pub omega: f64,
    pub wheel_rate: [f64; 2],
}

/// One time constant of a model: what it is and how long, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeConstant {
    /// What relaxes at this rate, in words.
    pub what: &'static str,
    /// τ, s.
    pub seconds: f64,
}

impl ModelKind {
    /// The shortest of [`ModelKind::time_constants`]: what bounds an
    /// explicit integrator's step (`None` for the kinematic model).
    pub fn shortest_time_constant(self, params: &RobotParams) -> Option<TimeConstant> {
        self.time_constants(params)
            .into_iter()
            .min_by(|a, b| a.seconds.total_cmp(&b.seconds))
    }

    /// How late the robot follows a command, s: its slowest time constant
    /// and, on the `pwm` model, its actuation delay (0 on the kinematic
    /// model). What a scenario's driver leads its path by.
    pub fn actuation_lag(self, params: &RobotParams) -> f64 {
        let slowest = self
            .time_constants(params)
            .into_iter()
            .map(|t| t.seconds)
            .fold(0.0, f64::max);
        let delay = if self == ModelKind::Pwm {
            params.physics.identified.delay
        } else {
            0.0
        };
        slowest + delay
    }

    /// The model's time constants near rest (MODEL.md §6–8): an explicit
    /// integrator is stable only with steps below a few of the shortest
    /// (see [`crate::Integrator::stability_limit`]). With the quasi-static
    /// current (L_a = 0), each wheel's torque is n K_i V/R_a − D φ̇ with the
    /// damping D = n² (K_i K_b/R_a + b), so:
    /// - `dc-motor`: τ = (I_w + n² J_m)/D per wheel;
    /// - `dynamic`: τ_v = M' R²/(2D) for the speed and
    ///   τ_ω = J' R²/(2 D L²) for the yaw rate (M', J' the effective mass and
    ///   yaw inertia);
    /// - both, with an inductance: τ_e = L_a/R_a;
    /// - `pwm`: 1/u1 and 1/w1;
    /// - `kinematic`: none.
    pub fn time_constants(self, params: &RobotParams) -> Vec<TimeConstant> {
        let ph = &params.physics;
        let m = &ph.motor;
        let n = m.gear_ratio;
        let damping = n * n * (m.torque_constant * m.back_emf / m.resistance + m.friction);
        let r = 0.5 * (params.wheel_radius_left + params.wheel_radius_right);
        let mut out = Vec::new();
        let mut push = |what, seconds: f64| {
            if seconds.is_finite() && seconds > 0.0 {
                out.push(TimeConstant { what, seconds });
            }
        };
        match self {
            ModelKind::Kinematic => {}
            ModelKind::Pwm => {
                push(
                    "the identified speed response (1/u1)",
                    1.0 / ph.identified.u1,
                );
                push(
                    "the identified yaw-rate response (1/w1)",
                    1.0 / ph.identified.w1,
                );
            }
            ModelKind::DcMotor | ModelKind::Dynamic => {
                if m.inductance > 0.0 {
                    push(
                        "the motor's electrical time constant (L_a/R_a)",
                        m.inductance / m.resistance,
                    );
                }
                if self == ModelKind::DcMotor {
                    let j = ph.chassis.wheel_inertia + n * n * m.rotor_inertia;
                    push("the wheel's mechanical time constant", j / damping);
                } else {
                    let (mass, yaw) = ph.effective_inertia(r, params.half_axle);
                    push("the chassis speed response", mass * r * r / (2.0 * damping));
                    let l = params.half_axle;
                    push(
                        "the chassis yaw-rate response",
                        yaw * r * r / (2.0 * damping * l * l),
                    );
                }
            }
        }
        out
    }
}

/// A model bound to a robot's parameters.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    pub kind: ModelKind,
    pub params: RobotParams,
    /// Effective mass and yaw inertia (MODEL.md §6).
    inertia: (f64, f64),
    /// Inertia at each wheel axle for `dc-motor`: I_w + n² J_m.
    wheel_inertia: f64,
    pub flaws: Imperfections,
    /// Reciprocals used at every evaluation: 1/R_l, 1/R_r, 1/(2L).
    inv_radius: [f64; 2],
    inv_axle: f64,
}

impl Model {
    pub fn new(kind: ModelKind, params: &RobotParams, flaws: Imperfections) -> Self {
        let ph = &params.physics;
        let r = 0.5 * (params.wheel_radius_left + params.wheel_radius_right);
        let n = ph.motor.gear_ratio;
        Self {
            kind,
            params: params.clone(),
            inertia: ph.effective_inertia(r, params.half_axle),
            wheel_inertia: ph.chassis.wheel_inertia + n * n * ph.motor.rotor_inertia,
            flaws,
            inv_radius: [
                1.0 / params.wheel_radius_left,
                1.0 / params.wheel_radius_right,
            ],
            inv_axle: 1.0 / (2.0 * params.half_axle),
        }
    }

    /// Resolves a command: twist through the kinematics node's map to duty
    /// cycles; duty ↔ voltage through the driver; wheel speeds ↔ duty
    /// through φ̇ = k·u.
    pub fn actuation(&self, command: Command) -> Actuation {
        let map = &self.params.kinematics;
        let driver = &self.params.physics.driver;
        let k = map.k;
        let limit = |u: f64| {
            let u = u.clamp(-1.0, 1.0);
            if u.abs() <= driver.dead_band { 0.0 } else { u }
        };
        let from_duty = |l: f64, r: f64| {
            let duty = [limit(l), limit(r)];
            Actuation {
                duty,
                voltage: [driver.voltage(duty[0]), driver.voltage(duty[1])],
                wheel_speed: [k * duty[0], k * duty[1]],
            }
        };
        match command {
            Command::Duty(l, r) => from_duty(l, r),
            Command::Twist(t) => {
                let d = map.duty_from_twist(t).duty;
                from_duty(d.left, d.right)
            }
            Command::WheelSpeed(l, r) => from_duty(l / k, r / k),
            Command::Voltage(l, r) => {
                let s = driver.supply_voltage;
                let v = [l.clamp(-s, s), r.clamp(-s, s)];
                Actuation {
                    duty: [driver.duty_for_voltage(v[0]), driver.duty_for_voltage(v[1])],
                    voltage: v,
                    wheel_speed: [
                        k * driver.duty_for_voltage(v[0]),
                        k * driver.duty_for_voltage(v[1]),
                    ],
                }
            }
        }
    }

    /// Ground twist and encoder wheel rates in state `s`.
    #[inline]
    pub fn motion(&self, s: &State, a: &Actuation, extra_slip: [f64; 2]) -> Motion {
        let p = &self.params;
        let (rl, rr, l) = (p.wheel_radius_left, p.wheel_radius_right, p.half_axle);
        let keep = [
            1.0 - self.flaws.slip[0] - extra_slip[0],
            1.0 - self.flaws.slip[1] - extra_slip[1],
        ];
        let from_wheels = |w: [f64; 2]| {
            let (gl, gr) = (rl * w[0] * keep[0], rr * w[1] * keep[1]);
            Motion {
                v: 0.5 * (gl + gr),
                omega: (gr - gl) * self.inv_axle,
                wheel_rate: w,
            }
        };
        let from_twist = |v: f64, omega: f64| {
            // Inverse kinematics (MODEL.md §2), then the slip.
            let (vl, vr) = (v - omega * l, v + omega * l);
            let mut wheel_rate = [vl * self.inv_radius[0], vr * self.inv_radius[1]];
            if keep != [1.0; 2] {
                wheel_rate = [wheel_rate[0] / keep[0], wheel_rate[1] / keep[1]];
            }
            Motion {
                v,
                omega,
                wheel_rate,
            }
        };
        match self.kind {
            ModelKind::Kinematic => from_wheels(a.wheel_speed),
            ModelKind::DcMotor => from_wheels([s[S0 + 2], s[S0 + 3]]),
            ModelKind::Pwm => from_twist(s[S0], s[S0 + 1]),
            ModelKind::Dynamic => from_twist(s[S0 + 2], s[S0 + 3]),
        }
    }

    /// Armature currents: the state when L_a > 0, else quasi-static.
    #[inline]
    fn currents(&self, s: &State, a: &Actuation, wheel_rate: [f64; 2]) -> [f64; 2] {
        let m = &self.params.physics.motor;
        if m.inductance > 0.0 {
            [s[S0], s[S0 + 1]]
        } else {
            let n = m.gear_ratio;
            [
                m.quasi_static_current(a.voltage[0], n * wheel_rate[0]),
                m.quasi_static_current(a.voltage[1], n * wheel_rate[1]),
            ]
        }
    }

    /// Time derivatives of the model states s0…s3 (the rest left 0).
    #[inline]
    pub fn model_rates(&self, s: &State, a: &Actuation, motion: &Motion, out: &mut State) {
        let ph = &self.params.physics;
        let m = &ph.motor;
        let n = m.gear_ratio;
        match self.kind {
            ModelKind::Kinematic => {}
            ModelKind::Pwm => {
                let (dv, dw) = ph
                    .identified
                    .acceleration(s[S0], s[S0 + 1], a.duty[0], a.duty[1]);
                out[S0] = dv;
                out[S0 + 1] = dw;
            }
            ModelKind::DcMotor | ModelKind::Dynamic => {
                let w = motion.wheel_rate;
                let i = self.currents(s, a, w);
                out[S0] = m.current_rate(a.voltage[0], i[0], n * w[0]);
                out[S0 + 1] = m.current_rate(a.voltage[1], i[1], n * w[1]);
                // Wheel torques through the gearbox, N·m.
                let tau = [
                    n * m.shaft_torque(i[0], n * w[0]),
                    n * m.shaft_torque(i[1], n * w[1]),
                ];
                if self.kind == ModelKind::DcMotor {
                    out[S0 + 2] = tau[0] / self.wheel_inertia;
                    out[S0 + 3] = tau[1] / self.wheel_inertia;
                } else {
                    let p = &self.params;
                    let (dv, dw) = crate::dynamics::chassis_acceleration(
                        &ph.chassis,
                        self.inertia,
                        p.half_axle,
                        s[S0 + 2],
                        s[S0 + 3],
                        tau[0] * self.inv_radius[0],
                        tau[1] * self.inv_radius[1],
                        self.flaws.torque_disturbance,
                    );
                    out[S0 + 2] = dv;
                    out[S0 + 3] = dw;
                }
            }
        }
    }

    /// The full derivative: pose and wheel angles from the motion, then the
    /// model states.
    #[inline]
    pub fn derivative(&self, s: &State, a: &Actuation, extra_slip: [f64; 2]) -> State {
        let motion = self.motion(s, a, extra_slip);
        let (sin, cos) = s[2].sin_cos();
        let mut d = [0.0; STATE_LEN];
        d[0] = motion.v * cos;
        d[1] = motion.v * sin;
        d[2] = motion.omega;
        d[3] = motion.wheel_rate[0];
        d[4] = motion.wheel_rate[1];
        self.model_rates(s, a, &motion, &mut d);
        d
    }

    /// Sets quasi-static currents in the state (for output when L_a = 0).
    pub fn settle_currents(&self, s: &mut State, a: &Actuation, extra_slip: [f64; 2]) {
        if matches!(self.kind, ModelKind::DcMotor | ModelKind::Dynamic)
            && self.params.physics.motor.inductance <= 0.0
        {
            let w = self.motion(s, a, extra_slip).wheel_rate;
            let i = self.currents(s, a, w);
            s[S0] = i[0];
            s[S0 + 1] = i[1];
        }
    }
}
