use approx::assert_abs_diff_eq;
use duckiebot::*;
use proptest::prelude::*;

const TOL: f64 = 5e-6; // MODEL.md quotes five decimals

#[test]
fn duty_cycles_match_spec_8() {
    let map = DutyCycleMap::default();
    let u = map.duty_from_twist(Twist2::new(0.41, 0.0));
    assert_abs_diff_eq!(u.duty.left, 0.47752, epsilon = TOL);
    assert_abs_diff_eq!(u.duty.right, 0.47752, epsilon = TOL);
    let u = map.duty_from_twist(Twist2::new(0.0, 8.0));
    assert_abs_diff_eq!(u.duty.right, 0.46587, epsilon = TOL);
    assert_abs_diff_eq!(u.duty.left, -0.46587, epsilon = TOL);
    let u = map.duty_from_twist(Twist2::new(0.5, 0.0));
    assert_abs_diff_eq!(u.duty.left, 0.58234, epsilon = TOL);
    assert_abs_diff_eq!(u.duty.right, 0.58234, epsilon = TOL);
    assert!(!u.saturated);
}

#[test]
fn clamps_change_the_command() {
    let map = DutyCycleMap::default();
    // v clamped to v_max = 1 and ω to omega_max = 8.
    let u = map.duty_from_twist(Twist2::new(3.0, -20.0));
    assert_eq!(u.twist_clamped, Twist2::new(1.0, -8.0));
    // φ̇_l = (1 + 0.4)/0.0318 = 44.03 rad/s → u_l = 1.63 → clamped to 1.
    assert!(u.saturated);
    assert_eq!(u.duty.left, 1.0);
    assert_abs_diff_eq!(u.duty.right, 0.6 / 0.0318 / 27.0, epsilon = 1e-12);
    assert_abs_diff_eq!(u.duty_unclamped.left, 1.4 / 0.0318 / 27.0, epsilon = 1e-12);
}

#[test]
fn positive_trim_curves_left() {
    let p = RobotParams::db21m();
    let mut map = p.kinematics;
    map.trim = 0.1;
    // The node sends the trimmed duty cycles; the motors respond as untrimmed.
    let u = map.duty_from_twist(Twist2::new(0.3, 0.0)).duty;
    assert!(u.right > u.left);
    let w = DutyCycleMap::default().wheel_speeds_from_duty(u);
    assert!(forward(&p, w).omega > 0.0);
}

#[test]
fn icc_special_cases() {
    let p = RobotParams::db21m();
    let l = p.half_axle;
    assert_eq!(icc(&p, WheelSpeeds::new(0.0, 0.0)), Icc::AtRest);
    assert_eq!(icc(&p, WheelSpeeds::new(2.0, 2.0)), Icc::Straight);
    assert_eq!(icc(&p, WheelSpeeds::new(2.0, -2.0)), Icc::SpinAboutAxle);
    assert_eq!(icc(&p, WheelSpeeds::new(0.0, 2.0)).distance(l), Some(l));
    assert_eq!(icc(&p, WheelSpeeds::new(2.0, 0.0)).distance(l), Some(-l));
    // v_l = 1, v_r = 2 (rim speeds): d = L·3/1 = 0.15 m to the left.
    let r = p.wheel_radius_left;
    let c = icc(&p, WheelSpeeds::new(1.0 / r, 2.0 / r));
    assert_abs_diff_eq!(c.distance(l).unwrap(), 0.15, epsilon = 1e-12);
    // Heading +y: the centre to the left is at −x.
    let (x, y) = c
        .world_position(&Pose2::new(1.0, 1.0, std::f64::consts::FRAC_PI_2), l)
        .unwrap();
    assert!((x - 0.85).abs() < 1e-12 && (y - 1.0).abs() < 1e-12);
    // Radius = v/ω for a twist.
    let w = inverse(&p, Twist2::new(0.3, 0.6));
    assert_abs_diff_eq!(icc(&p, w).distance(l).unwrap(), 0.5, epsilon = 1e-12);
}

#[test]
fn forward_kinematics_by_hand() {
    let p = RobotParams::db21m();
    // φ̇_l = 0, φ̇_r = 10 rad/s: v = 0.159 m/s, ω = 0.318/0.1 = 3.18 rad/s.
    let t = forward(&p, WheelSpeeds::new(0.0, 10.0));
    assert_abs_diff_eq!(t, Twist2::new(0.159, 3.18), epsilon = 1e-12);
    let q = pose_rate(&Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2), t);
    assert_abs_diff_eq!(q, Pose2::new(0.0, 0.159, 3.18), epsilon = 1e-12);
}

proptest! {
    #[test]
    fn forward_inverts_inverse(v in -1.0f64..1.0, omega in -8.0f64..8.0, rl in 0.02f64..0.04, rr in 0.02f64..0.04, l in 0.03f64..0.07) {
        let p = RobotParams { wheel_radius_left: rl, wheel_radius_right: rr, half_axle: l, ..RobotParams::db21m() };
        let t = forward(&p, inverse(&p, Twist2::new(v, omega)));
        prop_assert!((t.v - v).abs() < 1e-12 && (t.omega - omega).abs() < 1e-11);
    }

    #[test]
    fn duty_mapping_round_trips_away_from_clamps(v in -0.4f64..0.4, omega in -3.0f64..3.0, gain in 0.7f64..1.3, trim in -0.15f64..0.15) {
        let map = DutyCycleMap { gain, trim, ..DutyCycleMap::default() };
        let cmd = map.duty_from_twist(Twist2::new(v, omega));
        prop_assume!(!cmd.saturated);
        let w = map.wheel_speeds_from_duty(cmd.duty);
        let back = map.duty_from_wheel_speeds(w);
        prop_assert!((back.left - cmd.duty.left).abs() < 1e-12 && (back.right - cmd.duty.right).abs() < 1e-12);
        // With the node's own radius and baseline, the twist comes back.
        let p = RobotParams::db21m();
        let t = forward(&p, w);
        prop_assert!((t.v - v).abs() < 1e-12 && (t.omega - omega).abs() < 1e-10);
    }
}
