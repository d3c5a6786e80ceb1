use approx::assert_abs_diff_eq;
use duckiebot::*;
use proptest::prelude::*;

#[test]
fn covariance_matches_the_straight_line_closed_form() {
    // MODEL.md §5: σ_x² = (k_r+k_l)D/4, σ_θ² = (k_r+k_l)D/b², σ_y² = (k_r+k_l)D³/(3b²).
    let p = RobotParams::db21m();
    let (kr, kl) = (1e-4, 3e-4);
    let mut o = Odometry::new(&p, PoseStep::Exact).with_noise(WheelNoise {
        k_right: kr,
        k_left: kl,
    });
    let (n, d) = (20_000, 2.0);
    for _ in 0..n {
        o.step_travel(d / n as f64, d / n as f64);
    }
    let c = o.covariance().unwrap();
    let b = p.baseline();
    assert_abs_diff_eq!(c[(0, 0)], (kr + kl) * d / 4.0, epsilon = 1e-9);
    assert_abs_diff_eq!(c[(2, 2)], (kr + kl) * d / (b * b), epsilon = 1e-9);
    assert!(
        (c[(1, 1)] - (kr + kl) * d.powi(3) / (3.0 * b * b)).abs() < 1e-9,
        "{}",
        c[(1, 1)]
    );
    // The cross terms of the same sums: x correlates with θ and y only
    // through k_r ≠ k_l.
    assert_abs_diff_eq!(c[(0, 2)], (kr - kl) * d / (2.0 * b), epsilon = 1e-9);
    assert_abs_diff_eq!(c[(0, 1)], (kr - kl) * d * d / (4.0 * b), epsilon = 1e-9);
    assert_abs_diff_eq!(c[(1, 2)], (kr + kl) * d * d / (2.0 * b * b), epsilon = 1e-9);
}

#[test]
fn paired_odometry_refuses_bad_time_and_changes_nothing() {
    let p = RobotParams::db21m();
    let mut o = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 32);
    o.push(1.0, 0, 0).unwrap();
    o.push(2.0, 10, 10).unwrap();
    let before = o.odometry().pose();
    assert_eq!(
        o.push(1.5, 20, 20),
        Err(OdometryError::TimeWentBackwards {
            t: 1.5,
            previous: 2.0
        })
    );
    assert!(matches!(
        o.push(f64::NAN, 20, 20),
        Err(OdometryError::NonFiniteTime { .. })
    ));
    assert_eq!(o.odometry().pose(), before);
    // Equal timestamps are fine.
    let s = o.push(2.0, 20, 20).unwrap();
    assert_abs_diff_eq!(s.pose.x, 20.0 * p.metres_per_tick().0, epsilon = 1e-12);
}

#[test]
fn paired_odometry_unwraps_counters() {
    let p = RobotParams::db21m();
    let mut wrapped = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 16);
    let mut plain = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 64);
    for k in 0..2000i64 {
        let (l, r) = (32000 + 3 * k, 32000 + 4 * k);
        let a = wrapped
            .push(k as f64, wrap_count(l, 16), wrap_count(r, 16))
            .unwrap();
        let b = plain.push(k as f64, l, r).unwrap();
        assert_eq!(a.pose, b.pose);
    }
}

/// On the Duckiebot's separate encoder streams, pairing by interpolation
/// is far closer to the truth than holding the other wheel's last count,
/// which is off by centimetres.
#[test]
fn interpolation_beats_holding_the_other_wheel() {
    let p = RobotParams::db21m();
    for name in PATH_NAMES {
        let path = Path::builtin(&p, name).unwrap();
        let events = encoder_events(&p, &path, &EncoderLog::default());
        let interp = dead_reckon(&p, PoseStep::Exact, Pairing::Interpolate, &events).unwrap();
        let hold = dead_reckon(&p, PoseStep::Exact, Pairing::Hold, &events).unwrap();
        assert_eq!(interp.len(), events.len());
        assert_eq!(hold.len(), events.len());
        let duckiebot::truth::ErrorSummary {
            rms_error: rms_i,
            max_error: max_i,
            ..
        } = track_error(&path, &interp);
        let duckiebot::truth::ErrorSummary {
            rms_error: rms_h,
            max_error: max_h,
            ..
        } = track_error(&path, &hold);
        // Tick quantisation alone: 1.48 mm per tick.
        assert!(max_i < 3e-3, "{name}: interpolation max error {max_i}");
        assert!(max_h > 2e-2, "{name}: hold max error {max_h}");
        assert!(rms_h > 10.0 * rms_i, "{name}: {rms_h} vs {rms_i}");
    }
}

