use approx::{abs_diff_eq, assert_abs_diff_eq};
use duckiebot::calibration::{
    self, CalibrationError, Param, WheelAngles, gain_trim, least_squares, two_step, umbmark,
};
use duckiebot::sim::{MocapTwin, TwinRun};
use duckiebot::truth::Trajectory;
use duckiebot::*;

/// A robot with known errors: R_l/R_r = 1.005, baseline 2 % wide.
fn flawed(ticks: u32) -> RobotParams {
    let mut p = RobotParams::db21m();
    p.wheel_radius_left = 0.0318 * 1.005;
    p.half_axle = 0.051;
    p.ticks_per_revolution = ticks;
    p
}

fn nominal(ticks: u32) -> RobotParams {
    RobotParams {
        ticks_per_revolution: ticks,
        ..RobotParams::db21m()
    }
}

fn record(truth: &RobotParams, scenario: Scenario, seed: u64) -> Recording {
    let log = EncoderLog {
        seed,
        direction: Direction::Quadrature,
        ..EncoderLog::default()
    };
    simulate_scenario(
        truth,
        ModelKind::Kinematic,
        Integrator::Euler,
        scenario,
        0.005,
        &log,
        Imperfections::default(),
        seed,
    )
    .unwrap()
}

fn angles(p: &RobotParams, rec: &Recording) -> WheelAngles {
    WheelAngles::from_events(p, rec.events.iter().map(|e| (e.t(), e.wheel, e.count))).unwrap()
}

fn track(rec: &Recording, with_heading: bool, offset: f64) -> Trajectory {
    let mut t = Trajectory::from_samples(&rec.truth, with_heading);
    t.t.iter_mut().for_each(|x| *x += offset);
    t
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

fn assert_recovers(c: &calibration::Calibration, truth: &RobotParams, tol: f64) {
    assert_recovers_within(c, truth, tol, tol, "");
}

/// The radii within `radii` and the baseline within `baseline`, relative;
/// `context` heads the message.
fn assert_recovers_within(
    c: &calibration::Calibration,
    truth: &RobotParams,
    radii: f64,
    baseline: f64,
    context: &str,
) {
    let p = &c.params;
    for (what, got, want, tol) in [
        ("R_l", p.wheel_radius_left, truth.wheel_radius_left, radii),
        ("R_r", p.wheel_radius_right, truth.wheel_radius_right, radii),
        ("2L", p.baseline(), truth.baseline(), baseline),
    ] {
        assert!(rel(got, want) < tol, "{context}{what} {got} vs {want}");
    }
}

#[test]
fn least_squares_recovers_a_noise_free_robot() {
    // Effectively noise-free encoders (10⁶ ticks per revolution), several
    // flawed robots, with and without heading in the truth.
    let cases = [
        flawed(1_000_000),
        RobotParams {
            wheel_radius_right: 0.0318 * 1.005,
            half_axle: 0.049,
            ..nominal(1_000_000)
        },
        RobotParams {
            wheel_radius_left: 0.0318 * 0.99,
            wheel_radius_right: 0.0318 * 1.01,
            ..nominal(1_000_000)
        },
    ];
    for (truth, with_heading) in cases.iter().flat_map(|t| [(t, true), (t, false)]) {
        let rec = record(truth, Scenario::FigureEight, 1);
        let c = least_squares::calibrate(
            &nominal(1_000_000),
            &angles(truth, &rec),
            &track(&rec, with_heading, 0.0),
            &least_squares::Options::default(),
        )
        .unwrap();
        assert_recovers(&c, truth, 1e-3);
        let (before, after) = c.residual.unwrap();
        assert!(after < before / 10.0, "{before} -> {after}");
    }
}

#[test]
fn least_squares_sees_through_slip_and_a_clock_offset() {
    // The UMBmark square with 135-tick encoders; at three corners the truth
    // turns a third of a radian in one second that the wheels do not show;
    // the motion capture's clock runs 0.9 s behind.
    let truth = flawed(135);
    let mut rec = record(&truth, Scenario::SquareCcw, 2);
    let slips = [(15.3, 0.33), (33.0, -0.33), (50.5, 0.33)];
    let extra = |t: f64| {
        slips
            .iter()
            .filter(|(s, _)| (*s..*s + 1.0).contains(&t))
            .map(|(_, w)| *w)
            .sum::<f64>()
    };
    // Re-integrate the truth with the extra yaw (slip: no wheel sees it).
    let mut q = Pose2::default();
    for k in 1..rec.truth.len() {
        let dt = rec.truth[k].t - rec.truth[k - 1].t;
        let tw = rec.truth[k].twist;
        q = PoseStep::Exact.apply(q, tw.v * dt, (tw.omega + extra(rec.truth[k].t)) * dt);
        rec.truth[k].pose = q;
    }
    // The truth is the axle midpoint's: no marker offset to estimate.
    let opt = least_squares::Options {
        marker: Some((0.0, 0.0)),
        ..least_squares::Options::default()
    };
    let c = least_squares::calibrate(
        &nominal(135),
        &angles(&truth, &rec),
        &track(&rec, true, 0.9),
        &opt,
    )
    .unwrap();
    // Radii within 0.5 %, the baseline within 1 % (its standard error on
    // this log, turning only at eight corners of which three slip, is
    // 0.7 %).
    assert_recovers_within(&c, &truth, 5e-3, 1e-2, "");
    let offset = c.get(Param::TimeOffset).unwrap().value;
    assert!(abs_diff_eq!(offset, 0.9, epsilon = 0.02), "offset {offset}");
    // The stretches set aside as slip are the slips, each found with its
    // size.
    let slipped: Vec<_> = c.set_aside.iter().filter(|a| a.is_slip()).collect();
    assert_eq!(slipped.len(), slips.len(), "{:?}", c.set_aside);
    for (a, (s, size)) in slipped.iter().zip(slips) {
        assert!(a.t0 <= s + 0.5 && a.t1 >= s + 0.5, "{a:?} vs slip at {s} s");
        assert!(
            abs_diff_eq!(a.turn, size, epsilon = 0.05),
            "{a:?} vs {size}"
        );
    }
    assert!(c.notes.iter().any(|n| n.contains("set aside")));
}

#[test]
fn least_squares_says_what_is_missing() {
    let truth = flawed(1_000_000);
    // A straight run only: the baseline is not observable.
    let rec = record(&truth, Scenario::Straight, 1);
    let e = least_squares::calibrate(
        &nominal(1_000_000),
        &angles(&truth, &rec),
        &track(&rec, true, 0.0),
        &least_squares::Options::default(),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            CalibrationError::Unobservable {
                what: "the baseline",
                ..
            }
        ),
        "{e}"
    );
    // Truth from another time.
    let rec = record(&truth, Scenario::FigureEight, 1);
    let e = least_squares::calibrate(
        &nominal(1_000_000),
        &angles(&truth, &rec),
        &track(&rec, true, 1000.0),
        &least_squares::Options::default(),
    )
    .unwrap_err();
    assert!(matches!(e, CalibrationError::NoOverlap { .. }), "{e}");
    // Too few samples.
    let short = WheelAngles {
        t: vec![0.0, 1.0],
        left: vec![0.0, 1.0],
        right: vec![0.0, 1.0],
    };
    let e = least_squares::calibrate(
        &nominal(135),
        &short,
        &track(&rec, true, 0.0),
        &least_squares::Options::default(),
    )
    .unwrap_err();
    assert!(matches!(e, CalibrationError::TooFew { .. }), "{e}");
}

