//! The node's estimator without ROS: live streams against the offline
//! pipeline on the same messages, and what a live stream brings (gaps,
//! restarts, resets, late and duplicated messages, a second clock). The
//! ROS graph itself is tested by `tests/ros` (rospy, rosbag).

mod parity;
mod virtual_time;

use duckiebot::{Covariance3, Pose2, RobotParams, Wheel};
use duckiebot_io::Stamp;
use duckiebot_io::log::Tick;
use duckiebot_io::pipeline::{EventList, OdometryConfig, PoseSink, run_odometry};
use duckiebot_ros::live::{self, Input, Msg, Published, Report, Settings, compose};
use duckiebot_ros::names::{Resolver, RosArgs};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::time::{Duration, Instant};

fn config() -> OdometryConfig {
    Settings::defaults(RobotParams::db21m()).config
}

/// The node's defaults, wheels only, with a shorter timeout (60 ms).
fn settings() -> Settings {
    Settings {
        fusion: None,
        timeout: Duration::from_millis(60),
        ..Settings::defaults(RobotParams::db21m())
    }
}

/// Both wheels at 30 Hz, the right 11 ms after the left, turning at
/// different speeds (a left curve), from stamp `t0` s, `n` messages each.
fn drive(t0: f64, n: usize, start: [i64; 2]) -> Vec<Tick> {
    let mut out = Vec::new();
    for k in 0..n {
        for (wheel, lag, speed, s) in [
            (Wheel::Left, 0.0, 60.0, start[0]),
            (Wheel::Right, 0.011, 80.0, start[1]),
        ] {
            let t = t0 + k as f64 / 30.0 + lag;
            // Ticks per second, with a wobble so that counts are uneven.
            let count = s + (speed * (t - t0) + 3.0 * (t * 7.0).sin()).floor() as i64;
            out.push(Tick {
                t: Stamp::from_secs_f64(t).unwrap(),
                wheel,
                count,
            });
        }
    }
    out
}

#[derive(Default)]
struct Capture(Vec<(Stamp, Pose2, Covariance3)>);
impl PoseSink for Capture {
    fn pose(
        &mut self,
        t: Stamp,
        s: &duckiebot::OdometrySample,
        c: Option<Covariance3>,
    ) -> std::io::Result<()> {
        self.0.push((t, s.pose, c.unwrap()));
        Ok(())
    }
}

/// `duckiebot odometry` on these messages (sorted by stamp, as a bag's).
fn offline(ticks: &[Tick]) -> Vec<(Stamp, Pose2, Covariance3)> {
    let mut sorted = ticks.to_vec();
    sorted.sort_by_key(|e| e.t);
    let mut out = Capture::default();
    run_odometry(
        &mut EventList::new(sorted, "x".as_ref()),
        &mut out,
        &config(),
        None,
    )
    .unwrap();
    out.0
}