#[test]
fn wrapped_event_counters_give_the_same_poses() {
    let p = RobotParams::db21m();
    let path = Path::builtin(&p, "figure-eight").unwrap();
    let plain = encoder_events(&p, &path, &EncoderLog::default());
    let wrapping = EncoderLog {
        counter_bits: 16,
        initial_count: [32_000, -32_700],
        ..EncoderLog::default()
    };
    let wrapped = encoder_events(&p, &path, &wrapping);
    assert!(wrapped.iter().any(|e| e.count < -30_000) && wrapped.iter().any(|e| e.count > 30_000));
    let p16 = RobotParams {
        counter_bits: 16,
        ..p.clone()
    };
    let a = dead_reckon(&p, PoseStep::Exact, Pairing::Interpolate, &plain).unwrap();
    let b = dead_reckon(&p16, PoseStep::Exact, Pairing::Interpolate, &wrapped).unwrap();
    assert_eq!(a.len(), b.len());
    for (a, b) in a.iter().zip(&b) {
        assert!(a.pose.distance(&b.pose) < 1e-12);
    }
}

/// The circle's encoder events, with the right wheel's left out from
/// `silent.start` to `silent.end` s.
fn circle_with_the_right_wheel_silent(
    p: &RobotParams,
    silent: std::ops::Range<f64>,
) -> (Path, Vec<EncoderEvent>) {
    let path = Path::builtin(p, "circle").unwrap();
    let all = encoder_events(p, &path, &EncoderLog::default());
    let events = all
        .into_iter()
        .filter(|e| !(e.wheel == Wheel::Right && silent.contains(&e.t())))
        .collect();
    (path, events)
}

#[test]
fn a_silent_wheel_neither_freezes_nor_loses_ticks() {
    let p = RobotParams::db21m();
    // The right encoder stops publishing from 3 s to 5 s.
    let (_, events) = circle_with_the_right_wheel_silent(&p, 3.0..5.0);
    let mut odo = EventOdometry::new(
        Odometry::new(&p, PoseStep::Exact),
        Pairing::Interpolate,
        32,
        0.5,
    );
    let mut out = Vec::new();
    let mut most_pending = 0;
    for e in &events {
        odo.push(e.t(), e.wheel, e.count).unwrap();
        most_pending = most_pending.max(odo.pending());
        while let Some(s) = odo.pop_ready() {
            out.push(s);
        }
    }
    // Never more than max_gap (0.5 s) of left events waits: no freeze.
    assert!(most_pending <= 17, "{most_pending} events pending");
    odo.finish();
    while let Some(s) = odo.pop_ready() {
        out.push(s);
    }
    assert_eq!(out.len(), events.len());
    // Every tick is counted once: the last pose's heading is exactly what
    // the final counts give.
    let (ml, mr) = p.metres_per_tick();
    let last = |w: Wheel| events.iter().rev().find(|e| e.wheel == w).unwrap().count as f64;
    let expected_theta = (last(Wheel::Right) * mr - last(Wheel::Left) * ml) / p.baseline();
    assert_abs_diff_eq!(
        out.last().unwrap().pose.theta,
        expected_theta,
        epsilon = 1e-12
    );
}

#[test]
fn a_short_silence_is_bridged_by_interpolation() {
    // A short gap (0.3 s) is bridged by interpolation: the error stays at
    // the quantisation level.
    let p = RobotParams::db21m();
    let (path, events) = circle_with_the_right_wheel_silent(&p, 3.0..3.3);
    let max = track_error(
        &path,
        &dead_reckon(&p, PoseStep::Exact, Pairing::Interpolate, &events).unwrap(),
    )
    .max_error;
    assert!(max < 3e-3, "{max}");
}

