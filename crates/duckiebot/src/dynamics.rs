//! Chassis dynamics, the full electromechanical chain and Duckietown's
//! identified velocity model (MODEL.md §6, §7, §8).

use crate::motor::{DcMotor, MotorDriver};
use serde::{Deserialize, Serialize};

/// Rigid-body parameters of the chassis (MODEL.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chassis {
    /// M, kg.
    pub mass: f64,
    /// J, yaw inertia about the centre of mass C, kg·m².
    pub yaw_inertia: f64,
    /// c, distance of C ahead of the axle midpoint A, m.
    pub com_offset: f64,
    /// I_w, inertia of one wheel about its axle, kg·m².
    pub wheel_inertia: f64,
}

/// Duckietown's identified velocity model (MODEL.md §8, duckietown-world):
/// v̇ = −u1 v − u2 ω + u3 ω² + α_u (u_r + u_l),
/// ω̇ = −w1 ω − w2 v − w3 v ω + α_w (u_r − u_l), with duty cycles u.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifiedModel {
    /// 1/s.
    pub u1: f64,
    /// m/rad·… (coupling ω → v̇).
    pub u2: f64,
    /// ω² → v̇.
    pub u3: f64,
    /// 1/s.
    pub w1: f64,
    /// v → ω̇.
    pub w2: f64,
    /// vω → ω̇.
    pub w3: f64,
    /// m/s² per unit duty.
    pub alpha_u: f64,
    /// rad/s² per unit duty.
    pub alpha_w: f64,
    /// Actuation delay, s (0.15 in the Duckietown simulator).
    pub delay: f64,
}

impl Default for IdentifiedModel {
    /// The nominal DB18 values: u1 = 5, w1 = 4, α_u = 1.5, α_w = 15, the
    /// couplings zero, no delay (MODEL.md §8).
    fn default() -> Self {
        Self {
            u1: 5.0,
            u2: 0.0,
            u3: 0.0,
            w1: 4.0,
            w2: 0.0,
            w3: 0.0,
            alpha_u: 1.5,
            alpha_w: 15.0,
            delay: 0.0,
        }
    }
}

impl IdentifiedModel {
    /// (v̇, ω̇) at velocities (v, ω) and duty cycles clipped to [−1, 1].
    #[inline]
    pub fn acceleration(&self, v: f64, omega: f64, u_left: f64, u_right: f64) -> (f64, f64) {
        let (ul, ur) = (u_left.clamp(-1.0, 1.0), u_right.clamp(-1.0, 1.0));
        (
            -self.u1 * v - self.u2 * omega + self.u3 * omega * omega + self.alpha_u * (ur + ul),
            -self.w1 * omega - self.w2 * v - self.w3 * v * omega + self.alpha_w * (ur - ul),
        )
    }
}

/// Everything below the kinematics: chassis, motors, driver and the
/// identified model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// The rigid body.
    pub chassis: Chassis,
    /// Each wheel's motor (both alike).
    pub motor: DcMotor,
    /// The motor driver.
    pub driver: MotorDriver,
    /// Duckietown's identified velocity model.
    pub identified: IdentifiedModel,
}

/// Targets of the DB21M estimate: 0.6 m/s at full duty, a 0.2 s velocity
/// time constant (MODEL.md §8's identified behaviour).
pub const DB21M_FULL_DUTY_SPEED: f64 = 0.6;
/// See [`DB21M_FULL_DUTY_SPEED`].
pub const DB21M_TIME_CONSTANT: f64 = 0.2;

