//! What goes in and out of the [`OdometryJob`](super::odometry::OdometryJob):
//! its inputs and streams, the estimates, what it refuses and what it
//! warns of.

use crate::csvlog::EncoderRow;
use crate::imulog::ImuRow;
use crate::pipeline::{GyroSummary, MAX_GYRO_WAITING};
use crate::time::Stamp;
use duckiebot::{Covariance3, FusedSample, OdometryError, OdometrySample, Remedy, Wheel};
use std::fmt;

/// The most inputs a stream may have held for the merge.
pub const MAX_HELD: usize = 10_000;

/// One input of the job.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// One wheel's cumulative count at its stamp (an event log's row, an
    /// encoder message).
    Ticks {
        /// The stamp.
        t: Stamp,
        /// Which wheel.
        wheel: Wheel,
        /// The raw count.
        count: i64,
        /// The message's sequence number, when it has one (a publisher
        /// that restarts counts it from zero again).
        seq: Option<u32>,
    },
    /// Both wheels' counts at one stamp (a paired log's row).
    Paired {
        /// The stamp.
        t: Stamp,
        /// Left count, ticks.
        left: i64,
        /// Right count, ticks.
        right: i64,
    },
    /// An IMU sample (on the encoders' clock).
    Imu {
        /// The stamp.
        t: Stamp,
        /// Yaw rate, rad/s.
        gyro_z: f64,
        /// Linear acceleration, m/s², when known.
        accel: Option<[f64; 3]>,
    },
}

impl Input {
    /// The input's stamp.
    pub fn t(&self) -> Stamp {
        match *self {
            Input::Ticks { t, .. } | Input::Paired { t, .. } | Input::Imu { t, .. } => t,
        }
    }

    /// The stream it belongs to.
    pub fn stream(&self) -> Stream {
        match self {
            Input::Imu { .. } => Stream::Imu,
            _ => Stream::Encoders,
        }
    }
}

impl From<EncoderRow> for Input {
    fn from(row: EncoderRow) -> Self {
        match row {
            EncoderRow::Paired { t, left, right } => Input::Paired { t, left, right },
            EncoderRow::Event { t, wheel, ticks } => Input::Ticks {
                t,
                wheel,
                count: ticks,
                seq: None,
            },
        }
    }
}

impl From<ImuRow> for Input {
    fn from(s: ImuRow) -> Self {
        Input::Imu {
            t: s.t,
            gyro_z: s.gyro_z,
            accel: s.accel,
        }
    }
}

/// The job's two streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The wheel encoders (one stream, in stamp order).
    Encoders,
    /// The IMU.
    Imu,
}

impl Stream {
    pub(super) fn index(self) -> usize {
        self as usize
    }
}

/// What a count that jumps faster than a wheel turns (or across its
/// publisher's restart) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ResetPolicy {
    /// An error: a file's counts are what they are.
    #[default]
    Refuse,
    /// A counter reset, taken as no motion, the count going on from there
    /// (a live stream, MODEL.md §13), with a [`Warning::CounterReset`].
    Rebase,
}

