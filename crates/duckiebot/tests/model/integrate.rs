use approx::{abs_diff_eq, assert_abs_diff_eq};
use duckiebot::*;
use proptest::prelude::*;
use std::f64::consts::{PI, TAU};

/// Integrates `n` equal steps of (d_A, Δθ) with the fast integrator.
fn integrate(method: PoseStep, start: Pose2, n: usize, d: f64, dth: f64) -> Pose2 {
    let mut h = HeadingIntegrator::new(method, start);
    for _ in 0..n {
        h.step(d, dth);
    }
    h.pose()
}

#[test]
fn quarter_periods_of_a_constant_twist() {
    // MODEL.md §3: v = 3.1 m/s, curvature 0.4 1/m → radius 2.5 m about (0, 2.5).
    let (v, kappa) = (3.1, 0.4);
    let omega = v * kappa;
    let quarter = (TAU / omega) / 4.0;
    let expected = [(2.5, 2.5), (0.0, 5.0), (-2.5, 2.5), (0.0, 0.0)];
    for steps_per_quarter in [1usize, 3, 10, 1000] {
        let dt = quarter / steps_per_quarter as f64;
        let mut h = HeadingIntegrator::new(PoseStep::Exact, Pose2::default());
        for (k, &(ex, ey)) in expected.iter().enumerate() {
            for _ in 0..steps_per_quarter {
                h.step(v * dt, omega * dt);
            }
            let p = h.pose();
            assert!(
                (p.x - ex).abs() < 1e-9 && (p.y - ey).abs() < 1e-9,
                "{steps_per_quarter} steps, quarter {}: {p:?}",
                k + 1
            );
            assert_abs_diff_eq!(p.theta, (k + 1) as f64 * PI / 2.0, epsilon = 1e-9);
        }
    }
}

#[test]
fn course_exercise_circle() {
    // MODEL.md §3: Δφ_l = 5°, Δφ_r = 10°, R = 0.0318 m, baseline 0.1 m.
    let r = 0.0318;
    let (dl, dr) = (r * 5f64.to_radians(), r * 10f64.to_radians());
    let d = 0.5 * (dl + dr);
    let dth = (dr - dl) / 0.1;
    assert_abs_diff_eq!(d, 4.16261e-3, epsilon = 5e-9);
    assert_abs_diff_eq!(dth, 0.0277507, epsilon = 5e-8);
    let dist = |p: Pose2| p.x.hypot(p.y - 0.15);
    for method in [PoseStep::Exact, PoseStep::Euler] {
        let mut h = HeadingIntegrator::new(method, Pose2::default());
        let (mut lo, mut hi) = (f64::MAX, f64::MIN);
        for _ in 0..226 {
            h.step(d, dth);
            lo = lo.min(dist(h.pose()));
            hi = hi.max(dist(h.pose()));
        }
        let p = h.pose();
        if method == PoseStep::Exact {
            assert!(
                (lo - 0.15).abs() < 5e-9 && (hi - 0.15).abs() < 5e-9,
                "{lo} {hi}"
            );
        } else {
            assert!(
                (lo - 0.14792).abs() < 5e-6 && (hi - 0.15209).abs() < 5e-6,
                "{lo} {hi}"
            );
        }
        assert!((p.x + 1.73e-3).abs() < 0.05e-3, "{method}: x = {}", p.x);
        assert_abs_diff_eq!(p.theta, 6.271666, epsilon = 5e-7);
    }
}

/// The ROS 2 diff_drive_controller's odometry cases: wheel separation 1,
/// radius 1.
#[test]
fn ros2_diff_drive_cases() {
    let p = RobotParams {
        wheel_radius_left: 1.0,
        wheel_radius_right: 1.0,
        half_axle: 0.5,
        ..RobotParams::db21m()
    };
    let run = |dl: f64, dr: f64| {
        let mut o = Odometry::new(&p, PoseStep::Exact);
        o.step_travel(dl, dr);
        o.pose()
    };
    let q = run(1.0, 1.0);
    assert_abs_diff_eq!(q, Pose2::new(1.0, 0.0, 0.0), epsilon = 1e-12);
    assert_eq!(q.theta, 0.0);
    let q = run(-1.0, 1.0);
    assert_abs_diff_eq!(q, Pose2::new(0.0, 0.0, 2.0), epsilon = 1e-12);
    let q = run(1.0, 2.0);
    assert_abs_diff_eq!(q.x, 1.5 * 1f64.sin(), epsilon = 1e-12);
    assert_abs_diff_eq!(q.y, 1.5 * (1.0 - 1f64.cos()), epsilon = 1e-12);
    assert_abs_diff_eq!(q.theta, 1.0, epsilon = 1e-12);
}

