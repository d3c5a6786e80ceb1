//! The parameters' validation shared by `params` and `imu`: why a value
//! was refused ([`ParamError`]), and the checks both use.

use crate::encoder::Wheel;

/// Why a set of parameters was refused. Each variant names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A number that must be finite is NaN or infinite.
    #[error("{field} must be a finite number, got {}", crate::Shown(*.value))]
    NonFinite {
        /// The field's name as in the TOML file.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A length, gain or limit that must be strictly positive.
    #[error("{field} must be greater than zero, got {}", crate::Shown(*.value))]
    NonPositive {
        /// The field's name as in the TOML file.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// The encoder must give at least one tick per revolution.
    #[error("ticks_per_revolution must be at least 1, got {0}")]
    NoTicks(u32),
    /// |trim| ≥ gain makes one wheel's effective gain (gain ± trim) zero or
    /// negative, so that wheel would stop or run backwards.
    #[error("trim {trim} makes the {wheel} wheel's gain (gain {gain} {sign} trim) zero or negative", sign = if *wheel == Wheel::Right { "+" } else { "-" })]
    TrimTooLarge {
        /// The wheel.
        wheel: Wheel,
        /// The gain given.
        gain: f64,
        /// The trim given.
        trim: f64,
    },
    /// A quantity that must not be negative.
    #[error("{field} must not be negative, got {}", crate::Shown(*.value))]
    Negative {
        /// The field's name as in the TOML file.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// The duty-cycle limit must lie in (0, 1].
    #[error("limit must lie in (0, 1], got {0}")]
    LimitOutOfRange(f64),
    /// A counter narrower than 2 bits cannot tell +1 from −1, and one of
    /// 64 bits leaves no room to unwrap in an i64.
    #[error("counter_bits must lie in 2..=63, got {0}")]
    CounterBits(u32),
    /// The IMU's mounting sign is +1 (z up) or −1 (z down).
    #[error("imu.mounting_sign must be 1 (z up) or -1 (mounted upside down), got {}", crate::Shown(*.0))]
    MountingSign(f64),
    /// A name too long to print, or with control characters (which a
    /// terminal would obey).
    #[error("name must have at most 200 characters and no control characters")]
    BadName,
    /// A number far outside anything physical: it would overflow or
    /// underflow the model's arithmetic (a radius of 1e308, a half axle of
    /// 1e-320).
    #[error("{field} must lie in {} to {}, got {}", crate::Shown(*.low), crate::Shown(*.high), crate::Shown(*.value))]
    OutOfRange {
        /// The field's name as in the TOML file.
        field: &'static str,
        /// The value given.
        value: f64,
        /// Smallest accepted.
        low: f64,
        /// Largest accepted.
        high: f64,
    },
}

pub(crate) fn in_range(
    field: &'static str,
    value: f64,
    (low, high): (f64, f64),
) -> Result<(), ParamError> {
    if (low..=high).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::OutOfRange {
            field,
            value,
            low,
            high,
        })
    }
}

pub(crate) fn finite(field: &'static str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::NonFinite { field, value })
    }
}