#[test]
fn event_odometry_refuses_time_going_backwards() {
    let p = RobotParams::db21m();
    let mut odo = EventOdometry::new(
        Odometry::new(&p, PoseStep::Exact),
        Pairing::Interpolate,
        32,
        0.5,
    );
    odo.push(1.0, Wheel::Left, 0).unwrap();
    assert_eq!(
        odo.push(0.9, Wheel::Right, 0),
        Err(OdometryError::TimeWentBackwards {
            t: 0.9,
            previous: 1.0
        })
    );
    assert!(matches!(
        odo.push(1.1, Wheel::Right, 1 << 40),
        Err(OdometryError::Count {
            wheel: Wheel::Right,
            ..
        })
    ));
    assert_eq!(odo.pending(), 1);
}

#[test]
fn event_odometry_interpolates_the_other_wheel() {
    // Left at t = 0, 1, 2 with counts 0, 10, 20; right at 0.5, 1.5 with 0, 20.
    let p = RobotParams::db21m();
    let mut odo = EventOdometry::new(
        Odometry::new(&p, PoseStep::Exact),
        Pairing::Interpolate,
        32,
        5.0,
    );
    let rows = [
        (0.0, Wheel::Left, 0),
        (0.5, Wheel::Right, 0),
        (1.0, Wheel::Left, 10),
        (1.5, Wheel::Right, 20),
        (2.0, Wheel::Left, 20),
    ];
    let mut out = Vec::new();
    let mut released = Vec::new();
    for (t, w, c) in rows {
        odo.push(t, w, c).unwrap();
        while let Some(s) = odo.pop_ready() {
            out.push(s);
        }
        released.push(out.len());
    }
    // Each estimate waits for the other wheel's next event.
    assert_eq!(released, [0, 1, 2, 3, 4]);
    odo.finish();
    while let Some(s) = odo.pop_ready() {
        out.push(s);
    }
    let (ml, mr) = p.metres_per_tick();
    let theta = |l: f64, r: f64| (r * mr - l * ml) / p.baseline();
    // t = 0.5: left interpolated 5, right 0.
    assert_abs_diff_eq!(out[1].pose.theta, theta(5.0, 0.0), epsilon = 1e-12);
    // t = 1: left 10, right interpolated 10 → straight so far.
    assert!(out[2].pose.theta.abs() < 1e-15);
    // t = 1.5: left interpolated 15, right 20.
    assert_abs_diff_eq!(out[3].pose.theta, theta(15.0, 20.0), epsilon = 1e-12);
    // t = 2: right held at 20 after the end of the input.
    assert_abs_diff_eq!(out[4].pose.theta, theta(20.0, 20.0), epsilon = 1e-12);
}

#[test]
fn push_all_matches_push_and_stops_at_the_refused_sample() {
    let p = RobotParams::db21m();
    let mut samples: Vec<(f64, i64, i64)> = duckiebot::workload::paired_samples(1000)
        .into_iter()
        .map(|(t, l, r)| (t, l.into(), r.into()))
        .collect();
    // Large turns (Δθ ≈ 0.6 rad, past the series) at 300 and 301.
    for s in &mut samples[300..] {
        s.2 += 40;
    }
    for s in &mut samples[301..] {
        s.1 += 40;
    }
    samples[700].0 = samples[699].0 - 1.0; // time goes backwards at index 700
    for method in POSE_STEPS {
        let mut one = PairedOdometry::new(Odometry::new(&p, method), 32);
        let expected: Vec<_> = samples[..700]
            .iter()
            .map(|&(t, l, r)| one.push(t, l, r).unwrap())
            .collect();
        let mut all = PairedOdometry::new(Odometry::new(&p, method), 32);
        let mut got = Vec::new();
        let err = all
            .push_all(samples.iter().copied(), |s| got.push(s))
            .unwrap_err();
        assert_eq!(err.0, 700);
        assert!(matches!(err.1, OdometryError::TimeWentBackwards { .. }));
        assert_eq!(got, expected, "{method}");
    }
}

#[test]
fn many_events_at_one_instant_with_one_wheel_unseen_stay_linear_and_bounded() {
    // 10⁶ left events at one instant and no right event yet: each event
    // waits for the right wheel. A linear search per event made this
    // quadratic (2·10⁵ events took 10 s); the queue is bounded too.
    let p = RobotParams::db21m();
    let mut odo = EventOdometry::new(
        Odometry::new(&p, PoseStep::Exact),
        Pairing::Interpolate,
        32,
        1e9,
    );
    let mut released = 0usize;
    let mut most = 0usize;
    for k in 0..1_000_000i64 {
        odo.push(0.0, Wheel::Left, k / 1000).unwrap();
        while odo.pop_ready().is_some() {
            released += 1;
        }
        most = most.max(odo.pending());
    }
    assert!(most <= duckiebot::MAX_PENDING + 1, "{most}");
    odo.finish();
    while odo.pop_ready().is_some() {
        released += 1;
    }
    assert_eq!(released, 1_000_000, "one estimate per event, none lost");
}