#[test]
fn the_four_steps_differ_as_documented() {
    // One step of d = 1, Δθ = 1 from the origin.
    let go = |m: PoseStep| m.apply(Pose2::default(), 1.0, 1.0);
    let e = go(PoseStep::Euler);
    assert_eq!((e.x, e.y), (1.0, 0.0));
    let n = go(PoseStep::EulerNewHeading);
    assert!((n.x - 1f64.cos()).abs() < 1e-15 && (n.y - 1f64.sin()).abs() < 1e-15);
    let m = go(PoseStep::Midpoint);
    assert!((m.x - 0.5f64.cos()).abs() < 1e-15 && (m.y - 0.5f64.sin()).abs() < 1e-15);
    let x = go(PoseStep::Exact);
    assert!((x.x - 1f64.sin()).abs() < 1e-15 && (x.y - (1.0 - 1f64.cos())).abs() < 1e-15);
    for m in POSE_STEPS {
        assert_eq!(m.name().parse::<PoseStep>(), Ok(m));
    }
    assert!("rk4".parse::<PoseStep>().is_err());
}

#[test]
fn exact_is_smooth_through_zero_turn() {
    // Either side of Δθ = 0 the chord changes by O(Δθ²), with no jump where
    // the series hands over to sin/cos (|Δθ/2| = 0.5).
    let at = |dth: f64| PoseStep::Exact.apply(Pose2::default(), 1.0, dth);
    for dth in [1e-300, 1e-12, 1e-7, 1e-3] {
        let p = at(dth);
        assert!((p.x - 1.0).abs() <= dth * dth / 6.0 + 1e-16);
        assert!((p.y - dth / 2.0).abs() <= dth * dth * dth + 1e-300);
    }
    let (below, above) = (at(1.0 - 1e-12), at(1.0 + 1e-12));
    assert_abs_diff_eq!(below.x, above.x, epsilon = 1e-11);
    assert_abs_diff_eq!(below.y, above.y, epsilon = 1e-11);
    assert_abs_diff_eq!(sinc(0.5 - 1e-15), 0.5f64.sin() / 0.5, epsilon = 1e-15);
}

proptest! {
    #[test]
    fn fast_integrator_agrees_with_reference(steps in prop::collection::vec((-0.05f64..0.05, -1.5f64..1.5), 1..3000), theta0 in -10.0f64..10.0) {
        for m in POSE_STEPS {
            let mut fast = HeadingIntegrator::new(m, Pose2::new(0.0, 0.0, theta0));
            let mut slow = Pose2::new(0.0, 0.0, theta0);
            for &(d, dth) in &steps {
                fast.step(d, dth);
                slow = m.apply(slow, d, dth);
            }
            let f = fast.pose();
            prop_assert!(abs_diff_eq!(f, slow, epsilon = 1e-11), "{m}: {f:?} vs {slow:?}");
        }
    }

    #[test]
    fn exact_constant_speeds_do_not_depend_on_step_count(v in -1.0f64..1.0, omega in -8.0f64..8.0, n in 1usize..2000) {
        let t = 3.0;
        let one = integrate(PoseStep::Exact, Pose2::default(), 1, v * t, omega * t);
        let many = integrate(PoseStep::Exact, Pose2::default(), n, v * t / n as f64, omega * t / n as f64);
        prop_assert!(abs_diff_eq!(one, many, epsilon = 1e-9));
    }

    #[test]
    fn odometry_commutes_with_a_rigid_change_of_start(x0 in -5.0f64..5.0, y0 in -5.0f64..5.0, th0 in -7.0f64..7.0,
        steps in prop::collection::vec((-0.02f64..0.02, -0.02f64..0.02), 1..500)) {
        let p = RobotParams::db21m();
        for m in POSE_STEPS {
            let start = Pose2::new(x0, y0, th0);
            let mut from_origin = Odometry::new(&p, m);
            let mut from_start = Odometry::starting_at(&p, m, start);
            for &(dl, dr) in &steps {
                from_origin.step_travel(dl, dr);
                from_start.step_travel(dl, dr);
            }
            let a = start.compose(&from_origin.pose());
            let b = from_start.pose();
            prop_assert!(abs_diff_eq!(a, b, epsilon = 1e-10));
        }
    }
}
