//! The CLI's one integration-test binary: runs the built `duckiebot`.

mod matrix;
mod outputs;
mod parity;

use approx::{abs_diff_eq, assert_abs_diff_eq};
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn duckiebot(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_duckiebot"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("runs")
}

/// A file of the repository's `fixtures/`.
fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures")
        .join(name)
}

/// Runs the tool and asserts it succeeded (its standard error shown if not).
fn ok(args: &[&str], dir: &Path) -> Output {
    let out = duckiebot(args, dir);
    assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    out
}

/// Asserts that the run `what` (its arguments, for the messages) ended
/// with exit code `code` and that its standard error holds `fragment`:
/// how every refusal and failure is checked.
#[track_caller]
fn assert_exit(what: impl std::fmt::Debug, out: &Output, code: i32, fragment: &str) {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{what:?}: {err}");
    assert!(
        err.contains(fragment),
        "{what:?}: no '{fragment}' in: {err}"
    );
}

/// Runs the tool in `dir` and asserts it refused the run as bad input:
/// exit 2, with `fragment` on standard error.
#[track_caller]
fn refused(args: &[&str], dir: &Path, fragment: &str) {
    assert_exit(args, &duckiebot(args, dir), 2, fragment);
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The number printed right after `label` in `report`.
fn number_after(report: &str, label: &str) -> f64 {
    let rest = report
        .split(label)
        .nth(1)
        .unwrap_or_else(|| panic!("no '{label}' in {report}"));
    rest.split(' ').next().unwrap().parse().unwrap()
}

/// A calibration's `--json` document (docs/RESULTS.md) with its estimates
/// also at the top, as `key` and `key_stderr`.
fn estimates(stdout: &[u8]) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(stdout).expect("a JSON document");
    let flat: Vec<(String, serde_json::Value)> = v["estimates"]
        .as_object()
        .expect("estimates")
        .iter()
        .flat_map(|(k, e)| {
            [
                (k.clone(), e["value"].clone()),
                (format!("{k}_stderr"), e["stderr"].clone()),
            ]
        })
        .collect();
    for (k, x) in flat {
        v[k] = x;
    }
    v
}

/// The demo output, made once per test that needs it.
fn demo(dir: &Path) -> Output {
    ok(&["demo", "--out", "demo"], dir)
}

#[test]
fn demo_runs_on_defaults_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo(dir.path());
    let table = text(&out.stdout);
    for word in [
        "circle",
        "square",
        "figure-eight",
        "euler-new-heading",
        "midpoint",
        "exact",
        "interpolate",
        "hold",
    ] {
        assert!(table.contains(word), "{word} missing from\n{table}");
    }
    // Every path, every method and both pairings: 3 × 4 × 2 rows; then
    // the dynamic model's section.
    let (kinematic, dynamic) = table.split_once("on the dynamic model").unwrap();
    let rows = kinematic
        .lines()
        .filter(|l| {
            ["circle ", "square ", "figure-eight "]
                .iter()
                .any(|p| l.starts_with(p))
        })
        .count();
    assert_eq!(rows, 24, "{table}");
    let quadrature = dynamic.lines().find(|l| l.contains("quadrature")).unwrap();
    let max_mm: f64 = quadrature
        .split_whitespace()
        .last()
        .unwrap()
        .parse()
        .unwrap();
    assert!(max_mm < 6.0, "{quadrature}");
    assert!(
        dir.path()
            .join("demo/dynamic/square-ccw/trajectory.svg")
            .exists()
    );
    for path in ["circle", "square", "figure-eight"] {
        for f in [
            "encoders.csv",
            "truth.csv",
            "odometry-interpolate.csv",
            "odometry-hold.csv",
            "trajectory.svg",
            "error.svg",
        ] {
            let p = dir.path().join("demo").join(path).join(f);
            assert!(
                p.metadata().map(|m| m.len() > 100).unwrap_or(false),
                "{}",
                p.display()
            );
        }
        let svg =
            std::fs::read_to_string(dir.path().join("demo").join(path).join("trajectory.svg"))
                .unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("x (m)") && svg.contains("truth"));
    }
}

#[test]
fn odometry_on_the_demo_log_reports_the_error_against_truth() {
    let dir = tempfile::tempdir().unwrap();
    demo(dir.path());
    let args = [
        "odometry",
        "demo/circle/encoders.csv",
        "--truth",
        "demo/circle/truth.csv",
        "--out",
        "poses.csv",
    ];
    let out = duckiebot(&args, dir.path());
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report = text(&out.stderr);
    // "truth: 690 rows compared; final position error 1.68 mm, RMS 0.96 mm, max 2.02 mm"
    let rms = number_after(&report, "RMS ");
    assert!(rms > 0.1 && rms < 1.5, "{report}");
    let poses = std::fs::read_to_string(dir.path().join("poses.csv")).unwrap();
    let events = std::fs::read_to_string(dir.path().join("demo/circle/encoders.csv")).unwrap();
    assert_eq!(poses.lines().next(), Some("t,x,y,theta"));
    assert_eq!(
        poses.lines().count(),
        events.lines().count(),
        "one row per input row"
    );
    assert!(
        poses.lines().nth(1).unwrap().ends_with(",0.0,0.0,0.0"),
        "starts at the origin"
    );
    // The plain pairing is centimetres off on the same log.
    let out = duckiebot(
        &[
            "odometry",
            "demo/circle/encoders.csv",
            "--truth",
            "demo/circle/truth.csv",
            "--pairing",
            "hold",
        ],
        dir.path(),
    );
    let report = text(&out.stderr);
    let max = number_after(&report, "max ");
    assert!(max > 20.0, "{report}");
    // Without --out the poses go to standard output.
    assert_eq!(text(&out.stdout).lines().count(), events.lines().count());
}

#[test]
fn bad_input_exits_2_naming_file_line_and_field_and_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("poses.csv"), "precious\n").unwrap();
    std::fs::write(
        d.join("bad.csv"),
        "t,left,right\n0,0,0\n0.1,3,3\n0.05,4,4\n",
    )
    .unwrap();
    refused(
        &["odometry", "bad.csv", "--out", "poses.csv"],
        d,
        "bad.csv:4: field 't': time 0.05 is earlier",
    );
    refused(&["odometry", "missing.csv"], d, "missing.csv: No such file");
    refused(
        &["odometry", "bad.csv", "--method", "rk4"],
        d,
        "unknown method 'rk4'",
    );
    refused(
        &["odometry", "bad.csv", "--covariance", "1e-4"],
        d,
        "--covariance takes two numbers k_r,k_l from 0 to 1",
    );
    refused(
        &["odometry", "bad.csv", "--robot", "DB99"],
        d,
        "DB99: no such robot",
    );
    refused(
        &["kinematics", "inverse", "--v", "nan", "--omega", "0"],
        d,
        "--v must be a finite number",
    );
    refused(&["kinematics", "inverse", "--v", "0.1"], d, "--omega");
    refused(&["frobnicate"], d, "unrecognized subcommand");
    refused(
        &["odometry", "bad.csv", "--out", "./bad.csv"],
        d,
        "is one of this run's inputs",
    );
    assert_eq!(
        std::fs::read_to_string(d.join("poses.csv")).unwrap(),
        "precious\n"
    );
    assert_eq!(
        std::fs::read_dir(d).unwrap().count(),
        2,
        "no temporary file left behind"
    );
    std::fs::write(d.join("empty.csv"), "").unwrap();
    refused(&["odometry", "empty.csv"], d, "empty.csv:1: empty file");
}

#[test]
fn kinematics_json_matches_spec_8() {
    let dir = tempfile::tempdir().unwrap();
    // SPEC §8's numbers are the kinematics node's defaults (k = 27), as a
    // Duckietown calibration file gives them.
    std::fs::write(
        dir.path().join("node.yaml"),
        "baseline: 0.1\ngain: 1.0\nk: 27.0\nlimit: 1.0\nradius: 0.0318\ntrim: 0.0\n",
    )
    .unwrap();
    let out = duckiebot(
        &[
            "kinematics",
            "inverse",
            "--v",
            "0",
            "--omega",
            "8",
            "--json",
            "--calibration",
            "node.yaml",
        ],
        dir.path(),
    );
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_abs_diff_eq!(v["duty_right"].as_f64().unwrap(), 0.46587, epsilon = 5e-6);
    assert!((v["duty_left"].as_f64().unwrap() + 0.46587).abs() < 5e-6);
    assert_abs_diff_eq!(v["omega"].as_f64().unwrap(), 8.0, epsilon = 1e-12);
    assert_eq!(v["icc"]["kind"], "spin");
    // Full duty on the left only: the right wheel stands, the robot pivots
    // on it, d = −L.
    let out = duckiebot(
        &[
            "kinematics",
            "forward",
            "--left",
            "1",
            "--right",
            "0",
            "--json",
            "--calibration",
            "node.yaml",
        ],
        dir.path(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["icc"]["kind"], "pivot-right");
    assert!((v["icc"]["d"].as_f64().unwrap() + 0.05).abs() < 1e-15);
    // u = 1 → φ̇ = k = 27 rad/s → v = 27·0.0318/2.
    assert_abs_diff_eq!(
        v["v"].as_f64().unwrap(),
        27.0 * 0.0318 / 2.0,
        epsilon = 1e-12
    );
    // Wheel speeds beyond the limit are clamped and say so.
    let out = duckiebot(
        &[
            "kinematics",
            "forward",
            "--left",
            "40",
            "--right",
            "40",
            "--wheel-speed",
            "--json",
            "--calibration",
            "node.yaml",
        ],
        dir.path(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["duty_left"], 1.0);
    assert_eq!(v["saturated"], true);
    // The preset itself is one robot: duty 1 is its motors' 0.6 m/s.
    let out = ok(
        &[
            "kinematics",
            "forward",
            "--left",
            "1",
            "--right",
            "1",
            "--json",
        ],
        dir.path(),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["v"].as_f64().unwrap() - 0.6).abs() < 1e-4, "{v}");
}

#[test]
fn params_print_toml_that_loads_back_with_a_calibration_on_top() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = duckiebot(&["params", "--robot", "DB18"], d);
    assert!(out.status.success());
    std::fs::write(d.join("db18.toml"), &out.stdout).unwrap();
    let again = duckiebot(&["params", "--robot", "db18.toml"], d);
    assert_eq!(again.stdout, out.stdout);
    std::fs::write(
        d.join("bot.yaml"),
        "baseline: 0.11\nradius: 0.033\ntrim: 0.04\ncalibration_time: x\n",
    )
    .unwrap();
    let cal = text(&duckiebot(&["params", "--calibration", "bot.yaml"], d).stdout);
    assert!(
        cal.contains("half_axle = 0.055")
            && cal.contains("wheel_radius_left = 0.033")
            && cal.contains("trim = 0.04"),
        "{cal}"
    );
}

#[test]
fn bench_prints_every_method() {
    let dir = tempfile::tempdir().unwrap();
    let out = duckiebot(
        &["bench", "--samples", "2000", "--runs", "1", "--json"],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "odometry/paired/euler",
        "odometry/paired/exact",
        "odometry/events/exact/interpolate",
        "odometry/events/exact/hold",
    ] {
        assert!(v["ns_per_sample"][key].as_f64().unwrap() > 0.0, "{key}");
    }
}

#[test]
fn a_closed_pipe_is_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    demo(dir.path());
    let mut child = Command::new(env!("CARGO_BIN_EXE_duckiebot"))
        .args(["odometry", "demo/figure-eight/encoders.csv"])
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away at once
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
}

#[test]
fn simulate_writes_truth_encoders_and_picture() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "step",
            "--model",
            "pwm",
            "--out",
            "step",
        ],
        d,
    );
    let truth = std::fs::read_to_string(d.join("step/truth.csv")).unwrap();
    assert_eq!(
        truth.lines().next(),
        Some("t,x,y,theta,v,omega,wheel_speed_left,wheel_speed_right")
    );
    // Full duty from 0.5 s to 2.5 s: v = 0.6 (1 − e^(−5 (t − 0.5))) on the pwm model.
    let row = truth.lines().find(|l| l.starts_with("1.5,")).unwrap();
    let v: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
    assert!(
        abs_diff_eq!(v, 0.6 * (1.0 - (-5.0f64).exp()), epsilon = 1e-4),
        "{row}"
    );
    let events = std::fs::read_to_string(d.join("step/encoders.csv")).unwrap();
    assert_eq!(events.lines().next(), Some("t,wheel,ticks"));
    // 4 s (the step's 2 s between half a second of rest and a second and a
    // half of hold) at 30 Hz per wheel, and the header.
    assert!(
        (events.lines().count() as i64 - 241).abs() <= 2,
        "{}",
        events.lines().count()
    );
    let svg = std::fs::read_to_string(d.join("step/trajectory.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("x (m)"));
}

#[test]
fn simulated_encoders_read_back_by_odometry() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "figure-eight",
            "--model",
            "dynamic",
            "--out",
            "f8",
        ],
        d,
    );
    let out = ok(
        &["odometry", "f8/encoders.csv", "--truth", "f8/truth.csv"],
        d,
    );
    let report = text(&out.stderr);
    assert!(number_after(&report, "max ") < 4.0, "{report}");
}

