//! The DC motor and the motor driver (MODEL.md §7, §8).

use serde::{Deserialize, Serialize};

/// A permanent-magnet DC motor with a gearbox (MODEL.md §7).
///
/// Electrical: L_a di/dt = V' − R_a i − K_b ω_m; mechanical:
/// J_m ω̇_m = K_i i − b ω_m − τ_load, with ω_m the motor shaft speed (rad/s)
/// and V' = sign(V)·max(|V| − V₀, 0) the voltage beyond the motor's dead
/// zone V₀ (its static friction, as a voltage; MODEL.md §8.3).
/// The gearbox of ratio n gives the wheel φ̇ = ω_m/n and n times the torque.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DcMotor {
    /// Armature resistance R_a, Ω.
    pub resistance: f64,
    /// Armature inductance L_a, H. Zero: the current follows the voltage at
    /// once (i = (V − K_b ω_m)/R_a), the usual choice when L_a/R_a is far
    /// below the mechanical time constant.
    pub inductance: f64,
    /// Back-EMF constant K_b, V·s/rad.
    pub back_emf: f64,
    /// Torque constant K_i, N·m/A.
    pub torque_constant: f64,
    /// Viscous friction b at the motor shaft, N·m·s/rad.
    pub friction: f64,
    /// Rotor (and gear train) inertia J_m at the motor shaft, kg·m².
    pub rotor_inertia: f64,
    /// Gear ratio n (motor turns per wheel turn), ≥ 1.
    pub gear_ratio: f64,
    /// Dead zone V₀, V: the voltage the motor takes before it turns (the
    /// brushes' and gears' static friction); 0, an ideal motor.
    #[serde(default)]
    pub dead_zone: f64,
}

impl DcMotor {
    /// The textbook motor of MODEL.md §7: J = 0.01, b = 0.1, K = 0.01, R = 1,
    /// L = 0.5, no gearbox. Poles −2.0025 and −9.9975, DC gain 0.0999.
    pub fn textbook() -> Self {
        Self {
            resistance: 1.0,
            inductance: 0.5,
            back_emf: 0.01,
            torque_constant: 0.01,
            friction: 0.1,
            rotor_inertia: 0.01,
            gear_ratio: 1.0,
            dead_zone: 0.0,
        }
    }

    /// The voltage beyond the dead zone, sign(V)·max(|V| − V₀, 0), V.
    #[inline]
    pub fn effective_voltage(&self, v: f64) -> f64 {
        if self.dead_zone > 0.0 {
            v.signum() * (v.abs() - self.dead_zone).max(0.0)
        } else {
            v
        }
    }

    /// Armature current for voltage `v` at shaft speed `omega_m` when
    /// L_a = 0: i = (V − K_b ω_m)/R_a, A.
    #[inline]
    pub fn quasi_static_current(&self, v: f64, omega_m: f64) -> f64 {
        (self.effective_voltage(v) - self.back_emf * omega_m) / self.resistance
    }

    /// di/dt = (V − R_a i − K_b ω_m)/L_a, A/s (0 when L_a = 0).
    #[inline]
    pub fn current_rate(&self, v: f64, current: f64, omega_m: f64) -> f64 {
        if self.inductance > 0.0 {
            (self.effective_voltage(v) - self.resistance * current - self.back_emf * omega_m)
                / self.inductance
        } else {
            0.0
        }
    }

    /// Shaft torque K_i i − b ω_m, N·m (before the load).
    #[inline]
    pub fn shaft_torque(&self, current: f64, omega_m: f64) -> f64 {
        self.torque_constant * current - self.friction * omega_m
    }

    /// No-load steady shaft speed for voltage `v`: ω_m = V'/(R_a b/K_i + K_b)
    /// (V' beyond the dead zone), rad/s.
    pub fn steady_speed(&self, v: f64) -> f64 {
        self.effective_voltage(v)
            / (self.resistance * self.friction / self.torque_constant + self.back_emf)
    }

    /// DC gain from voltage to shaft speed, K_i/(R_a b + K_i K_b), rad/s per V.
    pub fn dc_gain(&self) -> f64 {
        self.torque_constant
            / (self.resistance * self.friction + self.torque_constant * self.back_emf)
    }

    /// Time constant of the first-order motor (L_a → 0) with total inertia
    /// `inertia` at the shaft: R_a J/(R_a b + K_i K_b), s.
    pub fn time_constant(&self, inertia: f64) -> f64 {
        self.resistance * inertia
            / (self.resistance * self.friction + self.torque_constant * self.back_emf)
    }

    /// The two poles of the unloaded motor with inductance, as (re, im)
    /// pairs: eigenvalues of [[−b/J, K_i/J], [−K_b/L_a, −R_a/L_a]], 1/s.
    /// `None` when L_a = 0 (first order: one pole, −1/time constant).
    pub fn poles(&self) -> Option<[(f64, f64); 2]> {
        if self.inductance <= 0.0 {
            return None;
        }
        let (j, l) = (self.rotor_inertia, self.inductance);
        let (a, b, c, d) = (
            -self.friction / j,
            self.torque_constant / j,
            -self.back_emf / l,
            -self.resistance / l,
        );
        let (tr, det) = (a + d, a * d - b * c);
        let disc = tr * tr / 4.0 - det;
        Some(if disc >= 0.0 {
            let s = disc.sqrt();
            [(tr / 2.0 + s, 0.0), (tr / 2.0 - s, 0.0)]
        } else {
            let s = (-disc).sqrt();
            [(tr / 2.0, s), (tr / 2.0, -s)]
        })
    }
}

/// The motor driver between a duty cycle and the motor's voltage (MODEL.md §8):
/// |u| ≤ `dead_band` is off, otherwise PWM = floor(|u|·195 + 60) of 255, so
/// V = sign(u)·V_supply·PWM/255, with u clamped to [−1, 1].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorDriver {
    /// Supply (battery) voltage at full PWM, V.
    pub supply_voltage: f64,
    /// Duty cycles at or below this magnitude switch the motor off.
    pub dead_band: f64,
}

impl Default for MotorDriver {
    fn default() -> Self {
        Self {
            supply_voltage: 5.0,
            dead_band: 0.01,
        }
    }
}

impl MotorDriver {
    /// The PWM level (0…255) for duty cycle `u`.
    pub fn pwm(&self, u: f64) -> f64 {
        let m = u.abs().min(1.0);
        if m <= self.dead_band || m.is_nan() {
            0.0
        } else {
            (m * 195.0 + 60.0).floor()
        }
    }

    /// Voltage for duty cycle `u`, V.
    #[inline]
    pub fn voltage(&self, u: f64) -> f64 {
        u.signum() * self.supply_voltage * self.pwm(u) / 255.0
    }

    /// The duty cycle whose voltage is nearest `v` (the driver's inverse,
    /// continuous: the floor is ignored), clamped to [−1, 1].
    pub fn duty_for_voltage(&self, v: f64) -> f64 {
        let level = (v.abs() / self.supply_voltage * 255.0).min(255.0);
        if level < 60.0 + 195.0 * self.dead_band {
            0.0
        } else {
            v.signum() * ((level - 60.0) / 195.0).clamp(0.0, 1.0)
        }
    }
}