#[test]
fn a_count_jump_faster_than_a_wheel_turns_is_refused() {
    let p = RobotParams::db21m();
    let odometry =
        || Odometry::new(&p, PoseStep::Exact).with_max_wheel_speed(duckiebot::MAX_WHEEL_SPEED);
    // 30 Hz: 100 rad/s is 71.6 ticks per message; 2 ticks of slack.
    let mut odo = EventOdometry::new(odometry(), Pairing::Interpolate, 32, 0.5);
    odo.push(0.0, Wheel::Left, 1000).unwrap();
    odo.push(1.0 / 30.0, Wheel::Left, 1073).unwrap();
    let e = odo.push(2.0 / 30.0, Wheel::Left, 1073 + 75).unwrap_err();
    match e {
        duckiebot::OdometryError::ImplausibleSpeed { ticks, speed, .. } => {
            assert_eq!(ticks, 75);
            // 75 ticks · 2π/135 in 1/30 s.
            assert!(
                (speed - 75.0 * std::f64::consts::TAU / 135.0 * 30.0).abs() < 1e-6,
                "{speed}"
            );
        }
        other => panic!("{other:?}"),
    }
    // Refused: nothing changed; the next plausible count is accepted.
    odo.push(2.0 / 30.0, Wheel::Left, 1073 + 70).unwrap();
    // A counter reset in a paired log.
    let mut paired = PairedOdometry::new(odometry(), 32);
    paired.push(0.0, 50_000, 50_000).unwrap();
    paired.push(0.1, 50_010, 50_010).unwrap();
    assert!(matches!(
        paired.push(0.2, 0, 50_020),
        Err(duckiebot::OdometryError::ImplausibleSpeed {
            wheel: Wheel::Left,
            ..
        })
    ));
    assert_eq!(paired.push(0.2, 50_020, 50_020).unwrap().pose.theta, 0.0);
}

#[test]
fn without_a_speed_limit_any_count_jump_is_taken() {
    // Off by default: the library does what it is told.
    let p = RobotParams::db21m();
    let mut free = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 32);
    free.push(0.0, 0, 0).unwrap();
    free.push(0.001, 1_000_000, 1_000_000).unwrap();
}

#[test]
fn estimates_consumed_whole_match_those_taken_one_by_one() {
    // `for_each`/`fold`/`last` hand estimates on without a buffer; `next`
    // takes them from one. Both must give the same items in the same
    // places, refused events included, whatever was taken before.
    let p = RobotParams::db21m();
    let mut events: Vec<(f64, Wheel, i64)> = (0..600)
        .map(|k| {
            let w = if k % 2 == 0 {
                Wheel::Left
            } else {
                Wheel::Right
            };
            (k as f64 * 0.02, w, (k / 2) as i64 * (3 + k % 3) as i64)
        })
        .collect();
    events[5].0 = -1.0; // backwards: refused
    events[300].2 = 1 << 40; // beyond a 32-bit counter: refused
    events.push((f64::INFINITY, Wheel::Left, 0)); // not finite: refused, last
    let one_by_one: Vec<_> = EventOdometry::for_robot(&p)
        .estimates(events.iter().copied())
        .collect();
    assert_eq!(one_by_one.len(), events.len());
    assert_eq!(one_by_one.iter().filter(|r| r.is_err()).count(), 3);
    for taken in [0, 1, 4, 5, 6, 255, 256, 257, 599, 601] {
        let mut drain = EventOdometry::for_robot(&p).estimates(events.iter().copied());
        let mut got: Vec<_> = drain.by_ref().take(taken).collect();
        drain.for_each(|r| got.push(r));
        assert_eq!(got, one_by_one, "after {taken} taken one by one");
    }
    let last = EventOdometry::for_robot(&p)
        .estimates(events.iter().copied())
        .filter_map(Result::ok)
        .last();
    assert_eq!(last, one_by_one.iter().rev().find_map(|r| r.clone().ok()));
}