/// `simulate --out run.bag` is a robot's bag, not a folder: its encoder
/// and IMU topics give the poses of the same run's CSV files, to the byte
/// (gyro-aided too); its truth is the run's truth; its wheel commands are
/// there; the robot's name is in every topic.
#[test]
fn a_simulated_bag_holds_the_runs_encoders_imu_commands_and_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = [
        "simulate",
        "--scenario",
        "figure-eight",
        "--model",
        "dynamic",
    ];
    ok(&[&sim[..], &["--out", "f8"]].concat(), d);
    ok(
        &[&sim[..], &["--out", "f8.bag", "--veh", "autobot01"]].concat(),
        d,
    );
    assert!(d.join("f8.bag").is_file());
    let info = text(&ok(&["logs", "info", "f8.bag"], d).stdout);
    for topic in [
        "/autobot01/left_wheel_encoder_node/tick",
        "/autobot01/right_wheel_encoder_node/tick",
        "/autobot01/imu_node/data",
        "/autobot01/wheels_driver_node/wheels_cmd",
        "/autobot01/truth",
    ] {
        assert!(info.contains(topic), "{topic} in {info}");
    }
    ok(&["odometry", "f8.bag", "--gyro", "--out", "bag.csv"], d);
    ok(
        &[
            "odometry",
            "f8/encoders.csv",
            "--imu",
            "f8/imu.csv",
            "--out",
            "csv.csv",
        ],
        d,
    );
    let (a, b) = (
        std::fs::read(d.join("bag.csv")).unwrap(),
        std::fs::read(d.join("csv.csv")).unwrap(),
    );
    assert!(
        a.len() > 10_000 && a == b,
        "{} and {} bytes",
        a.len(),
        b.len()
    );
    // The truth found in the bag itself, as good as the CSV's.
    let report = text(&ok(&["odometry", "f8.bag", "--truth", "f8.bag"], d).stderr);
    assert!(number_after(&report, "max ") < 4.0, "{report}");
    ok(&["logs", "export", "f8.bag", "--out", "x"], d);
    let rows = |p: &str| std::fs::read_to_string(d.join(p)).unwrap().lines().count();
    assert_eq!(rows("x/truth.csv"), rows("f8/truth.csv"));
    assert!(rows("x/commands.csv") > 100, "{}", rows("x/commands.csv"));
    refused(
        &[&sim[..], &["--out", "g.bag", "--veh", "auto-bot"]].concat(),
        d,
        "--veh: 'auto-bot' is not a robot name",
    );
    assert!(!d.join("g.bag").exists());
}

/// `--calibration-dir` reads a robot's calibration folder as Duckietown
/// keeps it (`encoder/{left,right}/<veh>.yaml`, `kinematics/<veh>.yaml`),
/// says what it found, and its encoders' resolution is used: 270 ticks per
/// revolution halve every distance of a 135-tick log.
#[test]
fn a_robots_calibration_folder_sets_its_encoders_resolution() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for wheel in ["left", "right"] {
        std::fs::create_dir_all(d.join("cal/encoder").join(wheel)).unwrap();
        std::fs::write(
            d.join("cal/encoder").join(wheel).join("bot.yaml"),
            "resolution: 270\n",
        )
        .unwrap();
    }
    let log = fixture("duckie-encoders.csv");
    let log = log.to_str().unwrap();
    let with = ok(
        &["odometry", log, "--calibration-dir", "cal", "--veh", "bot"],
        d,
    );
    let without = ok(&["odometry", log], d);
    let (a, b) = (
        number_after(&text(&with.stderr), "distance "),
        number_after(&text(&without.stderr), "distance "),
    );
    assert!((a - b / 2.0).abs() < 2e-3, "{a} against {b}");
    let said = text(&with.stderr);
    assert!(
        said.contains("note: encoders: 270 ticks per revolution, from cal/encoder/left/bot.yaml and cal/encoder/right/bot.yaml")
            && said.contains("note: kinematics calibration: none at cal/kinematics/bot.yaml"),
        "{said}"
    );
    let params = text(&ok(&["params", "--calibration-dir", "cal", "--veh", "bot"], d).stdout);
    assert!(params.contains("ticks_per_revolution = 270"), "{params}");
    std::fs::write(d.join("cal/encoder/right/bot.yaml"), "resolution: -3\n").unwrap();
    refused(
        &["odometry", log, "--calibration-dir", "cal", "--veh", "bot"],
        d,
        "cal/encoder/right/bot.yaml: field 'resolution': -3 is not a resolution",
    );
}

/// The report's longest gap is `logs info`'s max gap: the longest step
/// between two messages (a 30 Hz stream's 0.033 s), not the longest of
/// the steps over a quarter second (which read 0 for a normal stream); and
/// its timing table covers the wheel commands too.
#[test]
fn the_reports_longest_gap_is_the_one_logs_info_gives() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    let doc: serde_json::Value =
        serde_json::from_slice(&ok(&["report", bag, "--out", "rep", "--json"], d).stdout).unwrap();
    let info = text(&ok(&["logs", "info", bag], d).stdout);
    for (name, topic) in [
        ("left encoder", "/duckie/left_wheel_encoder_node/tick"),
        ("right encoder", "/duckie/right_wheel_encoder_node/tick"),
    ] {
        let stream = doc["streams"]
            .as_array()
            .unwrap()
            .iter()
            .find(|s| s["name"] == name)
            .unwrap();
        let gap = stream["longest_gap"].as_f64().unwrap();
        assert!((gap - 1.0 / 30.0).abs() < 1e-3, "{name}: {gap}");
        let line = info.lines().find(|l| l.starts_with(topic)).unwrap();
        let said: f64 = line.split_whitespace().last().unwrap().parse().unwrap();
        assert!(
            (said - gap).abs() < 6e-4,
            "{name}: logs info {said}, report {gap}"
        );
    }
    // The log's wheel commands are timed too: 50 at 10 Hz.
    let commands = doc["streams"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "wheel commands")
        .expect("the commands' timing");
    assert_eq!(commands["count"], 50);
    assert!((commands["rate"].as_f64().unwrap() - 10.0).abs() < 1e-6);
}

#[test]
fn simulate_holds_each_twist_of_a_commands_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A commands file of twists, zero-order hold.
    std::fs::write(d.join("tw.csv"), "t,v,omega\n0,0.3,0\n2,0.3,1.5\n3,0,0\n").unwrap();
    let out = ok(
        &[
            "simulate",
            "--commands",
            "tw.csv",
            "--model",
            "kinematic",
            "--integrator",
            "euler",
            "--out",
            "tw",
        ],
        d,
    );
    let report = text(&out.stderr);
    assert!(
        report.contains("theta = 1.5000 rad") && report.contains("distance 0.900 m"),
        "{report}"
    );
}

#[test]
fn bad_simulation_input_exits_2_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("gap.csv"), "t,left,right\n0,0.5,0.5\n1,,0.2\n").unwrap();
    std::fs::write(d.join("nan.csv"), "t,left,right\n0,0.5,NaN\n").unwrap();
    std::fs::write(
        d.join("back.csv"),
        "t,left,right\n0,0.5,0.5\n1,0.2,0.2\n0.5,0,0\n",
    )
    .unwrap();
    refused(
        &["simulate", "--scenario", "loop", "--out", "x"],
        d,
        "unknown scenario 'loop'",
    );
    refused(
        &[
            "simulate",
            "--scenario",
            "step",
            "--model",
            "warp",
            "--out",
            "x",
        ],
        d,
        "unknown model 'warp'",
    );
    refused(
        &[
            "simulate",
            "--scenario",
            "step",
            "--integrator",
            "rk45",
            "--out",
            "x",
        ],
        d,
        "unknown integrator 'rk45'",
    );
    refused(
        &["simulate", "--scenario", "step", "--dt", "0", "--out", "x"],
        d,
        "--dt takes a number above 0 and at most 3600 s",
    );
    refused(
        &[
            "simulate",
            "--scenario",
            "step",
            "--dt",
            "-0.1",
            "--out",
            "x",
        ],
        d,
        "--dt takes a number above 0 and at most 3600 s",
    );
    refused(
        &["simulate", "--commands", "gap.csv", "--out", "x"],
        d,
        "gap.csv:3: field 'left': missing value",
    );
    refused(
        &["simulate", "--commands", "nan.csv", "--out", "x"],
        d,
        "nan.csv:2: field 'right': 'NaN' is not a finite number",
    );
    refused(
        &["simulate", "--commands", "back.csv", "--out", "x"],
        d,
        "back.csv:4: field 't': time 0.5 does not come after",
    );
    refused(
        &[
            "simulate",
            "--scenario",
            "step",
            "--slip",
            "1.5,0",
            "--out",
            "x",
        ],
        d,
        "--slip takes a number from 0 and below 1, got 1.5",
    );
    refused(&["simulate", "--out", "x"], d, "--scenario");
    assert!(
        !d.join("x").join("truth.csv").exists(),
        "no output from a refused run"
    );
}

#[test]
fn calibrate_least_squares_writes_loadable_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A robot whose left wheel is 0.5 % larger and baseline 2 % wider.
    let sim = [
        "simulate",
        "--scenario",
        "figure-eight",
        "--model",
        "kinematic",
        "--wheel-radius-left",
        "0.031959",
        "--baseline",
        "0.102",
        "--out",
        "f8",
    ];
    assert!(duckiebot(&sim, d).status.success());
    let args = [
        "calibrate",
        "least-squares",
        "--encoders",
        "f8/encoders.csv",
        "--truth",
        "f8/truth.csv",
        "--json",
        "--out",
        "cal.toml",
        "--duckietown",
        "cal.yaml",
    ];
    let out = duckiebot(&args, d);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v = estimates(&out.stdout);
    let near = |key: &str, truth: f64| {
        let (x, s) = (
            v[key].as_f64().unwrap(),
            v[format!("{key}_stderr")].as_f64().unwrap(),
        );
        assert!(
            (x / truth - 1.0).abs() < 3e-3 && s > 0.0 && s < 0.01 * truth,
            "{key}: {x} ± {s} vs {truth}"
        );
    };
    near("wheel_radius_left", 0.031959);
    near("wheel_radius_right", 0.0318);
    near("baseline", 0.102);
    let residual = &v["residual"];
    assert!(residual["after"].as_f64().unwrap() < residual["before"].as_f64().unwrap());
    // The TOML loads as a robot; the YAML as a Duckietown calibration.
    let p = text(&duckiebot(&["params", "--robot", "cal.toml"], d).stdout);
    assert!(p.contains("wheel_radius_left = 0.0319"), "{p}");
    let y = std::fs::read_to_string(d.join("cal.yaml")).unwrap();
    let key = |k: &str| -> f64 {
        let line = y
            .lines()
            .find(|l| l.starts_with(&format!("{k}: ")))
            .unwrap();
        line.split(": ").nth(1).unwrap().parse().unwrap()
    };
    // The trim that makes the 0.5 % larger left wheel drive straight:
    // (R_l − R_r)/(R_l + R_r) ≈ 0.0025.
    assert!(
        (key("baseline") / 0.102 - 1.0).abs() < 3e-3 && (key("trim") - 0.0025).abs() < 5e-4,
        "{y}"
    );
    assert!(
        duckiebot(&["params", "--calibration", "cal.yaml"], d)
            .status
            .success()
    );
}

#[test]
fn calibrate_least_squares_refuses_a_run_that_never_turns() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert!(
        duckiebot(
            &[
                "simulate",
                "--scenario",
                "straight",
                "--model",
                "kinematic",
                "--out",
                "st"
            ],
            d
        )
        .status
        .success()
    );
    refused(
        &[
            "calibrate",
            "least-squares",
            "--encoders",
            "st/encoders.csv",
            "--truth",
            "st/truth.csv",
        ],
        d,
        "the baseline cannot be estimated from this data: the run never turns",
    );
}

#[test]
fn calibrate_umbmark_refuses_a_bad_direction_and_too_few_runs_each_way() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("e.csv"), "direction,x,y\ncw,0.1,0.2\nsideways,0,0\n").unwrap();
    refused(
        &["calibrate", "umbmark", "--errors", "e.csv", "--side", "4"],
        d,
        "e.csv:3: field 'direction': expected 'cw' or 'ccw'",
    );
    std::fs::write(d.join("e.csv"), "direction,x,y\ncw,0.1,0.2\ncw,0.1,0.1\n").unwrap();
    refused(
        &["calibrate", "umbmark", "--errors", "e.csv", "--side", "4"],
        d,
        "too few counter-clockwise runs",
    );
}

#[test]
fn calibrate_gain_trim_gives_a_robot_curving_right_a_positive_trim() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = duckiebot(
        &[
            "calibrate",
            "gain-trim",
            "--speed",
            "0.3",
            "--duration",
            "5",
            "--x",
            "1.45",
            "--y",
            "-0.2",
            "--json",
        ],
        d,
    );
    let v = estimates(&out.stdout);
    assert!(
        v["trim"].as_f64().unwrap() > 0.0,
        "curving right needs a positive trim"
    );
}

#[test]
fn calibrate_motor_recovers_gain_and_time_constant_from_a_step_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A first-order motor written out by hand: τ = 0.06 s, 27 rad/s per unit duty.
    let mut csv = String::from("t,command,speed\n");
    let (mut t, mut y) = (0.0f64, 0.0f64);
    for u in [0.3, 0.6, 1.0, 0.0] {
        for _ in 0..200 {
            t += 0.005;
            let s = 27.0 * u;
            y = s + (y - s) * (-0.005f64 / 0.06).exp();
            csv += &format!("{t:.3},{u},{y}\n");
        }
    }
    std::fs::write(d.join("motor.csv"), csv).unwrap();
    let out = ok(&["calibrate", "motor", "--log", "motor.csv", "--json"], d);
    let v = estimates(&out.stdout);
    assert_abs_diff_eq!(v["slope"].as_f64().unwrap(), 27.0, epsilon = 1e-6);
    assert_abs_diff_eq!(v["time_constant"].as_f64().unwrap(), 0.06, epsilon = 1e-6);
}