#[derive(Default)]
struct Collect {
    estimates: Vec<Published>,
    warnings: Vec<(&'static str, String)>,
}
impl Report for Collect {
    fn estimate(&mut self, p: Published) {
        self.estimates.push(p);
    }
    fn warn(&mut self, kind: &'static str, text: String) {
        self.warnings.push((kind, text));
    }
}
impl Collect {
    fn poses(&self) -> Vec<&Published> {
        self.estimates.iter().filter(|p| !p.heartbeat).collect()
    }
}

fn send(tx: &SyncSender<Msg>, e: &Tick) {
    send_seq(tx, e, 0);
}

/// `e` as the node receives it.
fn tick(e: &Tick) -> Input {
    Input::Tick {
        wheel: e.wheel,
        t: e.t,
        data: e.count,
        seq: 0,
    }
}

/// `e` with the header's sequence number `seq`.
fn send_seq(tx: &SyncSender<Msg>, e: &Tick, seq: u32) {
    let input = Input::Tick {
        wheel: e.wheel,
        t: e.t,
        data: e.count,
        seq,
    };
    tx.send(Msg::Input(input, Instant::now())).unwrap();
}

/// Runs the estimator on `msgs` sent at once (then Shutdown).
fn live_run(msgs: &[Tick], settings: &Settings) -> Collect {
    let (tx, rx) = sync_channel(msgs.len() + 1);
    for e in msgs {
        send(&tx, e);
    }
    tx.send(Msg::Shutdown).unwrap();
    let mut c = Collect::default();
    live::run(rx, settings, &mut c);
    c
}

/// The tests' settings, gyro-aided.
fn gyro_settings() -> Settings {
    Settings {
        fusion: Some(duckiebot::Fusion::Ekf),
        ..settings()
    }
}

/// An IMU sample at `t` turning at `gyro_z`, level.
fn send_imu(tx: &SyncSender<Msg>, t: Stamp, gyro_z: f64) {
    let input = Input::Imu {
        t,
        gyro_z,
        accel: [0.0, 0.0, 9.81],
    };
    tx.send(Msg::Input(input, Instant::now())).unwrap();
}

/// The right wheel's messages sent up to three ahead of the left's (two
/// connections), each wheel's in order.
fn interleaved(ticks: &[Tick]) -> Vec<Tick> {
    let (l, r): (Vec<Tick>, Vec<Tick>) = ticks.iter().partition(|e| e.wheel == Wheel::Left);
    let mut out = r[..3].to_vec();
    for (i, e) in l.iter().enumerate() {
        out.push(*e);
        out.extend(r.get(i + 3));
    }
    out
}

fn assert_same(live: &[&Published], off: &[(Stamp, Pose2, Covariance3)]) {
    assert_eq!(live.len(), off.len());
    for (p, (t, pose, c)) in live.iter().zip(off) {
        assert_eq!(p.t, *t);
        assert_eq!(p.pose, *pose, "at {t}");
        assert_eq!(p.covariance, *c, "at {t}");
    }
}

#[test]
fn interleaved_wheels_live_give_the_offline_poses_bit_for_bit() {
    let ticks = drive(1.7e9, 300, [1000, -20]);
    let off = offline(&ticks);
    assert_eq!(off.len(), 600);
    // A left curve of 10 s: 20 ticks/s more on the right, θ = 20·m·10/L.
    let robot = RobotParams::db21m();
    let m = robot.metres_per_tick().0;
    let turn = 20.0 * m * 10.0 / robot.baseline();
    assert!(
        (off[599].1.theta - turn).abs() < 0.05 * turn,
        "{:?} vs {turn}",
        off[599]
    );
    let c = live_run(&interleaved(&ticks), &settings());
    assert_same(&c.poses(), &off);
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
}

#[test]
fn the_live_twist_is_the_wheels_tick_rate() {
    // The twist is the bag writer's: 60 and 80 ticks/s, v = (m·60 + m·80)/2.
    let ticks = drive(1.7e9, 300, [1000, -20]);
    let m = RobotParams::db21m().metres_per_tick().0;
    let c = live_run(&interleaved(&ticks), &settings());
    let last = c.poses()[599];
    assert!(
        (last.twist.0 - m * 70.0).abs() < 0.1 * m * 70.0,
        "{:?}",
        last.twist
    );
}

#[test]
fn a_wrapped_32_bit_counter_gives_the_poses_of_the_unwrapped_one() {
    let plain = drive(100.0, 200, [0, 0]);
    let off = offline(&plain);
    // The same motion, the same numbers.
    let near = (1i64 << 31) - 300;
    let wrapped: Vec<Tick> = plain
        .iter()
        .map(|e| Tick {
            count: i64::from((e.count + near) as i32),
            ..*e
        })
        .collect();
    assert!(wrapped.iter().any(|e| e.count < 0) && wrapped.iter().any(|e| e.count > 0));
    let c = live_run(&wrapped, &settings());
    assert_same(&c.poses(), &off);
}

#[test]
fn a_counter_reset_loses_that_one_interval_and_nothing_jumps() {
    // The left counter back to 0 at its 100th message.
    let plain = drive(100.0, 200, [0, 0]);
    let off = offline(&plain);
    let mut reset = plain.clone();
    let left: Vec<i64> = plain
        .iter()
        .filter(|e| e.wheel == Wheel::Left)
        .map(|e| e.count)
        .collect();
    let (at, lost) = (left[100], left[100] - left[99]);
    for (seen, e) in reset
        .iter_mut()
        .filter(|e| e.wheel == Wheel::Left)
        .enumerate()
    {
        if seen >= 100 {
            e.count -= at;
        }
    }
    let c = live_run(&reset, &settings());
    assert!(
        c.warnings.iter().any(|w| w.0 == "reset"),
        "{:?}",
        c.warnings
    );
    let poses = c.poses();
    assert_eq!(poses.len(), 400);
    let step = 3.0 * RobotParams::db21m().metres_per_tick().0; // a few ticks at most
    for w in poses.windows(2) {
        assert!(
            w[0].pose.distance(&w[1].pose) < step,
            "a jump at {}",
            w[1].t
        );
    }
    // The heading is the wheels' total counts over the baseline: it ends
    // turned by the lost ticks' travel over L, exactly.
    let robot = RobotParams::db21m();
    let extra = lost as f64 * robot.metres_per_tick().0 / robot.baseline();
    assert!(lost > 0);
    let dtheta = poses[399].pose.theta - off[399].1.theta;
    assert!((dtheta - extra).abs() < 1e-9, "{dtheta} vs {extra}");
}

#[test]
fn a_duplicate_is_estimated_twice_and_an_old_message_dropped() {
    let ticks = drive(5.0, 100, [0, 0]);
    let mut msgs = interleaved(&ticks);
    // A duplicate (the same message twice) is an estimate twice, as
    // offline; an old message on one topic is dropped.
    let dup = msgs[40];
    msgs.insert(41, dup);
    let old = Tick {
        t: Stamp::from_nanos(msgs[60].t.nanos() - 500_000_000),
        ..msgs[60]
    };
    msgs.insert(61, old);
    let mut expected = ticks.clone();
    expected.push(dup);
    let c = live_run(&msgs, &settings());
    assert_same(&c.poses(), &offline(&expected));
    assert!(
        c.warnings.iter().any(|w| w.0 == "order"),
        "{:?}",
        c.warnings
    );
    assert!(
        c.poses()
            .iter()
            .all(|p| p.pose.x.is_finite() && p.covariance.iter().all(|v| v.is_finite()))
    );
}

/// 2 s of a left curve, 1.2 s of silence, then the encoder node
/// restarted: counts from zero again, stamps 2 s on (in virtual time: the
/// first drive arrives at 0, the second at 1.2 s, shutdown at 1.4 s).
fn restart_after_a_silence() -> Collect {
    let a = drive(50.0, 60, [0, 0]);
    let b = drive(54.0, 60, [0, 0]);
    let tick = |e: &Tick, seq: u32| Input::Tick {
        wheel: e.wheel,
        t: e.t,
        data: e.count,
        seq,
    };
    // (Its header's sequence numbers start again too.)
    let msgs = a
        .iter()
        .enumerate()
        .map(|(k, e)| (Duration::ZERO, tick(e, 100 + k as u32)))
        .chain(
            b.iter()
                .enumerate()
                .map(|(k, e)| (Duration::from_millis(1200), tick(e, k as u32))),
        )
        .collect();
    let mut c = Collect::default();
    live::run(
        virtual_time::Script::timed(msgs, Duration::from_millis(1400)),
        &settings(),
        &mut c,
    );
    c
}

#[test]
fn a_silence_is_heartbeats_of_the_held_pose_with_a_growing_covariance() {
    let c = restart_after_a_silence();
    let first = c
        .estimates
        .iter()
        .position(|p| p.heartbeat)
        .expect("heartbeats in the silence");
    let beats: Vec<&Published> = c.estimates[first..]
        .iter()
        .take_while(|p| p.heartbeat)
        .collect();
    // In the 1.2 s of silence: the estimate that waits for the other wheel
    // goes out 750 ms in (max_gap, half again), then a beat every 100 ms
    // from 850 ms: four, in virtual time always the same.
    assert_eq!(
        beats.len(),
        4,
        "{:?}",
        beats.iter().map(|b| b.t).collect::<Vec<_>>()
    );
    assert_eq!(beats[1].t.nanos() - beats[0].t.nanos(), 100_000_000);
    let before = &c.estimates[first - 1];
    let grows = |p: &&Published| p.twist == (0.0, 0.0) && p.pose == before.pose && p.t > before.t;
    assert!(beats.iter().all(grows));
    for w in beats.windows(2) {
        assert!(w[1].covariance[(0, 0)] > w[0].covariance[(0, 0)] && w[1].t > w[0].t);
    }
    // At 0.5 m/s: stamped 790 ms on (the silence beyond the 60 ms
    // timeout), σ is about 0.4 m.
    let sd = beats[0].covariance[(0, 0)].sqrt();
    assert!((0.35..0.45).contains(&sd), "{sd}");
    // Exactly: each heartbeat is stamped the silence Δ later and adds
    // (v_s Δ)² in x and y and (v_s Δ / b)² in θ (MODEL.md §13).
    let b = RobotParams::db21m().half_axle;
    for p in &beats {
        let d = 0.5 * p.t.seconds_since(before.t);
        let grown = p.covariance - before.covariance;
        assert!((grown[(0, 0)] - d * d).abs() < 1e-9 && (grown[(1, 1)] - d * d).abs() < 1e-9);
        assert!(
            (grown[(2, 2)] - (d / b).powi(2)).abs() < 1e-6,
            "{} vs {}",
            grown[(2, 2)],
            (d / b).powi(2)
        );
    }
}

#[test]
fn after_a_restart_odometry_goes_on_from_the_pose_reached() {
    // The restart's first message counts as no motion (its count is a
    // reset), the rest turn as the restarted run turns.
    let c = restart_after_a_silence();
    let off_a = offline(&drive(50.0, 60, [0, 0]));
    let off_b = offline(&drive(54.0, 60, [0, 0]));
    let poses = c.poses();
    assert_eq!(poses.len(), 240);
    assert_same(&poses[..118], &off_a[..118]);
    assert!(
        c.warnings.iter().any(|w| w.0 == "reset"),
        "{:?}",
        c.warnings
    );
    let step = 3.0 * RobotParams::db21m().metres_per_tick().0;
    for w in poses.windows(2) {
        assert!(
            w[0].pose.distance(&w[1].pose) < step,
            "a jump at {}",
            w[1].t
        );
    }
    let turned = poses[239].pose.theta - poses[119].pose.theta;
    assert!(
        (turned - off_b[119].1.theta).abs() < 0.02,
        "{turned} vs {}",
        off_b[119].1.theta
    );
}

#[test]
fn one_silent_wheel_never_freezes_the_pose() {
    // The left encoder stops for 1.5 s of stamps (its node hung) while
    // the right goes on: estimates keep coming for the right's messages.
    let all = drive(10.0, 150, [0, 0]);
    let msgs: Vec<Tick> = all
        .iter()
        .filter(|e| !(e.wheel == Wheel::Left && (11.0..12.5).contains(&(e.t.as_secs_f64()))))
        .copied()
        .collect();
    // In virtual time, one message a millisecond.
    let timed: Vec<(Duration, Input)> = msgs
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let input = Input::Tick {
                wheel: e.wheel,
                t: e.t,
                data: e.count,
                seq: 0,
            };
            (Duration::from_millis(k as u64), input)
        })
        .collect();
    let end = Duration::from_millis(msgs.len() as u64);
    let mut c = Collect::default();
    live::run(virtual_time::Script::timed(timed, end), &settings(), &mut c);
    let poses = c.poses();
    let in_gap: Vec<&&Published> = poses
        .iter()
        .filter(|p| (11.1..12.4).contains(&(p.t.as_secs_f64())))
        .collect();
    // Each of the right's 39 messages in those 1.3 s of stamps is estimated.
    assert_eq!(in_gap.len(), 39, "{}", in_gap.len());
    assert!(in_gap[0].pose.distance(&in_gap[in_gap.len() - 1].pose) > 0.01);
}

