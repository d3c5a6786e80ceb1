//! The odometry job without I/O: inputs pushed, estimates polled.

use duckiebot::{Fusion, Opt, Remedy, RobotParams, Wheel};
use duckiebot_io::{
    Estimate, Input, OdometryConfig, OdometryJob, Refused, ResetPolicy, Stamp, Stream, Warning,
};

/// The library's defaults for a DB21M (exact steps, interpolated pairing,
/// no covariance).
fn config() -> OdometryConfig {
    OdometryConfig::default_for(&RobotParams::db21m())
}

fn at(secs: f64) -> Stamp {
    Stamp::from_secs_f64(secs).unwrap()
}

fn paired(t: f64, left: i64, right: i64) -> Input {
    Input::Paired {
        t: at(t),
        left,
        right,
    }
}

fn tick(t: f64, wheel: Wheel, count: i64, seq: Option<u32>) -> Input {
    Input::Ticks {
        t: at(t),
        wheel,
        count,
        seq,
    }
}

fn imu(t: f64, gyro_z: f64) -> Input {
    Input::Imu {
        t: at(t),
        gyro_z,
        accel: None,
    }
}

fn drain(job: &mut OdometryJob) -> Vec<Estimate> {
    std::iter::from_fn(|| job.poll()).collect()
}

/// One revolution of a DB21M's wheel, 135 ticks, is 2πR = 0.199805 m.
const PER_TICK: f64 = 0.199_805 / 135.0;

#[test]
fn an_input_earlier_than_its_streams_last_is_refused_and_the_job_goes_on() {
    let mut job = OdometryJob::new(config(), None);
    job.push(paired(0.0, 0, 0)).unwrap();
    job.push(paired(1.0, 135, 135)).unwrap();
    assert_eq!(
        job.push(paired(0.5, 200, 200)),
        Err(Refused::Backwards {
            stream: Stream::Encoders,
            t: at(0.5),
            previous: at(1.0)
        })
    );
    job.push(paired(2.0, 270, 270)).unwrap();
    let summary = job.finish().unwrap();
    let out = drain(&mut job);
    assert_eq!((summary.estimates, out.len()), (3, 3));
    let (pose, _) = out[2].pose();
    assert!((pose.x - 2.0 * 0.199_805).abs() < 1e-6, "{pose:?}");
    assert_eq!(out[2].t(), at(2.0));
    // After the end, nothing more is taken.
    assert_eq!(job.push(paired(3.0, 300, 300)), Err(Refused::Ended));
}

#[test]
fn a_paired_row_among_event_rows_is_refused() {
    let mut job = OdometryJob::new(config(), None);
    job.push(tick(0.0, Wheel::Left, 0, None)).unwrap();
    assert_eq!(
        job.push(paired(0.1, 1, 1)),
        Err(Refused::Mixed { paired: true })
    );
}

/// Ticks of both wheels at 20 Hz, 5 per step; at step 10 both counters
/// read from 0 again (their counts were 100 000 on): under `Rebase` that
/// step is no motion, said once per wheel; under `Refuse` it is an error
/// naming the wheel speed to raise.
fn reset_ticks() -> Vec<Input> {
    let mut out = Vec::new();
    for k in 0..=20i64 {
        let count = if k < 10 {
            100_000 + 5 * k
        } else {
            5 * (k - 10)
        };
        let t = k as f64 * 0.05;
        out.push(tick(t, Wheel::Left, count, None));
        out.push(tick(t + 0.001, Wheel::Right, count, None));
    }
    out
}

