//! The parity table (`tests/parity.json`) through the node's parameters:
//! each row's option given as `_key:=value`, read by the node's own
//! parameter reading, accepted or refused with the words the command and
//! the Python package use, the option spelled `~key`.

use duckiebot_ros::params::{Params, settings};

#[test]
fn every_option_of_the_parity_table_is_accepted_or_refused_as_it_says() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/parity.json");
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the table")).expect("JSON");
    let jobs = &table["jobs"];
    let mut checked = 0;
    for (i, row) in table["rows"].as_array().unwrap().iter().enumerate() {
        let fronts = row
            .get("fronts")
            .unwrap_or(&jobs[row["job"].as_str().unwrap()]);
        if !fronts.as_array().unwrap().iter().any(|f| f == "node") {
            continue;
        }
        let option = row["option"].as_str().unwrap();
        let mut p = Params::default();
        for (k, v) in row
            .get("with")
            .and_then(|w| w.as_object())
            .into_iter()
            .flatten()
        {
            p.given.insert(k.clone(), v.as_str().unwrap().to_owned());
        }
        p.given
            .insert(option.to_owned(), row["value"].as_str().unwrap().to_owned());
        // The node reads its settings, then its frames.
        let got = settings(&p, "parity").and_then(|s| {
            p.frames(&duckiebot_io::names::Names::new("parity").unwrap())
                .map(|_| s)
        });
        if row["accepted"].as_bool().unwrap() {
            assert!(got.is_ok(), "row {i} {row}: {:?}", got.err());
        } else {
            let expect = row["expect"]
                .as_str()
                .unwrap()
                .replace("{name}", &format!("~{option}"));
            let err = got
                .err()
                .unwrap_or_else(|| panic!("row {i} {row}: accepted"))
                .0;
            assert!(
                err.contains(&expect),
                "row {i} {row}: '{expect}' not in {err}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 20, "{checked} rows");
}

#[test]
fn a_parameter_given_nothing_takes_the_librarys_default() {
    let (s, said) = settings(&Params::default(), "parity").unwrap();
    assert_eq!(
        said,
        [
            "robot: the DB21M preset",
            "kinematics calibration: none at /data/config/calibrations/kinematics/parity.yaml (the robot's own numbers)",
            "encoders: 135 ticks per revolution (the robot's; no file at /data/config/calibrations/encoder/left/parity.yaml or /data/config/calibrations/encoder/right/parity.yaml)",
        ]
    );
    let d = duckiebot_ros::live::Settings::defaults(duckiebot::RobotParams::db21m());
    assert_eq!(s.config.max_gap, duckiebot::options::defaults::MAX_GAP);
    assert_eq!(s.config.max_gap, d.config.max_gap);
    assert_eq!(s.config.noise, Some(duckiebot::WheelNoise::FLOOR));
    assert_eq!(s.timeout, std::time::Duration::from_millis(500));
    assert_eq!(s.stale_speed, 0.5);
    assert_eq!(s.fusion, Some(duckiebot::Fusion::Ekf));
}

/// A robot's calibration folder as Duckietown keeps it: the kinematics
/// YAML and both encoders' resolution are read and said, as the command's
/// `--calibration-dir` reads them; encoders that disagree are refused
/// naming both files.
#[test]
fn the_robots_calibration_folder_is_read_and_said() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (sub, text) in [
        (
            "kinematics",
            "baseline: 0.11\ngain: 1.1\ntrim: 0.02\nradius: 0.0335\nk: 27.0\nlimit: 1.0\n",
        ),
        ("encoder/left", "resolution: 270\n"),
        ("encoder/right", "resolution: 270\n"),
    ] {
        std::fs::create_dir_all(d.join(sub)).unwrap();
        std::fs::write(d.join(sub).join("bot.yaml"), text).unwrap();
    }
    let mut p = Params::default();
    p.given
        .insert("calibration_dir".into(), d.display().to_string());
    let (s, said) = settings(&p, "bot").unwrap();
    let r = &s.config.params;
    assert_eq!(r.ticks_per_revolution, 270);
    assert!((r.wheel_radius_left - 0.0335).abs() < 1e-12);
    assert!((2.0 * r.half_axle - 0.11).abs() < 1e-12);
    assert!(said[1].ends_with("kinematics/bot.yaml"), "{said:?}");
    assert!(
        said[2].starts_with("encoders: 270 ticks per revolution, from "),
        "{said:?}"
    );
    std::fs::write(d.join("encoder/right/bot.yaml"), "resolution: 135\n").unwrap();
    let e = settings(&p, "bot").unwrap_err().0;
    assert!(
        e.contains("the two encoders' resolutions differ, left 270") && e.contains("right 135"),
        "{e}"
    );
    std::fs::write(d.join("encoder/right/bot.yaml"), "resolution: 1.5\n").unwrap();
    let e = settings(&p, "bot").unwrap_err().0;
    assert!(
        e.contains("bot.yaml: field 'resolution': 1.5 is not a resolution"),
        "{e}"
    );
}

/// The roslaunch file shipped takes every parameter the node reads, each
/// set only when given (so that its defaults stay the node's own).
#[test]
fn the_launch_file_takes_every_parameter_of_the_node() {
    let launch = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/ros/duckiebot_odometry/launch/duckiebot_odometry.launch"
    ))
    .unwrap();
    for name in duckiebot_ros::params::NAMES {
        assert!(
            launch.contains(&format!("<arg name=\"{name}\"")),
            "no argument {name}"
        );
        if name != "veh" {
            assert!(
                launch.contains(&format!(
                    "<param name=\"{name}\" value=\"$(arg {name})\" if=\"$(eval arg('{name}') != '')\"/>"
                )),
                "parameter {name} not set only when given"
            );
        }
    }
}