#[test]
fn calibrate_motor_refuses_a_log_whose_time_stands_still() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("bad.csv"),
        "t,command,speed\n0,0.5,1\n0,0.5,2\n0.1,0.5,3\n",
    )
    .unwrap();
    refused(
        &["calibrate", "motor", "--log", "bad.csv"],
        d,
        "bad.csv:3: field 't'",
    );
}

#[test]
fn logs_info_lists_a_bag_s_topics_and_types() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    let out = ok(&["logs", "info", bag], d);
    let info = text(&out.stdout);
    assert!(
        info.contains("/duckie/left_wheel_encoder_node/tick")
            && info.contains("duckietown_msgs/WheelEncoderStamped"),
        "{info}"
    );
}

#[test]
fn a_bag_gives_the_poses_of_its_exported_csv() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    assert!(
        duckiebot(&["logs", "export", bag, "--out", "x"], d)
            .status
            .success()
    );
    // The same poses, row for row, from the bag and from its export.
    assert!(
        duckiebot(&["odometry", bag, "--out", "from-bag.csv"], d)
            .status
            .success()
    );
    assert!(
        duckiebot(&["odometry", "x/encoders.csv", "--out", "from-csv.csv"], d)
            .status
            .success()
    );
    let (a, b) = (
        std::fs::read(d.join("from-bag.csv")).unwrap(),
        std::fs::read(d.join("from-csv.csv")).unwrap(),
    );
    assert!(a.len() > 1000 && a == b);
}

#[test]
fn a_truncated_bag_is_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    // A truncated bag: exit 2 and the file named.
    let bytes = std::fs::read(bag).unwrap();
    std::fs::write(d.join("cut.bag"), &bytes[..bytes.len() / 3]).unwrap();
    refused(&["odometry", "cut.bag"], d, "cut.bag: truncated");
}

#[test]
fn an_encoder_topic_of_another_type_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    refused(
        &["odometry", bag, "--left-topic", "/mocap/duckie/pose"],
        d,
        "has type geometry_msgs/PoseStamped",
    );
}

#[test]
fn mcap_in_every_encoding_gives_the_poses_of_the_bag() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |name: &str, out: &str| {
        let f = fixture(name);
        let o = duckiebot(&["odometry", f.to_str().unwrap(), "--out", out], d);
        assert!(o.status.success(), "{name}: {}", text(&o.stderr));
        std::fs::read(d.join(out)).unwrap()
    };
    let bag = run("duckie.bag", "bag.csv");
    for e in ["ros1", "cdr", "json"] {
        assert_eq!(
            run(&format!("duckie-{e}.mcap"), &format!("{e}.csv")),
            bag,
            "{e}"
        );
    }
}

#[test]
fn odometry_writes_mcap_for_foxglove() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    ok(&["odometry", bag.to_str().unwrap(), "--out", "run.mcap"], d);
    let info = text(&duckiebot(&["logs", "info", "run.mcap"], d).stdout);
    let line = info
        .lines()
        .find(|l| l.starts_with("/duckiebot/duckiebot_odometry/odom"))
        .unwrap();
    assert!(
        line.contains("foxglove.PoseInFrame") && line.split_whitespace().nth(2) == Some("300"),
        "{info}"
    );
    assert!(info.contains("/duckiebot/left_wheel_encoder_node/tick"));
    assert_eq!(
        std::fs::read_dir(d).unwrap().count(),
        1,
        "no temporary file left"
    );
}

#[test]
fn simulate_writes_mcap_that_odometry_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "circle",
            "--model",
            "kinematic",
            "--out",
            "run.mcap",
        ],
        d,
    );
    assert!(d.join("run.svg").exists());
    let info = text(&duckiebot(&["logs", "info", "run.mcap"], d).stdout);
    assert!(
        info.contains("/duckiebot/truth") && info.contains("foxglove.PoseInFrame"),
        "{info}"
    );
    // Its ticks read back as an encoder log: odometry from the MCAP file.
    let out = ok(
        &[
            "odometry",
            "run.mcap",
            "--left-topic",
            "/duckiebot/left_wheel_encoder_node/tick",
            "--right-topic",
            "/duckiebot/right_wheel_encoder_node/tick",
        ],
        d,
    );
    assert!(
        text(&out.stderr).contains("distance 3.1"),
        "{}",
        text(&out.stderr)
    );
}

/// The poses of a pose CSV, as numbers per row.
fn pose_rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect()
}

#[test]
fn stamps_lose_nothing_in_any_time_base() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The same events: a bag (ROS stamps), its CSV in epoch seconds, and
    // the CSV in seconds from zero (1700000000 s taken off the whole
    // seconds, the fraction's digits kept as they are).
    let epoch = std::fs::read_to_string(fixture("duckie-encoders.csv")).unwrap();
    let zero: String = epoch
        .lines()
        .map(|l| match l.split_once('.') {
            Some((whole, rest)) if whole.parse::<i64>().is_ok() => {
                format!("{}.{rest}\n", whole.parse::<i64>().unwrap() - 1_700_000_000)
            }
            _ => format!("{l}\n"),
        })
        .collect();
    assert!(
        zero.lines().nth(1).unwrap().starts_with("0.0,left"),
        "{zero}"
    );
    std::fs::write(d.join("zero.csv"), zero).unwrap();
    let bag = fixture("duckie.bag");
    let csv = fixture("duckie-encoders.csv");
    for (input, out) in [
        (bag.to_str().unwrap(), "bag.csv"),
        (csv.to_str().unwrap(), "epoch.csv"),
        ("zero.csv", "zero-poses.csv"),
    ] {
        let o = duckiebot(&["odometry", input, "--out", out], d);
        assert!(o.status.success(), "{input}: {}", text(&o.stderr));
    }
    let (bag, epoch, zero) = (
        pose_rows(&d.join("bag.csv")),
        pose_rows(&d.join("epoch.csv")),
        pose_rows(&d.join("zero-poses.csv")),
    );
    assert_eq!(bag.len(), 300);
    assert_eq!((epoch.len(), zero.len()), (300, 300));
    let mut worst: f64 = 0.0;
    for ((a, b), c) in bag.iter().zip(&epoch).zip(&zero) {
        assert_eq!(a[0], b[0], "epoch stamps written back exactly");
        for k in 1..4 {
            worst = worst.max((a[k] - b[k]).abs()).max((a[k] - c[k]).abs());
        }
    }
    assert!(worst <= 1e-12, "largest difference {worst:e}");
    // The exact stamps are what a file shows: the bag's first right-wheel
    // message at 1700000000.003 s, then 30 Hz.
    let text = std::fs::read_to_string(d.join("bag.csv")).unwrap();
    assert!(text.contains("\n1700000000.033333333,"), "{}", &text[..200]);
}

#[test]
fn epoch_commands_are_simulated_over_their_own_span() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // What `logs export` writes: epoch stamps.
    std::fs::write(
        d.join("commands.csv"),
        "t,left,right\n1700000000.25,0.5,0.5\n1700000002.0,0.3,0.6\n1700000003.75,0,0\n",
    )
    .unwrap();
    ok(
        &[
            "simulate",
            "--commands",
            "commands.csv",
            "--model",
            "kinematic",
            "--out",
            "s",
        ],
        d,
    );
    // 3.5 s at 100 truth rows per second, in the commands' own clock.
    let truth = std::fs::read_to_string(d.join("s/truth.csv")).unwrap();
    let times: Vec<&str> = truth
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(times.len(), 351, "{}", times.len());
    assert_eq!(
        (times[0], times[1], times[350]),
        ("1700000000.25", "1700000000.26", "1700000003.75")
    );
    let events = std::fs::read_to_string(d.join("s/encoders.csv")).unwrap();
    let last: f64 = events
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (1_700_000_003.6..=1_700_000_003.75).contains(&last),
        "{last}"
    );
    // Half duty for 1.75 s on the kinematic model: k·u·R with the preset's
    // k = 18.868 (its motors' 0.6 m/s at full duty).
    let row = truth.lines().nth(176).unwrap();
    let x: f64 = row.split(',').nth(1).unwrap().parse().unwrap();
    assert!(
        abs_diff_eq!(x, 18.868 * 0.5 * 0.0318 * 1.75, epsilon = 1e-9),
        "{row}"
    );
}

/// The last row of a truth CSV as (x, y).
fn last_position(csv: &Path) -> (f64, f64) {
    let text = std::fs::read_to_string(csv).unwrap();
    let row: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    (row[1], row[2])
}

/// A robot with a larger left wheel (32.0 mm) and a 103 mm baseline.
const FLAWS: [&str; 4] = ["--wheel-radius-left", "0.032", "--baseline", "0.103"];

/// The flawed robot's figure eight in `d/sim`, calibrated into `cal.toml`
/// and `cal.yaml`; what the calibration printed.
fn calibrate_the_flawed_robot(d: &Path) -> Output {
    ok(
        &[
            &["simulate", "--scenario", "figure-eight", "--out", "sim"][..],
            &FLAWS,
        ]
        .concat(),
        d,
    );
    ok(
        &[
            "calibrate",
            "--out",
            "cal.toml",
            "--duckietown",
            "cal.yaml",
            "least-squares",
            "--encoders",
            "sim/encoders.csv",
            "--truth",
            "sim/truth.csv",
            "--time-offset",
            "0",
            "--marker",
            "0,0",
        ],
        d,
    )
}

#[test]
fn a_duckietown_yaml_holds_one_wheel_radius_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = calibrate_the_flawed_robot(d);
    // What Duckietown's format cannot hold is said, and measured: odometry
    // from the YAML (one radius) against the TOML (both).
    assert!(
        text(&out.stderr).contains("holds one wheel radius"),
        "{}",
        text(&out.stderr)
    );
    let rms = |robot: &[&str]| {
        let args = [
            &[
                "odometry",
                "sim/encoders.csv",
                "--truth",
                "sim/truth.csv",
                "--out",
                "o.csv",
            ][..],
            robot,
        ]
        .concat();
        number_after(&text(&ok(&args, d).stderr), "RMS ")
    };
    let (toml, yaml) = (
        rms(&["--robot", "cal.toml"]),
        rms(&["--calibration", "cal.yaml"]),
    );
    // (Measured: 26.6 mm and 176 mm; the TOML's error is what the fit's
    // 0.09 % of wheel ratio leaves over 7 m of figure eight.)
    assert!(
        toml < 30.0 && yaml > 5.0 * toml,
        "RMS {toml} mm with the TOML, {yaml} mm with the YAML"
    );
}

/// The calibrated robot is the whole robot: calibrated from its figure
/// eight, `cal.toml`'s duty mapping gives the duty cycles that drive the
/// flawed robot straight: 1.5 m with under 1 cm of drift (the nominal
/// DB21M's drift 6.9 cm).
#[test]
fn the_calibrated_robot_drives_the_flawed_one_straight() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    calibrate_the_flawed_robot(d);
    let run = |args: &[&str]| ok(args, d);
    let drift = |robot: &str| {
        let out = run(&[
            "kinematics",
            "inverse",
            "--robot",
            robot,
            "--v",
            "0.3",
            "--omega",
            "0",
            "--json",
        ]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let (l, r) = (
            v["duty_left"].as_f64().unwrap(),
            v["duty_right"].as_f64().unwrap(),
        );
        std::fs::write(
            d.join("cmd.csv"),
            format!("t,left,right\n0,{l},{r}\n5,{l},{r}\n"),
        )
        .unwrap();
        let out = format!("straight-{robot}");
        run(&[
            &[
                "simulate",
                "--model",
                "kinematic",
                "--commands",
                "cmd.csv",
                "--out",
                &out,
            ][..],
            &FLAWS,
        ]
        .concat());
        last_position(&d.join(out).join("truth.csv"))
    };
    let (x, y) = drift("cal.toml");
    assert!(
        (x - 1.5).abs() < 0.01 && y.abs() < 0.01,
        "calibrated: ({x}, {y})"
    );
    let (_, y0) = drift("DB21M");
    assert!(y0.abs() > 0.05, "nominal: {y0}");
}

/// The motor step test is a scenario whose output `calibrate
/// motor` reads as it is: on the default dynamic DB21M the steady speed is
/// the preset's own map, 18.868·u rad/s (0.6 m/s at full duty, the motors'
/// dead zone taking the driver's PWM floor: MODEL.md §8.3), with a 0.2 s
/// time constant; the calibrated robot's k is written to its precision.
#[test]
fn the_motor_step_scenario_feeds_calibrate_motor() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = ok(&["simulate", "--scenario", "motor-step", "--out", "ms"], d);
    assert!(text(&out.stderr).contains("calibrate motor --log ms/motor.csv"));
    let out = ok(
        &[
            "calibrate",
            "--out",
            "cal.toml",
            "--json",
            "motor",
            "--log",
            "ms/motor.csv",
        ],
        d,
    );
    let v = estimates(&out.stdout);
    let got = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    assert!((got("slope") / 18.868 - 1.0).abs() < 0.01, "{v}");
    assert!(got("intercept").abs() < 0.2, "{v}");
    assert!((got("time_constant") / 0.2 - 1.0).abs() < 0.02, "{v}");
    assert_abs_diff_eq!(got("dead_band"), 0.005, epsilon = 1e-12);
    let toml = std::fs::read_to_string(d.join("cal.toml")).unwrap();
    let k: f64 = toml
        .lines()
        .find_map(|l| l.strip_prefix("k = "))
        .unwrap()
        .parse()
        .unwrap();
    // Written to its precision: at the hundredth of its standard error.
    let stderr = got("slope_stderr");
    assert!(
        (k - got("slope")).abs() <= stderr / 200.0 + 1e-12,
        "{k} vs {} ± {stderr}",
        got("slope")
    );
    assert_ne!(k, got("slope"), "rounded");
}