/// One revolution of each wheel in 0.4 s (within the 0.5 s a wheel may be
/// silent and still be interpolated), the left 10 ms ahead, with a right
/// event earlier than the one before it (index 3).
const WITH_A_REFUSED_EVENT: [(f64, Wheel, i64); 5] = [
    (0.0, Wheel::Left, 0),
    (0.01, Wheel::Right, 0),
    (0.4, Wheel::Left, 135),
    (0.2, Wheel::Right, 10), // earlier than the event before: refused
    (0.41, Wheel::Right, 135),
];

#[test]
fn estimates_yield_a_refused_event_in_its_place_and_go_on() {
    let p = RobotParams::db21m();
    let events = WITH_A_REFUSED_EVENT;
    let out: Vec<_> = EventOdometry::for_robot(&p).estimates(events).collect();
    assert_eq!(out.len(), 5);
    let refused: Vec<_> = out.iter().filter_map(|r| r.as_ref().err()).collect();
    assert_eq!(refused.len(), 1);
    assert_eq!((refused[0].index, refused[0].wheel), (3, Wheel::Right));
    assert!(
        refused[0]
            .to_string()
            .contains("event 3 (right wheel, t = 0.2 s)")
    );
    // The refused event changed nothing: one revolution of each wheel, so
    // the heading is back to zero and the robot about 2πR = 0.1998 m on
    // (the left wheel's 10 ms lead, 2.5 % of the way, turns it a little
    // on the way: 0.25 mm short).
    let last = out.last().unwrap().as_ref().unwrap();
    assert!(last.pose.theta.abs() < 1e-12);
    assert_abs_diff_eq!(last.pose.x, std::f64::consts::TAU * 0.0318, epsilon = 5e-4);
    // The lead of 3.4 ticks (5 mm) over the 0.1 m baseline turns it right
    // by 0.05 rad at the start, held until the end: y ≈ −0.2 m · 0.05.
    assert!(
        (-0.012..-0.008).contains(&last.pose.y),
        "y = {}",
        last.pose.y
    );
}

#[test]
fn paired_counts_pair_the_events_as_by_hand_and_step_to_the_estimates() {
    let p = RobotParams::db21m();
    let events = WITH_A_REFUSED_EVENT;
    // Paired counts: the same pairing, counts in ticks.
    let counts: Vec<_> = EventOdometry::for_robot(&p)
        .paired_counts(events)
        .filter_map(Result::ok)
        .collect();
    assert_eq!(counts.len(), 4);
    assert_eq!((counts[3].left, counts[3].right), (135.0, 135.0));
    // By hand: the first left event precedes the right counter's zero; the
    // right at 0.01 s reads the left at 0.01/0.4 of its 135 ticks; the left
    // at 0.4 s reads the right at (0.4 − 0.01)/(0.41 − 0.01) of its; the
    // last right event holds the left at 135.
    let by_hand = [
        (0.0, 0.0, 0.0),
        (0.01, 3.375, 0.0),
        (0.4, 135.0, 131.625),
        (0.41, 135.0, 135.0),
    ];
    for (c, (t, l, r)) in counts.iter().zip(by_hand) {
        assert_eq!(c.t, t);
        assert_abs_diff_eq!(c.left, l, epsilon = 1e-12);
        assert_abs_diff_eq!(c.right, r, epsilon = 1e-12);
    }
    // The estimates are those counts stepped by the reference pose step.
    let out: Vec<_> = EventOdometry::for_robot(&p).estimates(events).collect();
    let last = out.last().unwrap().as_ref().unwrap();
    let (ml, mr) = p.metres_per_tick();
    let mut q = Pose2::default();
    for w in counts.windows(2) {
        let (dl, dr) = ((w[1].left - w[0].left) * ml, (w[1].right - w[0].right) * mr);
        q = PoseStep::Exact.apply(q, 0.5 * (dl + dr), (dr - dl) / p.baseline());
    }
    assert_abs_diff_eq!(last.pose, q, epsilon = 1e-12);
}

#[test]
fn paired_odometry_for_robot_is_the_exact_step_at_the_robots_counter() {
    let p = RobotParams::db21m();
    let mut paired = PairedOdometry::for_robot(&p);
    paired.push(0.0, 0, 0).unwrap();
    let s = paired.push(1.0, 135, 135).unwrap();
    assert_abs_diff_eq!(s.pose.x, std::f64::consts::TAU * 0.0318, epsilon = 1e-12);
}