/// One metre straight ahead.
const AHEAD: Pose2 = Pose2 {
    x: 1.0,
    y: 0.0,
    theta: 0.0,
};

#[test]
fn composing_after_a_quarter_turn_swaps_the_x_and_y_variances() {
    let z = Covariance3::zeros();
    let q = AHEAD;
    let qc = Covariance3::new(1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0);
    // Turned a quarter: x and y swap their variances.
    let (p, c) = compose(
        (
            Pose2 {
                x: 0.0,
                y: 0.0,
                theta: std::f64::consts::FRAC_PI_2,
            },
            z,
        ),
        q,
        qc,
    );
    assert!((p.y - 1.0).abs() < 1e-15 && p.x.abs() < 1e-15);
    assert!(
        (c[(0, 0)] - 2.0).abs() < 1e-12
            && (c[(1, 1)] - 1.0).abs() < 1e-12
            && (c[(2, 2)] - 3.0).abs() < 1e-12
    );
}

#[test]
fn the_starts_heading_variance_moves_the_end_sideways() {
    // By 1 m · σθ.
    let (z, q) = (Covariance3::zeros(), AHEAD);
    let sc = Covariance3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01);
    let (_, c) = compose((Pose2::default(), sc), q, z);
    assert!(
        (c[(1, 1)] - 0.01).abs() < 1e-15
            && c[(0, 0)].abs() < 1e-15
            && (c[(1, 2)] - 0.01).abs() < 1e-15
    );
}

