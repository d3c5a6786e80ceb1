//! The hot paths that `benches/` and `duckiebot bench` both time, so that the
//! two measure the same functions on the same data.

use crate::encoder::Wheel;
use crate::integrate::PoseStep;
use crate::odometry::{EventOdometry, Odometry, PairedOdometry, Pairing};
use crate::params::RobotParams;
use crate::pose::Pose2;

/// `n` paired samples `(t, left, right)` at 30 Hz of a robot weaving at
/// about 0.3 m/s: tick increments vary from sample to sample so that no
/// branch or series term is constant. Counts are `i32`, as the Duckiebot's
/// encoder message carries them.
pub fn paired_samples(n: usize) -> Vec<(f64, i32, i32)> {
    let (mut l, mut r) = (0i32, 0i32);
    (0..n)
        .map(|k| {
            let phase = (k / 90) % 4;
            l += 5 + (k % 3) as i32 + if phase == 1 { 3 } else { 0 };
            r += 5 + (k % 5) as i32 + if phase == 3 { 3 } else { 0 };
            (k as f64 / 30.0, l, r)
        })
        .collect()
}

/// The same motion as separate left/right events, the right wheel 3 ms
/// behind the left.
pub fn event_samples(n: usize) -> Vec<(f64, Wheel, i64)> {
    paired_samples(n.div_ceil(2))
        .into_iter()
        .flat_map(|(t, l, r)| {
            [
                (t, Wheel::Left, l.into()),
                (t + 0.003, Wheel::Right, r.into()),
            ]
        })
        .take(n)
        .collect()
}

/// Paired odometry over `samples`; returns the last pose.
pub fn run_paired(params: &RobotParams, method: PoseStep, samples: &[(f64, i32, i32)]) -> Pose2 {
    let mut odo = PairedOdometry::new(Odometry::new(params, method), params.counter_bits);
    let mut last = Pose2::default();
    let all = samples
        .iter()
        .map(|&(t, l, r)| (t, i64::from(l), i64::from(r)));
    // The workload is valid: no sample is refused.
    let _ = odo.push_all(all, |s| last = s.pose);
    last
}

/// Event odometry over `events`, paired by `pairing`; returns the last pose.
pub fn run_events(
    params: &RobotParams,
    method: PoseStep,
    pairing: Pairing,
    events: &[(f64, Wheel, i64)],
) -> Pose2 {
    let odo = EventOdometry::new(
        Odometry::new(params, method),
        pairing,
        params.counter_bits,
        0.5,
    );
    // The workload is valid: no event is refused.
    odo.estimates(events.iter().copied())
        .filter_map(Result::ok)
        .last()
        .map_or_else(Pose2::default, |s| s.pose)
}

/// Steps a simulator of the default robot `steps` times under a command
/// that changes every 100 steps; returns the final pose.
pub fn step_simulator(model: crate::ModelKind, integrator: crate::Integrator, steps: u64) -> Pose2 {
    let p = RobotParams::db21m();
    let mut sim = crate::Simulator::new(&p, model, integrator, crate::Imperfections::default(), 1)
        .expect("the default robot is valid");
    for k in 0..steps {
        if k % 100 == 0 {
            let u = 0.3 + 0.05 * ((k / 100) % 7) as f64;
            let _ = sim.command(crate::Command::Duty(u, 0.6 - 0.5 * u));
        }
        let _ = sim.step(0.01);
    }
    sim.sample().pose
}

/// `n` default robots with wheel radii spread by ±1 % (a parameter sweep).
pub fn batch_robots(n: usize) -> Vec<crate::BatchRobot> {
    (0..n)
        .map(|i| {
            let f = 1.0 + 0.02 * (i as f64 / n.max(1) as f64 - 0.5);
            let mut params = RobotParams::db21m();
            params.wheel_radius_left *= f;
            crate::BatchRobot {
                params,
                flaws: crate::Imperfections::default(),
            }
        })
        .collect()
}

/// `steps` kinematic Euler steps of 10 ms under a command that changes
/// every second.
pub fn batch_spec(steps: u64) -> crate::BatchSpec {
    let commands = (0..(steps / 100 + 1))
        .map(|k| {
            let u = 0.3 + 0.1 * (k % 5) as f64;
            (k as f64, crate::Command::Duty(u, 0.8 - u))
        })
        .collect();
    crate::BatchSpec {
        model: crate::ModelKind::Kinematic,
        integrator: crate::Integrator::Euler,
        dt: 0.01,
        steps,
        commands,
        seed: 1,
    }
}

/// A 10-minute run for the calibration benchmark: the robot of
/// [`crate::calibration`]'s tests (left wheel 0.5 % large, baseline 2 %
/// wide) weaving under twists that change every 2 s, encoders at 30 Hz per
/// wheel, truth at 100 Hz stamped 0.9 s late. Returns (nominal robot, wheel
/// angles, truth).
pub fn calibration_log() -> (
    RobotParams,
    crate::calibration::WheelAngles,
    crate::truth::Trajectory,
) {
    let mut truth = RobotParams::db21m();
    truth.wheel_radius_left *= 1.005;
    truth.half_axle = 0.051;
    let mut sim = crate::Simulator::new(
        &truth,
        crate::ModelKind::Kinematic,
        crate::Integrator::Euler,
        crate::Imperfections::default(),
        1,
    )
    .expect("valid robot");
    let mut bank = crate::EncoderBank::new(&truth, &crate::EncoderLog::default(), 0.0);
    let mut track = crate::truth::Trajectory {
        theta: Some(Vec::new()),
        ..Default::default()
    };
    let mut events = Vec::new();
    let _ = crate::run(
        &mut sim,
        &mut bank,
        600.0,
        0.01,
        |t, _| {
            let k = (t / 2.0) as u64;
            let w = [0.0, 1.2, -0.8, 2.5, 0.4, -2.0, 0.0][(k % 7) as usize];
            std::ops::ControlFlow::Continue(Some(crate::Command::Twist(crate::Twist2::new(
                if k % 7 == 3 { 0.05 } else { 0.3 },
                w,
            ))))
        },
        |o| {
            match o {
                crate::Output::Truth(x) => {
                    track.t.push(x.t + 0.9);
                    track.x.push(x.pose.x);
                    track.y.push(x.pose.y);
                    if let Some(th) = track.theta.as_mut() {
                        th.push(crate::wrap_angle(x.pose.theta));
                    }
                }
                crate::Output::Encoder(e) => events.push((e.t(), e.wheel, e.count)),
            }
            std::ops::ControlFlow::Continue(())
        },
    );
    let nominal = RobotParams::db21m();
    let angles = crate::calibration::WheelAngles::from_events(&nominal, events)
        .expect("simulated events are valid");
    (nominal, angles, track)
}
