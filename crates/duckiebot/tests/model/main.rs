//! The model crate's one integration-test binary.

mod encoder;
mod integrate;
mod kinematics;
mod odometry;
mod params;

use duckiebot::*;

/// Runs an event log through [`EventOdometry`] and returns every estimate.
pub fn run_events(
    params: &RobotParams,
    method: PoseStep,
    pairing: Pairing,
    events: &[EncoderEvent],
) -> Vec<OdometrySample> {
    let mut odo = EventOdometry::new(
        Odometry::new(params, method),
        pairing,
        params.counter_bits,
        0.5,
    );
    let mut out = Vec::with_capacity(events.len());
    for e in events {
        odo.push(e.t(), e.wheel, e.count).unwrap();
        while let Some(s) = odo.pop_ready() {
            out.push(s);
        }
    }
    odo.finish();
    while let Some(s) = odo.pop_ready() {
        out.push(s);
    }
    out
}

/// (RMS, max) position error of estimates against a path's truth, m.
pub fn errors(path: &Path, samples: &[OdometrySample]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for s in samples {
        let d = s.pose.distance(&path.pose_at(s.t));
        sum += d * d;
        max = max.max(d);
    }
    ((sum / samples.len() as f64).sqrt(), max)
}
