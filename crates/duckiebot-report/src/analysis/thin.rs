//! The thinned lines of the report: a line thinned as it streams, and each
//! method's estimates collected (as a [`PoseSink`]) into one.

use duckiebot::{FusedSample, OdometrySample, Pose2};
use duckiebot_io::Stamp;
use duckiebot_io::pipeline::PoseSink;

/// The most points a line keeps; beyond, every other is dropped (and the
/// stride doubled) as more come.
pub const MAX_POINTS: usize = 4000;

/// A line thinned as it streams (see [`MAX_POINTS`]).
#[derive(Debug, Clone, Default)]
pub struct Thin<T> {
    /// The points kept.
    pub points: Vec<T>,
    stride: usize,
    seen: usize,
}

impl<T> Thin<T> {
    /// One more point (kept or not by the stride).
    pub fn push(&mut self, p: T) {
        let stride = self.stride.max(1);
        if self.seen.is_multiple_of(stride) {
            self.points.push(p);
            if self.points.len() >= 2 * MAX_POINTS {
                let mut k = 0;
                self.points.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride = stride * 2;
            }
        }
        self.seen += 1;
    }
}

/// The estimates of one method, thinned: (stamp, pose, covariance, slip).
#[derive(Debug, Clone, Default)]
pub struct Poses {
    /// (stamp, pose, covariance, in slip).
    pub rows: Thin<(Stamp, Pose2, Option<duckiebot::Covariance3>, bool)>,
}

impl PoseSink for Poses {
    fn pose(
        &mut self,
        t: Stamp,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> std::io::Result<()> {
        self.rows.push((t, s.pose, covariance, false));
        Ok(())
    }

    fn fused(&mut self, t: Stamp, s: &FusedSample) -> std::io::Result<()> {
        self.rows.push((t, s.pose, Some(s.covariance), s.slip));
        Ok(())
    }
}

/// Wheel speeds (rad/s) over time, per wheel, thinned.
pub type Speeds = [Thin<(f64, f64)>; 2];