/// UMBmark as people run it: runs differ (the random slip, seeded, so the
/// same seed repeats them and another does not), the square's side is the
/// user's (two Duckietown tiles), and the robot that steered is named as
/// given.
#[test]
fn umbmark_runs_differ_by_their_slip_and_take_the_side_and_robot_given() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rows = |name: &str| -> Vec<(String, f64, f64)> {
        std::fs::read_to_string(d.join(name))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                (
                    f[0].to_string(),
                    f[1].parse().unwrap(),
                    f[2].parse().unwrap(),
                )
            })
            .collect()
    };
    ok(&["umbmark", "--out", "a.csv"], d);
    ok(&["umbmark", "--out", "b.csv"], d);
    ok(&["umbmark", "--seed", "2", "--out", "c.csv"], d);
    let (a, b, c) = (rows("a.csv"), rows("b.csv"), rows("c.csv"));
    assert_eq!(a.len(), 10);
    assert_eq!(a, b, "one seed, one set of runs");
    assert_ne!(a, c, "another seed, other runs");
    // Five runs each way, each its own: a spread of centimetres.
    let cw: Vec<_> = a.iter().filter(|r| r.0 == "cw").collect();
    let spread = cw.iter().map(|r| r.1).fold(f64::MIN, f64::max)
        - cw.iter().map(|r| r.1).fold(f64::MAX, f64::min);
    assert!((0.005..0.2).contains(&spread), "{spread}");
    // Without the random slip every run is alike.
    ok(
        &[
            "umbmark",
            "--slip-noise",
            "0",
            "--runs",
            "2",
            "--out",
            "z.csv",
        ],
        d,
    );
    let z = rows("z.csv");
    assert_eq!((z[0].1, z[0].2), (z[1].1, z[1].2));
    // Two tiles' square, steered by a robot file: named as given.
    std::fs::write(d.join("mine.toml"), ok(&["params"], d).stdout).unwrap();
    let o = ok(
        &[
            "umbmark",
            "--side",
            "1.17",
            "--robot",
            "mine.toml",
            "--wheel-radius-left",
            "0.0322",
            "--out",
            "t.csv",
        ],
        d,
    );
    let said = text(&o.stderr);
    assert!(
        said.contains("5 squares of 1.17 m each way")
            && said.contains("steered by the odometry of mine.toml (DB21M)"),
        "{said}"
    );
    assert!(said.contains("--side 1.17"), "{said}");
    // A larger left wheel curves the robot right: the return errors grow
    // with the side (E_max,syst ∝ L², so 4 m gives about 12 times 1.17 m's).
    let e = |said: &str| number_after(said, "E_max,syst ");
    let o4 = ok(
        &[
            "umbmark",
            "--robot",
            "mine.toml",
            "--wheel-radius-left",
            "0.0322",
            "--slip-noise",
            "0",
            "--out",
            "t4.csv",
        ],
        d,
    );
    let o1 = ok(
        &[
            "umbmark",
            "--side",
            "1.17",
            "--robot",
            "mine.toml",
            "--wheel-radius-left",
            "0.0322",
            "--slip-noise",
            "0",
            "--out",
            "t1.csv",
        ],
        d,
    );
    let ratio = e(&text(&o4.stderr)) / e(&text(&o1.stderr));
    assert!((6.0..20.0).contains(&ratio), "{ratio}");
    refused(
        &["umbmark", "--side", "400", "--out", "x.csv"],
        d,
        "the side looks like centimetres",
    );
    assert!(!d.join("x.csv").exists());
}

/// The UMBmark procedure with the CLI alone. Squares steered by
/// the robot's own odometry (a DB21M that believes itself nominal, with a
/// 32.0 mm left wheel and a 103 mm baseline), their return errors into
/// `calibrate umbmark`, and the squares again with the calibrated robot:
/// E_max,syst at least 20 times smaller.
#[test]
fn the_umbmark_procedure_from_the_cli_cuts_the_error_twentyfold() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let geometry = [
        "--wheel-radius-left",
        "0.032",
        "--wheel-radius-right",
        "0.0318",
        "--baseline",
        "0.103",
    ];
    let e_max = |robot: &str, out: &str| {
        let args = [&["umbmark", "--robot", robot, "--out", out][..], &geometry].concat();
        let o = duckiebot(&args, d);
        assert!(o.status.success(), "{}", text(&o.stderr));
        number_after(&text(&o.stderr), "E_max,syst ")
    };
    let before = e_max("DB21M", "before.csv");
    let o = ok(
        &[
            "calibrate",
            "--out",
            "cal.toml",
            "umbmark",
            "--errors",
            "before.csv",
            "--side",
            "4",
        ],
        d,
    );
    // 3.6 m on a 4 m side: the report says one round cannot be enough.
    assert!(
        text(&o.stdout).contains("far beyond the small errors"),
        "{}",
        text(&o.stdout)
    );
    let after = e_max("cal.toml", "after.csv");
    assert!(
        before > 1000.0 && after < before / 20.0,
        "E_max,syst {before} mm -> {after} mm"
    );
    // The errors file is what `calibrate umbmark` reads: 5 runs each way.
    let rows = std::fs::read_to_string(d.join("after.csv")).unwrap();
    assert_eq!(rows.lines().next(), Some("direction,x,y"));
    assert_eq!(rows.lines().filter(|l| l.starts_with("cw,")).count(), 5);
    assert_eq!(rows.lines().filter(|l| l.starts_with("ccw,")).count(), 5);
}

/// Gyro-aided odometry from the CLI. The default simulation (the
/// dynamic DB21M, single-channel encoders that take their sign from the
/// last command) drives a square; at each corner the wheels still roll
/// the old way while the command has reversed, so ticks alone end half a
/// metre off (RMS 270 mm). With the simulated IMU the error is at least
/// five times smaller (measured: 6 mm), the corners are reported and marked as slip, and the same run
/// written as MCAP gives the same poses from its IMU topic.
#[test]
fn gyro_aided_odometry_of_a_slipping_square_is_five_times_closer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for out in ["s", "s.mcap"] {
        ok(&["simulate", "--scenario", "square-ccw", "--out", out], d);
    }
    let plain = ok(
        &[
            "odometry",
            "s/encoders.csv",
            "--truth",
            "s/truth.csv",
            "--out",
            "plain.csv",
        ],
        d,
    );
    let fused = duckiebot(
        &[
            "odometry",
            "s/encoders.csv",
            "--imu",
            "s/imu.csv",
            "--truth",
            "s/truth.csv",
            "--out",
            "fused.csv",
        ],
        d,
    );
    let report = text(&fused.stderr);
    assert!(fused.status.success(), "{report}");
    let rms = |r: &str| number_after(r, "RMS ");
    let (e_plain, e_fused) = (rms(&text(&plain.stderr)), rms(&report));
    assert!(e_plain > 200.0, "ticks alone: RMS {e_plain} mm");
    assert!(
        e_fused < e_plain / 5.0,
        "fused RMS {e_fused} mm vs {e_plain} mm"
    );
    assert!(report.contains("slip stretches set aside"), "{report}");
    assert!(report.contains("  slip "), "{report}");
    let csv = std::fs::read_to_string(d.join("fused.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t,x,y,theta,var_x,var_y,var_theta,gyro_bias,slip")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    let flagged = rows.iter().filter(|r| r[8] == 1.0).count();
    assert!(
        flagged > 0 && flagged < rows.len() / 10,
        "{flagged} of {} rows in slip",
        rows.len()
    );
    // The bias settles near the simulated part's (seed 0's turn-on bias).
    let bias = rows.last().unwrap()[7];
    let part = duckiebot::GyroSim::new(&duckiebot::ImuParams::default(), 0.0, 1).bias();
    assert!((bias - part).abs() < 1e-3, "bias {bias}, the part's {part}");
    ok(
        &["odometry", "s.mcap", "--gyro", "--out", "fused-mcap.csv"],
        d,
    );
    assert_eq!(
        csv,
        std::fs::read_to_string(d.join("fused-mcap.csv")).unwrap()
    );
}

/// The fixtures written by an independent library (encoders,
/// commands, truth and IMU in one bag, and as MCAP in three encodings)
/// give the same gyro-aided poses as their CSV files, byte for byte.
#[test]
fn bags_give_the_fused_poses_of_their_csv_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (enc, imu) = (fixture("duckie-encoders.csv"), fixture("duckie-imu.csv"));
    ok(
        &[
            "odometry",
            enc.to_str().unwrap(),
            "--imu",
            imu.to_str().unwrap(),
            "--out",
            "csv.csv",
        ],
        d,
    );
    let want = std::fs::read_to_string(d.join("csv.csv")).unwrap();
    assert_eq!(want.lines().count(), 301);
    for f in [
        "duckie.bag",
        "duckie-lz4.bag",
        "duckie-ros1.mcap",
        "duckie-cdr.mcap",
        "duckie-json.mcap",
    ] {
        let log = fixture(f);
        let o = duckiebot(
            &[
                "odometry",
                log.to_str().unwrap(),
                "--gyro",
                "--out",
                "log.csv",
            ],
            d,
        );
        assert!(o.status.success(), "{f}: {}", text(&o.stderr));
        assert_eq!(
            std::fs::read_to_string(d.join("log.csv")).unwrap(),
            want,
            "{f}"
        );
    }
}

/// `calibrate gyro` on a simulated desk run. The simulated IMU
/// reads 3 % high and is mounted upside down; from the spin scenario's
/// encoders and IMU the calibration finds the sign, the scale error within
/// its 3σ (and 1 %), the bias within 0.0005 rad/s of the simulated part's,
/// and writes them into the robot file, which then loads.
#[test]
fn calibrate_gyro_finds_the_sign_scale_and_bias_of_a_simulated_part() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let params = duckiebot(&["params"], d);
    let toml = text(&params.stdout)
        .replace("scale_error = 0.0", "scale_error = 0.03")
        .replace("mounting_sign = 1.0", "mounting_sign = -1.0");
    std::fs::write(d.join("part.toml"), toml).unwrap();
    ok(
        &[
            "simulate",
            "--scenario",
            "spin",
            "--model",
            "kinematic",
            "--robot",
            "part.toml",
            "--duration",
            "12",
            "--out",
            "s",
        ],
        d,
    );
    let o = ok(
        &[
            "calibrate",
            "--json",
            "--out",
            "cal.toml",
            "gyro",
            "--encoders",
            "s/encoders.csv",
            "--imu",
            "s/imu.csv",
        ],
        d,
    );
    let v = estimates(&o.stdout);
    let got = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k} in {v}"));
    let sd = |k: &str| got(&format!("{k}_stderr"));
    let scale = got("gyro_scale_error");
    assert!(
        (scale - 0.03).abs() < 0.01 && (scale - 0.03).abs() < 3.0 * sd("gyro_scale_error"),
        "{v}"
    );
    let bias = duckiebot::GyroSim::new(&duckiebot::ImuParams::default(), 0.0, 1).bias();
    assert!((got("gyro_bias") - bias).abs() < 5e-4, "{v} vs {bias}");
    let cal = std::fs::read_to_string(d.join("cal.toml")).unwrap();
    assert!(cal.contains("mounting_sign = -1.0"), "{cal}");
    ok(&["params", "--robot", "cal.toml"], d);
}

/// Found by an adversarial tester: on clean simulated runs the gyro makes
/// odometry no worse (the zero-velocity update no longer takes a slow turn
/// between ticks for rest).
#[test]
fn the_gyro_makes_odometry_of_clean_runs_no_worse() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for scenario in ["circle", "figure-eight", "straight"] {
        ok(&["simulate", "--scenario", scenario, "--out", scenario], d);
        let (enc, imu, truth) = (
            format!("{scenario}/encoders.csv"),
            format!("{scenario}/imu.csv"),
            format!("{scenario}/truth.csv"),
        );
        let plain = duckiebot(&["odometry", &enc, "--truth", &truth, "--out", "p.csv"], d);
        let fused = duckiebot(
            &[
                "odometry", &enc, "--imu", &imu, "--truth", &truth, "--out", "f.csv",
            ],
            d,
        );
        let rms = |o: &Output| number_after(&text(&o.stderr), "RMS ");
        let (p, f) = (rms(&plain), rms(&fused));
        assert!(
            f <= 1.2 * p + 0.2,
            "{scenario}: fused RMS {f} mm, ticks alone {p} mm"
        );
    }
}

