//! What the report's page shows, gathered from the passes: the methods
//! drawn, the truth in their frame, the slip stretches.

use super::stream::Stream;
use super::thin::{Poses, Speeds};
use duckiebot::Pose2;
use duckiebot_io::pipeline::GyroSummary;
use duckiebot_io::{OdometrySummary, Stamp, Truth};
use std::path::Path;

/// The pictures by file name, SVG text.
pub(super) type Pictures = Vec<(&'static str, String)>;

/// What the page shows.
pub(super) struct Page<'a> {
    pub(super) log: &'a Path,
    pub(super) params: &'a duckiebot::RobotParams,
    pub(super) origin: Stamp,
    pub(super) truth: Option<&'a Truth>,
    pub(super) wheels: (&'a Poses, &'a OdometrySummary),
    pub(super) gyro: Option<(&'a Poses, &'a OdometrySummary, &'a GyroSummary)>,
    pub(super) streams: &'a [Stream],
    pub(super) speeds: &'a Speeds,
    /// The log's commands as wheel speeds (rad/s), held until the next.
    pub(super) commands: &'a [(f64, duckiebot::WheelSpeeds)],
    /// The truth's clock less the encoders', s, or why it was not found.
    pub(super) offset: Option<Result<f64, String>>,
    /// Whether the offset was given (--time-offset) rather than found.
    pub(super) offset_given: bool,
    /// With --calibrate: the calibration and the odometry of its robot, or
    /// why it failed.
    pub(super) calibration: Option<Result<Calibrated<'a>, &'a str>>,
}

/// A calibration and the odometry of its robot.
pub(super) type Calibrated<'a> = (
    &'a duckiebot::calibration::Calibration,
    &'a (Poses, OdometrySummary),
);

impl Page<'_> {
    /// The methods drawn: label and poses.
    pub(super) fn methods(&self) -> Vec<(&'static str, &Poses)> {
        let mut v = vec![("wheel odometry (exact)", self.wheels.0)];
        if let Some(Ok((_, (p, _)))) = self.calibration {
            v.push(("wheel odometry, calibrated", p));
        }
        if let Some((p, _, _)) = self.gyro {
            v.push(("gyro-aided (ekf)", p));
        }
        v
    }

    /// The truth's pose at `t` in the frame the estimates start in (the
    /// truth's pose at the log's first row), as the summary compares.
    pub(super) fn truth_at(&self, t: Stamp) -> Option<Pose2> {
        let truth = self.truth?;
        let origin = truth
            .pose_at(self.origin)
            .unwrap_or_else(|| truth.first_pose());
        truth.pose_at(t).map(|p| origin.relative(&p))
    }

    pub(super) fn secs(&self, t: Stamp) -> f64 {
        t.seconds_since(self.origin)
    }

    /// The slip stretches, s from the log's start.
    pub(super) fn slips(&self) -> Vec<(f64, f64)> {
        self.gyro.map_or(Vec::new(), |(_, _, g)| {
            g.slips
                .iter()
                .map(|&(a, b, _)| (self.secs(a), self.secs(b).max(self.secs(a) + 0.05)))
                .collect()
        })
    }
}
