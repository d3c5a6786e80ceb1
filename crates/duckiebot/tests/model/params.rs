use approx::assert_abs_diff_eq;
use duckiebot::*;

#[test]
fn presets_carry_the_spec_numbers() {
    let p = RobotParams::default();
    assert_eq!(p.name, "DB21M");
    assert_eq!(
        (p.wheel_radius_left, p.wheel_radius_right),
        (0.0318, 0.0318)
    );
    assert_eq!(p.baseline(), 0.1);
    assert_eq!(p.ticks_per_revolution, 135);
    // 1 tick = 1.480 mm at R = 0.0318 m (MODEL.md §4).
    assert_abs_diff_eq!(p.metres_per_tick().0, 1.480e-3, epsilon = 5e-7);
    assert_eq!(
        RobotParams::preset("db18").unwrap().kinematics.baseline,
        0.102
    );
    for name in PRESET_NAMES {
        RobotParams::preset(name).unwrap().validate().unwrap();
    }
    assert!(RobotParams::preset("DB99").is_none());
}

#[test]
fn validation_names_the_field() {
    let mut p = RobotParams::db21m();
    p.wheel_radius_right = -0.03;
    assert_eq!(
        p.validate(),
        Err(ParamError::NonPositive {
            field: "wheel_radius_right",
            value: -0.03
        })
    );
    let mut p = RobotParams::db21m();
    p.half_axle = f64::NAN;
    assert!(matches!(
        p.validate(),
        Err(ParamError::NonFinite {
            field: "half_axle",
            ..
        })
    ));
    let mut p = RobotParams::db21m();
    p.kinematics.trim = 1.0;
    assert!(matches!(
        p.validate(),
        Err(ParamError::TrimTooLarge {
            wheel: Wheel::Left,
            ..
        })
    ));
    p.kinematics.trim = -1.2;
    assert!(matches!(
        p.validate(),
        Err(ParamError::TrimTooLarge {
            wheel: Wheel::Right,
            ..
        })
    ));
    let mut p = RobotParams::db21m();
    p.kinematics.limit = 1.5;
    assert_eq!(p.validate(), Err(ParamError::LimitOutOfRange(1.5)));
    let mut p = RobotParams::db21m();
    p.ticks_per_revolution = 0;
    assert_eq!(p.validate(), Err(ParamError::NoTicks(0)));
    let mut p = RobotParams::db21m();
    p.counter_bits = 1;
    assert_eq!(p.validate(), Err(ParamError::CounterBits(1)));
}