/// Found by an adversarial tester: `logs export` of a log without an IMU
/// keeps a user's `imu.csv` (`t,gyro_z`), removing only an earlier
/// export's (which has the accelerations a bag's IMU always carries).
#[test]
fn an_export_without_an_imu_keeps_a_user_s_imu_csv_and_removes_an_old_export_s() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The fixture bag with its IMU topic's type made unknown.
    let bag = std::fs::read(fixture("duckie.bag")).unwrap();
    let (from, to) = (b"sensor_msgs/Imu".as_slice(), b"sensor_msgs/Imx".as_slice());
    let mut renamed = Vec::with_capacity(bag.len());
    let mut i = 0;
    while i < bag.len() {
        if bag[i..].starts_with(from) {
            renamed.extend_from_slice(to);
            i += from.len();
        } else {
            renamed.push(bag[i]);
            i += 1;
        }
    }
    std::fs::write(d.join("no-imu.bag"), renamed).unwrap();
    std::fs::create_dir(d.join("x")).unwrap();
    std::fs::write(d.join("x/imu.csv"), "t,gyro_z\n999,0.5\n").unwrap();
    ok(&["logs", "export", "no-imu.bag", "--out", "x"], d);
    assert_eq!(
        std::fs::read_to_string(d.join("x/imu.csv")).unwrap(),
        "t,gyro_z\n999,0.5\n"
    );
    ok(
        &[
            "logs",
            "export",
            fixture("duckie.bag").to_str().unwrap(),
            "--out",
            "y",
        ],
        d,
    );
    let o = duckiebot(&["logs", "export", "no-imu.bag", "--out", "y"], d);
    assert!(
        text(&o.stderr).contains("removed y/imu.csv"),
        "{}",
        text(&o.stderr)
    );
}

/// A simulated square (dynamic DB21M, single-channel encoders that
/// miscount at the corners) in `d/s`, and its report with its truth and
/// IMU in `d/r`; the page.
fn square_report(d: &Path) -> String {
    ok(&["simulate", "--scenario", "square-ccw", "--out", "s"], d);
    ok(
        &[
            "report",
            "s/encoders.csv",
            "--truth",
            "s/truth.csv",
            "--imu",
            "s/imu.csv",
            "--out",
            "r",
        ],
        d,
    );
    std::fs::read_to_string(d.join("r/report.html")).unwrap()
}

/// `duckiebot report` on a simulated square: one self-contained page with
/// every section, its pictures inline and beside it, every picture with
/// labelled axes; nothing fetched from the network.
#[test]
fn a_report_is_one_self_contained_page_with_every_section_and_labelled_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let html = square_report(d);
    for id in [
        "summary",
        "trajectory",
        "errors",
        "heading",
        "wheels",
        "timing",
        "slip",
    ] {
        assert!(
            html.contains(&format!("<h2 id=\"{id}\">")),
            "no section {id}"
        );
    }
    // Self-contained: no script, no link, no source fetched; the only
    // addresses are the SVG namespace's.
    assert!(!html.contains("<script") && !html.contains("<link") && !html.contains("src=\""));
    assert_eq!(
        html.matches("http").count(),
        html.matches("xmlns=\"http://www.w3.org/2000/svg\"").count()
    );
    for svg in [
        "trajectory",
        "error",
        "heading_error",
        "heading",
        "wheels",
        "timing",
    ] {
        let pic = std::fs::read_to_string(d.join(format!("r/{svg}.svg"))).unwrap();
        assert!(html.contains(&pic[..200]), "{svg} not inline");
        let axes = if svg == "trajectory" {
            ["x (m)", "y (m)"]
        } else {
            ["t (s)", "("]
        };
        for a in axes {
            assert!(pic.contains(a), "{svg}: no axis label {a}");
        }
    }
}

/// The summary's numbers are the odometry command's.
#[test]
fn a_report_s_summary_holds_the_odometry_command_s_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let html = square_report(d);
    // The summary's RMS errors are the odometry command's.
    let plain = duckiebot(
        &[
            "odometry",
            "s/encoders.csv",
            "--truth",
            "s/truth.csv",
            "--out",
            "p.csv",
        ],
        d,
    );
    // (The report says it to 0.1 mm, the command to 0.01 mm.)
    let rms = number_after(&text(&plain.stderr), "RMS ");
    assert!(
        [rms - 0.05, rms, rms + 0.05]
            .iter()
            .any(|v| html.contains(&format!("<td>{v:.1}</td>"))),
        "RMS {rms} not in the summary"
    );
    assert!(html.contains("slip (gyro ≠ wheels)"));
    // The same clocks: found within a few milliseconds of none.
    let offset = number_after(&html, "The truth's clock is ");
    assert!(offset < 0.005, "{offset}");
}

#[test]
fn a_report_finds_a_truth_clock_0_9_s_late() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["simulate", "--scenario", "square-ccw", "--out", "s"], d);
    // The same truth on a clock 0.9 s late: the report finds the offset.
    let truth = std::fs::read_to_string(d.join("s/truth.csv")).unwrap();
    let mut lines = truth.lines();
    let mut late = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let (t, rest) = l.split_once(',').unwrap();
        late += &format!("{},{rest}\n", t.parse::<f64>().unwrap() + 0.9);
    }
    std::fs::write(d.join("late.csv"), late).unwrap();
    ok(
        &[
            "report",
            "s/encoders.csv",
            "--truth",
            "late.csv",
            "--out",
            "r2",
        ],
        d,
    );
    let html = std::fs::read_to_string(d.join("r2/report.html")).unwrap();
    let offset = number_after(&html, "The truth's clock is ");
    assert!(
        (offset - 0.9).abs() < 0.005 && html.contains(&format!("{offset:.3} s ahead of")),
        "offset {offset}"
    );
}

/// The fixtures are one drive of a DB21M whose right tyre is 0.6 % small
/// and whose tyres touch the floor 0.102 m apart, its motion capture's
/// clock 0.9 s ahead (scripts/make_fixtures.py). `odometry --truth` finds
/// that offset from the speeds. With the robot's own geometry only the
/// ticks' rounding is left: at most a tick on each wheel, a heading within
/// 2·(2π·0.0318/135)/0.102 = 0.029 rad, a position within that times the
/// 1.23 m driven (36 mm). With the preset's nominal geometry the heading
/// ends 0.074 rad off: the difference of the two geometries' turn over the
/// final counts (824 ticks left, 833 right).
#[test]
fn the_fixtures_odometry_matches_their_truth_within_the_ticks_rounding() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let robot = text(&ok(&["params"], d).stdout)
        .lines()
        .map(|l| match l.split_once(" = ").map(|(k, _)| k) {
            Some("wheel_radius_right") => "wheel_radius_right = 0.0316".to_string(),
            Some("half_axle") => "half_axle = 0.051".to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(d.join("twin.toml"), robot).unwrap();
    let bag = fixture("duckie.bag");
    let (enc, truth) = (fixture("duckie-encoders.csv"), fixture("duckie-truth.csv"));
    let run = |log: &Path, truth: &Path, robot: &str| -> serde_json::Value {
        let o = ok(
            &[
                "odometry",
                log.to_str().unwrap(),
                "--truth",
                truth.to_str().unwrap(),
                "--robot",
                robot,
                "--json",
                "--out",
                "o.csv",
            ],
            d,
        );
        assert!(
            text(&o.stderr)
                .contains("truth: its clock 0.899 s ahead of the encoders' (found from the speeds"),
            "{}",
            text(&o.stderr)
        );
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let twin = run(&bag, &bag, "twin.toml");
    let offset = twin["clock_offset"]["value"].as_f64().unwrap();
    assert!((offset - 0.9).abs() < 0.002, "{offset}");
    let e = &twin["error"];
    let (heading, position) = (
        e["heading"]["max"].as_f64().unwrap(),
        e["max"].as_f64().unwrap(),
    );
    assert!(heading < 0.029 && position < 0.036, "{e}");
    assert!(e["compared"].as_u64().unwrap() >= 295, "{e}");
    let preset = run(&bag, &bag, "DB21M");
    let off = preset["error"]["heading"]["final"].as_f64().unwrap();
    assert!((off - 0.074).abs() < 0.005, "{off}");
    // The CSV fixtures are the bag's messages: the same comparison.
    assert_eq!(run(&enc, &truth, "DB21M")["error"], preset["error"]);
}

/// The report and `odometry --truth` put the truth on the encoders' clock
/// by one rule, so their errors are the same numbers: found, given, and
/// given as 0 (the stamps compared as they are).
#[test]
fn the_report_s_errors_are_odometry_truth_s() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    for extra in [&[][..], &["--time-offset", "0.9"], &["--time-offset", "0"]] {
        let with = |args: &[&str]| -> serde_json::Value {
            let args: Vec<&str> = args.iter().chain(extra).copied().collect();
            serde_json::from_slice(&ok(&args, d).stdout).unwrap()
        };
        let odometry = with(&["odometry", bag, "--truth", bag, "--json", "--out", "o.csv"]);
        let report = with(&["report", bag, "--truth", bag, "--json", "--out", "r"]);
        assert_eq!(
            report["methods"][0]["error"], odometry["error"],
            "{extra:?}"
        );
        assert_eq!(
            report["clock_offset"], odometry["clock_offset"],
            "{extra:?}"
        );
    }
}

/// A scenario ends with its motion: the square once round and its 1.5 s
/// settle, not the 103 s planned for the slowest robot (it stood still for
/// its last 43 s); `--duration` repeats it instead, each lap from where
/// the last ended, and the summary says which.
#[test]
fn a_scenario_ends_with_its_motion_and_duration_repeats_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let run = |args: &[&str]| -> (serde_json::Value, String) {
        let o = ok(args, d);
        (serde_json::from_slice(&o.stdout).unwrap(), text(&o.stderr))
    };
    let (v, said) = run(&[
        "simulate",
        "--scenario",
        "square-ccw",
        "--out",
        "sq",
        "--json",
    ]);
    let t = v["duration"].as_f64().unwrap();
    assert!((40.0..70.0).contains(&t), "{v}");
    assert!(
        said.contains(&format!("the square-ccw's motion ended at {t:.1} s")),
        "{said}"
    );
    assert_eq!(v["laps"], 1);
    // Back at its start (its fourth corner), facing its fourth side.
    let (x, y) = last_position(&d.join("sq/truth.csv"));
    assert!(x.hypot(y) < 0.05, "({x}, {y})");
    let (v, said) = run(&[
        "simulate",
        "--scenario",
        "circle",
        "--duration",
        "40",
        "--out",
        "c",
        "--json",
    ]);
    assert_eq!(
        (v["duration"].as_f64(), v["laps"].as_u64()),
        (Some(40.0), Some(4)),
        "{v}"
    );
    assert!(
        said.contains("3 whole laps of the circle and part of another in 40.0 s"),
        "{said}"
    );
    // Each lap of 13.2 s closes near where it began: the start, thrice.
    let truth = std::fs::read_to_string(d.join("c/truth.csv")).unwrap();
    let rows: Vec<Vec<f64>> = truth
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    let lap = 13.222;
    for k in 1..=3 {
        let r = rows
            .iter()
            .min_by(|a, b| {
                (a[0] - k as f64 * lap)
                    .abs()
                    .total_cmp(&(b[0] - k as f64 * lap).abs())
            })
            .unwrap();
        assert!(r[1].hypot(r[2]) < 0.05, "lap {k} ends at {r:?}");
    }
    // And each a circle of 0.5 m round: a metre across.
    let far = rows
        .iter()
        .filter(|r| r[0] < lap)
        .map(|r| r[2])
        .fold(0.0, f64::max);
    assert!((far - 1.0).abs() < 0.02, "{far}");
}

/// `report --method` and `--covariance` are odometry's: the same errors as
/// `odometry --method euler --truth`, the method named, and the wheels' 2σ
/// ellipses drawn; a covariance out of range refused as odometry refuses it.
#[test]
fn a_report_takes_the_odometry_s_method_and_covariance() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    let args = ["--method", "euler", "--covariance", "1e-4,1e-4"];
    let json = |a: &[&str]| -> serde_json::Value {
        serde_json::from_slice(&ok(&[a, &args[..]].concat(), d).stdout).unwrap()
    };
    let report = json(&["report", bag, "--truth", bag, "--json", "--out", "r"]);
    let odometry = json(&["odometry", bag, "--truth", bag, "--json", "--out", "o.csv"]);
    assert_eq!(report["methods"][0]["method"], "wheel odometry (euler)");
    assert_eq!(report["methods"][0]["error"], odometry["error"]);
    let svg = std::fs::read_to_string(d.join("r/trajectory.svg")).unwrap();
    assert!(svg.contains("2σ ellipses (wheel odometry)"));
    for cmd in [&["report", bag, "--out", "x"][..], &["odometry", bag]] {
        refused(
            &[cmd, &["--covariance", "2,1"]].concat(),
            d,
            "--covariance takes two numbers k_r,k_l from 0 to 1",
        );
    }
}

/// A bag that carries its motion capture is compared with it without
/// --truth (as --gyro takes its IMU), and says so; the same numbers as
/// naming it. A log with no truth cannot be calibrated, said plainly.
#[test]
fn a_report_finds_the_truth_a_bag_holds() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    let o = ok(&["report", bag, "--calibrate", "--json", "--out", "a"], d);
    assert!(
        text(&o.stderr).contains(
            "note: the truth is the log's own /mocap/duckie/pose (give --truth for another)"
        ),
        "{}",
        text(&o.stderr)
    );
    let own: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let named: serde_json::Value = serde_json::from_slice(
        &ok(
            &[
                "report",
                bag,
                "--truth",
                bag,
                "--calibrate",
                "--json",
                "--out",
                "b",
            ],
            d,
        )
        .stdout,
    )
    .unwrap();
    assert_eq!(own["methods"], named["methods"]);
    assert_eq!(
        own["calibration"]["estimates"],
        named["calibration"]["estimates"]
    );
    assert!(
        own["methods"][0]["error"]["rms"].as_f64().unwrap() < 0.05,
        "{own}"
    );
    let enc = fixture("duckie-encoders.csv");
    refused(
        &["report", enc.to_str().unwrap(), "--calibrate", "--out", "c"],
        d,
        "a calibration needs a ground truth",
    );
    assert!(!d.join("c").exists());
}

