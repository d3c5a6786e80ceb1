//! The report's pictures: trajectory (with the gyro-aided 2σ ellipses),
//! heading, errors against the truth, wheel speeds and message timing.

use super::page::{Page, Pictures};
use crate::analysis::{MAX_POINTS, Thin};
use crate::plot::{Rings, Series, Shade, ellipse, time_plot, trajectories_with};
use duckiebot_io::Truth;

impl Page<'_> {
    /// The truth's heading over time on the estimates' frame (s, rad),
    /// unwrapped: its own, or with positions only the direction of its
    /// path over ±50 ms where it moves 3 cm/s or more.
    fn truth_heading(&self, truth: &Truth) -> Vec<(f64, f64)> {
        let stamps = truth.stamps();
        let step = (stamps.len() / MAX_POINTS).max(1);
        let mut out = Vec::new();
        let mut last: Option<f64> = None;
        for &t in stamps.iter().step_by(step) {
            let theta = if truth.has_heading() {
                self.truth_at(t).map(|q| q.theta)
            } else {
                let (a, b) = (
                    self.truth_at(t.plus_seconds(-0.05)),
                    self.truth_at(t.plus_seconds(0.05)),
                );
                a.zip(b)
                    .filter(|(a, b)| a.distance(b) >= 0.03 * 0.1)
                    .map(|(a, b)| (b.y - a.y).atan2(b.x - a.x))
            };
            let Some(theta) = theta else { continue };
            let theta = match last {
                Some(l) => l + duckiebot::wrap_angle(theta - l),
                None => theta,
            };
            last = Some(theta);
            out.push((self.secs(t), theta));
        }
        out
    }

    /// The pictures, by file name.
    pub(crate) fn pictures(&self) -> Result<Pictures, String> {
        let mut pictures = Vec::new();
        let methods = self.methods();
        let slips = self.slips();
        let shade = || {
            Some(Shade {
                label: "slip (gyro ≠ wheels)",
                spans: &slips,
            })
        };
        // Trajectory.
        let mut paths = Vec::new();
        if let Some(truth) = self.truth {
            let mut thin = Thin::default();
            for (k, t) in truth.stamps().iter().enumerate() {
                if k % (truth.len() / MAX_POINTS).max(1) == 0
                    && let Some(p) = self.truth_at(*t)
                {
                    thin.push((p.x, p.y));
                }
            }
            paths.push(Series::truth("truth", thin.points));
        }
        for (k, (label, poses)) in methods.iter().enumerate() {
            paths.push(Series::nth(
                k,
                label,
                poses.rows.points.iter().map(|r| (r.1.x, r.1.y)).collect(),
            ));
        }
        // 2σ ellipses of the gyro-aided estimate's position, a dozen along
        // it; without one, of the wheels' when they carry a covariance
        // (--covariance).
        let with_covariance =
            |poses: &crate::analysis::Poses| poses.rows.points.iter().any(|r| r.2.is_some());
        let ringed = match self.gyro {
            Some((poses, _, _)) => Some((poses, "2σ ellipses (gyro-aided)", 1)),
            None if with_covariance(self.wheels.0) => {
                Some((self.wheels.0, "2σ ellipses (wheel odometry)", 0))
            }
            None => None,
        };
        let rings = ringed.map(|(poses, label, k)| {
            let rows = &poses.rows.points;
            let step = (rows.len() / 12).max(1);
            Rings {
                label,
                color: crate::plot::PALETTE[k],
                rings: rows
                    .iter()
                    .step_by(step)
                    .filter_map(|r| r.2.map(|c| (r.1, c)))
                    .map(|(p, c)| {
                        let xy = [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]];
                        ellipse(p.x, p.y, xy, 2.0)
                    })
                    .collect(),
            }
        });
        pictures.push((
            "trajectory.svg",
            trajectories_with(
                &format!("{}: trajectory", self.log.display()),
                &paths,
                rings,
            )?,
        ));
        // Heading over time: the truth's own, or where it has positions
        // only the direction its path takes (where it moves), unwrapped.
        let mut heading = Vec::new();
        if let Some(truth) = self.truth {
            heading.push(Series::truth(
                if truth.has_heading() {
                    "truth"
                } else {
                    "truth (its path's direction)"
                },
                self.truth_heading(truth),
            ));
        }
        for (k, (label, poses)) in methods.iter().enumerate() {
            heading.push(Series::nth(
                k,
                label,
                poses
                    .rows
                    .points
                    .iter()
                    .map(|r| (self.secs(r.0), r.1.theta))
                    .collect(),
            ));
        }
        pictures.push((
            "heading.svg",
            time_plot("heading", "θ (rad)", &heading, shade(), false)?,
        ));
        // Errors against the truth.
        if self.truth.is_some() {
            let mut position = Vec::new();
            let mut theta = Vec::new();
            let has_heading = self.truth.is_some_and(Truth::has_heading);
            for (k, (label, poses)) in methods.iter().enumerate() {
                let mut p = Vec::new();
                let mut h = Vec::new();
                for r in &poses.rows.points {
                    if let Some(q) = self.truth_at(r.0) {
                        p.push((self.secs(r.0), 1e3 * r.1.distance(&q)));
                        h.push((self.secs(r.0), duckiebot::wrap_angle(r.1.theta - q.theta)));
                    }
                }
                position.push(Series::nth(k, label, p));
                theta.push(Series::nth(k, label, h));
            }
            pictures.push((
                "error.svg",
                time_plot(
                    "position error against the truth",
                    "error (mm)",
                    &position,
                    shade(),
                    true,
                )?,
            ));
            if has_heading {
                pictures.push((
                    "heading_error.svg",
                    time_plot(
                        "heading error against the truth",
                        "error (rad)",
                        &theta,
                        shade(),
                        false,
                    )?,
                ));
            }
        }
        // Wheel speeds.
        let mut wheels = vec![
            Series::nth(0, "left wheel", self.speeds[0].points.clone()),
            Series::nth(1, "right wheel", self.speeds[1].points.clone()),
        ];
        if !self.commands.is_empty() {
            // Held until the next: a step line.
            let steps = |f: fn(&duckiebot::WheelSpeeds) -> f64| {
                let mut v = Vec::with_capacity(2 * self.commands.len());
                for pair in self.commands.windows(2) {
                    let ((t0, w0), (t1, _)) = (pair[0], pair[1]);
                    v.extend([(t0, f(&w0)), (t1, f(&w0))]);
                }
                if let Some(&(t, w)) = self.commands.last() {
                    v.push((t, f(&w)));
                }
                v
            };
            wheels.push(Series::nth(2, "left command", steps(|w| w.left)));
            wheels.push(Series::nth(3, "right command", steps(|w| w.right)));
        }
        pictures.push((
            "wheels.svg",
            time_plot(
                "wheel speeds from the ticks",
                "φ̇ (rad/s)",
                &wheels,
                shade(),
                false,
            )?,
        ));
        // Timing.
        let rates: Vec<Series<'_>> = self
            .streams
            .iter()
            .enumerate()
            .map(|(k, s)| s.series(k))
            .collect();
        pictures.push((
            "timing.svg",
            time_plot(
                "messages per second, each stream",
                "rate (1/s)",
                &rates,
                shade(),
                true,
            )?,
        ));
        Ok(pictures)
    }
}
