//! The live estimator behind the ROS node (MODEL.md §13), free of ROS: the
//! messages come in on a channel as they arrive, the estimates go out to a
//! callback.
//!
//! The estimates are those of the offline commands themselves: each *run*
//! is one [`OdometryJob`] (gyro-aided when an IMU streams), fed what it
//! wants as the messages come, so that `rosbag play` of a log through the
//! node gives `duckiebot odometry`'s numbers on it, to the bit. The job
//! owns the stream's rules (order, the IMU's merge by stamp and its clock,
//! counter resets under [`ResetPolicy::Rebase`]); what the estimator does
//! on top, since a live stream cannot be refused as a file can, is a small
//! state machine (idle, running, silent, clock gone back, stopping) over
//! the arrivals ([`feed`]) with the time passed in:
//! - **Merge**: the two wheels' messages (over two connections) are put in
//!   stamp order, as the offline reader sorts a bag, by holding a wheel's
//!   message until the other wheel has sent one at least as late (each
//!   wheel's come in order), or has been silent for [`Settings::timeout`].
//! - **Drop**: a message older than its wheel's last, or than what the
//!   merge has already released, and IMU samples with non-finite values or
//!   out of order, are dropped with a warning.
//! - **Counter reset**: a change of count faster than a wheel turns, or
//!   across a restart of its publisher (the header's sequence number going
//!   back), is taken as no motion, and the count goes on from there. A wrap
//!   of the counter is just counted on.
//! - **Silence**: while both wheels are silent for longer than the timeout,
//!   the estimates waiting for the other wheel go out (its count held)
//!   once the silence exceeds `max_gap` (as offline, MODEL.md §4); then,
//!   with nothing held, the last estimate is re-published every
//!   [`HEARTBEAT`] with zero twist and a covariance that grows at
//!   [`Settings::stale_speed`] (the robot may be moving unseen), stamped so
//!   that no stamp published is earlier than the one before. The run goes
//!   on: when the wheels speak again the ticks over the silence count, as
//!   offline.
//! - **Clock going back**: a wheel whose every message is older than its
//!   last for the timeout (a log played again, a clock set back) ends the
//!   run; the next starts at the pose reached, its covariance grown by the
//!   silence, composed (MODEL.md §13).
//! - **IMU**: a run is gyro-aided when an IMU sample has come within the
//!   timeout before it starts (at the node's start the wheels' first
//!   messages wait the timeout for the IMU's first); an IMU that falls
//!   silent for the timeout leaves the run to the wheels, and when it is
//!   back a gyro-aided run starts. Without the IMU a run is the wheels'
//!   alone, with their own covariance; an IMU that has sent nothing
//!   [`IMU_GRACE`] after the wheels' first message is said
//!   once.
//! - **End**: at shutdown the run ends as a file does (the estimates still
//!   waiting for the other wheel's next message are released).

mod feed;
mod run;

pub use duckiebot::odometry::compose;
pub use run::{IMU_GRACE, run};

use duckiebot::{Covariance3, Fusion, Pose2, Wheel};
#[cfg(doc)]
use duckiebot_io::{OdometryJob, ResetPolicy};
use duckiebot_io::{Stamp, pipeline::OdometryConfig};
use std::sync::mpsc::{Receiver, RecvTimeoutError};

/// Where the messages come from, and the time: a channel the estimator
/// waits on (the node's drives the ROS client's I/O while it waits, on the
/// same thread) and the clock it waits by. The estimator reads the time
/// only here, so that a test may run it in virtual time.
pub trait Inbox {
    /// The next message, waiting `timeout` at most.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError>;
    /// Now (the wall clock's monotonic time, by default).
    fn now(&self) -> Instant {
        Instant::now()
    }
}

impl Inbox for Receiver<Msg> {
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Msg, RecvTimeoutError> {
        Receiver::recv_timeout(self, timeout)
    }
}
use std::time::{Duration, Instant};

/// How often the last pose is re-published while the encoders are silent.
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// The most messages held per stream (a wheel waiting for the other); the
/// oldest is dropped beyond it.
pub const MAX_HELD: usize = 10_000;

/// What the node runs with.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The odometry, as `duckiebot odometry` takes it.
    pub config: OdometryConfig,
    /// Gyro-aided with this fusion when an IMU streams; `None`: wheels only.
    pub fusion: Option<Fusion>,
    /// Silence after which a stream is taken to have stopped.
    pub timeout: Duration,
    /// How fast the robot may move unseen while the encoders are silent,
    /// m/s (the heading: this over the half axle, rad/s).
    pub stale_speed: f64,
}