/// The fixture bag with its own IMU: every stream counted, and the bag's
/// wheel commands beside the wheel speeds.
#[test]
fn a_report_of_a_bag_counts_its_streams_and_draws_its_commands() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    ok(
        &[
            "report",
            bag.to_str().unwrap(),
            "--gyro",
            "--truth",
            bag.to_str().unwrap(),
            "--out",
            "b",
        ],
        d,
    );
    let html = std::fs::read_to_string(d.join("b/report.html")).unwrap();
    assert!(
        html.contains("<td>IMU</td><td>150</td><td>30.00</td>"),
        "IMU stream row missing"
    );
    assert!(html.contains("<td>left encoder</td><td>150</td><td>30.00</td>"));
    // The bag's wheel commands beside the wheel speeds.
    let wheels = std::fs::read_to_string(d.join("b/wheels.svg")).unwrap();
    assert!(wheels.contains("left command") && wheels.contains("right command"));
}

/// The kinematic spin simulated into `d/s`, with its `--json` summary.
fn simulated_spin(d: &Path) -> Output {
    ok(
        &[
            "simulate",
            "--scenario",
            "spin",
            "--model",
            "kinematic",
            "--out",
            "s",
            "--json",
        ],
        d,
    )
}

// `--json` summaries for odometry (with and without a gyro), `logs info`
// and `simulate`: one object each, parsed, with their keys; the numbers
// are the report's.

#[test]
fn simulate_s_json_summary_has_its_keys() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = simulated_spin(d);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "model",
        "integrator",
        "steps",
        "dt",
        "duration",
        "final_pose",
        "distance",
        "files",
    ] {
        assert!(!v[k].is_null(), "simulate: no {k} in {v}");
    }
    assert_eq!(v["model"], "kinematic");
    assert!(
        (v["final_pose"]["theta"].as_f64().unwrap() - std::f64::consts::TAU).abs() < 0.02,
        "{v}"
    );
    assert_eq!(v["files"].as_array().unwrap().len(), 6);
}

#[test]
fn odometry_s_json_summary_has_its_keys_and_the_printed_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulated_spin(d);
    let o = ok(
        &[
            "odometry",
            "s/encoders.csv",
            "--imu",
            "s/imu.csv",
            "--truth",
            "s/truth.csv",
            "--out",
            "o.csv",
            "--json",
        ],
        d,
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in [
        "log",
        "rows",
        "t_first",
        "t_last",
        "duration",
        "distance",
        "final_pose",
        "error",
        "gyro",
    ] {
        assert!(!v[k].is_null(), "odometry: no {k} in {v}");
    }
    let rms = number_after(&text(&o.stderr), "RMS ");
    assert!(
        (v["error"]["rms"].as_f64().unwrap() * 1e3 - rms).abs() < 0.01,
        "{v} vs {rms}"
    );
    assert_eq!(v["gyro"]["fusion"], "ekf");
    // The truth has headings: the heading error too, the gyro-aided spin's
    // within a few hundredths of a radian, its RMS between 0 and its max.
    let h = &v["error"]["heading"];
    let (fin, rms, max) = (
        h["final"].as_f64().unwrap(),
        h["rms"].as_f64().unwrap(),
        h["max"].as_f64().unwrap(),
    );
    assert!(fin < 0.05 && rms > 0.0 && rms <= max && fin <= max, "{h}");
}

#[test]
fn odometry_json_without_out_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    simulated_spin(d);
    refused(
        &["odometry", "s/encoders.csv", "--json"],
        d,
        "give --out for the poses",
    );
}

#[test]
fn logs_info_s_json_lists_topics_with_their_counts_and_rates() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let o = duckiebot(&["logs", "info", bag.to_str().unwrap(), "--json"], d);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topics = v["topics"].as_array().unwrap();
    assert_eq!(topics.len(), 5);
    let imu = topics
        .iter()
        .find(|t| t["type"] == "sensor_msgs/Imu")
        .unwrap();
    // 150 samples 33 333 333 ns apart: 30 Hz to 1e-8.
    assert_eq!(imu["count"].as_u64(), Some(150));
    let rate = imu["rate"].as_f64().unwrap();
    assert!((rate - 30.0).abs() < 1e-6, "{rate}");
}

/// Every subcommand's `--help` ends with examples, and every
/// example runs as written on `duckiebot demo`'s outputs.
#[test]
fn every_help_example_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(&["demo"], d);
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_duckiebot"));
    let path = format!(
        "{}:{}",
        exe.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut ran = 0;
    // Every subcommand, and every leaf below one (`calibrate
    // least-squares`, `logs info`, …), from the help's own lists.
    let mut subs: Vec<Vec<String>> = Vec::new();
    for sub in [
        "params",
        "kinematics",
        "odometry",
        "report",
        "logs",
        "simulate",
        "demo",
        "calibrate",
        "umbmark",
        "bench",
    ] {
        subs.push(vec![sub.to_string()]);
        let help = text(&duckiebot(&[sub, "--help"], d).stdout);
        if let Some(list) = help.split("Commands:\n").nth(1) {
            for line in list.lines().take_while(|l| l.starts_with("  ")) {
                let leaf = line.split_whitespace().next().unwrap();
                if leaf != "help" {
                    subs.push(vec![sub.to_string(), leaf.to_string()]);
                }
            }
        }
    }
    assert!(subs.len() >= 20, "{subs:?}");
    for sub in &subs {
        let args: Vec<&str> = sub.iter().map(String::as_str).chain(["--help"]).collect();
        let help = text(&duckiebot(&args, d).stdout);
        let sub = sub.join(" ");
        // Said to run on the demo's outputs only where they do.
        assert_eq!(
            help.contains("Examples (on `duckiebot demo`'s outputs):"),
            help.contains("duckiebot-demo/"),
            "{sub}"
        );
        let examples: Vec<&str> = help
            .lines()
            .filter_map(|l| l.strip_prefix("  $ "))
            .collect();
        assert!(
            !examples.is_empty(),
            "{sub} --help has no examples:\n{help}"
        );
        for e in examples {
            let o = std::process::Command::new("sh")
                .args(["-c", e])
                .current_dir(d)
                .env("PATH", &path)
                .output()
                .unwrap();
            assert!(o.status.success(), "`{e}` failed: {}", text(&o.stderr));
            ran += 1;
        }
    }
    assert!(ran >= 30, "{ran} examples");
}

/// `simulate` draws the truth with the odometry of its own
/// encoders over it (on a robot 1 % off in its left wheel, the odometry of
/// the robot file drifts from the truth: both lines are there), and writes
/// the speed and heading over time, each with labelled axes.
#[test]
fn simulate_draws_its_odometry_speed_and_heading() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "circle",
            "--model",
            "kinematic",
            "--wheel-radius-left",
            "0.0315",
            "--out",
            "s",
        ],
        d,
    );
    let traj = std::fs::read_to_string(d.join("s/trajectory.svg")).unwrap();
    assert!(traj.contains("truth") && traj.contains("odometry of its encoders"));
    for (name, labels) in [
        ("speed", ["t (s)", "v (m/s), ω (rad/s)"]),
        ("heading", ["t (s)", "θ (rad)"]),
    ] {
        let svg = std::fs::read_to_string(d.join(format!("s/{name}.svg"))).unwrap();
        for l in labels {
            assert!(svg.contains(l), "{name}: no {l}");
        }
    }
}

/// The demo's report holds what the demo prints: the 24 rows of
/// every path, method and pairing, and the dynamic model's runs with
/// single-channel and quadrature encoders (the same page pieces as
/// `report`).
#[test]
fn the_demo_report_holds_what_the_demo_prints() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = demo(d);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let html = std::fs::read_to_string(d.join("demo/report.html")).unwrap();
    let printed = text(&o.stdout);
    let mut rows = 0;
    for line in printed.lines() {
        let cells: Vec<&str> = line.split_whitespace().collect();
        if cells.len() == 7 && ["circle", "square", "figure-eight"].contains(&cells[0]) {
            let row: String = cells.iter().map(|c| format!("<td>{c}</td>")).collect();
            assert!(html.contains(&row), "the report lacks the row {line}");
            rows += 1;
        }
    }
    assert_eq!(rows, 24);
    assert!(html.contains("<td>square-ccw</td><td>quadrature</td>"));
    assert!(html.contains("<td>square-ccw</td><td>single-channel</td>"));
    // Its closing line runs as printed (the tool named as it was run).
    let try_line = printed
        .lines()
        .find_map(|l| l.strip_prefix("Try: "))
        .unwrap();
    assert!(
        try_line.starts_with(env!("CARGO_BIN_EXE_duckiebot")),
        "{try_line}"
    );
    let o = std::process::Command::new("sh")
        .args(["-c", try_line])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(
        o.status.success() && d.join("circle-odometry.csv").is_file(),
        "{}",
        text(&o.stderr)
    );
    // The pictures are of the interesting case: the square, where the
    // single-channel encoders fail and quadrature ones do not.
    for encoders in ["single-channel", "quadrature"] {
        let title = format!("square-ccw on the dynamic model, {encoders} encoders");
        assert!(html.contains(&title), "no picture of {title}");
    }
}

/// `report --calibrate` on a robot whose left wheel is 0.0315 m
/// and baseline 0.103 m (quadrature encoders): the calibration section
/// gives the left radius within 0.5 % and the baseline within 1 %, and the
/// calibrated odometry's RMS error in the summary is a fifth of the
/// nominal robot's or less.
#[test]
fn report_calibrate_recovers_the_robot_and_cuts_the_rms_fivefold() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "square-ccw",
            "--quadrature",
            "--wheel-radius-left",
            "0.0315",
            "--baseline",
            "0.103",
            "--out",
            "s",
        ],
        d,
    );
    ok(
        &[
            "report",
            "s/encoders.csv",
            "--truth",
            "s/truth.csv",
            "--calibrate",
            "--out",
            "r",
        ],
        d,
    );
    let html = std::fs::read_to_string(d.join("r/report.html")).unwrap();
    assert!(html.contains("<h2 id=\"calibration\">"));
    let cell_after = |key: &str, nth: usize| -> f64 {
        let row = html.split(&format!("<td>{key}</td>")).nth(1).unwrap();
        row.split("<td>")
            .nth(nth)
            .unwrap()
            .split("</td>")
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!((cell_after("wheel_radius_left", 2) / 0.0315 - 1.0).abs() < 5e-3);
    assert!((cell_after("baseline", 2) / 0.103 - 1.0).abs() < 1e-2);
    let rms = |label: &str| cell_after(label, 9);
    let (before, after) = (
        rms("wheel odometry (exact)"),
        rms("wheel odometry, calibrated (in-sample)"),
    );
    assert!(
        after < before / 5.0,
        "RMS {after} mm calibrated vs {before} mm"
    );
}

/// A TOML the tool writes carries no arithmetic noise: every
/// number has at most 12 significant digits (the DB21M's estimated motor
/// constants 6), in the preset and in a calibration's output.
#[test]
fn written_toml_numbers_carry_no_arithmetic_noise() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(
        &[
            "simulate",
            "--scenario",
            "square-ccw",
            "--quadrature",
            "--wheel-radius-left",
            "0.0315",
            "--out",
            "s",
        ],
        d,
    );
    ok(
        &[
            "calibrate",
            "--out",
            "cal.toml",
            "least-squares",
            "--encoders",
            "s/encoders.csv",
            "--truth",
            "s/truth.csv",
            "--time-offset",
            "0",
        ],
        d,
    );
    // The fitted values are written to their precision: rounded at the
    // hundredth of their standard error (here 1.1e-5 m: 7 decimals).
    let fit = estimates(
        &ok(
            &[
                "calibrate",
                "--json",
                "least-squares",
                "--encoders",
                "s/encoders.csv",
                "--truth",
                "s/truth.csv",
                "--time-offset",
                "0",
            ],
            d,
        )
        .stdout,
    );
    let cal = std::fs::read_to_string(d.join("cal.toml")).unwrap();
    for (key, field, half) in [
        ("wheel_radius_left", "wheel_radius_left", 1.0),
        ("wheel_radius_right", "wheel_radius_right", 1.0),
        ("baseline", "half_axle", 0.5),
    ] {
        let (value, stderr) = (
            fit[key].as_f64().unwrap() * half,
            fit[format!("{key}_stderr")].as_f64().unwrap() * half,
        );
        let written = cal
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{field} = ")))
            .unwrap();
        let decimals = written.split('.').nth(1).unwrap().len() as i32;
        assert_eq!(
            decimals,
            2 - stderr.log10().floor() as i32,
            "{field} = {written} ± {stderr}"
        );
        let w: f64 = written.parse().unwrap();
        assert!(
            (w - value).abs() <= 0.5 * 10f64.powi(-decimals) + 1e-15,
            "{w} {value}"
        );
        assert!((w - value).abs() <= stderr / 20.0, "{w} {value} {stderr}");
    }
    let preset = text(&duckiebot(&["params"], d).stdout);
    assert!(preset.contains("friction = 0.00000069536\n"), "{preset}");
    for toml in [preset, std::fs::read_to_string(d.join("cal.toml")).unwrap()] {
        for line in toml.lines() {
            let Some((_, v)) = line.split_once(" = ") else {
                continue;
            };
            if v.parse::<f64>().is_err() {
                continue;
            }
            let digits = v
                .trim_start_matches('-')
                .split('e')
                .next()
                .unwrap()
                .replace('.', "");
            let significant = digits.trim_start_matches('0').trim_end_matches('0').len();
            assert!(significant <= 12, "{line}");
        }
    }
}