#[test]
fn a_counter_reset_under_rebase_is_no_motion_and_said_once_per_wheel() {
    let mut job = OdometryJob::new(config(), None).with_resets(ResetPolicy::Rebase);
    let mut out = Vec::new();
    for input in reset_ticks() {
        job.push(input).unwrap();
        out.extend(drain(&mut job));
    }
    job.finish().unwrap();
    out.extend(drain(&mut job));
    let warned: Vec<Warning> = std::iter::from_fn(|| job.poll_warning()).collect();
    // From 100 045 to 0: a jump of −100 045 ticks in 50 ms.
    assert_eq!(
        warned,
        [Wheel::Left, Wheel::Right].map(|wheel| Warning::CounterReset {
            wheel,
            delta: -100_045,
            t: at(if wheel == Wheel::Left { 0.5 } else { 0.501 }),
            restarted: false,
        })
    );
    // 9 steps before the reset and 10 after, 5 ticks each: 95 ticks ahead.
    assert_eq!(out.len(), 42);
    let (pose, _) = out.last().unwrap().pose();
    assert!((pose.x - 95.0 * PER_TICK).abs() < 1e-6, "{pose:?}");
    // (Sideways: the interpolated pairing's sub-tick turns around the
    // reset, 0.2 mm.)
    assert!(pose.y.abs() < 1e-3 && pose.theta.abs() < 1e-9, "{pose:?}");
    for w in out.windows(2) {
        let (a, b) = (w[0].pose().0, w[1].pose().0);
        assert!(a.distance(&b) < 6.0 * PER_TICK, "a jump at {}", w[1].t());
    }
}

#[test]
fn a_counter_reset_of_a_file_is_refused_naming_the_speed_to_raise() {
    let mut job = OdometryJob::new(config(), None);
    let e = reset_ticks()
        .into_iter()
        .find_map(|input| job.push(input).err())
        .unwrap();
    assert!(
        matches!(
            e,
            Refused::Model {
                error: duckiebot::OdometryError::ImplausibleSpeed {
                    wheel: Wheel::Left,
                    ..
                },
                paired: false
            }
        ),
        "{e:?}"
    );
    assert_eq!(e.field(), Some("ticks"));
    assert_eq!(e.remedies(), &[Remedy::Raise(Opt::MaxWheelSpeed)]);
}

#[test]
fn a_sequence_number_back_to_zero_is_a_publisher_restart() {
    let mut job = OdometryJob::new(config(), None).with_resets(ResetPolicy::Rebase);
    for k in 0..10u32 {
        let t = f64::from(k) * 0.05;
        // Its sequence restarts at step 6; the counts go on as ever.
        let seq = if k < 6 { 100 + k } else { k - 6 };
        job.push(tick(t, Wheel::Left, i64::from(k) * 5, Some(seq)))
            .unwrap();
        job.push(tick(
            t + 0.001,
            Wheel::Right,
            i64::from(k) * 5,
            Some(100 + k),
        ))
        .unwrap();
    }
    let warned: Vec<Warning> = std::iter::from_fn(|| job.poll_warning()).collect();
    assert_eq!(
        warned,
        [Warning::CounterReset {
            wheel: Wheel::Left,
            delta: 5,
            t: at(0.3),
            restarted: true
        }]
    );
}

/// A turn in place at 1 rad/s from 2 s to 5 s as wheel events at 30 Hz
/// from 1 s, and an IMU at 100 Hz reading it with a bias of 0.02 rad/s
/// from 0.5 s to 6 s (before the encoders' first and after their last).
fn turn() -> (Vec<Input>, Vec<Input>) {
    let p = RobotParams::db21m();
    let per_s = p.half_axle / p.wheel_radius_left * 135.0 / std::f64::consts::TAU;
    let mut ticks = Vec::new();
    for k in 30..=150 {
        let t = k as f64 / 30.0;
        let n = (per_s * (t - 2.0).clamp(0.0, 3.0)).floor() as i64;
        ticks.push(tick(t, Wheel::Left, -n, None));
        ticks.push(tick(t + 0.002, Wheel::Right, n, None));
    }
    let gyro = (50..=600)
        .map(|k| {
            let t = k as f64 / 100.0;
            let rate = if t > 2.0 && t <= 5.0 { 1.0 } else { 0.0 };
            imu(t, rate + 0.02)
        })
        .collect();
    (ticks, gyro)
}

/// Everything `job` gives for `inputs` pushed in that order.
fn run_all(inputs: impl IntoIterator<Item = Input>) -> (Vec<Estimate>, duckiebot_io::JobSummary) {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    let mut out = Vec::new();
    for input in inputs {
        job.push(input).unwrap();
        out.extend(drain(&mut job));
    }
    let summary = job.finish().unwrap();
    out.extend(drain(&mut job));
    (out, summary)
}

