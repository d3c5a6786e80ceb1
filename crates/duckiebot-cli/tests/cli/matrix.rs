//! The matrix of every command × every bad input or output: one row per
//! case and per command. Each row runs in a
//! fresh folder holding the same small inputs, and checks the exit code, a
//! fragment of the message, that nothing panicked, that every input is
//! byte-identical afterwards and that no file appeared but the row's
//! outputs (no temporary file, no half result).

use super::{duckiebot, fixture, text};
use std::collections::BTreeMap;
use std::path::Path;

/// An encoder event log: both wheels at 30 Hz for 2 s, 3 ms apart, the
/// right wheel a little faster (a gentle left curve).
fn events() -> String {
    let mut s = String::from("t,wheel,ticks\n");
    for k in 0..60 {
        let t = k as f64 / 30.0;
        s += &format!("{t:.6},left,{}\n", 4 * k);
        s += &format!("{:.6},right,{}\n", t + 0.003, 5 * k);
    }
    s
}

/// Motion-capture truth along the log's first metre.
fn truth() -> String {
    let mut s = String::from("t,x,y,theta\n");
    for k in 0..=200 {
        let t = k as f64 / 100.0;
        s += &format!("{t},{},{},{}\n", 0.2 * t, 0.01 * t * t, 0.02 * t);
    }
    s
}