/// The flawed robot's straight run and spin, with what a tape measure and
/// a protractor would give of them (the drift included).
fn two_step_runs() -> (RobotParams, Recording, Recording, two_step::Measured) {
    let truth = flawed(1_000_000);
    let straight = record(&truth, Scenario::Straight, 1);
    let spin = record(&truth, Scenario::Spin, 1);
    let end = straight.truth.last().unwrap().pose;
    let turned = spin.truth.last().unwrap().pose.theta;
    let m = two_step::Measured {
        distance: end.x,
        drift: Some(end.y),
        angle: turned,
    };
    (truth, straight, spin, m)
}

#[test]
fn two_step_recovers_radii_and_baseline() {
    let (truth, straight, spin, m) = two_step_runs();
    let c = two_step::calibrate(
        &nominal(1_000_000),
        &angles(&truth, &straight),
        &angles(&truth, &spin),
        &m,
    )
    .unwrap();
    assert_recovers(&c, &truth, 1e-3);
}

#[test]
fn two_step_without_the_drift_gives_one_radius_the_mean() {
    let (truth, straight, spin, m) = two_step_runs();
    // Without the drift: one radius, the mean.
    let m = two_step::Measured { drift: None, ..m };
    let c = two_step::calibrate(
        &nominal(1_000_000),
        &angles(&truth, &straight),
        &angles(&truth, &spin),
        &m,
    )
    .unwrap();
    let mean = 0.5 * (truth.wheel_radius_left + truth.wheel_radius_right);
    assert!(
        rel(c.params.wheel_radius_left, mean) < 1e-3
            && c.params.wheel_radius_left == c.params.wheel_radius_right
    );
}

