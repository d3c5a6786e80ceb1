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

fn kind(paired: bool) -> &'static str {
    if paired { "paired" } else { "one-wheel" }
}

impl Refused {
    /// The stream at fault.
    pub fn stream(&self) -> Stream {
        match self {
            Refused::Backwards { stream, .. } | Refused::Held { stream } => *stream,
            Refused::Imu(_) | Refused::ImuApart { .. } | Refused::ImuWaiting => Stream::Imu,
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
            Refused::Empty | Refused::OneWheel { .. } | Refused::Ended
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
    /// The gyro turns the other way from the wheels.
    GyroOpposite {
        /// Its turn over the wheels'.
        ratio: f64,
    },
    /// The gyro's turn is far from the wheels'.
    GyroScale {
        /// Its turn over the wheels'.
        ratio: f64,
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
            Warning::GyroOpposite { .. } | Warning::GyroScale { .. } => "gyro",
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
                "the IMU is silent {times} time{} for longer than {timeout} s (the longest {longest:.3} s from {from} s): the wheels carried the heading there",
                if times == 1 { "" } else { "s" }
            ),
            Warning::GyroOpposite { ratio } => write!(
                f,
                "the gyro turns the other way from the wheels (its turn is {ratio:.2} times theirs): the IMU is mounted the other way up from what [imu] mounting_sign says, or the log's gyro axis is flipped (`calibrate gyro` finds the sign)"
            ),
            Warning::GyroScale { ratio } => write!(
                f,
                "the gyro's turn is {ratio:.2} times the wheels': rates in °/s rather than rad/s (57.3 times), the wrong IMU topic, or the wrong robot? (`calibrate gyro` finds the scale)"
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