#[test]
fn the_job_merges_the_imu_by_stamp_whatever_order_the_streams_come_in() {
    let (ticks, gyro) = turn();
    // Fed as a file driver feeds it: the stream the job wants.
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    let (mut e, mut g) = (ticks.iter().copied(), gyro.iter().copied());
    let mut wanted = Vec::new();
    while let Some(stream) = job.wants() {
        match stream {
            Stream::Encoders => match e.next() {
                Some(i) => job.push(i).unwrap(),
                None => job.end(Stream::Encoders).unwrap(),
            },
            Stream::Imu => match g.next() {
                Some(i) => job.push(i).unwrap(),
                None => job.end(Stream::Imu).unwrap(),
            },
        }
        wanted.extend(drain(&mut job));
    }
    let summary = job.finish().unwrap();
    wanted.extend(drain(&mut job));
    assert_eq!(wanted.len(), ticks.len());
    let (pose, _) = wanted.last().unwrap().pose();
    assert!((pose.theta - 3.0).abs() < 0.01, "{pose:?}");
    let gyro_part = summary.gyro.unwrap();
    assert_eq!(gyro_part.imu_samples, 551);
    assert!(
        (gyro_part.bias.0 - 0.02).abs() < 1e-3,
        "{:?}",
        gyro_part.bias
    );
    // 50 samples before the encoders' first (0.5 … 0.99 s), said; and
    // 100 after their last (5.01 … 6 s).
    assert!(
        gyro_part.warnings.contains(&Warning::ImuBefore {
            samples: 50,
            origin: at(1.0)
        }),
        "{:?}",
        gyro_part.warnings
    );
    assert!(
        gyro_part.warnings.contains(&Warning::ImuAfter {
            samples: 100,
            end: at(5.002)
        }),
        "{:?}",
        gyro_part.warnings
    );
    // The IMU all at once before the ticks, or after them: the same
    // estimates to the bit.
    for inputs in [
        gyro.iter().chain(&ticks).copied().collect::<Vec<_>>(),
        ticks.iter().chain(&gyro).copied().collect(),
    ] {
        let (out, _) = run_all(inputs);
        assert_eq!(out, wanted);
    }
}

#[test]
fn wants_asks_for_the_stream_the_merge_waits_on() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    assert_eq!(job.wants(), Some(Stream::Encoders));
    job.push(tick(1.0, Wheel::Left, 0, None)).unwrap();
    // The tick waits until the IMU has passed it.
    assert_eq!(job.wants(), Some(Stream::Imu));
    job.push(imu(0.99, 0.0)).unwrap();
    assert_eq!(job.wants(), Some(Stream::Imu));
    job.push(imu(1.01, 0.0)).unwrap();
    assert_eq!(job.wants(), Some(Stream::Encoders));
    job.end(Stream::Encoders).unwrap();
    // (The IMU's samples after the encoders' end are counted.)
    assert_eq!(job.wants(), Some(Stream::Imu));
    job.end(Stream::Imu).unwrap();
    assert_eq!(job.wants(), None);
    // A wheels-only job never asks for the IMU.
    let mut job = OdometryJob::new(config(), None);
    job.push(tick(1.0, Wheel::Left, 0, None)).unwrap();
    assert_eq!(job.wants(), Some(Stream::Encoders));
}

#[test]
fn an_imu_on_another_clock_is_refused_and_leaves_the_job_as_it_was() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    job.push(tick(100.0, Wheel::Left, 0, None)).unwrap();
    let e = job.push(imu(5000.0, 0.0)).unwrap_err();
    assert_eq!(
        e,
        Refused::ImuApart {
            t: at(5000.0),
            encoders: at(100.0),
            apart: 4900.0
        }
    );
    assert_eq!(e.stream(), Stream::Imu);
    // The IMU left out, the wheels go on.
    job.end(Stream::Imu).unwrap();
    job.push(tick(100.001, Wheel::Right, 0, None)).unwrap();
    job.push(tick(100.1, Wheel::Left, 10, None)).unwrap();
    job.push(tick(100.101, Wheel::Right, 10, None)).unwrap();
    let summary = job.finish().unwrap();
    assert_eq!(summary.estimates, 4);
    let out = drain(&mut job);
    let (pose, _) = out.last().unwrap().pose();
    assert!((pose.x - 10.0 * PER_TICK).abs() < 1e-6, "{pose:?}");
}