/// A node's command line: its name, a private parameter, two remaps and
/// a special argument.
fn ros_args() -> RosArgs {
    RosArgs::parse(
        [
            "__name:=odo",
            "_veh:=duckie",
            "left_wheel_encoder_node/tick:=/other/tick",
            "__log:=/tmp/x",
            "~odom:=/odom",
        ]
        .map(String::from),
    )
    .unwrap()
}

#[test]
fn ros_arguments_give_the_node_name_and_private_parameters() {
    let args = ros_args();
    assert_eq!(args.name.as_deref(), Some("odo"));
    assert_eq!(args.params["veh"], "duckie");
}

#[test]
fn names_resolve_in_the_namespace_through_the_remaps() {
    let args = ros_args();
    let r = Resolver::new("/duckie", "odo", &args.remaps).unwrap();
    assert_eq!(r.node, "/duckie/odo");
    assert_eq!(r.resolve("left_wheel_encoder_node/tick"), "/other/tick");
    assert_eq!(
        r.resolve("right_wheel_encoder_node/tick"),
        "/duckie/right_wheel_encoder_node/tick"
    );
    assert_eq!(r.resolve("~odom"), "/odom");
    assert_eq!(r.resolve("~covariance"), "/duckie/odo/covariance");
    assert_eq!(r.resolve("/tf"), "/tf");
    assert_eq!(Resolver::new("/", "n", &[]).unwrap().resolve("x"), "/x");
}

