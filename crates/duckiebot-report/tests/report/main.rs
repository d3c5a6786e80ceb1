//! The report crate's one integration-test binary: the analysis of a
//! synthetic twin of a run with a motion-capture truth on another clock.

use duckiebot::{Plain, RobotParams};
use duckiebot_io::log::Selection;
use duckiebot_io::{TimeUnit, Truth};
use duckiebot_report::{Progress, ReportError, ReportInputs, ReportOptions, analyse};
use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The truth's clock less the encoders' in the twin, s.
const OFFSET: f64 = 0.5;

/// A DB21M driving 12 s with a varying speed and turn rate: its wheel
/// encoders at 30 Hz (the right 2 ms after the left), its IMU at 100 Hz,
/// and a motion-capture truth at 100 Hz stamped `OFFSET` s later; the
/// paths of the three CSV files written into `dir`.
fn twin(dir: &Path) -> [PathBuf; 3] {
    let p = RobotParams::db21m();
    let alpha = TAU / f64::from(p.ticks_per_revolution);
    let (mut enc, mut imu, mut truth) = (
        String::from("t,wheel,ticks\n"),
        String::from("t,gyro_z\n"),
        String::from("t,x,y,theta\n"),
    );
    let (mut x, mut y, mut th, mut phi) = (0.0f64, 0.0f64, 0.0f64, [0.0f64; 2]);
    let dt = 1e-4;
    for k in 0..=120_000 {
        let t = k as f64 * dt;
        let v = 0.2 * (1.0 - (TAU * t / 4.0).cos());
        let w = 0.8 * (TAU * t / 6.0).sin();
        if k % 100 == 0 {
            writeln!(truth, "{:.4},{x},{y},{th}", t + OFFSET).unwrap();
            writeln!(imu, "{t:.4},{w}").unwrap();
        }
        if k % 333 == 0 && k < 120_000 - 40 {
            let n = |i: usize| (phi[i] / alpha).floor() as i64;
            writeln!(enc, "{t:.4},left,{}", n(0)).unwrap();
            // (The right wheel's count 2 ms later, as near enough.)
            writeln!(enc, "{:.4},right,{}", t + 0.002, n(1)).unwrap();
        }
        x += v * th.cos() * dt;
        y += v * th.sin() * dt;
        th += w * dt;
        phi[0] += (v - w * p.half_axle) / p.wheel_radius_left * dt;
        phi[1] += (v + w * p.half_axle) / p.wheel_radius_right * dt;
    }
    let paths = ["encoders.csv", "imu.csv", "truth.csv"].map(|f| dir.join(f));
    for (path, text) in paths.iter().zip([enc, imu, truth]) {
        std::fs::write(path, text).unwrap();
    }
    paths
}

fn inputs(dir: &Path, options: ReportOptions) -> ReportInputs {
    let [enc, imu, truth] = twin(dir);
    ReportInputs {
        log: vec![enc],
        truth: Some(truth),
        imu: Some(imu),
        topics: Selection::default(),
        time_unit: TimeUnit::Auto,
        params: RobotParams::db21m(),
        options,
    }
}

#[test]
fn the_analysis_finds_the_clock_offset_and_the_odometry_follows_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (mut passes, mut warnings) = (Vec::new(), Vec::new());
    let i = inputs(dir.path(), ReportOptions::default());
    let a = analyse(&i, &mut |p| match p {
        Progress::Pass(p) => passes.push(p),
        Progress::Warning(w) => warnings.push(w.to_owned()),
        Progress::NotCalibrated(e) => panic!("{e}"),
    })
    .unwrap();
    assert_eq!(
        passes,
        [
            "timing and wheel speeds",
            "wheel odometry",
            "gyro-aided odometry"
        ]
    );
    assert_eq!(passes.len(), i.passes());
    // (The twin's IMU ends with its encoders: nothing to say.)
    assert!(warnings.is_empty() && a.warnings.is_empty(), "{warnings:?}");
    // Found from the speeds, to the 20 ms of the search.
    let offset = *a.offset.as_ref().unwrap().as_ref().unwrap();
    assert!((offset - OFFSET).abs() < 0.021, "offset {offset}");
    // 361 events per wheel; the IMU's 1201 samples, the truth's 1201 rows.
    let counts: Vec<u64> = a.streams.iter().map(|s| s.stats.count).collect();
    assert_eq!(counts, [361, 361, 1201, 1201]);
    assert_eq!(a.streams[3].name, "truth");
    let (_, wheels) = &a.wheels;
    assert_eq!(wheels.rows, 722);
    // The ticks' rounding only: within a centimetre of the truth moved
    // onto the encoders' clock.
    let e = wheels.error.unwrap();
    assert!(e.compared > 600 && e.rms_error < 0.01, "{e:?}");
    // Gyro-aided: the summary of the odometry job itself on the same
    // files, against the truth moved by the offset found.
    let (_, gyro, g) = a.gyro.as_ref().unwrap();
    let i = inputs(dir.path(), ReportOptions::default());
    let mut log = duckiebot_io::EncoderCsv::open(&i.log[0]).unwrap();
    let mut imu =
        duckiebot_io::imulog::ImuCsv::open(i.imu.as_ref().unwrap(), TimeUnit::Auto).unwrap();
    let mut out = duckiebot_io::CsvOut::new(std::io::sink(), "t").unwrap();
    let truth = Truth::read(&i.truth.unwrap()).unwrap().shifted(offset);
    let (s, direct) = duckiebot_io::pipeline::run_gyro_odometry(
        &mut log,
        &mut imu,
        &mut out,
        &duckiebot_io::OdometryConfig::default_for(&i.params),
        duckiebot::options::defaults::FUSION,
        Some(&truth),
    )
    .unwrap();
    assert_eq!((gyro, g), (&s, &direct));
}