/// A log of a huge time span, `d/huge.csv`.
fn huge_span_log(d: &Path) {
    std::fs::write(
        d.join("huge.csv"),
        "t,left,right\n0,0,0\n0.01,1,1\n0.02,2,2\n1000000000,10,10\n",
    )
    .unwrap();
}

/// Found by an adversarial tester: a log of a huge time span with a truth
/// gives a report at once (the clock offset's search refused by its size,
/// not an allocation of 400 GB).
#[test]
fn a_report_of_a_huge_time_span_bounds_the_clock_offset_s_search() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    huge_span_log(d);
    std::fs::write(
        d.join("truth.csv"),
        "t,x,y\n0,0,0\n0.01,0.001,0\n0.02,0.002,0\n",
    )
    .unwrap();
    ok(
        &["report", "huge.csv", "--truth", "truth.csv", "--out", "r"],
        d,
    );
    let html = std::fs::read_to_string(d.join("r/report.html")).unwrap();
    // (Refused as the log is read: it runs past what a calibration takes.)
    assert!(
        html.contains("runs on past 20000 s"),
        "the offset's search was not bounded"
    );
}

/// Found by an adversarial tester: a file name with a control character
/// leaves the pictures valid XML.
#[test]
fn a_file_name_with_a_control_character_leaves_the_pictures_valid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    huge_span_log(d);
    let named = "bad\u{1}.csv";
    std::fs::copy(d.join("huge.csv"), d.join(named)).unwrap();
    ok(&["report", named, "--out", "b"], d);
    let svg = std::fs::read_to_string(d.join("b/trajectory.svg")).unwrap();
    assert!(
        !svg.chars()
            .any(|c| c.is_control() && c != '\n' && c != '\t' && c != '\r')
    );
}

/// Found by an adversarial tester: a log through a pipe is refused (the
/// report reads it several times).
#[cfg(unix)]
#[test]
fn a_report_reads_a_redirected_file_but_refuses_a_pipe() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    huge_span_log(d);
    let o = std::process::Command::new("sh")
        .args([
            "-c",
            &format!(
                "{} report /dev/stdin --out p < huge.csv",
                env!("CARGO_BIN_EXE_duckiebot")
            ),
        ])
        .current_dir(d)
        .output()
        .unwrap();
    // A redirected file is a file: read as one, and its report written;
    // a pipe is not.
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(d.join("p/report.html").exists());
    let o = std::process::Command::new("sh")
        .args([
            "-c",
            &format!(
                "cat huge.csv | {} report /dev/stdin --out q",
                env!("CARGO_BIN_EXE_duckiebot")
            ),
        ])
        .current_dir(d)
        .output()
        .unwrap();
    assert_exit(
        "cat huge.csv | report /dev/stdin",
        &o,
        2,
        "not a regular file",
    );
}

/// `man` prints any subcommand's page, a leaf's too, and `man --dir`
/// writes every page, so each `duckiebot-…(1)` a page refers to exists;
/// bash completion offers the presets for --robot.
#[test]
fn man_writes_every_page_the_pages_refer_to_and_refuses_an_unknown_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let man = duckiebot(&["man", "report"], d);
    assert!(man.status.success() && text(&man.stdout).contains("duckiebot\\-report"));
    let leaf = text(&ok(&["man", "calibrate", "least-squares"], d).stdout);
    assert!(
        leaf.contains(".TH duckiebot-calibrate-least-squares 1"),
        "{leaf}"
    );
    assert!(
        leaf.contains("\\fBduckiebot calibrate least\\-squares\\fR"),
        "{leaf}"
    );
    assert!(leaf.contains("Examples"), "{leaf}");
    refused(&["man", "nope"], d, "no subcommand 'nope': one of params");
    refused(&["man", "calibrate", "nope"], d, "calibrate least-squares");
    ok(&["man", "--dir", "m"], d);
    let pages: Vec<String> = std::fs::read_dir(d.join("m"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".1"))
        .collect();
    assert!(pages.len() >= 20, "{pages:?}");
    for page in &pages {
        let body = std::fs::read_to_string(d.join("m").join(page)).unwrap();
        for r in body.split("duckiebot\\-").skip(1) {
            let Some((name, _)) = r.split_once("(1)") else {
                continue;
            };
            if name
                .chars()
                .all(|c| c.is_ascii_lowercase() || c == '\\' || c == '-')
            {
                let file = format!("duckiebot-{}.1", name.replace("\\-", "-"));
                assert!(pages.contains(&file), "{page} refers to {file}");
            }
        }
    }
    let bash = text(&ok(&["completions", "bash"], d).stdout);
    let robot = bash
        .split("--robot)")
        .nth(1)
        .unwrap()
        .split(";;")
        .next()
        .unwrap();
    assert!(PRESETS.iter().all(|p| robot.contains(p)), "{robot}");
}

const PRESETS: [&str; 4] = ["DB21M", "DB21J", "DB19", "DB18"];

#[test]
fn odometry_writes_a_ros1_bag_whose_poses_read_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let log = fixture("duckie-encoders.csv");
    let log = log.to_str().unwrap();
    ok(
        &[
            "odometry",
            log,
            "--covariance",
            "0.01,0.01",
            "--out",
            "run.bag",
        ],
        d,
    );
    let info = text(&duckiebot(&["logs", "info", "run.bag"], d).stdout);
    for (topic, tp) in [
        ("/duckiebot/duckiebot_odometry/odom", "nav_msgs/Odometry"),
        ("/tf", "tf2_msgs/TFMessage"),
    ] {
        let line = info.lines().find(|l| l.starts_with(topic)).unwrap();
        assert_eq!(
            line.split_whitespace().take(3).collect::<Vec<_>>(),
            [topic, tp, "300"],
            "{info}"
        );
    }
    // The bag's odometry read back as a pose topic is the CSV run's own
    // estimate: no error at all.
    let out = ok(
        &[
            "odometry",
            log,
            "--truth",
            "run.bag",
            "--truth-topic",
            "/duckiebot/duckiebot_odometry/odom",
            "--time-offset",
            "0",
            "--out",
            "run.csv",
            "--json",
        ],
        d,
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["compared"], 300, "{v}");
    assert!(v["error"]["max"].as_f64().unwrap() < 1e-12, "{v}");
    // Nothing left beside it but the two outputs.
    let mut names: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["run.bag", "run.csv"]);
}

#[test]
fn a_bag_output_onto_a_fifo_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let log = fixture("duckie-encoders.csv");
    let log = log.to_str().unwrap();
    // A FIFO (as a process substitution would be) is refused before any
    // work, and is still a FIFO.
    let fifo = d.join("out.bag");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    refused(
        &["odometry", log, "--out", "out.bag"],
        d,
        "out.bag: is a FIFO: a ROS 1 bag is finished by going back",
    );
    use std::os::unix::fs::FileTypeExt;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
}

#[test]
fn a_bag_output_onto_a_device_is_written_into() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let log = fixture("duckie-encoders.csv");
    let log = log.to_str().unwrap();
    // A null device (made here, as root: 1,3 is /dev/null's) can seek:
    // written into, and still a device.
    let null = d.join("null.bag");
    if std::process::Command::new("mknod")
        .args([null.to_str().unwrap(), "c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success())
    {
        ok(&["odometry", log, "--out", "null.bag"], d);
        assert!(
            std::fs::metadata(&null)
                .unwrap()
                .file_type()
                .is_char_device()
        );
    }
}

#[test]
fn times_before_1970_cannot_go_into_a_bag_and_the_old_file_stays() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Times before 1970 cannot be ROS times: refused as bad input, and
    // the old file stays.
    std::fs::write(
        d.join("neg.csv"),
        "t,left,right\n-2.0,0,0\n-1.0,10,12\n0.5,20,24\n",
    )
    .unwrap();
    std::fs::write(d.join("old.bag"), "old").unwrap();
    refused(
        &["odometry", "neg.csv", "--out", "old.bag"],
        d,
        "time -2.0 s cannot be a ROS 1 time",
    );
    assert_eq!(std::fs::read(d.join("old.bag")).unwrap(), b"old");
}

/// A report whose calibration cannot run is still written, its section
/// saying why (here: one mean speed throughout, so no clock offset shows in
/// the speeds), and `--time-offset` lets it run.
#[test]
fn a_report_keeps_going_when_calibration_cannot_and_time_offset_lets_it_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut cmd = String::from("t,left,right\n");
    for k in 0..=3000 {
        let t = k as f64 * 0.2;
        let s = 0.2 * (0.21 * t).sin() + 0.1 * (0.05 * t).sin();
        cmd += &format!("{t:.1},{:.4},{:.4}\n", 0.45 - s, 0.45 + s);
    }
    std::fs::write(d.join("cmd.csv"), cmd).unwrap();
    // (The kinematic model: the speed is the duties' sum exactly; the
    // chassis of the dynamic model sways it in the turns, and that shows.)
    ok(
        &[
            "simulate",
            "--commands",
            "cmd.csv",
            "--model",
            "kinematic",
            "--out",
            "s",
        ],
        d,
    );
    let args = [
        "report",
        "s/encoders.csv",
        "--truth",
        "s/truth.csv",
        "--calibrate",
        "--out",
        "r",
    ];
    let out = ok(&args, d);
    assert!(
        text(&out.stderr).contains("warning: not calibrated: the clock offset cannot be estimated"),
        "{}",
        text(&out.stderr)
    );
    let html = std::fs::read_to_string(d.join("r/report.html")).unwrap();
    assert!(html.contains("(MODEL.md §9.2) failed: the clock offset cannot be estimated"));
    assert!(html.contains("id=\"trajectory\"") && !html.contains("wheel odometry, calibrated"));
    let mut given = args.to_vec();
    given.extend(["--time-offset", "0"]);
    ok(&given, d);
    let html = std::fs::read_to_string(d.join("r/report.html")).unwrap();
    assert!(
        html.contains("wheel odometry, calibrated (in-sample)"),
        "calibrated"
    );
    assert!(
        html.contains("The calibrated row is <em>in-sample</em>"),
        "labelled"
    );
    assert!(html.contains("0.000 s ahead of the encoders' (given with"));
}

/// A simulation's own MCAP file is its truth (foxglove.PoseInFrame reads
/// back).
#[test]
fn a_simulation_s_mcap_file_is_its_own_truth_in_a_report() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The simulation's MCAP file: encoders, IMU and truth from one file.
    ok(&["simulate", "--scenario", "circle", "--out", "s.mcap"], d);
    ok(
        &[
            "report", "s.mcap", "--gyro", "--truth", "s.mcap", "--out", "m",
        ],
        d,
    );
    let html = std::fs::read_to_string(d.join("m/report.html")).unwrap();
    assert!(html.contains("id=\"errors\""), "errors against the truth");
}

// From a third adversarial tester: reports against a truth on another
// clock, their options, their files; the truth topic; a bag's size.

/// A simulated circle in `d/c`, and its truth 100 s late in `d/late.csv`.
fn circle_with_a_late_truth(d: &Path) {
    ok(&["simulate", "--scenario", "circle", "--out", "c"], d);
    let truth = std::fs::read_to_string(d.join("c/truth.csv")).unwrap();
    let mut shifted = String::new();
    for (i, line) in truth.lines().enumerate() {
        match (i, line.split_once(',')) {
            (0, _) | (_, None) => shifted += line,
            (_, Some((t, rest))) => {
                shifted += &format!("{},{rest}", t.parse::<f64>().unwrap() + 100.0)
            }
        }
        shifted += "\n";
    }
    std::fs::write(d.join("late.csv"), shifted).unwrap();
}

/// The cells of the summary's wheel-odometry row of the report in `d/dir`.
fn wheel_odometry_summary(d: &Path, dir: &str) -> String {
    let html = std::fs::read_to_string(d.join(dir).join("report.html")).unwrap();
    html.split("<tr><td>wheel odometry (exact)</td>")
        .nth(1)
        .unwrap()
        .split("</tr>")
        .next()
        .unwrap()
        .to_owned()
}

/// The report compares the truth moved onto the encoders' clock by
/// `--time-offset`.
#[test]
fn a_report_compares_the_truth_moved_by_time_offset() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    circle_with_a_late_truth(d);
    let summary = |dir: &str| wheel_odometry_summary(d, dir);
    let enc = "c/encoders.csv";
    let same = ["--time-offset", "0"];
    ok(
        &[
            &["report", enc, "--truth", "c/truth.csv", "--out", "r0"][..],
            &same,
        ]
        .concat(),
        d,
    );
    ok(
        &[
            "report",
            enc,
            "--truth",
            "late.csv",
            "--time-offset",
            "100",
            "--out",
            "r1",
        ],
        d,
    );
    assert_eq!(summary("r0"), summary("r1"));
    assert!(!summary("r0").contains("–"), "{}", summary("r0"));
}