#[test]
fn malformed_ros_arguments_and_names_are_refused() {
    for bad in ["veh=duckie", "_veh:=", ":=x"] {
        assert!(RosArgs::parse([bad.to_string()]).is_err(), "{bad}");
    }
    assert!(Resolver::new("/duck ie", "n", &[]).is_err());
    assert!(Resolver::new("/d", "a/b", &[]).is_err());
}

#[test]
fn gyro_aided_live_gives_the_offline_poses_bit_for_bit() {
    use duckiebot_io::imulog::{ImuList, ImuRow};
    let ticks = drive(20.0, 150, [0, 0]);
    let robot = RobotParams::db21m();
    // The curve's true rate (20 ticks/s more on the right), a 0.01 rad/s
    // bias, at 100 Hz from just before the encoders.
    let rate = 20.0 * robot.metres_per_tick().0 / robot.baseline();
    let imu: Vec<ImuRow> = (0..505)
        .map(|k| ImuRow {
            t: Stamp::from_secs_f64(19.995 + k as f64 * 0.01).unwrap(),
            gyro_z: rate + 0.01 + 0.002 * (k as f64).sin(),
            accel: Some([0.0, 0.0, 9.81]),
            yaw: None,
        })
        .collect();
    let mut sorted = ticks.clone();
    sorted.sort_by_key(|e| e.t);
    let mut off = Capture::default();
    duckiebot_io::pipeline::run_gyro_odometry(
        &mut EventList::new(sorted, "x".as_ref()),
        &mut ImuList::new(imu.clone(), "i".as_ref()),
        &mut off,
        &config(),
        duckiebot::Fusion::Ekf,
        None,
    )
    .unwrap();
    // Live: IMU and wheels through one channel, interleaved as they come.
    let (tx, rx) = sync_channel(2000);
    let msgs = interleaved(&ticks);
    let (mut i, mut j) = (0, 0);
    while i < msgs.len() || j < imu.len() {
        let imu_next = j < imu.len() && (i >= msgs.len() || imu[j].t <= msgs[i].t);
        if imu_next {
            send_imu(&tx, imu[j].t, imu[j].gyro_z);
            j += 1;
        } else {
            send(&tx, &msgs[i]);
            i += 1;
        }
    }
    tx.send(Msg::Shutdown).unwrap();
    let mut c = Collect::default();
    let settings = gyro_settings();
    live::run(rx, &settings, &mut c);
    assert_same(&c.poses(), &off.0);
    // And the gyro did something: the wheels alone end elsewhere.
    let wheels = offline(&ticks);
    assert!((wheels[299].1.theta - off.0[299].1.theta).abs() > 1e-4);
}