/// The folder every row starts from: name → content.
fn inputs() -> BTreeMap<&'static str, Vec<u8>> {
    let mut ns = String::from("t,wheel,ticks\n");
    for line in events().lines().skip(1) {
        let (t, rest) = line.split_once(',').unwrap();
        let ns_t = (t.parse::<f64>().unwrap() * 1e9).round() as i64;
        ns += &format!("{ns_t},{rest}\n");
    }
    let mut left_only = String::from("t,wheel,ticks\n");
    for k in 0..40 {
        left_only += &format!("{},left,{}\n", k as f64 / 30.0, 3 * k);
    }
    let mut rostopic = [String::new(), String::new()];
    for (w, (file, per)) in rostopic.iter_mut().zip([4, 5]).enumerate() {
        *file = "%time,field.header.seq,field.header.stamp,field.header.frame_id,field.data,field.resolution,field.type\n".into();
        for k in 0..60i64 {
            let stamp = 1_700_000_000_000_000_000 + k * 33_333_333 + 3_000_000 * w as i64;
            *file += &format!("{},{k},{stamp},,{},135,1\n", stamp + 1_000_000, per * k);
        }
    }
    let robot = duckiebot(&["params"], Path::new(".")).stdout;
    let robot_text = String::from_utf8(robot.clone()).unwrap();
    let with = |key: &str, value: &str| {
        robot_text
            .lines()
            .map(|l| {
                if l.starts_with(&format!("{key} =")) {
                    format!("{key} = {value}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect::<String>()
            .into_bytes()
    };
    let mut m: BTreeMap<&'static str, Vec<u8>> = BTreeMap::new();
    m.insert("enc.csv", events().into_bytes());
    m.insert("truth.csv", truth().into_bytes());
    m.insert("ns.csv", ns.into_bytes());
    m.insert("left-only.csv", left_only.into_bytes());
    m.insert("left.csv", rostopic[0].clone().into_bytes());
    m.insert("right.csv", rostopic[1].clone().into_bytes());
    m.insert(
        "jump.csv",
        b"t,left,right\n0,0,0\n0.033,3,3\n0.066,50000,6\n".to_vec(),
    );
    m.insert(
        "back.csv",
        b"t,left,right\n0,0,0\n0.1,3,3\n0.05,4,4\n".to_vec(),
    );
    m.insert("nan.csv", b"t,left,right\n0,0,0\nNaN,3,3\n".to_vec());
    m.insert("empty.csv", Vec::new());
    m.insert("header-only.csv", b"t,left,right\n".to_vec());
    let mut wide = b"t,left,right,".to_vec();
    wide.extend(std::iter::repeat_n(b',', 2 << 20));
    wide.extend(b"\n0,0,0\n");
    m.insert("wide.csv", wide);
    let mut long_field = b"t,left,right\n0,0,0\n0.1,".to_vec();
    long_field.extend(std::iter::repeat_n(b'7', 100_000));
    long_field.extend(b"x,1\n");
    m.insert("long-field.csv", long_field);
    m.insert(
        "zero-q.csv",
        b"t,x,y,qx,qy,qz,qw\n0,0,0,0,0,0,1\n1,1,0,0,0,0,0\n".to_vec(),
    );
    m.insert("late-truth.csv", b"t,x,y\n1000,0,0\n1001,1,0\n".to_vec());
    // IMU logs: the enc.csv run's clock, one in °/s, one going backwards.
    let imu: String = (0..400)
        .map(|k| format!("{},0.01\n", k as f64 * 0.01))
        .collect();
    m.insert("imu.csv", format!("t,gyro_z\n{imu}").into_bytes());
    m.insert("imu-deg.csv", b"t,gyro_z\n0,0\n0.01,450\n".to_vec());
    m.insert("imu-back.csv", b"t,gyro_z\n0,0\n0.02,0\n0.01,0\n".to_vec());
    let imu_ms: String = (0..400).map(|k| format!("{},0.01\n", k * 10)).collect();
    m.insert("imu-ms.csv", format!("t,gyro_z\n{imu_ms}").into_bytes());
    m.insert("rate0.toml", with("rate_hz", "0.0"));
    m.insert("sign-half.toml", with("mounting_sign", "0.5"));
    m.insert(
        "cmds.csv",
        b"t,left,right\n1700000000.0,0.5,0.5\n1700000002.0,0.3,0.6\n1700000003.5,0,0\n".to_vec(),
    );
    m.insert(
        "errors.csv",
        b"direction,x,y\ncw,0.12,0.05\ncw,0.11,0.06\nccw,-0.1,0.02\nccw,-0.09,0.03\n".to_vec(),
    );
    // A first-order wheel (k 27, τ 0.06 s) logged with its sign reversed.
    let mut motor = String::from("t,command,speed\n");
    for k in 0..300 {
        let t = k as f64 * 0.01;
        let (u, t0) = if t < 1.0 {
            (0.0, 0.0)
        } else if t < 2.0 {
            (0.5, 1.0)
        } else {
            (1.0, 2.0)
        };
        let before = if t < 2.0 { 0.0 } else { 13.5 };
        let speed = before + (27.0 * u - before) * (1.0 - (-(t - t0) / 0.06f64).exp());
        motor += &format!("{t},{u},{}\n", -speed);
    }
    m.insert("motor-rev.csv", motor.into_bytes());
    m.insert("r.toml", robot.clone());
    m.insert("huge-radius.toml", with("wheel_radius_left", "1e308"));
    m.insert("tiny-axle.toml", with("half_axle", "1e-320"));
    m.insert("bits64.toml", with("counter_bits", "64"));
    m.insert(
        "cal.yaml",
        b"baseline: 0.1\ngain: 1.0\nk: 27.0\nlimit: 1.0\nradius: 0.0318\ntrim: 0.0\n".to_vec(),
    );
    let mut deep = b"baseline: ".to_vec();
    deep.extend(std::iter::repeat_n(b'[', 20_000));
    deep.extend(std::iter::repeat_n(b']', 20_000));
    m.insert("deep.yaml", deep);
    for f in ["duckie.bag", "duckie-json.mcap"] {
        m.insert(
            if f.ends_with("bag") {
                "run.bag"
            } else {
                "run.mcap"
            },
            std::fs::read(fixture(f)).unwrap(),
        );
    }
    m.insert("RUN-NO-EXT", std::fs::read(fixture("duckie.bag")).unwrap());
    m.insert("plain", b"a file\n".to_vec());
    // Found by an adversarial run.
    m.insert("L.csv", b"t,ticks\n0,0\n0.1,5\n0.2,10\n".to_vec());
    m.insert(
        "R.csv",
        b"t,ticks\n1700000000.01,0\n1700000000.11,5\n".to_vec(),
    );
    let mut wrap = String::from("t,command,ticks\n");
    let (mut w, mut angle) = (0.0f64, 0.0f64);
    for i in 0..650 {
        let t = i as f64 * 0.01;
        let u = match t {
            t if t < 0.5 => 0.0,
            t if t < 2.0 => 0.3,
            t if t < 3.5 => 0.6,
            t if t < 5.0 => 0.0,
            _ => -0.4,
        };
        let count = (angle * 135.0 / std::f64::consts::TAU) as i64 + 2_147_483_600;
        let wrapped = (count + (1 << 31)).rem_euclid(1 << 32) - (1 << 31);
        wrap += &format!("{t:.2},{u},{wrapped}\n");
        angle += w * 0.01;
        w += (27.0 * u - w) * 0.01 / 0.2;
    }
    m.insert("motor-wrap.csv", wrap.into_bytes());
    m.insert(
        "volts.csv",
        b"t,command,speed\n0,0,0\n0.1,4.5,3\n0.2,4.5,6\n".to_vec(),
    );
    m.insert(
        "far-truth.csv",
        b"t,x,y,theta\n0,1e308,1e308,0\n1,-1e308,-1e308,0\n".to_vec(),
    );
    m.insert("volt-robot.toml", with("supply_voltage", "1e4"));
    m.insert("offset-robot.toml", with("offset", "4.4"));
    m.insert(
        "huge-theta.csv",
        b"t,x,y,theta\n0,0,0,0\n1,0,0,1e300\n".to_vec(),
    );
    m.insert("odd-robot.toml", with("counter_bits", "2"));
    let mut bom = b"\xef\xbb\xbf".to_vec();
    bom.extend(b"baseline: 0.1\ngain: 1.2\n");
    m.insert("bom.yaml", bom);
    m.insert(
        "dup-t.csv",
        b"t,t,left,right\n0,5,0,0\n0.1,3,1,1\n".to_vec(),
    );
    m.insert("beyond.csv", b"t,left,right\n1e20,0,0\n1e20,1,1\n".to_vec());
    m.insert("esc.csv", b"t,left,\x1b]0;pwned\x07right\n0,0,0\n".to_vec());
    m
}

/// One row: arguments, the exit code, a fragment of standard error (of
/// standard output for the rows made by `printed`), and the files the run
/// may leave (paths relative to the folder; a folder counts by its files;
/// `*`: any, for a demo cut short).
struct Row {
    args: &'static [&'static str],
    code: i32,
    fragment: &'static str,
    on_stdout: bool,
    outputs: &'static [&'static str],
}

/// A row whose fragment is on standard error.
const fn row(
    args: &'static [&'static str],
    code: i32,
    fragment: &'static str,
    outputs: &'static [&'static str],
) -> Row {
    Row {
        args,
        code,
        fragment,
        on_stdout: false,
        outputs,
    }
}