/// No estimate inside the truth's span shows "–", not NaN.
#[test]
fn a_report_with_nothing_in_the_truth_s_span_shows_dashes_not_nan() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    circle_with_a_late_truth(d);
    let summary = |dir: &str| wheel_odometry_summary(d, dir);
    let enc = "c/encoders.csv";
    // 1e9 s away: nothing compared.
    ok(
        &[
            "report",
            enc,
            "--truth",
            "late.csv",
            "--time-offset",
            "1e9",
            "--out",
            "r2",
        ],
        d,
    );
    assert!(
        summary("r2").ends_with("<td>–</td><td>–</td><td>–</td>"),
        "{}",
        summary("r2")
    );
    assert!(!summary("r2").contains("NaN"));
}

#[test]
fn report_refuses_a_max_offset_or_time_offset_out_of_range() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    circle_with_a_late_truth(d);
    let enc = "c/encoders.csv";
    for (bad, says) in [
        (
            ["--max-offset", "0"],
            "--max-offset takes a number above 0 and at most 60 s, got 0",
        ),
        (
            ["--max-offset", "-1"],
            "--max-offset takes a number above 0 and at most 60 s, got -1",
        ),
        (
            ["--time-offset", "1e300"],
            "--time-offset takes a number from -1e10 to 1e10 s, got 1e300",
        ),
    ] {
        let mut a = vec!["report", enc, "--truth", "late.csv", "--out", "r3"];
        a.extend(bad);
        refused(&a, d, says);
    }
}

#[test]
fn report_gyro_without_an_imu_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    circle_with_a_late_truth(d);
    let enc = "c/encoders.csv";
    refused(
        &["report", enc, "--gyro", "--out", "r3"],
        d,
        "c/encoders.csv: the IMU topic of the log itself needs a bag or MCAP file, and this is neither: give --imu",
    );
}

#[test]
fn a_report_that_cannot_write_one_of_its_files_writes_none() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    circle_with_a_late_truth(d);
    let enc = "c/encoders.csv";
    // One of the files cannot be written (a folder holds its name): none
    // of the others is.
    std::fs::create_dir_all(d.join("r4/timing.svg")).unwrap();
    refused(
        &["report", enc, "--out", "r4"],
        d,
        "r4/timing.svg: is a folder, expected a file name",
    );
    let left: Vec<_> = std::fs::read_dir(d.join("r4"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, ["timing.svg"], "{left:?}");
}

#[test]
fn truth_topic_names_a_topic_of_the_truth_file_not_of_the_log() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The truth topic of the truth file, not of the log.
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    ok(&["odometry", bag, "--out", "run.bag"], d);
    let out = ok(
        &[
            "odometry",
            bag,
            "--truth",
            "run.bag",
            "--truth-topic",
            "/duckiebot/duckiebot_odometry/odom",
            "--time-offset",
            "0",
            "--out",
            "o.csv",
            "--json",
        ],
        d,
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["error"]["compared"], 300, "{v}");
}

#[test]
fn a_bag_beyond_max_output_is_refused_and_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bag = fixture("duckie.bag");
    let bag = bag.to_str().unwrap();
    refused(
        &[
            "odometry",
            bag,
            "--out",
            "big.bag",
            "--max-output",
            "100000",
        ],
        d,
        "the bag would be larger than 100000 bytes",
    );
    assert!(!d.join("big.bag").exists());
}

/// Stamps before 1970 are refused by every output that cannot hold them
/// (a bag and an MCAP file alike, never written as 0), leaving no file;
/// a CSV keeps them as they are.
#[test]
fn a_stamp_before_1970_is_refused_by_a_bag_and_an_mcap_file_alike() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("neg.csv"),
        "t,left,right\n-1.0,0,0\n-0.5,10,10\n0.5,20,20\n",
    )
    .unwrap();
    for out in ["o.bag", "o.mcap"] {
        refused(
            &["odometry", "neg.csv", "--out", out],
            d,
            &format!("neg.csv into {out}: time -1.0 s cannot be a ROS 1 time"),
        );
        assert!(!d.join(out).exists(), "{out} left behind");
    }
    ok(&["odometry", "neg.csv", "--out", "o.csv"], d);
    let rows = std::fs::read_to_string(d.join("o.csv")).unwrap();
    assert!(rows.lines().nth(1).unwrap().starts_with("-1.0,"), "{rows}");
    // A simulation of commands stamped so, into MCAP: the same refusal.
    std::fs::write(
        d.join("cmd.csv"),
        "t,left,right\n-1.0,0.3,0.3\n0.5,0.3,0.3\n1.0,0,0\n",
    )
    .unwrap();
    refused(
        &["simulate", "--commands", "cmd.csv", "--out", "s.mcap"],
        d,
        "s.mcap: time -1.0 s cannot be a ROS 1 time",
    );
    assert!(!d.join("s.mcap").exists());
    let left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .collect();
    assert_eq!(left.len(), 3, "{left:?}");
}

/// The fixture bag with its index damaged in the ways a copy or a crash
/// damages one, by name: each has all its messages (in one chunk ending
/// at byte 147 002; the index starts at 159 277).
fn damaged_indexes(bytes: &[u8]) -> Vec<(&'static str, Vec<u8>)> {
    let index_pos = |b: &[u8]| {
        let at = b.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
        u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
    };
    assert_eq!(
        (index_pos(bytes), bytes.len()),
        (159_277, 162_419),
        "the fixture's layout changed (scripts/make_fixtures.py): the cuts below are its records' bytes"
    );
    let with_index_pos = |pos: u64| {
        let mut b = bytes.to_vec();
        // The header's index_pos field: its value follows "index_pos=".
        let at = b.windows(10).position(|w| w == b"index_pos=").unwrap() + 10;
        b[at..at + 8].copy_from_slice(&pos.to_le_bytes());
        b
    };
    vec![
        (
            "index at the end of the file",
            with_index_pos(bytes.len() as u64),
        ),
        ("index past the end", with_index_pos(1 << 40)),
        ("bag never closed", with_index_pos(0)),
        ("cut among the connections", bytes[..160_575].to_vec()),
        ("cut before the chunk info", bytes[..162_271].to_vec()),
        ("cut inside the chunk info", bytes[..162_334].to_vec()),
        ("cut right after the chunks", bytes[..147_002].to_vec()),
        // Inside the first index record's header (found by fuzzing).
        (
            "cut inside the index's first header",
            bytes[..159_287].to_vec(),
        ),
    ]
}

#[test]
fn every_reader_recovers_a_bag_whose_index_is_damaged_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bytes = std::fs::read(fixture("duckie.bag")).unwrap();
    std::fs::write(d.join("whole.bag"), &bytes).unwrap();
    let run = |args: &[&str]| {
        let out = duckiebot(args, d);
        (out.status.code(), text(&out.stdout), text(&out.stderr))
    };
    let info = run(&["logs", "info", "whole.bag"]);
    assert!(info.1.contains("5 topics"), "{}", info.1);
    assert!(run(&["odometry", "whole.bag", "--out", "whole.csv"]).0 == Some(0));
    assert!(run(&["logs", "export", "whole.bag", "--out", "whole"]).0 == Some(0));
    for (case, damaged) in damaged_indexes(&bytes) {
        std::fs::write(d.join("bad.bag"), &damaged).unwrap();
        let warned = |what: &str, err: &str| {
            assert!(
                err.contains("bad.bag: the bag's index is damaged")
                    && err.contains("recovered by reading its chunks"),
                "{case}, {what}: {err}"
            )
        };
        let (code, out, err) = run(&["logs", "info", "bad.bag"]);
        assert_eq!(code, Some(0), "{case}: {err}");
        warned("info", &err);
        assert_eq!(out.replace("bad.bag", "whole.bag"), info.1, "{case}");
        let (code, _, err) = run(&["odometry", "bad.bag", "--out", "bad.csv"]);
        assert_eq!(code, Some(0), "{case}: {err}");
        warned("odometry", &err);
        assert_eq!(
            std::fs::read(d.join("bad.csv")).unwrap(),
            std::fs::read(d.join("whole.csv")).unwrap(),
            "{case}"
        );
        let (code, _, err) = run(&["logs", "export", "bad.bag", "--out", "bad"]);
        assert_eq!(code, Some(0), "{case}: {err}");
        warned("export", &err);
        for f in ["encoders.csv", "commands.csv", "truth.csv", "imu.csv"] {
            assert_eq!(
                std::fs::read(d.join("bad").join(f)).unwrap(),
                std::fs::read(d.join("whole").join(f)).unwrap(),
                "{case}: {f}"
            );
        }
    }
}

#[test]
fn a_bag_cut_inside_its_chunks_is_refused_by_every_reader_naming_the_byte() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bytes = std::fs::read(fixture("duckie.bag")).unwrap();
    for (cut, why) in [
        (100_000, "the record at byte 4109 runs past the end"),
        (4_109, "the file ends at byte 4109, after 0 of the 1 chunks"),
    ] {
        std::fs::write(d.join("cut.bag"), &bytes[..cut]).unwrap();
        for args in [
            &["logs", "info", "cut.bag"][..],
            &["odometry", "cut.bag"],
            &["logs", "export", "cut.bag", "--out", "x"],
        ] {
            refused(args, d, &format!("cut.bag: truncated: {why}"));
        }
        assert!(!d.join("x").exists());
    }
    // A topic's name damaged in the index (its copy in the chunk intact):
    // every reader refuses it alike, rather than read a stream under one
    // name and look for it under the other.
    let mut flipped = bytes.clone();
    flipped[159_340] ^= 0xff;
    std::fs::write(d.join("flipped.bag"), &flipped).unwrap();
    for args in [
        &["logs", "info", "flipped.bag"][..],
        &["odometry", "flipped.bag"],
        &["logs", "export", "flipped.bag", "--out", "x"],
    ] {
        refused(args, d, "flipped.bag: corrupt: two copies of connection");
    }
}

#[test]
fn a_truth_in_millimetres_is_refused_by_every_command_that_compares_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let truth = std::fs::read_to_string(fixture("duckie-truth.csv")).unwrap();
    let mut mm = String::new();
    for (k, line) in truth.lines().enumerate() {
        if k == 0 {
            mm += line;
        } else {
            let v: Vec<&str> = line.split(',').collect();
            let x: f64 = v[1].parse().unwrap();
            let y: f64 = v[2].parse().unwrap();
            mm += &format!("{},{},{},{}", v[0], x * 1000.0, y * 1000.0, v[3]);
        }
        mm += "\n";
    }
    std::fs::write(d.join("mm.csv"), mm).unwrap();
    let enc = fixture("duckie-encoders.csv");
    let enc = enc.to_str().unwrap();
    for args in [
        &["odometry", enc, "--truth", "mm.csv", "--out", "o.csv"][..],
        &[
            "calibrate",
            "least-squares",
            "--encoders",
            enc,
            "--truth",
            "mm.csv",
            "--out",
            "r.toml",
        ],
        &["report", enc, "--truth", "mm.csv", "--out", "r"],
    ] {
        refused(args, d, "mm.csv: the truth travels");
        refused(args, d, "its positions are most likely in millimetres");
    }
    // Nothing written.
    let mut left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["mm.csv"]);
}

#[test]
fn a_log_too_long_to_calibrate_is_refused_as_it_is_read_and_reported_without() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 25 000 s at 10 rows a second, turning gently, and its truth.
    let (mut log, mut truth) = (String::from("t,left,right\n"), String::from("t,x,y\n"));
    for k in 0..250_000 {
        let t = 0.1 * k as f64;
        log += &format!("{t:.1},{},{}\n", k, k + k / 10);
        if k % 10 == 0 {
            truth += &format!("{t:.1},{},{}\n", (t * 0.01).cos(), (t * 0.01).sin());
        }
    }
    std::fs::write(d.join("long.csv"), log).unwrap();
    std::fs::write(d.join("truth.csv"), truth).unwrap();
    refused(
        &[
            "calibrate",
            "least-squares",
            "--encoders",
            "long.csv",
            "--truth",
            "truth.csv",
            "--time-offset",
            "0",
        ],
        d,
        "long.csv:200003: field 't': the log runs on past 20000 s, more than one calibration takes",
    );
    let out = duckiebot(
        &[
            "report",
            "long.csv",
            "--truth",
            "truth.csv",
            "--calibrate",
            "--time-offset",
            "0",
            "--json",
            "--out",
            "r",
        ],
        d,
    );
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let calibration = doc["calibration"].to_string();
    assert!(
        calibration.contains("runs on past 20000 s"),
        "{calibration}"
    );
}

#[test]
fn control_characters_in_names_and_fields_reach_no_terminal() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A file name that would turn the terminal red, and a field that
    // would clear it.
    let name = "e\u{1b}[31mvil.csv";
    std::fs::copy(fixture("duckie-encoders.csv"), d.join(name)).unwrap();
    std::fs::write(
        d.join("bad.csv"),
        "t,wheel,ticks\n0,left,0\n1,\u{1b}[2Jright,4\n",
    )
    .unwrap();
    for (args, said) in [
        (
            vec!["odometry", name, "--out", "o.csv"],
            "e\\u{1b}[31mvil.csv: 300 rows",
        ),
        (vec!["odometry", "bad.csv"], "got '\\u{1b}[2Jright'"),
    ] {
        let out = duckiebot(&args, d);
        let all = format!("{}{}", text(&out.stdout), text(&out.stderr));
        assert!(!all.contains('\u{1b}'), "{args:?}: {all:?}");
        assert!(all.contains(said), "{args:?}: {all}");
    }
}