impl Settings {
    /// The node's defaults (`duckiebot-node --help`) for `params`' robot:
    /// exact steps, interpolated pairing bridging 0.5 s, wheel noise
    /// 1e-5,1e-5, the gyro-aided EKF, a 0.5 s timeout, 0.5 m/s unseen.
    pub fn defaults(params: duckiebot::RobotParams) -> Self {
        use duckiebot::options::defaults;
        Self {
            config: OdometryConfig {
                noise: Some(duckiebot::WheelNoise::FLOOR),
                ..OdometryConfig::default_for(&params)
            },
            fusion: Some(defaults::FUSION),
            timeout: Duration::from_secs_f64(defaults::TIMEOUT),
            stale_speed: defaults::STALE_SPEED,
        }
    }

    /// A timeout of `secs` s, if [`Opt::Timeout`](duckiebot::Opt::Timeout)
    /// takes it.
    pub fn timeout_of(secs: f64) -> Result<Duration, duckiebot::OptionError> {
        duckiebot::Opt::Timeout
            .check(secs)
            .map(Duration::from_secs_f64)
    }

    /// Each option within what it takes ([`duckiebot::Opt::range`]): the
    /// odometry's, the timeout and the unseen speed.
    pub fn validate(&self) -> Result<(), duckiebot::OptionError> {
        self.config.validate()?;
        Self::timeout_of(self.timeout.as_secs_f64())?;
        duckiebot::Opt::StaleSpeed.check(self.stale_speed)?;
        Ok(())
    }
}

/// One message as it reaches the node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// A wheel's cumulative count (the message's `data`) at its stamp.
    Tick {
        /// Which wheel.
        wheel: Wheel,
        /// The header stamp.
        t: Stamp,
        /// The raw count.
        data: i64,
        /// The header's sequence number (a publisher that restarts counts
        /// it from zero again; 0 when not set).
        seq: u32,
    },
    /// An IMU sample.
    Imu {
        /// The header stamp.
        t: Stamp,
        /// Yaw rate, rad/s.
        gyro_z: f64,
        /// Linear acceleration, m/s².
        accel: [f64; 3],
    },
}

/// What the channel carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Msg {
    /// A message and when it arrived.
    Input(Input, Instant),
    /// Flush and stop.
    Shutdown,
}

/// One estimate to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// Stamp: the input message's (a heartbeat's: the last one's plus the
    /// silence since it arrived).
    pub t: Stamp,
    /// The pose in the odometry frame.
    pub pose: Pose2,
    /// Its covariance over (x, y, θ).
    pub covariance: Covariance3,
    /// Forward speed, m/s, and yaw rate, rad/s.
    pub twist: (f64, f64),
    /// The twist's 6×6 covariance (row-major).
    pub twist_covariance: [f64; 36],
    /// Whether this is a heartbeat (no new input: publish no transform).
    pub heartbeat: bool,
    /// Whether it was released by a silence (the end of a run), not by an
    /// input's arrival.
    pub flushed: bool,
    /// When the input whose arrival released this estimate arrived (for
    /// latency).
    pub arrival: Instant,
    /// When this estimate's own encoder message arrived (its age: the
    /// pairing waits for the other wheel's next message).
    pub own_arrival: Instant,
}

/// What the estimator reports beside the estimates, for the node's log.
pub trait Report {
    /// A published estimate.
    fn estimate(&mut self, p: Published);
    /// Something worth a warning (the node rate-limits them by `kind`).
    fn warn(&mut self, kind: &'static str, text: String);
}

/// The last estimate `p` re-published `silence` s after the encoders' last
/// message: stamped that much later, zero twist, the covariance grown by
/// (v Δt)² in x and y and (v Δt / half axle)² in θ, v the settings' stale
/// speed (MODEL.md §13).
fn heartbeat(p: &Published, silence: f64, settings: &Settings) -> Published {
    let covariance = duckiebot::odometry::grow_unseen(
        p.covariance,
        settings.stale_speed * silence,
        settings.config.params.half_axle,
    );
    Published {
        t: p.t.plus_seconds(silence),
        covariance,
        twist: (0.0, 0.0),
        twist_covariance: [0.0; 36],
        heartbeat: true,
        flushed: false,
        ..*p
    }
}