/// An input the job does not take, or a run it cannot end. The job is
/// unchanged by a refused input: a live driver may drop it and go on. (In
/// a gyro-aided job a [`Refused::Model`] may be of an input held for the
/// merge, met while the inputs are taken in order: the run cannot go on
/// past it, and the driver finishes it.)
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refused {
    /// Earlier than the stream's input before.
    #[error("time {t} is earlier than the previous row's {previous}")]
    Backwards {
        /// Which stream.
        stream: Stream,
        /// The input's stamp.
        t: Stamp,
        /// The stamp before it.
        previous: Stamp,
    },
    /// A paired row among one-wheel rows, or the reverse.
    #[error("a {} row among {} rows", kind(*paired), kind(!paired))]
    Mixed {
        /// Whether the row refused is paired.
        paired: bool,
    },
    /// The model refused the sample (a count that does not fit the
    /// counter, a change faster than a wheel turns).
    #[error("{error}")]
    Model {
        /// Why.
        error: OdometryError,
        /// Whether the encoders' rows are paired.
        paired: bool,
    },
    /// An IMU sample no gyro could give.
    #[error("{0}")]
    Imu(duckiebot::imu::BadSample),
    /// The IMU's first sample is far from the encoders' first input.
    #[error(
        "starts at {t} s, {apart:.3} s from the encoder log's first row ({encoders} s): the two logs are on different clocks or of different runs"
    )]
    ImuApart {
        /// The IMU's first stamp.
        t: Stamp,
        /// The encoders' first.
        encoders: Stamp,
        /// How far apart, s.
        apart: f64,
    },
    /// Too many IMU samples wait for the encoders.
    #[error(
        "more than {MAX_GYRO_WAITING} IMU samples wait for an encoder event: one wheel's encoder is silent (for less than the longest gap bridged) while the IMU goes on"
    )]
    ImuWaiting,
    /// Too many inputs of one stream wait for the other's.
    #[error("more than {MAX_HELD} inputs of one stream wait for the other's next")]
    Held {
        /// Which stream.
        stream: Stream,
    },
    /// An input of a stream already ended, or after the end.
    #[error("an input after its stream's end")]
    Ended,
    /// The run ended before any encoder input.
    #[error("no rows: the log has a header only")]
    Empty,
    /// The gyro's turn disagrees with the wheels' in scale, sign or
    /// presence: its heading is not used (see [`gyro_verdict`]).
    #[error("{}", gyro_verdict(*ratio, *imu))]
    Gyro {
        /// The gyro's turn over the wheels', as the robot file's `[imu]`
        /// reads it.
        ratio: f64,
        /// That `[imu]`'s scale error and mounting sign.
        imu: (f64, f64),
    },
    /// One wheel reports for fewer than 1 % of the other's inputs.
    #[error(
        "the {} wheel barely reports ({} messages to the {} wheel's {}): odometry needs both wheels' encoders reporting alike (is one topic the wrong one, or its encoder loose?)",
        if left < right { "left" } else { "right" },
        left.min(right),
        if left < right { "right" } else { "left" },
        left.max(right)
    )]
    BarelyOneWheel {
        /// The left wheel's inputs.
        left: u64,
        /// The right wheel's.
        right: u64,
    },
    /// One wheel never reported.
    #[error(
        "the {missing} wheel never reports (only {} events): odometry needs both wheels' encoders",
        missing.other()
    )]
    OneWheel {
        /// The wheel never heard.
        missing: Wheel,
    },
}

/// What a gyro whose turn is `ratio` times the wheels' most likely is, and
/// how to say so in the robot file (whose `[imu]` has `imu` = (scale
/// error, mounting sign)):
/// - about 0: dead, or the wrong topic (or the wheels turned in the air);
/// - about 57.3: rates in °/s;
/// - about 1/57.3: rates in rad/s converted again by π/180 (Duckietown's
///   newer IMU driver);
/// - about −1 (or −57.3): mounted upside down (the DB21J's IMU is rotated
///   by π about its y axis), in °/s too.
pub fn gyro_verdict(ratio: f64, imu: (f64, f64)) -> String {
    let deg = 180.0 / std::f64::consts::PI;
    let near = |want: f64| (ratio / want - 1.0).abs() < 0.3;
    let (scale_error, sign) = imu;
    // The `[imu]` that would read this gyro right.
    let fix = |factor: f64| {
        let s = (1.0 + scale_error) * factor.abs() - 1.0;
        let mut keys = Vec::new();
        if (s - scale_error).abs() > 1e-9 {
            keys.push(format!(
                "scale_error = {}",
                crate::robot::round_to_precision(s, 1e-4 * s.abs())
            ));
        }
        if factor < 0.0 {
            keys.push(format!("mounting_sign = {}", -sign));
        }
        format!(
            "if it is, say so in the robot file's [imu] ({}), and the gyro is used",
            keys.join(", ")
        )
    };
    let seen = format!(
        "the gyro's turn is {} times the wheels' over the run",
        crate::robot::round_to_precision(ratio, 0.1 * ratio.abs())
    );
    if ratio.abs() < 0.005 {
        format!(
            "{seen}: the gyro reads no turn while the wheels turn — a dead gyro, the wrong IMU topic, or wheels turning in the air; odometry without the gyro uses the wheels alone"
        )
    } else if near(deg) {
        format!(
            "{seen}: its rates are most likely in °/s, not rad/s; {}",
            fix(deg)
        )
    } else if near(1.0 / deg) {
        format!(
            "{seen}: its rates are most likely rad/s converted again by π/180 (as Duckietown's newer IMU driver does), 57.3 times too small; {}",
            fix(1.0 / deg)
        )
    } else if near(-1.0) {
        format!(
            "{seen}: the IMU is most likely mounted upside down from what the robot file says (a DB21J's is rotated by π about its y axis, a DB21M's is not); {}",
            fix(-1.0)
        )
    } else if near(-deg) {
        format!(
            "{seen}: the IMU is most likely upside down and its rates in °/s; {}",
            fix(-deg)
        )
    } else {
        format!(
            "{seen}: the wrong IMU topic or the wrong robot file? (`calibrate gyro` on a run that turns measures the gyro's scale and sign)"
        )
    }
}