#[test]
fn an_imu_sample_no_gyro_could_give_is_refused() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    job.push(tick(0.0, Wheel::Left, 0, None)).unwrap();
    for bad in [f64::NAN, 1e308] {
        let e = job.push(imu(0.01, bad)).unwrap_err();
        assert!(matches!(e, Refused::Imu(_)), "{e:?}");
    }
    // (Refused, the sample left no trace: a good one of that stamp is
    // taken.)
    job.push(imu(0.01, 0.1)).unwrap();
}

#[test]
fn a_run_without_encoder_inputs_or_with_one_wheel_is_refused_at_the_end() {
    let mut job = OdometryJob::new(config(), None);
    assert_eq!(job.finish().unwrap_err(), Refused::Empty);
    let mut job = OdometryJob::new(config(), None);
    for k in 0..5 {
        job.push(tick(f64::from(k) * 0.1, Wheel::Left, k.into(), None))
            .unwrap();
    }
    let e = job.finish().unwrap_err();
    assert_eq!(
        e,
        Refused::OneWheel {
            missing: Wheel::Right
        }
    );
    assert!(!e.at_input());
}

#[test]
fn a_row_refused_by_the_model_leaves_the_job_as_it_was() {
    let mut job = OdometryJob::new(config(), None);
    job.push(paired(0.0, 0, 0)).unwrap();
    job.push(paired(1.0, 135, 135)).unwrap();
    // 10⁶ ticks in a second: faster than a wheel turns.
    let e = job.push(paired(2.0, 1_000_000, 135)).unwrap_err();
    assert!(matches!(e, Refused::Model { paired: true, .. }), "{e:?}");
    assert_eq!(e.field(), Some("left"));
    // Not taken: a row between the last taken and the refused one is.
    job.push(paired(1.5, 200, 200)).unwrap();
    job.finish().unwrap();
    let out = drain(&mut job);
    assert_eq!(out.len(), 3);
    let (pose, _) = out[2].pose();
    assert!((pose.x - 200.0 * PER_TICK).abs() < 1e-6, "{pose:?}");
}

#[test]
fn the_first_rows_refusal_names_its_wheel() {
    let mut job = OdometryJob::new(config(), None);
    let e = job.push(paired(0.0, 1 << 40, 0)).unwrap_err();
    assert_eq!(e.field(), Some("left"), "{e:?}");
    // (Refused, the row set no origin: the next is the first.)
    job.push(paired(5.0, 0, 0)).unwrap();
    assert_eq!(job.origin(), Some(at(5.0)));
}

#[test]
fn a_run_finishes_once() {
    let (ticks, gyro) = turn();
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    for input in gyro.iter().chain(&ticks) {
        job.push(*input).unwrap();
    }
    let summary = job.finish().unwrap();
    assert_eq!(job.finish().unwrap_err(), Refused::Ended);
    let warnings = summary.gyro.unwrap().warnings;
    assert_eq!(
        warnings
            .iter()
            .filter(|w| matches!(w, Warning::ImuAfter { .. }))
            .count(),
        1,
        "{warnings:?}"
    );
}

#[test]
fn without_encoder_inputs_the_imu_is_not_asked_for() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    job.end(Stream::Encoders).unwrap();
    assert_eq!(job.wants(), None);
    assert_eq!(job.finish().unwrap_err(), Refused::Empty);
}

#[test]
fn a_one_wheel_event_log_is_refused_gyro_aided_too() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    for k in 0..20 {
        let t = f64::from(k) * 0.05;
        job.push(tick(t, Wheel::Left, k.into(), None)).unwrap();
        job.push(imu(t + 0.01, 0.0)).unwrap();
    }
    assert_eq!(
        job.finish().unwrap_err(),
        Refused::OneWheel {
            missing: Wheel::Right
        }
    );
}