impl Physics {
    /// **Estimates** for the DB21M: none of these numbers is published
    /// (MODEL.md §10). Chosen as follows.
    ///
    /// Set by hand, as plausible for the robot: M = 1.2 kg; J = 4.9e-3 kg·m²
    /// (a uniform 0.18 m × 0.13 m slab of that mass); c = 0.02 m; a 1:48
    /// plastic gearmotor ("TT" type) with R_a = 6 Ω, rotor and gears
    /// J_m = 1e-7 kg·m², inductance neglected (L_a/R_a well under 1 ms);
    /// I_w = 2e-5 kg·m² per wheel; a 5 V supply.
    ///
    /// Then K_i = K_b = K and b follow from the two targets. Straight ahead,
    /// each wheel carries J_w = n² J_m + I_w + M R²/2 and the motor gives the
    /// wheel τ = nK V/R_a − n²(b + K²/R_a) φ̇, so the speed is first order with
    /// time constant T = J_w/(n² D), D = b + K²/R_a, and steady wheel speed
    /// φ̇ = K V/(n R_a D). With T = 0.2 s and φ̇ = 0.6 m/s / R at V = 5 V:
    /// D = J_w/(n² T), K = φ̇ n R_a D/V, b = D − K²/R_a (≈ 2.0e-3 V·s/rad and
    /// 1.2e-6 N·m·s/rad: a lossy gearbox, friction taking more than half the
    /// torque at full speed, as cheap TT motors have). The identified model
    /// keeps its nominal DB18 values.
    pub fn db21m_estimate(wheel_radius: f64) -> Self {
        let chassis = Chassis {
            mass: 1.2,
            yaw_inertia: 4.9e-3,
            com_offset: 0.02,
            wheel_inertia: 2e-5,
        };
        let driver = MotorDriver::default();
        let (n, r_a, j_m) = (48.0, 6.0, 1e-7);
        let j_w =
            n * n * j_m + chassis.wheel_inertia + chassis.mass * wheel_radius * wheel_radius / 2.0;
        let d = j_w / (n * n * DB21M_TIME_CONSTANT);
        let phi_dot = DB21M_FULL_DUTY_SPEED / wheel_radius;
        // Estimates from targets known to two or three digits: kept to six,
        // so that a robot file does not carry arithmetic's last bits.
        let six = |x: f64| format!("{x:.5e}").parse::<f64>().unwrap_or(x);
        // The driver's PWM floor (60 of 255) is what the motor's static
        // friction takes: its dead zone (MODEL.md §8.3).
        let dead_zone = six(driver.supply_voltage * 60.0 / 255.0);
        let k = six(phi_dot * n * r_a * d / (driver.supply_voltage - dead_zone));
        let b = six(d - k * k / r_a);
        Self {
            chassis,
            motor: DcMotor {
                resistance: r_a,
                inductance: 0.0,
                back_emf: k,
                torque_constant: k,
                friction: b,
                rotor_inertia: j_m,
                gear_ratio: n,
                dead_zone,
            },
            driver,
            identified: IdentifiedModel::default(),
        }
    }

    /// The wheels' steady speed against the duty cycle u this physics
    /// gives (MODEL.md §8.3): the driver's PWM level 60 + 195|u| of 255
    /// times the supply, through the motor's steady speed (beyond its dead
    /// zone) and the gearbox, is affine in |u|: φ̇ = slope·|u| + offset
    /// above the dead band (the offset 0 when the dead zone takes the PWM
    /// floor, as on the DB21M estimate). As `(slope, offset)`, rad/s per
    /// unit duty and rad/s: the duty map that agrees with the motor (a
    /// preset's, [`crate::RobotParams::db21m`]).
    pub fn steady_duty_law(&self) -> (f64, f64) {
        let speed = |level: f64| {
            let v = self.driver.supply_voltage * level / 255.0;
            self.motor.steady_speed(v) / self.motor.gear_ratio
        };
        let floor = speed(60.0);
        (speed(255.0) - floor, floor)
    }

    /// Effective mass and yaw inertia with the wheels' and rotors' inertia
    /// (MODEL.md §6): M + 2I/R², M c² + J + 2L²I/R², with I = I_w + n² J_m and
    /// R the mean wheel radius.
    pub fn effective_inertia(&self, wheel_radius: f64, half_axle: f64) -> (f64, f64) {
        let n = self.motor.gear_ratio;
        let i = self.chassis.wheel_inertia + n * n * self.motor.rotor_inertia;
        let r2 = wheel_radius * wheel_radius;
        let c = &self.chassis;
        (
            c.mass + 2.0 * i / r2,
            c.mass * c.com_offset * c.com_offset
                + c.yaw_inertia
                + 2.0 * half_axle * half_axle * i / r2,
        )
    }
}

/// The chassis accelerations (MODEL.md §6) from the wheel forces F = τ/R:
///
/// M' v̇_u = M c θ̇² + F_r + F_l,
/// J' θ̈ = −M c θ̇ v_u + L (F_r − F_l) + τ_d,
///
/// with M', J' from [`Physics::effective_inertia`] (`inertia`), in m/s² and
/// rad/s². The coupling terms are skew, so with no force the kinetic energy
/// ½M' v² + ½J' θ̇² is conserved.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn chassis_acceleration(
    chassis: &Chassis,
    inertia: (f64, f64),
    half_axle: f64,
    v: f64,
    theta_dot: f64,
    force_left: f64,
    force_right: f64,
    torque_disturbance: f64,
) -> (f64, f64) {
    let mc = chassis.mass * chassis.com_offset;
    (
        (mc * theta_dot * theta_dot + force_right + force_left) / inertia.0,
        (-mc * theta_dot * v + half_axle * (force_right - force_left) + torque_disturbance)
            / inertia.1,
    )
}