fn kind(paired: bool) -> &'static str {
    if paired { "paired" } else { "one-wheel" }
}

impl Refused {
    /// The stream at fault.
    pub fn stream(&self) -> Stream {
        match self {
            Refused::Backwards { stream, .. } | Refused::Held { stream } => *stream,
            Refused::Imu(_)
            | Refused::ImuApart { .. }
            | Refused::ImuWaiting
            | Refused::Gyro { .. } => Stream::Imu,
            _ => Stream::Encoders,
        }
    }

    /// The column at fault: a wheel's count (`left`/`right` in a paired
    /// log, `ticks` in an event log) or the time; none for the whole run.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            Refused::Model {
                error:
                    OdometryError::Count { wheel, .. } | OdometryError::ImplausibleSpeed { wheel, .. },
                paired,
            } => Some(if *paired { wheel.name() } else { "ticks" }),
            Refused::Model { .. } | Refused::Backwards { .. } | Refused::ImuApart { .. } => {
                Some("t")
            }
            Refused::Imu(duckiebot::imu::BadSample::NonFiniteAccel) => Some("accel"),
            Refused::Imu(_) => Some("gyro_z"),
            _ => None,
        }
    }

    /// Whether it concerns one input (with a line) rather than the run.
    pub fn at_input(&self) -> bool {
        !matches!(
            self,
            Refused::Empty
                | Refused::OneWheel { .. }
                | Refused::BarelyOneWheel { .. }
                | Refused::Ended
                | Refused::Gyro { .. }
        )
    }

    /// What the user may do about it.
    pub fn remedies(&self) -> &'static [Remedy] {
        use duckiebot::Opt;
        match self {
            Refused::Model {
                error: OdometryError::ImplausibleSpeed { .. },
                ..
            } => &[Remedy::Raise(Opt::MaxWheelSpeed)],
            Refused::ImuWaiting => &[Remedy::Lower(Opt::MaxGap)],
            _ => &[],
        }
    }
}

/// Something worth the user's attention that does not stop the run.
#[derive(Debug, Clone, PartialEq)]
pub enum Warning {
    /// IMU samples before the encoders' first input, not used.
    ImuBefore {
        /// How many.
        samples: u64,
        /// The encoders' first stamp.
        origin: Stamp,
    },
    /// IMU samples after the encoders' last input, not used.
    ImuAfter {
        /// How many.
        samples: u64,
        /// The encoders' last stamp.
        end: Stamp,
    },
    /// No IMU sample within the encoders' span.
    NoImuWithin {
        /// The encoders' first stamp.
        start: Stamp,
        /// Their last.
        end: Stamp,
    },
    /// The IMU fell silent for longer than the filter's timeout.
    ImuSilent {
        /// How many times.
        times: u64,
        /// The longest silence, s.
        longest: f64,
        /// When it began.
        from: Stamp,
        /// The filter's timeout, s.
        timeout: f64,
    },
    /// The gyro's turn disagrees with the wheels' (see [`gyro_verdict`]):
    /// said live, as soon as the wheels have turned enough to tell; the
    /// run is refused at its end ([`Refused::Gyro`]).
    GyroDisagrees {
        /// The gyro's turn over the wheels', so far.
        ratio: f64,
        /// The robot file's `[imu]` scale error and mounting sign.
        imu: (f64, f64),
    },
    /// A count taken as a counter reset ([`ResetPolicy::Rebase`]).
    CounterReset {
        /// Which wheel.
        wheel: Wheel,
        /// The jump, ticks.
        delta: i64,
        /// The input's stamp.
        t: Stamp,
        /// Whether its publisher restarted (else: faster than a wheel
        /// turns).
        restarted: bool,
    },
}