#[test]
fn a_log_played_again_goes_on_from_the_pose_reached() {
    // `rosbag play -l`: the same 3 s twice, without a pause; the second
    // time the stamps start 3 s earlier than the last.
    let once = drive(30.0, 90, [0, 0]);
    // In virtual time: a message every 2 ms, shutdown 100 ms after the last.
    let timed: Vec<(Duration, Input)> = once
        .iter()
        .chain(&once)
        .enumerate()
        .map(|(k, e)| (Duration::from_millis(2 * k as u64), tick(e)))
        .collect();
    let end = Duration::from_millis(2 * timed.len() as u64 + 100);
    let mut c = Collect::default();
    live::run(virtual_time::Script::timed(timed, end), &settings(), &mut c);
    assert!(
        c.warnings.iter().any(|w| w.0 == "clock"),
        "{:?}",
        c.warnings
    );
    let poses = c.poses();
    // The first play whole; of the second, all but what came within the
    // 60 ms timeout of the jump and the run's start (34 messages at 2 ms).
    assert_eq!(poses.len(), 180 + 146, "{}", poses.len());
    let step = 3.0 * RobotParams::db21m().metres_per_tick().0;
    for w in poses.windows(2) {
        assert!(
            w[0].pose.distance(&w[1].pose) < step,
            "a jump at {}",
            w[1].t
        );
    }
    // It went on turning: the second play adds to the first's heading.
    assert!(poses[poses.len() - 1].pose.theta > 1.5 * poses[179].pose.theta);
}