#[test]
fn two_step_without_a_spin_cannot_estimate_the_baseline() {
    let (truth, straight, _, m) = two_step_runs();
    let m = two_step::Measured { drift: None, ..m };
    let e = two_step::calibrate(
        &nominal(135),
        &angles(&truth, &straight),
        &angles(&truth, &straight),
        &m,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            CalibrationError::Unobservable {
                what: "the baseline",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn umbmark_reduces_the_systematic_error_tenfold() {
    for truth in [
        flawed(135),
        RobotParams {
            wheel_radius_right: 0.0318 * 0.996,
            half_axle: 0.0495,
            ..RobotParams::db21m()
        },
    ] {
        let believed = RobotParams::db21m();
        let before = umbmark::simulate_runs(
            &truth,
            &believed,
            &umbmark::RunsOptions {
                runs: 5,
                ..Default::default()
            },
        )
        .unwrap();
        let c = umbmark::calibrate(&believed, &before, 4.0).unwrap();
        let after = umbmark::simulate_runs(
            &truth,
            &c.params,
            &umbmark::RunsOptions {
                runs: 5,
                ..Default::default()
            },
        )
        .unwrap();
        let (e0, e1) = (
            umbmark::e_max(&before).unwrap(),
            umbmark::e_max(&after).unwrap(),
        );
        assert!(e1 < e0 / 10.0, "E_max,syst {e0} -> {e1}");
        // UMBmark sees the wheel ratio and the baseline relative to the mean
        // radius (a uniform scale of all three returns the same squares).
        let ratio = |p: &RobotParams| p.wheel_radius_left / p.wheel_radius_right;
        let shape = |p: &RobotParams| p.baseline() / (p.wheel_radius_left + p.wheel_radius_right);
        assert!(
            rel(ratio(&c.params), ratio(&truth)) < 1e-3,
            "{} vs {}",
            ratio(&c.params),
            ratio(&truth)
        );
        assert!(
            rel(shape(&c.params), shape(&truth)) < 1e-3,
            "{} vs {}",
            shape(&c.params),
            shape(&truth)
        );
    }
}

#[test]
fn gain_trim_straightens_the_robot() {
    // A robot whose left wheel is 2 % larger curves right with trim 0; a
    // positive trim makes it curve left (MODEL.md §8).
    let mut truth = RobotParams::db21m();
    truth.wheel_radius_left *= 1.02;
    let drive = |p: &RobotParams| {
        let mut s = Simulator::new(
            p,
            ModelKind::Kinematic,
            Integrator::Euler,
            Imperfections::default(),
            1,
        )
        .unwrap();
        s.command(Command::Twist(Twist2::new(0.3, 0.0))).unwrap();
        for _ in 0..500 {
            s.step(0.01).unwrap();
        }
        s.sample().pose
    };
    let end = drive(&truth);
    assert!(end.y < -0.1, "{end:?}");
    let run = gain_trim::Run {
        speed: 0.3,
        duration: 5.0,
        x: end.x,
        y: end.y,
    };
    let c = gain_trim::calibrate(&truth, &run).unwrap();
    assert!(c.get(Param::Trim).unwrap().value > 0.0);
    assert!(c.notes.iter().any(|n| n.contains("0.10 m")));
    let mut fixed = truth.clone();
    fixed.kinematics = c.params.kinematics;
    let end = drive(&fixed);
    assert!(
        end.y.abs() < 1e-3 && (end.x - 1.5).abs() < 1.5e-3,
        "{end:?}"
    );
}

/// The reported uncertainty is honest. With 135-tick encoders,
/// timing jitter and random slip, the truth lies inside the reported 3σ
/// interval in at least 95 % of 200 seeded trials, for every parameter.
#[test]
fn least_squares_standard_errors_cover_the_truth() {
    let truth = flawed(135);
    let flaws = Imperfections {
        slip_noise: 0.01,
        ..Imperfections::default()
    };
    let mut inside = [0usize; 3];
    let trials = 200;
    for seed in 0..trials as u64 {
        let log = EncoderLog {
            seed,
            phase: [0.0, 0.001 * (seed % 30) as f64],
            direction: Direction::Quadrature,
            ..EncoderLog::default()
        };
        let rec = simulate_scenario(
            &truth,
            ModelKind::Kinematic,
            Integrator::Euler,
            Scenario::FigureEight,
            0.01,
            &log,
            flaws,
            seed,
        )
        .unwrap();
        let c = least_squares::calibrate(
            &nominal(135),
            &angles(&truth, &rec),
            &track(&rec, true, 0.0),
            &least_squares::Options::default(),
        )
        .unwrap();
        for (k, (key, value)) in [
            ("wheel_radius_left", truth.wheel_radius_left),
            ("wheel_radius_right", truth.wheel_radius_right),
            ("baseline", truth.baseline()),
        ]
        .into_iter()
        .enumerate()
        {
            let e = c.get(key.parse().unwrap()).unwrap();
            if (e.value - value).abs() <= 3.0 * e.stderr.unwrap() {
                inside[k] += 1;
            }
        }
    }
    for (k, n) in inside.iter().enumerate() {
        assert!(
            *n >= trials * 95 / 100,
            "parameter {k}: {n} of {trials} inside 3σ"
        );
    }
}

/// `p` on the DC-motor model, RK4, seed 1.
fn dc_motor(p: &RobotParams) -> Simulator {
    Simulator::new(
        p,
        ModelKind::DcMotor,
        Integrator::Rk4,
        Imperfections::default(),
        1,
    )
    .unwrap()
}

fn motor_log(commands: &[(f64, Command)], voltage: bool) -> Vec<calibration::motor::MotorSample> {
    motor_log_of(&RobotParams::db21m(), commands, voltage)
}

/// `p`'s DC-motor model's samples over `commands`.
fn motor_log_of(
    p: &RobotParams,
    commands: &[(f64, Command)],
    voltage: bool,
) -> Vec<calibration::motor::MotorSample> {
    let mut s = dc_motor(p);
    let mut out = Vec::new();
    for &(duration, c) in commands {
        s.command(c).unwrap();
        let u = match c {
            Command::Duty(l, _) | Command::Voltage(l, _) => l,
            _ => unreachable!(),
        };
        for _ in 0..(duration / 0.005) as usize {
            s.step(0.005).unwrap();
            let x = s.sample();
            out.push(calibration::motor::MotorSample {
                t: x.t,
                command: u,
                speed: x.wheel_speeds.left,
                current: voltage.then(|| s.state()[5]),
            });
        }
    }
    out
}

#[test]
fn motor_identification_from_duty_steps_recovers_gain_time_constant_and_dead_band() {
    let p = RobotParams::db21m();
    let m = p.physics.motor;
    let n = m.gear_ratio;
    let tau = (n * n * m.rotor_inertia + p.physics.chassis.wheel_inertia)
        / (n * n * (m.friction + m.back_emf * m.torque_constant / m.resistance));
    // Duty steps through the driver (PWM offset 60/255, dead band 0.01).
    let steps = [
        (1.0, Command::Duty(0.3, 0.3)),
        (1.0, Command::Duty(0.6, 0.6)),
        (1.0, Command::Duty(1.0, 1.0)),
        (1.0, Command::Duty(0.005, 0.005)),
        (1.0, Command::Duty(0.45, 0.45)),
    ];
    let c = calibration::motor::calibrate(&p, &motor_log(&steps, false), false).unwrap();
    let got = |k: &str| c.get(k.parse().unwrap()).unwrap().value;
    assert!(
        rel(got("time_constant"), tau) < 0.01,
        "{} vs {tau}",
        got("time_constant")
    );
    // The driver's line: V = 5 (195u + 60)/255, φ̇ = (V − V₀)/(n (R_a b/K + K))
    // with the motor's dead zone V₀ = 5·60/255 taking the floor: a line
    // through the origin, 0.6 m/s at full duty.
    let per_volt = 1.0 / (n * (m.resistance * m.friction / m.torque_constant + m.back_emf));
    assert!(
        rel(got("slope"), per_volt * 5.0 * 195.0 / 255.0) < 0.02,
        "slope {}",
        got("slope")
    );
    assert!(
        rel(got("slope"), 0.6 / 0.0318) < 0.02,
        "slope {}",
        got("slope")
    );
    assert!(
        got("intercept").abs() < 0.01 * got("slope"),
        "intercept {}",
        got("intercept")
    );
    assert_abs_diff_eq!(got("dead_band"), 0.005, epsilon = 1e-12);
    assert_eq!(c.params.kinematics.k, got("slope"));
}

/// Voltage steps of 1.5, 3 and 4.5 V, 1 s each.
const VOLTAGE_STEPS: [(f64, Command); 3] = [
    (1.0, Command::Voltage(1.5, 1.5)),
    (1.0, Command::Voltage(3.0, 3.0)),
    (1.0, Command::Voltage(4.5, 4.5)),
];

#[test]
fn motor_identification_from_voltage_steps_recovers_the_dc_motors_constants() {
    let p = RobotParams::db21m();
    let m = p.physics.motor;
    let n = m.gear_ratio;
    // Voltage steps with the current logged: the DC motor's constants.
    let steps = VOLTAGE_STEPS;
    let c = calibration::motor::calibrate(&p, &motor_log(&steps, true), true).unwrap();
    let got = |k: &str| c.get(k.parse().unwrap()).unwrap().value;
    assert!(
        rel(got("armature_resistance"), m.resistance) < 0.01,
        "{}",
        got("armature_resistance")
    );
    assert!(
        rel(got("back_emf"), m.back_emf) < 0.01,
        "{}",
        got("back_emf")
    );
    assert!(
        (got("dead_zone") - m.dead_zone).abs() < 0.02,
        "{} vs {}",
        got("dead_zone"),
        m.dead_zone
    );
    assert!(
        rel(got("friction"), m.friction) < 0.02,
        "{}",
        got("friction")
    );
    assert!(
        rel(
            got("shaft_inertia"),
            m.rotor_inertia + p.physics.chassis.wheel_inertia / (n * n)
        ) < 0.02,
        "{}",
        got("shaft_inertia")
    );
}

#[test]
fn motor_identification_from_one_step_is_unobservable() {
    let p = RobotParams::db21m();
    let steps = VOLTAGE_STEPS;
    // One step is not a line.
    let e = calibration::motor::calibrate(&p, &motor_log(&steps[..1], true), true).unwrap_err();
    assert!(matches!(e, CalibrationError::Unobservable { .. }), "{e}");
}

/// The DB21M, and it with R_l = 32.0 mm, R_r = 31.8 mm and a 102 mm
/// baseline.
fn db21m_and_a_measured_one() -> (RobotParams, RobotParams) {
    let nominal = RobotParams::db21m();
    let mut params = nominal.clone();
    params.wheel_radius_left = 0.032;
    params.half_axle = 0.051;
    (nominal, params)
}

#[test]
fn duckietown_map_takes_the_trim_from_the_radii() {
    // R_l = 32.0 mm, R_r = 31.8 mm, gain 1, from the DB21M (equal wheels,
    // no trim): trim = (R_l − R_r)/(R_l + R_r) = 0.2/63.8, radius their
    // mean, baseline 2L.
    let (nominal, params) = db21m_and_a_measured_one();
    let m = params.whole_kinematics(&nominal);
    assert!(
        abs_diff_eq!(m.trim, 0.2 / 63.8, epsilon = 1e-12),
        "{}",
        m.trim
    );
    assert!((m.radius - 0.0319).abs() < 1e-12 && (m.baseline - 0.102).abs() < 1e-12);
}

#[test]
fn duckietown_map_keeps_the_motors_share_of_an_earlier_trim() {
    // The motors' share of a trim before is kept, (g + t)/(g − t)
    // = (1.01/0.99)·(32.0/31.8); and a map made whole stays as it is.
    let (nominal, mut params) = db21m_and_a_measured_one();
    let mut before = nominal.clone();
    before.kinematics.trim = 0.01;
    let r = (1.01 / 0.99) * (0.032 / 0.0318);
    let m = params.whole_kinematics(&before);
    assert!(
        abs_diff_eq!(m.trim, (r - 1.0) / (r + 1.0), epsilon = 1e-12),
        "{}",
        m.trim
    );
    params.kinematics = m;
    assert_eq!(params.whole_kinematics(&params), m);
    assert!(params.inconsistencies().is_empty());
}

#[test]
fn a_robot_whose_geometry_moved_without_its_map_is_inconsistent() {
    // The old calibrated robot files: geometry moved, the map not.
    let nominal = RobotParams::db21m();
    let mut old = nominal.clone();
    old.half_axle = 0.0513;
    assert_eq!(
        old.inconsistencies().len(),
        1,
        "{:?}",
        old.inconsistencies()
    );
}

/// Calibrates the twin run `run` with the defaults (offset and marker
/// estimated).
fn calibrate_twin(tw: &MocapTwin, run: &TwinRun) -> calibration::Calibration {
    let angles = WheelAngles::from_events(&tw.nominal, run.events.iter().copied()).unwrap();
    least_squares::calibrate(
        &tw.nominal,
        &angles,
        &run.truth,
        &least_squares::Options::default(),
    )
    .unwrap()
}

/// Event odometry of the twin's log with `p`: its total turn less the
/// truth's without the slip (rad), and its position RMS against the path
/// the robot would have driven without the slip (m).
fn twin_odometry(p: &RobotParams, run: &TwinRun) -> (f64, f64) {
    let est: Vec<OdometrySample> = EventOdometry::for_robot(p)
        .estimates(run.events.iter().copied())
        .collect::<Result<_, _>>()
        .unwrap();
    let want = run.pose_at(run.duration()).theta - run.slip.2;
    let turn = est.last().unwrap().pose.theta - want;
    let sq: f64 = est
        .iter()
        .map(|s| s.pose.distance(&run.unslipped_pose_at(s.t)).powi(2))
        .sum();
    (turn, (sq / est.len() as f64).sqrt())
}

/// The synthetic twin of the real run (MODEL.md §4: 25 Hz
/// recorder-stamped events with duplicates, back-ups and a 0.3 s gap;
/// x, y only of a marker off the axle, 0.9 s late, 0.1 mm noise; a third of
/// a radian of slip). The radii come back within 0.5 %, the baseline within
/// 1 %, the offset within 20 ms, the marker within 5 mm; the slip is found
/// with its size; calibrated odometry turns within 0.02 rad of the truth
/// less the slip and drives the unslipped path at least five times closer
/// than the nominal robot.
#[test]
fn least_squares_recovers_the_mocap_twin() {
    let tw = MocapTwin::default();
    for seed in 1..=5 {
        let run = tw.run(seed);
        let c = calibrate_twin(&tw, &run);
        let (p, t) = (&c.params, &run.robot);
        assert_recovers_within(&c, t, 5e-3, 1e-2, &format!("seed {seed}: "));
        let offset = c.get(Param::TimeOffset).unwrap().value;
        assert!(
            (offset - run.clock_offset).abs() < 0.02,
            "seed {seed}: offset {offset}"
        );
        let marker = (
            c.get(Param::MarkerX).unwrap().value,
            c.get(Param::MarkerY).unwrap().value,
        );
        assert!(
            (marker.0 - run.marker.0).abs() < 5e-3 && (marker.1 - run.marker.1).abs() < 5e-3,
            "seed {seed}: marker {marker:?} vs {:?}",
            run.marker
        );
        let slips: Vec<_> = c.set_aside.iter().filter(|a| a.is_slip()).collect();
        let (t_slip, length, size) = run.slip;
        assert!(
            slips
                .iter()
                .any(|a| a.t0 <= t_slip + length && a.t1 >= t_slip && (a.turn - size).abs() < 0.08),
            "seed {seed}: slip at {t_slip} s not found: {:?}",
            c.set_aside
        );
        let (turn, rms) = twin_odometry(p, &run);
        let (_, rms_nominal) = twin_odometry(&tw.nominal, &run);
        assert!(turn.abs() < 0.02, "seed {seed}: total turn off by {turn}");
        assert!(
            rms < rms_nominal / 5.0,
            "seed {seed}: RMS {rms} vs nominal {rms_nominal}"
        );
    }
}

/// Honest uncertainty. In 200 seeded twins, each radius, the
/// baseline, the wheel ratio, the marker's two coordinates and the clock
/// offset (the one that aligns the recorded stamps: less the recorder's
/// mean latency) lie within the reported 3σ in at least 97 %; and in every
/// one the estimates are within the recovery bounds.
#[test]
fn least_squares_uncertainty_covers_the_twin() {
    let tw = MocapTwin::default();
    let trials = 200;
    let mut inside = [0usize; 7];
    let mut turns = Vec::new();
    for seed in 0..trials as u64 {
        let run = tw.run(seed);
        let c = calibrate_twin(&tw, &run);
        let t = &run.robot;
        for (k, (param, value)) in [
            (Param::WheelRadiusLeft, t.wheel_radius_left),
            (Param::WheelRadiusRight, t.wheel_radius_right),
            (Param::Baseline, t.baseline()),
            (
                Param::WheelRatio,
                t.wheel_radius_right / t.wheel_radius_left,
            ),
            (Param::MarkerX, run.marker.0),
            (Param::MarkerY, run.marker.1),
            (Param::TimeOffset, run.clock_offset - run.latency),
        ]
        .into_iter()
        .enumerate()
        {
            let e = c.get(param).unwrap();
            if (e.value - value).abs() <= 3.0 * e.stderr.unwrap() {
                inside[k] += 1;
            }
        }
        let p = &c.params;
        assert_recovers_within(&c, t, 5e-3, 1e-2, &format!("seed {seed}: "));
        let offset = c.get(Param::TimeOffset).unwrap().value;
        assert!(
            (offset - run.clock_offset).abs() < 0.02,
            "seed {seed}: offset {offset}"
        );
        turns.push(twin_odometry(p, &run).0.abs());
    }
    for (k, n) in inside.iter().enumerate() {
        assert!(
            *n >= trials * 97 / 100,
            "parameter {k}: {n} of {trials} inside 3σ"
        );
    }
    turns.sort_by(f64::total_cmp);
    let (p90, max) = (turns[trials * 9 / 10], turns[trials - 1]);
    assert!(
        p90 < 0.02 && max < 0.05,
        "total turn error: 90th percentile {p90}, max {max}"
    );
}

/// A window that turns more than π is measured right. Spins at
/// 8 rad/s between straights, windows of up to 1 s that close on nothing
/// else: every spinning window turns about 8 rad (the old wrap of each
/// window's heading change aliased them).
#[test]
fn headings_of_windows_turning_more_than_pi_never_alias() {
    let truth = flawed(135);
    let mut twists = vec![(0.5, Twist2::new(0.0, 0.0))];
    for k in 0..6 {
        let w = if k % 2 == 0 { 8.0 } else { -8.0 };
        twists.push((1.5, Twist2::new(0.2, 0.0)));
        twists.push((2.0, Twist2::new(0.0, w)));
        twists.push((1.0, Twist2::new(0.15, 0.5 * w.signum())));
    }
    twists.push((0.5, Twist2::new(0.0, 0.0)));
    let path = Path::from_twists(&truth, &twists);
    let log = EncoderLog {
        direction: Direction::Quadrature,
        ..EncoderLog::default()
    };
    let events = encoder_events(&truth, &path, &log);
    let angles =
        WheelAngles::from_events(&truth, events.iter().map(|e| (e.t(), e.wheel, e.count))).unwrap();
    // The truth at 100 Hz with its heading wrapped, as an export has it.
    let mut track = Trajectory::default();
    let mut th = Vec::new();
    for k in 0..=(path.duration() * 100.0) as usize {
        let t = k as f64 * 0.01;
        let q = path.pose_at(t);
        track.t.push(t);
        track.x.push(q.x);
        track.y.push(q.y);
        th.push(duckiebot::wrap_angle(q.theta));
    }
    track.theta = Some(th);
    let opt = least_squares::Options {
        offset: Some(0.0),
        marker: Some((0.0, 0.0)),
        travel: 100.0,
        turn: 100.0,
        max_window: 1.0,
        ..least_squares::Options::default()
    };
    let c = least_squares::calibrate(&nominal(135), &angles, &track, &opt).unwrap();
    assert!(c.set_aside.is_empty(), "{:?}", c.notes);
    assert_recovers_within(&c, &truth, 5e-3, 1e-2, "");
}

/// The DB21M with an ideal motor (no dead zone) behind Duckietown's driver:
/// its steady speed is affine in the duty, the PWM floor's offset left.
fn floor_motor() -> RobotParams {
    let mut p = RobotParams::db21m();
    p.physics.motor.dead_zone = 0.0;
    p
}

/// The duty mapping identified from a step test of `p`'s motor, and that
/// calibration.
fn motor_step_mapping(p: &RobotParams) -> (DutyCycleMap, calibration::Calibration) {
    let steps = [
        (1.0, Command::Duty(0.3, 0.3)),
        (1.0, Command::Duty(0.6, 0.6)),
        (1.0, Command::Duty(1.0, 1.0)),
        (1.0, Command::Duty(0.005, 0.005)),
        (1.0, Command::Duty(0.45, 0.45)),
    ];
    let c = calibration::motor::calibrate(p, &motor_log_of(p, &steps, false), false).unwrap();
    (c.params.kinematics, c)
}

/// The steady wheel speed of `p`'s DC-motor model at the duty `map` gives
/// for `target` rad/s.
fn steady_at(p: &RobotParams, map: &DutyCycleMap, target: f64) -> f64 {
    let u = map.duty_from_wheel_speeds(WheelSpeeds::new(target, target));
    let mut s = dc_motor(p);
    s.command(Command::Duty(u.left, u.right)).unwrap();
    for _ in 0..400 {
        s.step(0.005).unwrap();
    }
    s.sample().wheel_speeds.left
}

/// The duty mapping holds the driver's offset. Identified from a step test
/// of a motor without a dead zone (φ̇ ≈ 18.9·u + 5.7 rad/s above the dead
/// band: the PWM floor, MODEL.md §8.3), the mapping's inverse gives duty
/// cycles that hold 6, 10 and 15 rad/s within 2 %; the node's proportional
/// k = 27 misses by up to 27 %.
#[test]
fn the_duty_mapping_holds_the_motor_offset() {
    let p = floor_motor();
    let (map, c) = motor_step_mapping(&p);
    assert_eq!(map.offset, c.get(Param::Intercept).unwrap().value);
    // The floor's 60 of 255 of the supply, through the motor.
    let m = p.physics.motor;
    let floor = 5.0 * 60.0
        / 255.0
        / (m.gear_ratio * (m.resistance * m.friction / m.torque_constant + m.back_emf));
    assert!(rel(map.offset, floor) < 0.05, "{} vs {floor}", map.offset);
    let node = DutyCycleMap::default();
    assert_eq!(node.k, 27.0);
    let mut worst_node: f64 = 0.0;
    for target in [6.0, 10.0, 15.0] {
        let got = steady_at(&p, &map, target);
        assert!(rel(got, target) < 0.02, "{target} rad/s: {got}");
        worst_node = worst_node.max(rel(steady_at(&p, &node, target), target));
    }
    assert!(worst_node > 0.15, "{worst_node}");
}

/// A preset is one robot: its own duty map's inverse holds 6, 10 and 15
/// rad/s on its own motor within 2 %, and its motor's step test gives that
/// map back (within 1 % and 0.2 rad/s), on every preset.
#[test]
fn every_preset_s_map_is_its_motor_s() {
    for name in duckiebot::PRESET_NAMES {
        let p = RobotParams::preset(name).unwrap();
        for target in [6.0, 10.0, 15.0] {
            let got = steady_at(&p, &p.kinematics, target);
            assert!(rel(got, target) < 0.02, "{name} {target} rad/s: {got}");
        }
        let (map, _) = motor_step_mapping(&p);
        assert!(
            rel(map.k, p.kinematics.k) < 0.01,
            "{name}: k {} vs {}",
            map.k,
            p.kinematics.k
        );
        assert!(
            (map.offset - p.kinematics.offset).abs() < 0.2,
            "{name}: offset {}",
            map.offset
        );
    }
}

#[test]
fn the_duty_mapping_is_its_own_inverse() {
    // Its own inverse: the speeds the node assumes the duty cycles give.
    let (map, _) = motor_step_mapping(&floor_motor());
    let u = map.duty_from_wheel_speeds(WheelSpeeds::new(-9.0, 12.0));
    let w = map.wheel_speeds_from_duty(u);
    assert_abs_diff_eq!(w.left, -9.0, epsilon = 1e-12);
    assert_abs_diff_eq!(w.right, 12.0, epsilon = 1e-12);
}

/// The flawed robot's figure eight with 135-tick encoders: the record and
/// its wheel angles.
fn figure_eight_135() -> (Recording, WheelAngles) {
    let truth = flawed(135);
    let rec = record(&truth, Scenario::FigureEight, 1);
    let a = angles(&truth, &rec);
    (rec, a)
}

// Least squares refuses what it cannot know, with the reason, instead of a
// confident wrong robot or a crash (found by an adversarial tester).

#[test]
fn least_squares_refuses_a_truth_that_does_not_move() {
    let (rec, a) = figure_eight_135();
    let known = least_squares::Options {
        offset: Some(0.0),
        ..least_squares::Options::default()
    };
    let mut still = track(&rec, true, 0.0);
    still.x.iter_mut().for_each(|x| *x = 1.0);
    still.y.iter_mut().for_each(|y| *y = 1.0);
    let e = least_squares::calibrate(&nominal(135), &a, &still, &known).unwrap_err();
    assert!(
        e.to_string()
            .contains("the truth travels 0 while the wheels travel"),
        "{e}"
    );
    assert!(e.to_string().contains("the truth hardly moves"), "{e}");
}

#[test]
fn least_squares_refuses_a_truth_in_millimetres_saying_so() {
    let (rec, a) = figure_eight_135();
    let mut mm = track(&rec, true, 0.0);
    mm.x.iter_mut().for_each(|x| *x *= 1000.0);
    mm.y.iter_mut().for_each(|y| *y *= 1000.0);
    // The clock offset found by correlation too (speeds correlate whatever
    // their unit).
    let e = least_squares::calibrate(&nominal(135), &a, &mm, &least_squares::Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("its positions are most likely in millimetres"),
        "{e}"
    );
    // In centimetres likewise.
    let mut cm = track(&rec, true, 0.0);
    cm.x.iter_mut().for_each(|x| *x *= 100.0);
    cm.y.iter_mut().for_each(|y| *y *= 100.0);
    let e = least_squares::calibrate(&nominal(135), &a, &cm, &least_squares::Options::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("most likely in centimetres"), "{e}");
}

#[test]
fn least_squares_refuses_a_clock_offset_beyond_its_search_and_finds_it_in_a_wider_one() {
    let (rec, a) = figure_eight_135();
    let late = track(&rec, false, 3.0);
    let e = least_squares::calibrate(&nominal(135), &a, &late, &Default::default()).unwrap_err();
    assert!(
        matches!(
            e,
            CalibrationError::Unobservable {
                what: "the clock offset",
                ..
            }
        ) && e.remedies() == [Remedy::Give(Opt::TimeOffset), Remedy::Raise(Opt::MaxOffset)],
        "{e}"
    );
    let wide = least_squares::Options {
        max_offset: 4.0,
        ..least_squares::Options::default()
    };
    let c = least_squares::calibrate(&nominal(135), &a, &late, &wide).unwrap();
    let offset = c.get(Param::TimeOffset).unwrap().value;
    assert!((offset - 3.0).abs() < 0.05, "{offset}");
}

#[test]
fn least_squares_refuses_out_of_range_options_naming_the_option() {
    let (rec, a) = figure_eight_135();
    let late = track(&rec, false, 3.0);
    for (bad, option) in [
        (
            least_squares::Options {
                max_offset: 1e9,
                ..least_squares::Options::default()
            },
            duckiebot::Opt::MaxOffset,
        ),
        (
            least_squares::Options {
                marker: Some((5.0, 5.0)),
                ..least_squares::Options::default()
            },
            duckiebot::Opt::Marker,
        ),
        (
            least_squares::Options {
                travel: 1e308,
                ..least_squares::Options::default()
            },
            duckiebot::Opt::Travel,
        ),
    ] {
        let e = least_squares::calibrate(&nominal(135), &a, &late, &bad).unwrap_err();
        assert!(
            matches!(&e, CalibrationError::Option(o) if o.option == option),
            "{bad:?}: {e}"
        );
    }
}

#[test]
fn umbmark_squares_the_robot_could_not_drive_are_refused_not_measured() {
    let believed = RobotParams::db21m();
    let mut tiny = believed.clone();
    tiny.wheel_radius_left = 0.001;
    // Its odometry counts 16 m of squares; the robot pivots on a wheel
    // that barely moves it (half that), and its "return errors" would be
    // a few centimetres: refused, not measured.
    match umbmark::simulate_runs(
        &tiny,
        &believed,
        &umbmark::RunsOptions {
            runs: 1,
            ..Default::default()
        },
    ) {
        Err(umbmark::RunsError::NotDriven {
            clockwise: true,
            travelled,
            counted,
            finished: true,
        }) => {
            assert!(
                (counted - 16.0).abs() < 0.1 && (travelled / counted - 0.52).abs() < 0.03,
                "{travelled} {counted}"
            );
        }
        other => panic!("{other:?}"),
    }
    // A robot 1 % off drives its squares and gets its return errors.
    let mut off = believed.clone();
    off.wheel_radius_left *= 1.01;
    assert_eq!(
        umbmark::simulate_runs(
            &off,
            &believed,
            &umbmark::RunsOptions {
                runs: 2,
                ..Default::default()
            }
        )
        .unwrap()
        .len(),
        4
    );
}