impl Warning {
    /// A short name of its kind (a live front-end rate-limits by it).
    pub fn kind(&self) -> &'static str {
        match self {
            Warning::CounterReset { .. } => "reset",
            _ => "imu",
        }
    }
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Warning::ImuBefore { samples, origin } => write!(
                f,
                "{samples} IMU samples come before the encoder log's first row ({origin} s) and are not used"
            ),
            Warning::ImuAfter { samples, end } => write!(
                f,
                "{samples} IMU samples come after the encoder log's last row ({end} s) and are not used"
            ),
            Warning::NoImuWithin { start, end } => write!(
                f,
                "the IMU log has no sample within the encoder log ({start} s to {end} s): the wheels carried the heading throughout (different clocks?)"
            ),
            Warning::ImuSilent {
                times,
                longest,
                from,
                timeout,
            } => write!(
                f,
                "the IMU is silent {times} time{} for longer than {timeout:.3} s (the longest {longest:.3} s from {from} s): the wheels carried the heading there",
                if times == 1 { "" } else { "s" }
            ),
            Warning::GyroDisagrees { ratio, imu } => write!(
                f,
                "{} (so far; its heading is fused as the robot file reads it until the run ends, which is then refused)",
                gyro_verdict(ratio, imu)
            ),
            Warning::CounterReset {
                wheel,
                delta,
                t,
                restarted,
            } => write!(
                f,
                "{wheel} encoder: the count jumps by {delta} ticks at {t} s ({}): a counter reset, taken as no motion",
                if restarted {
                    "its publisher restarted"
                } else {
                    "faster than a wheel turns"
                }
            ),
        }
    }
}

/// One estimate, for the encoder input stamped `t` (one per input, in
/// order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Estimate {
    /// Wheel odometry, with the covariance when propagated.
    Wheels {
        /// The input's stamp.
        t: Stamp,
        /// The estimate.
        sample: OdometrySample,
        /// Its covariance.
        covariance: Option<Covariance3>,
    },
    /// Gyro-aided odometry.
    Fused {
        /// The input's stamp.
        t: Stamp,
        /// The estimate.
        sample: FusedSample,
    },
}

impl Estimate {
    /// The input's stamp.
    pub fn t(&self) -> Stamp {
        match *self {
            Estimate::Wheels { t, .. } | Estimate::Fused { t, .. } => t,
        }
    }

    /// The pose and its covariance (zero when not propagated).
    pub fn pose(&self) -> (duckiebot::Pose2, Covariance3) {
        match self {
            Estimate::Wheels {
                sample, covariance, ..
            } => (sample.pose, covariance.unwrap_or_else(Covariance3::zeros)),
            Estimate::Fused { sample, .. } => (sample.pose, sample.covariance),
        }
    }
}

/// Where drained estimates go, each by its kind
/// ([`OdometryJob::drain_into`](super::odometry::OdometryJob::drain_into)).
pub trait Take {
    /// A wheel-odometry estimate for the input stamped `t`.
    fn wheels(&mut self, t: Stamp, sample: OdometrySample, covariance: Option<Covariance3>);
    /// A gyro-aided estimate for the input stamped `t`.
    fn fused(&mut self, t: Stamp, sample: &FusedSample);
}

/// What a finished run found.
#[derive(Debug, Clone, PartialEq)]
pub struct JobSummary {
    /// Estimates given (one per encoder input).
    pub estimates: u64,
    /// The gyro's part, for a gyro-aided job.
    pub gyro: Option<GyroSummary>,
}