#[test]
fn the_ticks_of_a_silence_count_as_offline_without_covariance_growth() {
    // The encoders go quiet for 2 s (a network hiccup) while the robot
    // drives on; their counts go on. The node's two runs give the one
    // offline run's poses, the gap's ticks included.
    let all = drive(70.0, 180, [0, 0]);
    let gap = |e: &Tick| (72.0..74.0).contains(&(e.t.as_secs_f64()));
    let msgs: Vec<Tick> = all.iter().filter(|e| !gap(e)).copied().collect();
    let off = offline(&msgs);
    let (before, after): (Vec<Tick>, Vec<Tick>) =
        msgs.iter().partition(|e| e.t.nanos() < 73_000_000_000);
    // In virtual time: the first part at 0, the rest after 300 ms.
    let tick = |e: &Tick, seq: usize| Input::Tick {
        wheel: e.wheel,
        t: e.t,
        data: e.count,
        seq: seq as u32,
    };
    let at = |ms| Duration::from_millis(ms);
    let timed = before
        .iter()
        .enumerate()
        .map(|(k, e)| (at(0), tick(e, k)))
        .chain(
            after
                .iter()
                .enumerate()
                .map(|(k, e)| (at(300), tick(e, before.len() + k))),
        )
        .collect();
    let mut c = Collect::default();
    live::run(
        virtual_time::Script::timed(timed, at(300)),
        &settings(),
        &mut c,
    );
    // No heartbeat in these 300 ms: an estimate waits for the other wheel
    // (a silence under max_gap may yet be bridged), and nothing is
    // published before it.
    assert_eq!(c.estimates.iter().filter(|p| p.heartbeat).count(), 0);
    let poses = c.poses();
    assert_eq!(poses.len(), off.len());
    for (p, (t, q, cov)) in poses.iter().zip(&off) {
        assert_eq!(p.t, *t);
        assert!(
            p.pose.distance(q) < 1e-12 && (p.pose.theta - q.theta).abs() < 1e-12,
            "at {t}"
        );
        // The ticks tell what happened in the silence: no growth.
        assert!((p.covariance - cov).abs().max() < 1e-15, "at {t}");
    }
    // (The gap is real driving: 2 s of 60 and 80 ticks/s.)
    assert!(off[off.len() - 1].1.distance(&off[0].1) > 0.2);
}

#[test]
fn while_the_imu_is_silent_the_wheels_carry_the_pose_without_a_jump() {
    // Gyro-aided; the IMU falls silent for 0.3 s of wall time in the middle
    // (its node restarting) and comes back: the wheels carry the pose
    // meanwhile, and a gyro-aided run starts again once it is back.
    let ticks = drive(40.0, 120, [0, 0]);
    let ticks_len = ticks.len();
    let imu_at = |k: usize| Stamp::from_secs_f64(40.0 + k as f64 * 0.01).unwrap();
    // In virtual time: a millisecond between encoder messages, 5 ms while
    // the IMU is silent (0.4 s of it).
    let (mut timed, mut at, mut j) = (Vec::new(), Duration::ZERO, 0);
    for (i, e) in ticks.iter().enumerate() {
        // 100 Hz IMU beside the encoders, except while i is in 80..160.
        while imu_at(j) <= e.t {
            if !(80..160).contains(&i) {
                let imu = Input::Imu {
                    t: imu_at(j),
                    gyro_z: 0.3,
                    accel: [0.0, 0.0, 9.81],
                };
                timed.push((at, imu));
            }
            j += 1;
        }
        timed.push((at, tick(e)));
        at += Duration::from_millis(if (80..160).contains(&i) { 5 } else { 1 });
    }
    let mut c = Collect::default();
    live::run(
        virtual_time::Script::timed(timed, at),
        &gyro_settings(),
        &mut c,
    );
    let kinds: Vec<&str> = c.warnings.iter().map(|w| w.0).collect();
    assert!(kinds.contains(&"imu-silent"), "{kinds:?}");
    let poses = c.poses();
    // Every encoder message has its estimate (the new run starts from the
    // pose reached); nothing jumps.
    assert_eq!(poses.len(), ticks_len, "{}", poses.len());
    let step = 4.0 * RobotParams::db21m().metres_per_tick().0;
    for w in poses.windows(2) {
        assert!(
            w[0].pose.distance(&w[1].pose) < step,
            "a jump at {}",
            w[1].t
        );
        assert!(w[1].t >= w[0].t);
    }
    assert!(
        poses
            .iter()
            .all(|p| p.covariance.iter().all(|v| v.is_finite()))
    );
}

