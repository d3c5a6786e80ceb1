//! What the report's page shows, gathered from the passes: the methods
//! drawn, the truth in their frame, the slip stretches.

use crate::analysis::{Analysis, Poses, Speeds, Stream};
use duckiebot::{Explain, Naming, Pose2};
use duckiebot_io::pipeline::GyroSummary;
use duckiebot_io::{OdometrySummary, Stamp, Truth};
use std::path::Path;

/// The pictures by file name, SVG text.
pub type Pictures = Vec<(&'static str, String)>;

/// What the page shows.
pub(crate) struct Page<'a> {
    pub(crate) log: &'a Path,
    pub(crate) params: &'a duckiebot::RobotParams,
    pub(crate) origin: Stamp,
    pub(crate) truth: Option<&'a Truth>,
    pub(crate) wheels: (&'a Poses, &'a OdometrySummary),
    pub(crate) gyro: Option<(&'a Poses, &'a OdometrySummary, &'a GyroSummary)>,
    pub(crate) streams: &'a [Stream],
    pub(crate) speeds: &'a Speeds,
    /// The log's commands as wheel speeds (rad/s), held until the next.
    pub(crate) commands: &'a [(f64, duckiebot::WheelSpeeds)],
    /// The truth's clock less the encoders', s, or why it was not found.
    pub(crate) offset: Option<Result<f64, String>>,
    /// Whether the offset was given rather than found.
    pub(crate) offset_given: bool,
    /// When asked: the calibration and the odometry of its robot, or
    /// why it failed.
    pub(crate) calibration: Option<Result<Calibrated<'a>, String>>,
    /// How the options are spelled (in the page's advice).
    pub(crate) naming: &'a dyn Naming,
    /// The wheel odometry's pose step.
    pub(crate) method: duckiebot::PoseStep,
}

/// A calibration and the odometry of its robot.
pub(crate) type Calibrated<'a> = (
    &'a duckiebot::calibration::Calibration,
    &'a (Poses, OdometrySummary),
);

impl<'a> Page<'a> {
    /// The page of `a`, its options spelled by `naming`.
    pub(crate) fn of(a: &'a Analysis, naming: &'a dyn Naming) -> Self {
        Page {
            log: &a.log,
            params: &a.params,
            origin: a.origin,
            truth: a.truth.as_ref(),
            wheels: (&a.wheels.0, &a.wheels.1),
            gyro: a.gyro.as_ref().map(|(p, s, g)| (p, s, g)),
            streams: &a.streams,
            speeds: &a.speeds,
            commands: &a.commands,
            offset: a
                .offset
                .as_ref()
                .map(|o| o.as_ref().copied().map_err(|e| e.explain(naming))),
            offset_given: a.offset_given,
            calibration: a.calibration.as_ref().map(|c| match c {
                Ok(c) => Ok((c, a.calibrated.as_ref().expect("run with the calibration"))),
                Err(e) => Err(e.explain(naming)),
            }),
            naming,
            method: a.method,
        }
    }

    /// The methods drawn: label and poses.
    pub(crate) fn methods(&self) -> Vec<(&'static str, &Poses)> {
        let mut v = vec![(
            super::super::analysis::wheel_label(self.method),
            self.wheels.0,
        )];
        if let Some(Ok((_, (p, _)))) = &self.calibration {
            v.push(("wheel odometry, calibrated", p));
        }
        if let Some((p, _, _)) = self.gyro {
            v.push(("gyro-aided (ekf)", p));
        }
        v
    }

    /// The truth's pose at `t` in the frame the estimates start in (the
    /// truth's pose at the log's first row), as the summary compares.
    pub(crate) fn truth_at(&self, t: Stamp) -> Option<Pose2> {
        let truth = self.truth?;
        let origin = truth
            .pose_at(self.origin)
            .unwrap_or_else(|| truth.first_pose());
        truth.pose_at(t).map(|p| origin.relative(&p))
    }

    pub(crate) fn secs(&self, t: Stamp) -> f64 {
        t.seconds_since(self.origin)
    }

    /// The slip stretches, s from the log's start.
    pub(crate) fn slips(&self) -> Vec<(f64, f64)> {
        self.gyro.map_or(Vec::new(), |(_, _, g)| {
            g.slips
                .iter()
                .map(|&(a, b, _)| (self.secs(a), self.secs(b).max(self.secs(a) + 0.05)))
                .collect()
        })
    }
}