#[test]
fn the_document_is_the_analysis_and_a_calibration_recovers_the_robot() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReportOptions {
        calibrate: true,
        ..ReportOptions::default()
    };
    let a = analyse(&inputs(dir.path(), options), &mut |_| {}).unwrap();
    let doc = serde_json::to_value(a.document(&Plain)).unwrap();
    let methods: Vec<&str> = doc["methods"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m["method"].as_str().unwrap())
        .collect();
    assert_eq!(
        methods,
        [
            "wheel odometry (exact)",
            "wheel odometry, calibrated",
            "gyro-aided (ekf)"
        ]
    );
    assert_eq!(doc["methods"][0]["rows"], 722);
    assert_eq!(doc["clock_offset"]["given"], false);
    assert_eq!(doc["streams"][2]["name"], "IMU");
    assert!((doc["streams"][2]["rate"].as_f64().unwrap() - 100.0).abs() < 0.01);
    // The twin's robot is the nominal one: its radius found within 1 %.
    let r = doc["calibration"]["estimates"]["wheel_radius_left"]["value"]
        .as_f64()
        .unwrap();
    let nominal = RobotParams::db21m().wheel_radius_left;
    assert!((r / nominal - 1.0).abs() < 0.01, "{r} against {nominal}");
    // The page and its pictures, written together.
    let rendered = a.render(&Plain).unwrap();
    let names: Vec<&str> = rendered.pictures.iter().map(|p| p.0).collect();
    for name in &names {
        assert!(duckiebot_report::FILES.contains(name), "{name}");
    }
    assert!(names.contains(&"error.svg") && names.contains(&"trajectory.svg"));
    let out = dir.path().join("report");
    let index = rendered.write(&out).unwrap();
    let html = std::fs::read_to_string(index).unwrap();
    assert!(html.contains("wheel odometry, calibrated (in-sample)"));
    // The heading plot holds the truth's own heading beside the estimates'.
    let heading = &rendered
        .pictures
        .iter()
        .find(|p| p.0 == "heading.svg")
        .unwrap()
        .1;
    assert!(
        heading.contains(">\ntruth\n<"),
        "no truth in the heading plot"
    );
    assert!(
        html.contains("<code>time_offset</code>"),
        "the offset's name as given"
    );
    for name in names {
        assert!(out.join(name).is_file(), "{name}");
    }
}

#[test]
fn a_given_offset_is_used_and_one_out_of_range_refused() {
    let dir = tempfile::tempdir().unwrap();
    let options = ReportOptions {
        time_offset: Some(OFFSET),
        ..ReportOptions::default()
    };
    let a = analyse(&inputs(dir.path(), options), &mut |_| {}).unwrap();
    assert!(a.offset_given);
    assert_eq!(*a.offset.as_ref().unwrap().as_ref().unwrap(), OFFSET);
    for options in [
        ReportOptions {
            max_offset: 1e9,
            ..ReportOptions::default()
        },
        ReportOptions {
            time_offset: Some(f64::NAN),
            ..ReportOptions::default()
        },
    ] {
        let e = analyse(&inputs(dir.path(), options), &mut |_| {}).unwrap_err();
        assert!(matches!(e, ReportError::Option(_)), "{e}");
    }
}

#[test]
fn a_warning_is_told_as_its_pass_finds_it_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let i = inputs(dir.path(), ReportOptions::default());
    // Five IMU samples more past the encoders' last event (11.99 s), after
    // the twin's own at 12 s.
    let imu = i.imu.clone().unwrap();
    let mut text = std::fs::read_to_string(&imu).unwrap();
    for k in 1..=5 {
        writeln!(text, "{:.4},0", 12.0 + 0.01 * f64::from(k)).unwrap();
    }
    std::fs::write(&imu, text).unwrap();
    let mut told = Vec::new();
    let a = analyse(&i, &mut |p| {
        told.push(match p {
            Progress::Pass(p) => format!("pass: {p}"),
            Progress::Warning(w) => format!("warning: {w}"),
            Progress::NotCalibrated(e) => format!("not calibrated: {e}"),
        })
    })
    .unwrap();
    assert_eq!(a.warnings.len(), 1, "{:?}", a.warnings);
    assert!(
        a.warnings[0].starts_with("6 IMU samples come after the encoder log's last row (11.99 s)"),
        "{:?}",
        a.warnings
    );
    // Told after the gyro-aided pass began, the last word.
    assert_eq!(
        told[told.len() - 2..],
        [
            "pass: gyro-aided odometry".to_owned(),
            format!("warning: {}", a.warnings[0])
        ]
    );
}

#[test]
fn a_report_reads_one_log_or_two_one_wheel_files() {
    let dir = tempfile::tempdir().unwrap();
    for n in [0, 3] {
        let mut i = inputs(dir.path(), ReportOptions::default());
        i.log = vec![i.log[0].clone(); n];
        let e = analyse(&i, &mut |_| {}).unwrap_err();
        assert!(matches!(e, ReportError::Logs(m) if m == n), "{e}");
    }
}

#[test]
fn a_log_that_is_not_a_regular_file_is_refused_before_any_pass() {
    let dir = tempfile::tempdir().unwrap();
    let i = inputs(dir.path(), ReportOptions::default());
    let fifo = dir.path().join("pipe.csv");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    // As the log or the IMU (read in several passes): refused, naming
    // it, before it is read.
    for as_imu in [false, true] {
        let mut i = i.clone();
        if as_imu {
            i.imu = Some(fifo.clone());
        } else {
            i.log = vec![fifo.clone()];
        }
        let e = analyse(&i, &mut |_| {}).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: ", fifo.display())) && e.contains("not a regular file"),
            "{e}"
        );
    }
}