/// Messages whose header sequence numbers are `seq(k)` for the k-th pair
/// are no restart: no reset, offline's numbers. (Only a sequence going
/// back to a small number is one: see
/// `after_a_restart_odometry_goes_on_from_the_pose_reached`.)
fn assert_no_restart(what: &str, seq: impl Fn(usize) -> u32) {
    let ticks = drive(90.0, 90, [0, 0]);
    let off = offline(&ticks);
    let (tx, rx) = sync_channel(1000);
    for (k, e) in interleaved(&ticks).iter().enumerate() {
        send_seq(&tx, e, seq(k / 2));
    }
    tx.send(Msg::Shutdown).unwrap();
    let mut c = Collect::default();
    live::run(rx, &settings(), &mut c);
    assert!(
        !c.warnings.iter().any(|w| w.0 == "reset"),
        "{what}: {:?}",
        c.warnings
    );
    assert_same(&c.poses(), &off);
}

#[test]
fn a_header_sequence_wrapping_past_2_pow_32_is_no_restart() {
    assert_no_restart("wrapping", |k| (u32::MAX - 40).wrapping_add(k as u32));
}

#[test]
fn two_publishers_interleaved_on_one_topic_are_no_restart() {
    // (A relay.)
    assert_no_restart("interleaved", |k| {
        if k.is_multiple_of(2) {
            1000 + k as u32
        } else {
            500 + k as u32
        }
    });
}

#[test]
fn an_imu_on_another_clock_is_left_out_once() {
    // The IMU stamps 1000 s off the encoders' (another machine's clock):
    // the run is the wheels' alone, said once, and its samples do not
    // start run after run.
    let ticks = drive(60.0, 90, [0, 0]);
    let (tx, rx) = sync_channel(5000);
    for (k, e) in interleaved(&ticks).iter().enumerate() {
        let t = Stamp::from_secs_f64(1060.0 + k as f64 * 0.005).unwrap();
        send_imu(&tx, t, 0.1);
        send(&tx, e);
    }
    tx.send(Msg::Shutdown).unwrap();
    let mut c = Collect::default();
    let settings = gyro_settings();
    live::run(rx, &settings, &mut c);
    let other_clock = c
        .warnings
        .iter()
        .filter(|w| w.1.contains("another clock"))
        .count();
    assert_eq!(other_clock, 1, "{:?}", c.warnings);
    // (The gyro filter's run on the wheels alone: the wheels' numbers, to
    // rounding.)
    let (poses, off) = (c.poses(), offline(&ticks));
    assert_eq!(poses.len(), off.len());
    for (p, (t, q, _)) in poses.iter().zip(&off) {
        assert_eq!(p.t, *t);
        assert!(
            p.pose.distance(q) < 1e-12 && (p.pose.theta - q.theta).abs() < 1e-12,
            "at {t}"
        );
    }
}

#[test]
fn an_imu_sample_beyond_any_gyros_range_is_dropped_with_a_warning_not_a_nan_pose() {
    // One sample of 1e308 rad/s among good ones (the offline readers
    // refuse a file with it: a live stream drops it, says so, goes on).
    let ticks = drive(60.0, 60, [0, 0]);
    let (tx, rx) = sync_channel(5000);
    for (k, e) in interleaved(&ticks).iter().enumerate() {
        let t = Stamp::from_secs_f64(60.0 + k as f64 * 0.005).unwrap();
        send_imu(&tx, t, if k == 40 { 1e308 } else { 0.1 });
        send(&tx, e);
    }
    tx.send(Msg::Shutdown).unwrap();
    let mut c = Collect::default();
    live::run(rx, &gyro_settings(), &mut c);
    let said: Vec<_> = c
        .warnings
        .iter()
        .filter(|w| w.1.contains("beyond any gyro's range"))
        .collect();
    assert_eq!(said.len(), 1, "{:?}", c.warnings);
    assert!(said[0].1.contains("dropped"), "{said:?}");
    let poses = c.poses();
    assert_eq!(poses.len(), ticks.len());
    assert!(
        poses
            .iter()
            .all(|p| { p.pose.x.is_finite() && p.pose.y.is_finite() && p.pose.theta.is_finite() })
    );
}
