use approx::assert_abs_diff_eq;
use duckiebot::{
    EncoderLog, Odometry, PairedOdometry, Pairing, Path, PoseStep, RobotParams, dead_reckon,
    encoder_events,
};
use duckiebot_io::{
    CsvOut, EncoderCsv, OdometryConfig, PipelineError, Stamp, Truth, pose_header, run_odometry,
};
use std::path::Path as FsPath;

fn config(noise: Option<duckiebot::WheelNoise>) -> OdometryConfig {
    OdometryConfig {
        params: RobotParams::db21m(),
        method: PoseStep::Exact,
        pairing: Pairing::Interpolate,
        max_gap: 0.5,
        max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
        noise,
    }
}

/// Runs the job on CSV text; returns the output rows parsed.
fn run(
    text: &str,
    cfg: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<(Vec<Vec<f64>>, duckiebot_io::OdometrySummary), PipelineError> {
    let mut log = EncoderCsv::from_reader(text.as_bytes(), FsPath::new("log.csv"))?;
    let mut out = CsvOut::new(Vec::new(), pose_header(cfg.noise.is_some()))?;
    let summary = run_odometry(&mut log, &mut out, cfg, truth)?;
    let rows = parse_rows(out.finish()?);
    Ok((rows, summary))
}

/// The numbers of a CSV output's rows (header skipped).
fn parse_rows(csv: Vec<u8>) -> Vec<Vec<f64>> {
    String::from_utf8(csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect()
}

#[test]
fn paired_log_gives_the_library_s_poses_row_for_row() {
    let samples = duckiebot::workload::paired_samples(10_000); // more than one block
    let mut text = String::from("t,left,right\n");
    for (t, l, r) in &samples {
        text += &format!("{t},{l},{r}\n");
    }
    let (rows, summary) = run(&text, &config(None), None).unwrap();
    assert_eq!(rows.len(), samples.len());
    assert_eq!(summary.rows, samples.len() as u64);
    let p = RobotParams::db21m();
    let mut odo = PairedOdometry::new(Odometry::new(&p, PoseStep::Exact), 32);
    for (row, &(t, l, r)) in rows.iter().zip(&samples) {
        let s = odo.push(t, l.into(), r.into()).unwrap();
        // Times are kept to the nanosecond, written exactly.
        let ns: f64 = Stamp::from_secs_f64(t)
            .unwrap()
            .to_string()
            .parse()
            .unwrap();
        assert_eq!(row, &vec![ns, s.pose.x, s.pose.y, s.pose.theta]);
    }
    assert_eq!(summary.final_pose, odo.odometry().pose());
}

#[test]
fn event_log_matches_dead_reckoning_and_the_truth() {
    let p = RobotParams::db21m();
    let path = Path::builtin(&p, "figure-eight").unwrap();
    let events = encoder_events(&p, &path, &EncoderLog::default());
    let mut text = String::from("t,wheel,ticks\n");
    let mut truth = String::from("t,x,y,theta\n");
    for e in &events {
        text += &format!("{},{},{}\n", e.t(), e.wheel.name(), e.count);
        let q = path.pose_at(e.t());
        truth += &format!("{},{},{},{}\n", e.t(), q.x, q.y, q.theta);
    }
    let truth = Truth::from_reader(truth.as_bytes(), FsPath::new("truth.csv")).unwrap();
    let (rows, summary) = run(&text, &config(None), Some(&truth)).unwrap();
    // The job measures time from the first event, exactly: the library on
    // the same events so shifted gives the same poses, bit for bit.
    let t0 = events[0].t_ns;
    let shifted: Vec<_> = events
        .iter()
        .map(|e| duckiebot::EncoderEvent {
            t_ns: e.t_ns - t0,
            ..*e
        })
        .collect();
    let expected = dead_reckon(&p, PoseStep::Exact, Pairing::Interpolate, &shifted).unwrap();
    assert_eq!(rows.len(), expected.len());
    assert_eq!(rows.len(), events.len());
    for ((row, s), e) in rows.iter().zip(&expected).zip(&events) {
        assert_eq!(row, &vec![e.t(), s.pose.x, s.pose.y, s.pose.theta]);
    }
    let e = summary.error.unwrap();
    assert_eq!(e.compared, events.len() as u64);
    // Quantisation level (1.48 mm per tick), as in the model's own test.
    assert!(e.max_error < 3e-3 && e.rms_error < 1.5e-3, "{e:?}");
    // The path is 6.28 m long.
    assert!(
        (summary.distance - path.distance()).abs() < 0.02,
        "{}",
        summary.distance
    );
}

#[test]
fn covariance_columns_grow_along_the_log() {
    let text = "t,left,right\n0,0,0\n1,100,100\n2,200,200\n";
    let noise = duckiebot::WheelNoise {
        k_right: 1e-4,
        k_left: 1e-4,
    };
    let (rows, _) = run(text, &config(Some(noise)), None).unwrap();
    assert_eq!(rows[0][4..], [0.0, 0.0, 0.0]);
    // var_x = (k_r + k_l) D / 4 on a straight line.
    let d = 200.0 * RobotParams::db21m().metres_per_tick().0;
    assert_abs_diff_eq!(rows[2][4], 2e-4 * d / 4.0, epsilon = 1e-15);
    assert!(rows[2][5] > rows[1][5] && rows[2][6] > rows[1][6]);
}

#[test]
fn refused_samples_name_the_line() {
    // Backwards time inside the second block of paired rows.
    let mut text = String::from("t,left,right\n");
    for k in 0..5000 {
        let t = if k == 4500 { 1.0 } else { k as f64 };
        text += &format!("{t},{k},{k}\n");
    }
    let e = run(&text, &config(None), None).unwrap_err().to_string();
    assert_eq!(
        e,
        "log.csv:4502: field 't': time 1.0 is earlier than the previous row's 4499.0"
    );
    let e = run("t,left,right\n0,0,0\n1,5000000000,0\n", &config(None), None)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "log.csv:3: field 'left': left wheel: count 5000000000 does not fit a 32-bit counter"
    );
    let e = run(
        "t,wheel,ticks\n1,left,0\n0.5,right,0\n",
        &config(None),
        None,
    )
    .unwrap_err()
    .to_string();
    assert_eq!(
        e,
        "log.csv:3: field 't': time 0.5 is earlier than the previous row's 1.0"
    );
    let e = run("t,wheel,ticks\n", &config(None), None)
        .unwrap_err()
        .to_string();
    assert_eq!(e, "log.csv: no rows: the log has a header only");
}

#[test]
fn wrapped_32_bit_counters_are_unwrapped() {
    let max = i32::MAX as i64;
    let text = format!(
        "t,left,right\n0,{},{}\n1,{},{}\n",
        max - 1,
        max - 1,
        i32::MIN as i64 + 8,
        i32::MIN as i64 + 8
    );
    let (rows, _) = run(&text, &config(None), None).unwrap();
    // 10 ticks forward on both wheels.
    let d = 10.0 * RobotParams::db21m().metres_per_tick().0;
    assert!((rows[1][1] - d).abs() < 1e-15 && rows[1][3] == 0.0);
}

/// Runs gyro-aided odometry on an encoder CSV and an IMU CSV; the rows.
use duckiebot_io::Warning;

fn run_gyro(
    enc: &str,
    imu: &str,
) -> Result<(Vec<Vec<f64>>, duckiebot_io::pipeline::GyroSummary), PipelineError> {
    run_gyro_with(enc, imu, &config(None))
}

fn run_gyro_with(
    enc: &str,
    imu: &str,
    cfg: &duckiebot_io::pipeline::OdometryConfig,
) -> Result<(Vec<Vec<f64>>, duckiebot_io::pipeline::GyroSummary), PipelineError> {
    use duckiebot_io::imulog::ImuCsv;
    use duckiebot_io::pipeline::{FUSED_HEADER, run_gyro_odometry};
    let mut log = EncoderCsv::from_reader(enc.as_bytes(), FsPath::new("log.csv"))?;
    let mut gyro = ImuCsv::new(
        imu.as_bytes(),
        FsPath::new("imu.csv"),
        duckiebot_io::TimeUnit::Auto,
    )?;
    let mut out = CsvOut::new(Vec::new(), FUSED_HEADER)?;
    let (_, g) = run_gyro_odometry(
        &mut log,
        &mut gyro,
        &mut out,
        cfg,
        duckiebot::Fusion::Ekf,
        None,
    )?;
    let rows = parse_rows(out.finish()?);
    Ok((rows, g))
}

/// A robot turning in place at 1 rad/s for 3 s, after 1 s at rest: as
/// paired counts and as the same counts in separate wheel events.
fn turn_in_place_logs() -> (String, String) {
    let p = RobotParams::db21m();
    // Ticks per second of each wheel for ω = 1 rad/s in place: Lω/R per
    // radian of wheel.
    let per_s = p.half_axle / p.wheel_radius_left * 135.0 / std::f64::consts::TAU;
    let (mut paired, mut events) = (
        String::from("t,left,right\n"),
        String::from("t,wheel,ticks\n"),
    );
    for k in 0..=120 {
        let t = k as f64 / 30.0;
        let turned = (t - 1.0).clamp(0.0, 3.0);
        let n = (per_s * turned).floor() as i64;
        paired += &format!("{t},{},{n}\n", -n);
        events += &format!("{t},left,{}\n{},right,{n}\n", -n, t + 0.002);
    }
    (paired, events)
}

/// Both encoder paths feed the filter. A robot turning in place at 1 rad/s
/// for 3 s, after 1 s at rest: as paired counts and as the same counts in
/// separate wheel events, with a gyro that reads the turn plus a bias of
/// 0.02 rad/s, both end at 3 rad and at the origin, one row per input row.
#[test]
fn gyro_odometry_reads_paired_and_event_logs() {
    let (paired, events) = turn_in_place_logs();
    let mut imu = String::from("t,gyro_z\n");
    for k in 0..=400 {
        let t = k as f64 / 100.0;
        let rate = if t > 1.0 && t <= 4.0 { 1.0 } else { 0.0 };
        imu += &format!("{t},{}\n", rate + 0.02);
    }
    for (log, rows) in [(&paired, 121), (&events, 242)] {
        let (out, g) = run_gyro(log, &imu).unwrap();
        assert_eq!(out.len(), rows);
        let last = out.last().unwrap();
        assert!((last[3] - 3.0).abs() < 0.01, "theta {}", last[3]);
        assert!(last[1].abs() < 1e-3 && last[2].abs() < 1e-3, "{last:?}");
        assert!((g.bias.0 - 0.02).abs() < 1e-3, "bias {:?}", g.bias);
        assert_eq!(g.imu_samples, 401);
    }
}

#[test]
fn imu_rows_that_go_backwards_are_refused_naming_the_line() {
    let (paired, _) = turn_in_place_logs();
    let back = "t,gyro_z\n0,0\n0.02,0\n0.01,0\n";
    let e = run_gyro(&paired, back).unwrap_err().to_string();
    assert!(e.contains("imu.csv:4") && e.contains("earlier"), "{e}");
}

/// Four paired rows from 100 s to 103 s.
const ENCODERS_FROM_100_S: &str = "t,left,right\n100,0,0\n100.5,10,10\n101,20,20\n103,40,40\n";

#[test]
fn an_imu_log_on_another_clock_is_refused() {
    let enc = ENCODERS_FROM_100_S;
    let far = "t,gyro_z\n5000,0\n5000.01,0\n";
    let e = run_gyro(enc, far).unwrap_err().to_string();
    assert!(
        e.contains("imu.csv:2") && e.contains("different clocks"),
        "{e}"
    );
}

/// IMU samples before the encoders' first row are not used, and a silent
/// IMU is said, each with a warning; the poses still start at the origin.
#[test]
fn imu_samples_before_the_encoders_and_an_imu_silence_are_warned_of() {
    let enc = ENCODERS_FROM_100_S;
    let mut imu = String::from("t,gyro_z\n");
    for k in 0..150 {
        imu += &format!("{},0.5\n", 99.0 + k as f64 * 0.01);
    }
    let (rows, g) = run_gyro(enc, &imu).unwrap();
    assert_eq!(rows.len(), 4);
    assert_eq!(&rows[0][1..4], &[0.0, 0.0, 0.0]);
    assert_eq!(
        g.warnings[0],
        Warning::ImuBefore {
            samples: 100,
            origin: Stamp::from_nanos(100_000_000_000)
        }
    );
    // The IMU's last sample at 100.49 s, the encoders' last row at 103 s.
    let Warning::ImuSilent {
        times: 1, longest, ..
    } = g.warnings[1]
    else {
        panic!("{:?}", g.warnings)
    };
    assert!((longest - 2.51).abs() < 1e-9, "{longest}");
    assert_eq!(
        g.warnings[1].to_string(),
        "the IMU is silent 1 time for longer than 0.083 s (the longest 2.510 s from 100.49 s): the wheels carried the heading there"
    );
}

/// A spin at 1 rad/s for `turning` s as separate wheel events at 30 Hz,
/// then rest until `until` s.
fn spin_events(turning: f64, until: f64) -> String {
    let p = RobotParams::db21m();
    let per_s = p.half_axle / p.wheel_radius_left * 135.0 / std::f64::consts::TAU;
    let mut out = String::from("t,wheel,ticks\n");
    for k in 0..=(until * 30.0) as usize {
        let t = k as f64 / 30.0;
        let n = (per_s * t.min(turning)).floor() as i64;
        out += &format!("{t:.6},left,{}\n{:.6},right,{n}\n", -n, t + 0.002);
    }
    out
}

/// A perfect IMU at 100 Hz for that spin, without the samples in `silent`.
fn spin_imu(turning: f64, until: f64, silent: (f64, f64), gain: f64) -> String {
    let mut out = String::from("t,gyro_z\n");
    for k in 0..=(until * 100.0) as usize {
        let t = k as f64 / 100.0;
        if t > silent.0 && t < silent.1 {
            continue;
        }
        let rate = if t > 0.0 && t <= turning { gain } else { 0.0 };
        out += &format!("{t:.2},{rate}\n");
    }
    out
}

// Found by an adversarial tester: an IMU beyond the encoders, silent or
// flipped.

/// IMU samples after the encoder log's last row change no pose (they were
/// added to the last one), and are said.
#[test]
fn imu_samples_after_the_encoders_change_no_pose_and_are_said() {
    let enc = spin_events(20.0, 50.0);
    let (rows, g) = run_gyro(&enc, &spin_imu(20.0, 60.0, (0.0, 0.0), 1.0)).unwrap();
    let last = rows.last().unwrap()[3];
    assert!((last - 20.0).abs() < 0.01, "final heading {last}");
    // The encoders' last row at 50.002 s: the IMU's 50.01 … 60.00 after it.
    assert!(
        g.warnings.contains(&Warning::ImuAfter {
            samples: 1000,
            end: Stamp::from_nanos(50_002_000_000)
        }),
        "{:?}",
        g.warnings
    );
    assert!(g.slips.is_empty(), "{:?}", g.slips);
}

/// A silence of the IMU makes no jump of the heading when it comes back
/// (its first sample was taken as the mean over the silence), and is said.
#[test]
fn an_imu_silence_makes_no_heading_jump_when_it_comes_back() {
    let enc = spin_events(20.0, 50.0);
    let (rows, g) = run_gyro(&enc, &spin_imu(20.0, 50.0, (5.0, 30.0), 1.0)).unwrap();
    let jump = rows
        .windows(2)
        .map(|w| (w[1][3] - w[0][3]).abs())
        .fold(0.0, f64::max);
    // (The wheels' own steps are up to two ticks of both wheels: 0.06 rad.)
    assert!(jump < 0.07, "largest heading step {jump} rad");
    // The wheels carried 15 rad of the turn: the filter's doubt about their
    // scales (learned over 5 s of one spin only) is in the heading, and its
    // reported variance says so.
    let (last, var) = (rows.last().unwrap()[3], rows.last().unwrap()[6]);
    assert!((last - 20.0).abs() < 0.06, "final heading {last}");
    assert!(
        (last - 20.0).abs() < 3.0 * var.sqrt(),
        "{last} σ {}",
        var.sqrt()
    );
    assert!(
        g.warnings
            .iter()
            .any(|w| matches!(w, Warning::ImuSilent { times: 1, longest, .. } if (longest - 25.0).abs() < 0.011)),
        "{:?}",
        g.warnings
    );
}

/// A gyro that disagrees with the wheels in scale, sign or presence is
/// refused, before its heading is used, with what it most likely is and
/// how to say so; said so in the robot file, it is used. The real cases:
/// rates in °/s, Duckietown's newer driver converting rad/s again by π/180
/// (57.3 times too small), a DB21J's IMU upside down, a dead gyro.
#[test]
fn a_gyro_in_the_wrong_unit_upside_down_or_dead_is_refused_saying_which() {
    let enc = spin_events(20.0, 50.0);
    let deg = 180.0 / std::f64::consts::PI;
    for (gain, likely, fix) in [
        (deg, "in °/s, not rad/s", "scale_error = 56.29"),
        (
            1.0 / deg,
            "converted again by π/180",
            "scale_error = -0.9825",
        ),
        (-1.0, "mounted upside down", "mounting_sign = -1"),
        (
            -deg,
            "upside down and its rates in °/s",
            "mounting_sign = -1",
        ),
        (0.0, "a dead gyro", "the wheels alone"),
        (5.0, "the wrong IMU topic", "calibrate gyro"),
    ] {
        let text = run_gyro(&enc, &spin_imu(20.0, 50.0, (0.0, 0.0), gain))
            .unwrap_err()
            .to_string();
        assert!(
            text.starts_with("imu.csv: the gyro's turn is ")
                && text.contains(likely)
                && text.contains(fix),
            "gain {gain}: {text}"
        );
        // The ratio said is the gyro's gain (the spin is 20 rad).
        let ratio: f64 = text["imu.csv: the gyro's turn is ".len()..]
            .split(' ')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            (ratio - gain).abs() < 0.02 * gain.abs().max(0.01),
            "{ratio} for {gain}"
        );
    }
    // Said so in the robot file, as the refusal suggests (its words put
    // into the TOML the robot is loaded from): used, and the heading is
    // the spin's.
    for gain in [deg, 1.0 / deg, -1.0, -deg] {
        let imu = spin_imu(20.0, 50.0, (0.0, 0.0), gain);
        let text = run_gyro(&enc, &imu).unwrap_err().to_string();
        let keys = text
            .split("robot file's [imu] (")
            .nth(1)
            .and_then(|rest| rest.split(')').next())
            .unwrap_or_else(|| panic!("{text}"));
        let mut toml = duckiebot_io::robot_toml(&RobotParams::db21m());
        for kv in keys.split(", ") {
            let key = kv.split(" = ").next().unwrap();
            let line = toml
                .lines()
                .find(|l| l.starts_with(&format!("{key} =")))
                .unwrap_or_else(|| panic!("{key} in {toml}"))
                .to_owned();
            toml = toml.replace(&line, kv);
        }
        let mut cfg = config(None);
        cfg.params = duckiebot_io::parse_robot(&toml, FsPath::new("fixed.toml")).unwrap();
        let (rows, g) = run_gyro_with(&enc, &imu, &cfg).unwrap();
        let end = rows.last().unwrap()[3];
        assert!(
            (end - 20.0).abs() < 0.05 && g.warnings.is_empty(),
            "gain {gain} with {keys}: {end} {:?}",
            g.warnings
        );
    }
    let (_, g) = run_gyro(&enc, &spin_imu(20.0, 50.0, (0.0, 0.0), 1.0)).unwrap();
    assert!(g.warnings.is_empty(), "{:?}", g.warnings);
}