/// A row whose fragment is on standard output (what the command prints).
const fn printed(
    args: &'static [&'static str],
    code: i32,
    fragment: &'static str,
    outputs: &'static [&'static str],
) -> Row {
    Row {
        on_stdout: true,
        ..row(args, code, fragment, outputs)
    }
}

#[rustfmt::skip]
const ROWS: &[Row] = &[
    // odometry: outputs
    row(&["odometry", "enc.csv", "--out", "o.csv"], 0, "120 rows", &["o.csv"]),
    row(&["odometry", "enc.csv", "--out", "new/sub/o.csv"], 0, "120 rows", &["new/sub/o.csv"]),
    row(&["odometry", "enc.csv", "--out", "enc.csv"], 2, "is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--out", "./new/../enc.csv"], 2, "is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--robot", "r.toml", "--out", "r.toml"], 2, "r.toml: is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--truth", "truth.csv", "--out", "truth.csv"], 2, "is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--out", "."], 2, "is a folder, expected a file name", &[]),
    row(&["odometry", "enc.csv", "--out", "plain/o.csv"], 2, "plain is a file, not a folder", &[]),
    row(&["odometry", "enc.csv", "--out", "-"], 0, "120 rows", &[]),
    // odometry with a gyro
    row(&["odometry", "run.bag", "--gyro", "--out", "g.csv"], 0, "gyro (ekf): 150 IMU samples", &["g.csv"]),
    row(&["odometry", "run.mcap", "--gyro", "--fusion", "gyrodometry", "--out", "g.csv"], 0, "gyro (gyrodometry): 150 IMU samples", &["g.csv"]),
    row(&["odometry", "enc.csv", "--imu", "imu.csv", "--out", "g.csv"], 0, "400 IMU samples", &["g.csv"]),
    row(&["odometry", "enc.csv", "--imu", "imu.csv", "--out", "imu.csv"], 2, "is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--gyro"], 2, "--gyro reads the IMU topic of a bag", &[]),
    row(&["odometry", "enc.csv", "--imu", "missing.csv"], 2, "missing.csv", &[]),
    row(&["odometry", "enc.csv", "--imu", "truth.csv"], 2, "expected 't,gyro_z'", &[]),
    row(&["odometry", "enc.csv", "--imu", "imu-deg.csv"], 2, "are the rates in °/s?", &[]),
    row(&["odometry", "enc.csv", "--imu", "imu-back.csv"], 2, "imu-back.csv:4", &[]),
    row(&["odometry", "enc.csv", "--imu", "header-only.csv"], 2, "expected 't,gyro_z'", &[]),
    row(&["odometry", "run.bag", "--gyro", "--imu-topic", "/nope"], 2, "no topic '/nope'", &[]),
    row(&["odometry", "run.bag", "--gyro", "--imu-topic", "/duckie/wheels_driver_node/wheels_cmd"], 2, "expected sensor_msgs/Imu", &[]),
    row(&["odometry", "run.bag", "--gyro", "--fusion", "magic"], 2, "unknown fusion 'magic'", &[]),
    row(&["odometry", "run.bag", "--gyro", "--imu", "imu.csv"], 2, "cannot be used with", &[]),
    row(&["odometry", "enc.csv", "--imu", "imu-ms.csv"], 2, "look like milliseconds", &[]),
    row(&["odometry", "enc.csv", "--fusion", "gyrodometry"], 0, "--fusion is for gyro-aided odometry", &[]),
    row(&["odometry", "enc.csv", "--imu", "imu.csv", "--method", "euler"], 0, "--method euler is for wheel-only odometry", &[]),
    row(&["odometry", "run.bag", "--gyro", "--out", "g.mcap"], 0, "an MCAP output holds the poses and the ticks", &["g.mcap"]),
    row(&["odometry", "enc.csv", "--robot", "rate0.toml"], 2, "imu.rate_hz must lie in 1 to 10000, got 0", &[]),
    row(&["odometry", "enc.csv", "--robot", "sign-half.toml"], 2, "imu.mounting_sign must be 1 (z up) or -1", &[]),
    row(&["calibrate", "gyro", "--encoders", "enc.csv"], 2, "holds no IMU: give the IMU log with --imu", &[]),
    printed(&["calibrate", "gyro", "--encoders", "run.bag"], 0, "gyro calibration of DB21M", &[]),
    // one steady turn: the bias and the scale cannot be told apart
    row(&["calibrate", "gyro", "--encoders", "enc.csv", "--imu", "imu.csv"], 2, "the gyro's scale cannot be estimated from this data", &[]),
    // odometry: inputs
    row(&["odometry", "left-only.csv"], 2, "the right wheel never reports", &[]),
    row(&["odometry", "ns.csv"], 2, "look like nanoseconds rather than seconds", &[]),
    row(&["odometry", "ns.csv", "--time-unit", "ns", "--out", "o.csv"], 0, "120 rows", &["o.csv"]),
    row(&["odometry", "left.csv", "right.csv", "--out", "o.csv"], 0, "120 rows, 1700000000.0 s", &["o.csv"]),
    row(&["odometry", "left.csv"], 2, "one wheel's messages only", &[]),
    row(&["odometry", "jump.csv"], 2, "jump.csv:4: field 'left': left wheel: the count changes by 49997 ticks", &[]),
    row(&["odometry", "back.csv"], 2, "back.csv:4: field 't': time 0.05 is earlier than the previous row's 0.1", &[]),
    row(&["odometry", "nan.csv"], 2, "nan.csv:3: field 't': 'NaN' is not a time", &[]),
    row(&["odometry", "empty.csv"], 2, "empty.csv:1: empty file", &[]),
    row(&["odometry", "header-only.csv"], 2, "no rows", &[]),
    row(&["odometry", "wide.csv"], 2, "longer than 1 MiB", &[]),
    row(&["odometry", "long-field.csv"], 2, "… (100001 bytes)", &[]),
    row(&["odometry", "missing.csv"], 2, "missing.csv: No such file", &[]),
    row(&["odometry", "."], 2, "is a folder, expected a file", &[]),
    row(&["odometry", "enc.csv", "--max-gap", "1e9"], 2, "--max-gap takes a number from 0 to 60 s", &[]),
    row(&["odometry", "enc.csv", "--robot", "huge-radius.toml"], 2, "wheel_radius_left must lie in", &[]),
    row(&["odometry", "enc.csv", "--robot", "tiny-axle.toml"], 2, "half_axle must", &[]),
    row(&["odometry", "enc.csv", "--robot", "bits64.toml"], 2, "counter_bits must lie in 2..=63", &[]),
    row(&["odometry", "enc.csv", "--calibration", "deep.yaml"], 2, "nested 20000 deep", &[]),
    row(&["odometry", "enc.csv", "--truth", "zero-q.csv"], 2, "zero-q.csv:3: field 'qw': a zero or non-finite quaternion", &[]),
    row(&["odometry", "enc.csv", "--truth", "late-truth.csv"], 0, "998.030 s apart", &[]),
    row(&["odometry", "run.bag", "--truth", "run.bag", "--out", "o.csv"], 0, "truth: its clock 0.899 s ahead", &["o.csv"]),
    row(&["odometry", "RUN-NO-EXT", "--out", "o.csv"], 0, "300 rows", &["o.csv"]),
    row(&["odometry", "run.mcap", "--truth", "run.mcap", "--out", "o.csv"], 0, "truth: 299 rows compared", &["o.csv"]),
    row(&["odometry", "run.bag", "--left-topic", "/duckie/left_wheel_encoder_node/tick", "--right-topic", "/duckie/left_wheel_encoder_node/tick"], 2, "topics are both '/duckie/left_wheel_encoder_node/tick': each wheel has its own encoder topic: check --left-topic and --right-topic", &[]),
    row(&["odometry", "run.bag", "--right-topic", "/duckie/wheels_driver_node/wheels_cmd"], 2, "has type duckietown_msgs/WheelsCmdStamped", &[]),
    row(&["odometry", "run.bag", "--out", "o.mcap"], 0, "300 rows", &["o.mcap"]),
    row(&["odometry", "run.bag", "--out", "o.bag"], 0, "300 rows", &["o.bag"]),
    row(&["odometry", "run.bag", "--gyro", "--out", "new/g.bag"], 0, "a bag holds the poses, twists and covariances", &["new/g.bag"]),
    row(&["odometry", "run.bag", "--out", "run.bag"], 2, "is one of this run's inputs", &[]),
    row(&["odometry", "enc.csv", "--out", "plain/o.bag"], 2, "plain is a file, not a folder", &[]),
    row(&["odometry", "ns.csv", "--time-unit", "ns", "--out", "far.bag"], 0, "rows", &["far.bag"]),
    // logs
    printed(&["logs", "info", "run.bag"], 0, "5 topics", &[]),
    row(&["logs", "info", "enc.csv"], 2, "not a ROS 1 bag or an MCAP file", &[]),
    row(&["logs", "export", "run.bag", "--out", "x"], 0, "wrote 300 encoder events", &["x/encoders.csv", "x/commands.csv", "x/truth.csv", "x/imu.csv"]),
    row(&["logs", "export", "run.bag", "--out", "plain"], 2, "is a file, expected a folder", &[]),
    row(&["logs", "export", "run.bag", "--out", "-"], 2, "cannot hold several files", &[]),
    // simulate
    row(&["simulate", "--scenario", "spin", "--model", "kinematic", "--out", "s"], 0, "wrote s/", &["s/truth.csv", "s/encoders.csv", "s/imu.csv", "s/trajectory.svg", "s/speed.svg", "s/heading.svg"]),
    row(&["simulate", "--scenario", "circle", "--dt", "100", "--out", "s"], 2, "is longer than the run", &[]),
    row(&["simulate", "--scenario", "circle", "--dt", "1e-9", "--duration", "1e6", "--out", "s"], 2, "would take 1e15 steps", &[]),
    row(&["simulate", "--scenario", "circle", "--dt", "1e-300", "--out", "s"], 2, "steps (its duration over the step), more than the limit of 100000000: raise --dt, or lower --duration, or raise --max-steps", &[]),
    row(&["simulate", "--scenario", "circle", "--dt", "1e300", "--duration", "1e300", "--out", "s"], 2, "--dt takes a number above 0 and at most 3600 s, got 1e300", &[]),
    row(&["simulate", "--scenario", "circle", "--dt", "0.001", "--duration", "100000", "--truth-rate", "1e6", "--out", "s"], 2, "would give about 16.3 GB (1.00000002e8 truth rows, 6000002 encoder messages, 3000001 IMU samples), more than the limit of 2.0 GB: lower --truth-rate", &[]),
    row(&["simulate", "--scenario", "circle", "--encoder-rate", "1e300", "--out", "s"], 2, "--encoder-rate takes a number above 0 and at most 10000 Hz, got 1e300", &[]),
    row(&["simulate", "--scenario", "circle", "--model", "dc-motor", "--dt", "0.2", "--out", "s"], 2, "shortest time constant is the wheel's mechanical time constant", &[]),
    row(&["simulate", "--scenario", "circle", "--integrator", "dopri5", "--tolerance", "1e-300", "--out", "s"], 2, "--tolerance takes a number from 1e-14 to 0.1, got 1e-300", &[]),
    row(&["simulate", "--scenario", "circle", "--out", "plain"], 2, "is a file, expected a folder", &[]),
    row(&["simulate", "--commands", "truth.csv", "--out", "."], 2, "truth.csv: is one of this run's inputs", &[]),
    row(&["simulate", "--commands", "cmds.csv", "--model", "kinematic", "--out", "c"], 0, "wrote c/", &["c/truth.csv", "c/encoders.csv", "c/imu.csv", "c/trajectory.svg", "c/speed.svg", "c/heading.svg"]),
    row(&["simulate", "--commands", "ns.csv", "--out", "c"], 2, "unknown header", &[]),
    // calibrate
    row(&["calibrate", "umbmark", "--errors", "errors.csv", "--side", "4", "--out", "errors.csv"], 2, "errors.csv: is one of this run's inputs", &[]),
    printed(&["calibrate", "umbmark", "--errors", "errors.csv", "--side", "400cm", "--out", "u.toml"], 0, "umbmark calibration", &["u.toml"]),
    row(&["calibrate", "umbmark", "--errors", "errors.csv", "--side", "4", "--out", "-", "--json"], 2, "standard output is already taken", &[]),
    row(&["calibrate", "umbmark", "--errors", "errors.csv", "--side", "4", "--out", "u.toml", "--duckietown", "./u.toml"], 2, "is also the output", &[]),
    row(&["calibrate", "least-squares", "--encoders", "enc.csv", "--truth", "truth.csv", "--duckietown", "truth.csv"], 2, "truth.csv: is one of this run's inputs", &[]),
    row(&["calibrate", "least-squares", "--encoders", "enc.csv", "--truth", "truth.csv", "--window", "1e-7"], 2, "--max-window takes a number from 0.01 to 3600 s, got 1e-7", &[]),
    row(&["calibrate", "two-step", "--straight", "enc.csv", "--distance", "1", "--spin", "enc.csv", "--angle", "1", "--out", "enc.csv"], 2, "is one of this run's inputs", &[]),
    row(&["calibrate", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "150", "--y", "0"], 2, "looks like centimetres", &[]),
    printed(&["calibrate", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "150cm", "--y", "-2cm", "--duckietown", "-"], 0, "trim", &[]),
    row(&["calibrate", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "150furlong", "--y", "0"], 2, "unknown unit 'furlong'", &[]),
    row(&["calibrate", "motor", "--log", "motor-rev.csv", "--out", "m.toml"], 2, "sign is reversed", &[]),
    // found by an adversarial run
    row(&["odometry", "L.csv", "R.csv"], 2, "different clocks", &[]),
    row(&["odometry", "L.csv", "./L.csv"], 2, "is the same file as", &[]),
    printed(&["calibrate", "motor", "--log", "motor-wrap.csv"], 0, "slope", &[]),
    row(&["calibrate", "motor", "--log", "volts.csv"], 2, "is not a duty cycle", &[]),
    row(&["calibrate", "motor", "--log", "run.bag"], 2, "run.bag: is a ROS bag, where a CSV file with a header 't,command,speed' or 't,command,ticks' was expected", &[]),
    row(&["odometry", "enc.csv", "--covariance", "1e308,1e308"], 2, "--covariance takes two numbers k_r,k_l from 0 to 1", &[]),
    row(&["odometry", "enc.csv", "--truth", "far-truth.csv"], 2, "is not a position", &[]),
    row(&["simulate", "--scenario", "circle", "--open-loop", "--robot", "volt-robot.toml", "--out", "s"], 2, "the robot's physics", &[]),
    row(&["simulate", "--commands", "cmds.csv", "--open-loop", "--out", "s"], 2, "--open-loop is for --scenario", &[]),
    row(&["umbmark", "--runs", "0", "--out", "e.csv"], 2, "--runs must be 1 to 100", &[]),
    row(&["odometry", "enc.csv", "--truth", "huge-theta.csv"], 2, "is not a heading", &[]),
    row(&["kinematics", "inverse", "--robot", "offset-robot.toml", "--v", "0.05", "--omega", "0"], 0, "cannot turn as slowly as 1.572 rad/s", &[]),
    row(&["simulate", "--scenario", "motor-step", "--model", "kinematic", "--out", "s"], 2, "no motor dynamics", &[]),
    row(&["calibrate", "least-squares", "--encoders", "enc.csv", "--truth", "truth.csv", "--travel", "-1"], 2, "--travel takes a number above 0 and at most 1000 m, got -1", &[]),
    row(&["calibrate", "least-squares", "--encoders", "enc.csv", "--truth", "truth.csv", "--max-offset", "1e9"], 2, "--max-offset takes a number above 0 and at most 60 s, got 1e9", &[]),
    row(&["calibrate", "least-squares", "--encoders", "enc.csv", "--truth", "truth.csv", "--marker", "5,5"], 2, "within 1 m of the axle", &[]),
    row(&["umbmark", "--runs", "1", "--out", "e.csv"], 0, "E_max,syst", &["e.csv"]),
    row(&["umbmark", "--baseline", "1e9", "--out", "e.csv"], 2, "--baseline takes a number from 0.002 to 20 m, got 1e9", &[]),
    row(&["demo", "--out", "d", "--robot", "odd-robot.toml"], 2, "the demo cannot run with the robot odd-robot.toml", &["*"]),
    printed(&["params", "--calibration", "bom.yaml"], 0, "gain = 1.2", &[]),
    row(&["odometry", "enc.csv", "--out", "newd/"], 2, "ends with '/'", &[]),
    row(&["odometry", "dup-t.csv"], 2, "the column 't' appears twice", &[]),
    row(&["odometry", "beyond.csv"], 2, "beyond any clock", &[]),
    row(&["odometry", "enc.csv", "--time-unit", "ns"], 2, "look like seconds", &[]),
    row(&["odometry", "esc.csv"], 2, "\\u{1b}]0;pwned\\u{7}", &[]),
    row(&["odometry", "run.bag", "--out", "o.MCAP"], 0, "300 rows", &["o.MCAP"]),
    row(&["calibrate", "umbmark", "--errors", "errors.csv", "--side", "400"], 2, "looks like centimetres", &[]),
    row(&["calibrate", "gain-trim", "--speed", "0.3", "--duration", "5", "--x", "1.5", "--y", "3"], 2, "not a straight run", &[]),
    row(&["simulate", "--scenario", "spin", "--model", "kinematic", "--max-output", "1EB", "--out", "s"], 0, "wrote s/", &["s/truth.csv", "s/encoders.csv", "s/imu.csv", "s/trajectory.svg", "s/speed.svg", "s/heading.svg"]),
    // the rest
    row(&["params", "--robot", "huge-radius.toml"], 2, "wheel_radius_left must lie in", &[]),
    printed(&["params", "--calibration", "cal.yaml"], 0, "name = \"DB21M\"", &[]),
    row(&["kinematics", "inverse", "--v", "nan", "--omega", "0"], 2, "--v must be a finite number", &[]),
    row(&["bench", "--samples", "18446744073709551615"], 2, "--samples must lie in", &[]),
    row(&["demo", "--out", "plain"], 2, "is a file, expected a folder", &[]),
];