#[test]
fn an_imu_pushed_first_on_another_clock_and_ended_leaves_the_wheels_to_run() {
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    job.push(imu(100.0, 0.5)).unwrap();
    let e = job.push(tick(0.0, Wheel::Left, 0, None)).unwrap_err();
    assert!(matches!(e, Refused::ImuApart { .. }), "{e:?}");
    job.end(Stream::Imu).unwrap();
    job.push(tick(0.0, Wheel::Left, 0, None)).unwrap();
    job.push(tick(0.001, Wheel::Right, 0, None)).unwrap();
    job.push(tick(0.1, Wheel::Left, 10, None)).unwrap();
    job.push(tick(0.101, Wheel::Right, 10, None)).unwrap();
    let summary = job.finish().unwrap();
    assert_eq!(summary.estimates, 4);
    // (The sample of the other clock was never used.)
    let out = drain(&mut job);
    let (pose, _) = out.last().unwrap().pose();
    assert!((pose.x - 10.0 * PER_TICK).abs() < 1e-6, "{pose:?}");
    assert!(pose.theta.abs() < 1e-9, "{pose:?}");
}

#[test]
fn a_wheel_that_barely_reports_is_refused_with_the_counts() {
    let run = |right_every: u32| {
        let mut job = OdometryJob::new(config(), None);
        for k in 0..1000u32 {
            let t = f64::from(k) * 0.033;
            job.push(tick(t, Wheel::Left, (4 * k).into(), None))
                .unwrap();
            if k % right_every == 0 {
                job.push(tick(t + 0.003, Wheel::Right, (4 * k).into(), None))
                    .unwrap();
            }
        }
        job.finish()
    };
    // One right message for a thousand left ones: a heading of the left
    // wheel's travel alone (−14 800 rad from 10⁶ of them), refused.
    let e = run(1000).unwrap_err();
    assert_eq!(
        e,
        Refused::BarelyOneWheel {
            left: 1000,
            right: 1
        }
    );
    assert!(
        e.to_string()
            .starts_with("the right wheel barely reports (1 messages to the left wheel's 1000)"),
        "{e}"
    );
    assert_eq!(
        run(200).unwrap_err(),
        Refused::BarelyOneWheel {
            left: 1000,
            right: 5
        }
    );
    // One in ten (a slower publisher): used.
    assert_eq!(run(10).unwrap().estimates, 1100);
}

/// A gyro upside down is said live, once, as soon as the wheels have
/// turned a radian (the turn starts at 2 s at 1 rad/s: about 3 s), long
/// before the stream ends; the run is refused at its end.
#[test]
fn a_gyro_that_disagrees_with_the_wheels_is_said_live_once() {
    let (ticks, gyro) = turn();
    let flipped = gyro.into_iter().map(|g| match g {
        Input::Imu { t, gyro_z, accel } => Input::Imu {
            t,
            gyro_z: -gyro_z,
            accel,
        },
        other => other,
    });
    let mut inputs: Vec<Input> = ticks.into_iter().chain(flipped).collect();
    inputs.sort_by_key(|i| i.t());
    let mut job = OdometryJob::new(config(), Some(Fusion::Ekf));
    let mut said = Vec::new();
    for input in inputs {
        let t = input.t();
        job.push(input).unwrap();
        drain(&mut job);
        while let Some(w) = job.poll_warning() {
            said.push((t, w));
        }
    }
    let disagreements: Vec<_> = said
        .iter()
        .filter(|(_, w)| matches!(w, Warning::GyroDisagrees { .. }))
        .collect();
    assert_eq!(disagreements.len(), 1, "{said:?}");
    let (t, w) = disagreements[0];
    let Warning::GyroDisagrees { ratio, .. } = w else {
        unreachable!()
    };
    assert!((ratio + 1.0).abs() < 0.1, "ratio {ratio}");
    let secs = t.as_secs_f64();
    assert!((3.0..3.5).contains(&secs), "said at {secs} s");
    assert!(w.to_string().contains("mounted upside down"), "{w}");
    assert!(matches!(job.finish(), Err(Refused::Gyro { .. })));
}