/// The pairing rule of [`EventOdometry`] written plainly (MODEL.md §4), as
/// the oracle of its own, faster implementation: each event's other wheel
/// read at its instant from that wheel's events before and after (held at
/// the end, after `max_gap`, across a silence of that wheel longer than
/// `max_gap`, or with `Hold`), its own wheel's count the
/// last one at or before it; the counter's first event is its zero.
fn reference_pairing(
    events: &[(f64, Wheel, i64)],
    pairing: Pairing,
    max_gap: f64,
) -> Vec<(f64, f64, f64)> {
    let zero = |w: Wheel| events.iter().find(|e| e.1 == w).map_or(0, |e| e.2);
    let count_at = |w: Wheel, k: usize, t: f64, seen: usize| -> Option<f64> {
        // Events of `w` among the first `seen` of the stream.
        let mine: Vec<(f64, i64)> = events[..seen]
            .iter()
            .filter(|e| e.1 == w)
            .map(|e| (e.0, e.2 - zero(w)))
            .collect();
        let latest = events[seen - 1].0;
        let hold =
            pairing == Pairing::Hold || seen == events.len() && k < seen || latest - t > max_gap;
        let after = mine.iter().position(|e| e.0 > t);
        let before = mine.iter().rev().find(|e| e.0 <= t);
        match (before, after) {
            (None, Some(_)) => Some(0.0),
            (None, None) => hold.then_some(0.0),
            (Some(b), _) if b.0 == t || pairing == Pairing::Hold => Some(b.1 as f64),
            // A silence of the wheel longer than max_gap: it held its count.
            (Some(b), Some(i)) if mine[i].0 - b.0 > max_gap => Some(b.1 as f64),
            (Some(b), Some(i)) => {
                let (t1, c1) = mine[i];
                Some(b.1 as f64 + (t - b.0) / (t1 - b.0) * (c1 - b.1) as f64)
            }
            (Some(b), None) => hold.then_some(b.1 as f64),
        }
    };
    // Release in order, after each event is read, as far as possible; at
    // the end, everything.
    let mut out = Vec::new();
    for seen in 1..=events.len() {
        while out.len() < seen {
            let k = out.len();
            let t = events[k].0;
            let (Some(l), Some(r)) = (
                count_at(Wheel::Left, k, t, seen),
                count_at(Wheel::Right, k, t, seen),
            ) else {
                break;
            };
            out.push((t, l, r));
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    #[test]
    fn event_pairing_matches_its_plain_statement(
        steps in proptest::collection::vec((0u8..6, any::<bool>(), -3i64..6), 1..60),
        hold in any::<bool>(),
    ) {
        // Time steps of 0 (ties), 10 ms, 33 ms and 0.8 s (beyond max_gap).
        let (mut t, mut counts) = (0.0, [0i64; 2]);
        let mut events = Vec::new();
        for (dt, right, dc) in steps {
            t += [0.0, 0.0, 0.01, 0.033, 0.033, 0.8][dt as usize];
            let w = if right { Wheel::Right } else { Wheel::Left };
            counts[w.index()] += dc;
            events.push((t, w, counts[w.index()]));
        }
        let pairing = if hold { Pairing::Hold } else { Pairing::Interpolate };
        let p = RobotParams::db21m();
        let odo = EventOdometry::new(
            Odometry::new(&p, PoseStep::Exact).with_max_wheel_speed(f64::INFINITY),
            pairing,
            32,
            0.5,
        );
        let got: Vec<(f64, f64, f64)> = odo
            .clone()
            .paired_counts(events.iter().copied())
            .map(|c| c.map(|c| (c.t, c.left, c.right)).unwrap())
            .collect();
        let want = reference_pairing(&events, pairing, 0.5);
        prop_assert_eq!(&got, &want, "{:?}", events);
        // Consumed whole (`fold`), after a few taken one by one: the same.
        let mut drain = odo.paired_counts(events.iter().copied());
        let mut folded: Vec<(f64, f64, f64)> = drain
            .by_ref()
            .take(3)
            .map(|c| c.map(|c| (c.t, c.left, c.right)).unwrap())
            .collect();
        drain.for_each(|c| folded.push(c.map(|c| (c.t, c.left, c.right)).unwrap()));
        prop_assert_eq!(folded, want, "{:?}", events);
    }
}