/// Every file under `dir`, relative, with its bytes.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap_or_default());
            }
        }
    }
    out
}

#[test]
fn every_command_on_every_case_exits_says_and_leaves_what_its_row_says() {
    let inputs = inputs();
    let mut failures = Vec::new();
    for r in ROWS {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for (name, bytes) in &inputs {
            std::fs::write(d.join(name), bytes).unwrap();
        }
        let before = snapshot(d);
        let out = duckiebot(r.args, d);
        let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
        let code = out.status.code();
        let after = snapshot(d);
        let mut problems = Vec::new();
        if code != Some(r.code) {
            problems.push(format!("exit {code:?}, expected {}", r.code));
        }
        let (said, stream) = if r.on_stdout {
            (&stdout, "output")
        } else {
            (&stderr, "error")
        };
        if !said.contains(r.fragment) {
            problems.push(format!("no '{}' on standard {stream}", r.fragment));
        }
        if stderr.contains("panicked") || code == Some(101) {
            problems.push("panicked".into());
        }
        for (name, bytes) in &before {
            if after.get(name) != Some(bytes) {
                problems.push(format!("input {name} changed"));
            }
        }
        if stderr.chars().any(|c| c.is_control() && c != '\n') {
            problems.push("a control character on standard error".into());
        }
        // A folder's record of what the tool wrote there comes with the
        // folder's files.
        let record = |name: &str| {
            name.strip_suffix(duckiebot_io::set::RECORD)
                .is_some_and(|dir| r.outputs.iter().any(|o| o.starts_with(dir)))
        };
        for name in after.keys().filter(|n| !before.contains_key(*n)) {
            if !r.outputs.contains(&name.as_str()) && r.outputs != ["*"] && !record(name) {
                problems.push(format!("stray file {name}"));
            }
        }
        if r.code == 0 && r.outputs != ["*"] {
            for o in r.outputs {
                if !after.contains_key(*o) {
                    problems.push(format!("no output {o}"));
                }
            }
        }
        // Messages stay short: no field is echoed whole.
        if stderr.len() > 2000 {
            problems.push(format!("{} bytes on standard error", stderr.len()));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{:?}: {}\n    stderr: {}",
                r.args,
                problems.join("; "),
                stderr.lines().take(3).collect::<Vec<_>>().join(" | ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rows failed:\n{}",
        failures.len(),
        ROWS.len(),
        failures.join("\n")
    );
}
