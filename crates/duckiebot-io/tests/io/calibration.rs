use approx::assert_abs_diff_eq;
use duckiebot::RobotParams;
use duckiebot_io::{apply_calibration, calibration_yaml, parse_robot, robot_toml};
use std::path::Path;

const REAL: &str = "baseline: 0.105\ncalibration_time: 2023-05-04-10:11:12\ngain: 0.92\nk: 27.0\nlimit: 1.0\nradius: 0.0335\ntrim: -0.05\nv_max: 1.0\nomega_max: 8.0\n";

#[test]
fn a_duckietown_calibration_file_sets_map_and_geometry() {
    let p = apply_calibration(&RobotParams::db21m(), REAL, Path::new("bot.yaml")).unwrap();
    assert_eq!(p.kinematics.gain, 0.92);
    assert_eq!(p.kinematics.trim, -0.05);
    assert_eq!(p.kinematics.baseline, 0.105);
    assert_eq!(
        (p.wheel_radius_left, p.wheel_radius_right),
        (0.0335, 0.0335)
    );
    assert_abs_diff_eq!(p.half_axle, 0.0525, epsilon = 1e-15);
    // The file's k is the node's proportional law: no offset with it.
    assert_eq!((p.kinematics.k, p.kinematics.offset), (27.0, 0.0));
    let floor = RobotParams {
        kinematics: duckiebot::DutyCycleMap {
            offset: 4.4,
            ..RobotParams::db21m().kinematics
        },
        ..RobotParams::db21m()
    };
    let p = apply_calibration(&floor, REAL, Path::new("bot.yaml")).unwrap();
    assert_eq!(p.kinematics.offset, 0.0);
    // Absent keys keep their values (the preset's k, its motors' 18.868).
    let p =
        apply_calibration(&RobotParams::db21m(), "trim: 0.02\n", Path::new("bot.yaml")).unwrap();
    assert_eq!(
        (p.kinematics.trim, p.kinematics.gain, p.kinematics.k),
        (0.02, 1.0, 18.868)
    );
    // What we write reads back.
    let back = apply_calibration(
        &RobotParams::db21m(),
        &calibration_yaml(&p.kinematics),
        Path::new("x.yaml"),
    )
    .unwrap();
    assert_eq!(back.kinematics, p.kinematics);
}

#[test]
fn bad_calibration_files_say_what_is_wrong() {
    let base = RobotParams::db21m();
    let e = apply_calibration(&base, "gain: 1.0\ntrim: fast\n", Path::new("bot.yaml")).unwrap_err();
    let e = e.to_string();
    assert!(e.starts_with("bot.yaml:2:") && e.contains("trim"), "{e}");
    let e = apply_calibration(&base, "gain: 0.1\ntrim: 0.2\n", Path::new("bot.yaml")).unwrap_err();
    assert!(
        e.to_string()
            .contains("trim 0.2 makes the left wheel's gain"),
        "{e}"
    );
    let e = apply_calibration(&base, "radius: -0.03\n", Path::new("bot.yaml")).unwrap_err();
    assert!(
        e.to_string()
            .contains("wheel_radius_left must be greater than zero"),
        "{e}"
    );
    let e = apply_calibration(&base, "  \n", Path::new("bot.yaml")).unwrap_err();
    assert!(e.to_string().contains("empty file"), "{e}");
}

#[test]
fn robot_toml_round_trips_and_is_validated() {
    for name in duckiebot::PRESET_NAMES {
        let p = RobotParams::preset(name).unwrap();
        assert_eq!(
            parse_robot(&robot_toml(&p), Path::new("r.toml")).unwrap(),
            p
        );
    }
    let text = robot_toml(&RobotParams::db21m()).replace("half_axle = 0.05", "half_axle = -0.05");
    let e = parse_robot(&text, Path::new("r.toml")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "r.toml: half_axle must be greater than zero, got -0.05"
    );
    let text = format!("wheel_size = 3\n{}", robot_toml(&RobotParams::db21m()));
    let e = parse_robot(&text, Path::new("r.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("r.toml:1:") && e.contains("wheel_size"),
        "{e}"
    );
}
