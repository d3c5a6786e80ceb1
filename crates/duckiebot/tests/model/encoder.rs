use approx::assert_abs_diff_eq;
use duckiebot::*;
use std::f64::consts::TAU;

#[test]
fn quantises_to_whole_pulses() {
    let mut e = Encoder::new(135, Direction::Quadrature, 32, 0.0);
    let alpha = TAU / 135.0;
    e.update(0.999 * alpha);
    assert_eq!(e.count(), 0);
    e.update(1.001 * alpha);
    assert_eq!(e.count(), 1);
    e.update(TAU + 0.5 * alpha); // one revolution and a half pulse
    assert_eq!(e.count(), 135);
    e.update(-0.5 * alpha); // back past zero: quadrature counts down
    assert_eq!(e.count(), -1);
}

#[test]
fn single_channel_takes_the_sign_of_the_last_command() {
    let alpha = TAU / 135.0;
    let mut e = Encoder::new(135, Direction::LastCommand, 32, 0.0);
    e.command(0.5);
    e.update(10.5 * alpha);
    assert_eq!(e.count(), 10);
    // The command reverses while the wheel still coasts forward 3 pulses:
    // the driver counts them backwards (MODEL.md §4).
    e.command(-0.5);
    e.update(13.5 * alpha);
    assert_eq!(e.count(), 7);
    // A zero command keeps the previous sign.
    e.command(0.0);
    e.update(11.5 * alpha);
    assert_eq!(e.count(), 5);
}

#[test]
fn published_counts_wrap_at_the_counter_width() {
    assert_eq!(wrap_count(32767, 16), 32767);
    assert_eq!(wrap_count(32768, 16), -32768);
    assert_eq!(wrap_count(-32769, 16), 32767);
    assert_eq!(wrap_count(i64::MAX, 64), i64::MAX);
    assert_eq!(wrap_count(i64::from(i32::MAX) + 1, 32), i64::from(i32::MIN));
    let mut e = Encoder::new(4, Direction::Quadrature, 3, 0.0);
    e.update(5.0 * TAU / 4.0);
    assert_eq!((e.count(), e.published()), (5, -3));
}

#[test]
fn unwrapper_follows_a_wrapping_counter() {
    let mut u = CounterUnwrapper::new(32);
    assert_eq!(u.push(i64::from(i32::MAX) - 1), Ok(0));
    assert_eq!(u.push(i64::from(i32::MIN) + 2), Ok(4));
    assert_eq!(u.push(i64::from(i32::MAX)), Ok(1));
    // An unsigned reading of the same counter is the same count.
    let mut u = CounterUnwrapper::new(16);
    u.push(65535).unwrap();
    assert_eq!(u.push(1), Ok(2));
    // Out of both the signed and unsigned ranges: refused, state unchanged.
    assert_eq!(
        u.push(70000),
        Err(CountOutOfRange {
            value: 70000,
            bits: 16
        })
    );
    assert_eq!(u.push(2), Ok(3));
    let mut u = CounterUnwrapper::new(64);
    u.push(i64::MAX).unwrap();
    assert_eq!(u.push(i64::MIN), Ok(1));
}

#[test]
fn simulated_events_count_every_pulse() {
    let p = RobotParams::db21m();
    let path = Path::builtin(&p, "circle").unwrap();
    let events = encoder_events(&p, &path, &EncoderLog::default());
    let (_, phi) = path.state_at(path.duration());
    let last = |w: Wheel| events.iter().rev().find(|e| e.wheel == w).unwrap().count;
    // The wheels end at rest, so the last count is floor(φ/α).
    let alpha = TAU / 135.0;
    assert_eq!(last(Wheel::Left), (phi[0] / alpha).floor() as i64);
    assert_eq!(last(Wheel::Right), (phi[1] / alpha).floor() as i64);
    // About 30 Hz per wheel, never both at once, in time order.
    let n_left = events.iter().filter(|e| e.wheel == Wheel::Left).count() as f64;
    assert_abs_diff_eq!(n_left / path.duration(), 30.0, epsilon = 0.5);
    assert!(events.windows(2).all(|w| w[0].t_ns < w[1].t_ns));
}

#[test]
fn per_wheel_is_indexed_by_wheel() {
    let mut counts = PerWheel::new(3, 5);
    counts[Wheel::Right] += 1;
    assert_eq!((counts[Wheel::Left], counts[Wheel::Right]), (3, 6));
    assert_eq!(counts.map(|c| c * 2), PerWheel::new(6, 12));
    assert_eq!(Wheel::BOTH.map(Wheel::other), [Wheel::Right, Wheel::Left]);
    assert_eq!(format!("{} {}", Wheel::Left, Wheel::Right), "left right");
}
