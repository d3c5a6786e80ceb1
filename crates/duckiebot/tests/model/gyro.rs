use duckiebot::sim::{Path, Slip, SlippedPath, encoder_events};
use duckiebot::*;
use std::f64::consts::FRAC_PI_2;

/// A drive with slips: the truth, the encoders' messages, the gyro's.
struct GyroRun {
    robot: RobotParams,
    truth: SlippedPath,
    events: Vec<(f64, Wheel, i64)>,
    imu: Vec<ImuSample>,
}

impl GyroRun {
    fn new(robot: &RobotParams, twists: &[(f64, Twist2)], slips: Vec<Slip>, seed: u64) -> Self {
        let path = Path::from_twists(robot, twists);
        let log = EncoderLog {
            seed,
            ..EncoderLog::default()
        };
        let events = encoder_events(robot, &path, &log)
            .iter()
            .map(|e| (e.t(), e.wheel, e.count))
            .collect();
        let truth = SlippedPath { path, slips };
        let imu = GyroSim::new(&robot.imu, 0.0, seed)
            .record(truth.path.duration(), |t| truth.pose_at(t).theta);
        Self {
            robot: robot.clone(),
            truth,
            events,
            imu,
        }
    }

    /// The same logs read with another robot.
    fn clone_with(&self, robot: &RobotParams) -> Self {
        Self {
            robot: robot.clone(),
            truth: self.truth.clone(),
            events: self.events.clone(),
            imu: self.imu.clone(),
        }
    }

    fn end(&self) -> Pose2 {
        self.truth.pose_at(self.truth.path.duration())
    }

    /// The last estimate of ticks alone.
    fn ticks(&self) -> Pose2 {
        let est = EventOdometry::for_robot(&self.robot).estimates(self.events.iter().copied());
        est.filter_map(Result::ok).last().unwrap().pose
    }

    /// Every fused estimate, with the default settings.
    fn fused(&self, fusion: Fusion) -> Vec<FusedSample> {
        self.fused_with(fusion, GyroConfig::default())
    }

    fn fused_with(&self, fusion: Fusion, cfg: GyroConfig) -> Vec<FusedSample> {
        let counts = EventOdometry::for_robot(&self.robot)
            .paired_counts(self.events.iter().copied())
            .filter_map(Result::ok);
        let inputs = merge_inputs(wheel_inputs(&self.robot, counts), self.imu.iter().copied());
        let mut odo = GyroOdometry::new(&self.robot, fusion, cfg);
        let mut out = Vec::new();
        for i in inputs {
            odo.push(i, &mut |s| out.push(s)).unwrap();
        }
        odo.finish(&mut |s| out.push(s));
        out
    }
}

/// A 4 m UMBmark square counter-clockwise at 0.2 m/s, turning in place at
/// 1 rad/s, 2 s at rest first and 1 s after; the three later corners slip
/// `slip` rad each.
fn square(slip: f64, seed: u64) -> GyroRun {
    let rest = |d| (d, Twist2::new(0.0, 0.0));
    let mut twists = vec![rest(2.0)];
    let mut slips = Vec::new();
    let mut t = 2.0;
    for corner in 0..4 {
        twists.push((20.0, Twist2::new(0.2, 0.0)));
        t += 20.0;
        twists.push((FRAC_PI_2, Twist2::new(0.0, 1.0)));
        if corner > 0 && slip != 0.0 {
            slips.push(Slip {
                t: t + 0.4,
                duration: 0.5,
                turn: slip,
            });
        }
        t += FRAC_PI_2;
    }
    twists.push(rest(1.0));
    GyroRun::new(&RobotParams::db21m(), &twists, slips, seed)
}

/// The slip stretches of fused samples.
fn slips(samples: &[FusedSample]) -> Vec<SlipInterval> {
    let mut track = SlipIntervals::default();
    let mut out: Vec<_> = samples.iter().filter_map(|s| track.push(s)).collect();
    out.extend(track.finish());
    out
}

/// The UMBmark square (4 m sides, 135-tick single-channel
/// encoders, a MEMS gyro with a turn-on bias of about 2 °/s) with three
/// slips of 0.3 rad at corners. Ticks alone end 0.9 rad and 2.5 m off; the
/// filter ends within 0.02 rad and a fifth of that distance (about 2 cm),
/// and reports each slip with its size. Gyrodometry, which trusts the
/// wheels wherever they agree (and so misses the slips' first and last
/// moments), ends several times worse over the seeds: the filter is the
/// default.
#[test]
fn gyro_odometry_survives_slip_on_the_umbmark_square() {
    // Position errors summed over the seeds: the filter's, gyrodometry's.
    let mut totals = (0.0, 0.0);
    for seed in 0..5 {
        let run = square(0.3, seed);
        let end = run.end();
        let ticks = run.ticks();
        assert!(
            (ticks.theta - end.theta + 0.9).abs() < 0.05,
            "ticks {ticks:?}"
        );
        let fused = run.fused(Fusion::Ekf);
        let last = fused.last().unwrap().pose;
        assert!(
            (last.theta - end.theta).abs() <= 0.02,
            "seed {seed}: heading off by {}",
            last.theta - end.theta
        );
        assert!(
            last.distance(&end) <= ticks.distance(&end) / 5.0 && last.distance(&end) < 0.05,
            "seed {seed}: {} m vs ticks' {} m",
            last.distance(&end),
            ticks.distance(&end)
        );
        let found = slips(&fused);
        assert_eq!(found.len(), 3, "seed {seed}: {found:?}");
        for (f, s) in found.iter().zip(&run.truth.slips) {
            assert!(
                f.t0 <= s.t + s.duration + 0.25 && f.t1 >= s.t,
                "{f:?} vs {s:?}"
            );
            assert!((f.turn - s.turn).abs() < 0.06, "{f:?} vs {s:?}");
        }
        let gyrodometry = run.fused(Fusion::Gyrodometry).last().unwrap().pose;
        totals.0 += last.distance(&end);
        totals.1 += gyrodometry.distance(&end);
    }
    assert!(totals.0 < totals.1 / 3.0, "{totals:?}");
}

/// Without slip the filter is no worse than ticks alone, given
/// what the wheels really are (here: perfect but for the ticks'
/// quantisation, so no travel noise). Its heading is better (the ticks'
/// quantisation averages out); its position within 2 mm over 16 m.
#[test]
fn gyro_odometry_without_slip_is_no_worse_than_ticks() {
    let cfg = GyroConfig {
        wheel_noise: WheelNoise {
            k_right: 1e-12,
            k_left: 1e-12,
        },
        skid: 1e-12,
        scale_sigma: 0.0,
        scale_walk: 0.0,
        ..GyroConfig::default()
    };
    for seed in 0..5 {
        let run = square(0.0, seed);
        let end = run.end();
        let ticks = run.ticks();
        let fused = run.fused_with(Fusion::Ekf, cfg);
        let last = fused.last().unwrap().pose;
        assert!(
            (last.theta - end.theta).abs() <= (ticks.theta - end.theta).abs(),
            "seed {seed}: heading {} vs ticks' {}",
            last.theta - end.theta,
            ticks.theta - end.theta
        );
        assert!(
            last.distance(&end) <= ticks.distance(&end) + 0.002,
            "seed {seed}: {} m vs ticks' {} m",
            last.distance(&end),
            ticks.distance(&end)
        );
        assert!(slips(&fused).is_empty(), "seed {seed}: {:?}", slips(&fused));
    }
}

/// A constant 5 % slip of the right wheel (its ground speed is
/// 95 % of what its encoder says) over a 60 s figure-eight at 0.2 m/s:
/// ticks alone drift by the slip's whole turn; the filter's heading error is
/// at most a tenth of theirs.
#[test]
fn gyro_odometry_holds_the_heading_under_constant_slip_of_one_wheel() {
    let nominal = RobotParams::db21m();
    let mut truth_robot = nominal.clone();
    truth_robot.wheel_radius_right *= 0.95;
    let (v, r) = (0.2, 0.5);
    let lap = std::f64::consts::TAU * r / v;
    let mut twists = vec![(2.0, Twist2::new(0.0, 0.0))];
    for _ in 0..2 {
        twists.push((lap, Twist2::new(v, v / r)));
        twists.push((lap, Twist2::new(v, -v / r)));
    }
    // The truth drives the true robot; its encoders count its wheel angles,
    // which odometry with the nominal robot reads.
    let mut run = GyroRun::new(&truth_robot, &twists, Vec::new(), 7);
    run.robot = nominal;
    let end = run.end();
    let ticks = run.ticks();
    let last = run.fused(Fusion::Ekf).last().unwrap().pose;
    let (e_ticks, e_fused) = (
        (ticks.theta - end.theta).abs(),
        (last.theta - end.theta).abs(),
    );
    assert!(e_ticks > 5.0, "ticks drift {e_ticks}");
    assert!(
        e_fused <= e_ticks / 10.0,
        "fused {e_fused} vs ticks {e_ticks}"
    );
}

/// `seconds` at rest: wheel samples every 1/30 s with no travel, and the
/// gyro's samples of `imu` (seeded); the gyro as it stands at the end.
fn at_rest(imu: &ImuParams, seconds: f64, seed: u64) -> (Vec<FusionInput>, GyroSim) {
    let mut gyro = GyroSim::new(imu, 0.0, seed);
    let samples = gyro.record(seconds, |_| 0.0);
    let wheels = (0..=(seconds * 30.0) as usize).map(|k| FusionInput::Wheels {
        t: k as f64 / 30.0,
        d_left: 0.0,
        d_right: 0.0,
    });
    (merge_inputs(wheels, samples).collect(), gyro)
}

/// `robot` with its IMU polled at 100 Hz (the part's own rate; a DB21M's
/// driver polls at 30), as these tests of the filter were set.
fn imu_at_100_hz(mut robot: RobotParams) -> RobotParams {
    robot.imu.rate_hz = 100.0;
    robot
}

/// 2 s at rest give the bias within 0.001 rad/s (the white noise
/// alone allows N/√T ≈ 7·10⁻⁵ rad/s), from a turn-on bias of a few °/s
/// that the prior does not know; the reported σ is that size too.
#[test]
fn a_standstill_gives_the_gyro_bias() {
    let robot = imu_at_100_hz(RobotParams::db21m());
    for seed in 0..20 {
        let (inputs, gyro) = at_rest(&robot.imu, 2.0, seed);
        let mut odo = GyroOdometry::new(&robot, Fusion::Ekf, GyroConfig::default());
        for i in inputs {
            odo.push(i, &mut |_| {}).unwrap();
        }
        let (b, sd) = odo.bias();
        assert!(
            (b - gyro.bias()).abs() < 1e-3,
            "seed {seed}: {b} vs {}",
            gyro.bias()
        );
        assert!(
            (b - gyro.bias()).abs() < 4.0 * sd,
            "seed {seed}: {b}±{sd} vs {}",
            gyro.bias()
        );
        assert!(sd > 4e-5 && sd < 1.2e-4, "seed {seed}: σ {sd}");
        assert!(
            odo.pose().theta.abs() < 1e-4,
            "rest turns {}",
            odo.pose().theta
        );
    }
}

/// With nothing but the gyro after the rest, the heading's error
/// grows as the bias's walk allows and no faster: its variance is
/// σ_b²t² + K²t³/3 + N²t (σ_b the bias's uncertainty when the wheels went,
/// K the walk's density, N the noise's), which the filter reports, and
/// the errors of 200 seeds lie within its 3σ.
#[test]
fn heading_error_grows_as_the_bias_walk_allows() {
    let mut robot = RobotParams::db21m();
    robot.imu.bias_walk = 1e-3; // a poor part, so the walk dominates
    let t = 60.0;
    let mut inside = 0;
    for seed in 0..200 {
        let (inputs, mut gyro) = at_rest(&robot.imu, 2.0, seed);
        let mut odo = GyroOdometry::new(&robot, Fusion::Ekf, GyroConfig::default());
        for i in inputs {
            odo.push(i, &mut |_| {}).unwrap();
        }
        let (theta0, sd_b) = (odo.pose().theta, odo.bias().1);
        // The robot turns at 1 rad/s with no wheel in the log.
        let start = gyro.next_time();
        for s in gyro.record(2.0 + t, |u| u - start) {
            odo.push(FusionInput::Gyro(s), &mut |_| {}).unwrap();
        }
        let truth = 2.0 + t - start;
        let elapsed = t;
        let p = robot.imu;
        let var = (sd_b * elapsed).powi(2)
            + p.bias_walk.powi(2) * elapsed.powi(3) / 3.0
            + p.noise_density.powi(2) * elapsed;
        // The filter's own variance: from the state's covariance.
        let theta = odo.pose().theta - theta0;
        let reported = odo.heading_variance();
        assert!(
            (reported.sqrt() / var.sqrt() - 1.0).abs() < 0.05,
            "seed {seed}: reported σ {} vs {}",
            reported.sqrt(),
            var.sqrt()
        );
        if (theta - truth).abs() <= 3.0 * reported.sqrt() {
            inside += 1;
        }
    }
    assert!(inside >= 194, "{inside} of 200 inside 3σ");
}

/// A desk calibration run: 3 s at rest, four turns left in place at
/// 2 rad/s, 2 s at rest, four turns right, a metre straight, 2 s at rest.
fn spins(robot: &RobotParams, seed: u64) -> GyroRun {
    let turns = 4.0 * std::f64::consts::TAU / 2.0;
    let twists = [
        (3.0, Twist2::new(0.0, 0.0)),
        (turns, Twist2::new(0.0, 2.0)),
        (2.0, Twist2::new(0.0, 0.0)),
        (turns, Twist2::new(0.0, -2.0)),
        (5.0, Twist2::new(0.2, 0.0)),
        (2.0, Twist2::new(0.0, 0.0)),
    ];
    GyroRun::new(robot, &twists, Vec::new(), seed)
}

fn calibrate_gyro(
    run: &GyroRun,
    nominal: &RobotParams,
    solve: calibration::gyro::Solve,
) -> calibration::Calibration {
    let angles =
        calibration::WheelAngles::from_events(nominal, run.events.iter().copied()).unwrap();
    let opt = calibration::gyro::Options {
        solve,
        ..Default::default()
    };
    calibration::gyro::calibrate(nominal, &angles, &run.imu, &opt).unwrap()
}

/// A run that never turns (rest, then a metre and a half straight) is
/// refused as telling no scale, saying how little it turned, instead of a
/// gain "not plausible".
#[test]
fn a_gyro_calibration_of_a_straight_run_says_it_never_turns() {
    let robot = RobotParams::db21m();
    let twists = [
        (3.0, Twist2::new(0.0, 0.0)),
        (7.5, Twist2::new(0.2, 0.0)),
        (2.0, Twist2::new(0.0, 0.0)),
    ];
    let run = GyroRun::new(&robot, &twists, Vec::new(), 7);
    let angles = calibration::WheelAngles::from_events(&robot, run.events.iter().copied()).unwrap();
    let e = calibration::gyro::calibrate(&robot, &angles, &run.imu, &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("the run never turns"), "{e}");
    // (Straight, the wheels' ticks turn it by their rounding alone.)
    let turned: f64 = e
        .split("the wheels turn ")
        .nth(1)
        .and_then(|r| r.split(" rad").next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!(turned < 0.2, "{e}");
}

/// The gyro's bias within 0.0005 rad/s and its scale error within
/// 0.5 % from a desk run, for parts reading 2 % high and 1.5 % low, mounted
/// either way up; each within its reported 3σ; and the mounting sign found.
#[test]
fn gyro_calibration_recovers_bias_scale_and_sign() {
    for (seed, scale, sign) in [
        (1, 0.02, 1.0),
        (2, -0.015, 1.0),
        (3, 0.01, -1.0),
        (4, 0.0, -1.0),
    ] {
        let mut robot = RobotParams::db21m();
        robot.imu.scale_error = scale;
        robot.imu.mounting_sign = sign;
        let run = spins(&robot, seed);
        let bias = GyroSim::new(&robot.imu, 0.0, seed).bias();
        let c = calibrate_gyro(&run, &RobotParams::db21m(), calibration::gyro::Solve::Scale);
        let b = c.get(calibration::Param::GyroBias).unwrap();
        let s = c.get(calibration::Param::GyroScaleError).unwrap();
        assert!(
            (b.value - bias).abs() < 5e-4,
            "seed {seed}: bias {} vs {bias}",
            b.value
        );
        assert!(
            (b.value - bias).abs() < 3.0 * b.stderr.unwrap() + 1e-4,
            "{b:?} vs {bias}"
        );
        assert!(
            (s.value - scale).abs() < 5e-3,
            "seed {seed}: scale {} vs {scale}",
            s.value
        );
        assert!(
            (s.value - scale).abs() < 3.0 * s.stderr.unwrap(),
            "{s:?} vs {scale}"
        );
        assert_eq!(c.params.imu.mounting_sign, sign);
        // The calibrated robot's filter then turns with the truth.
        let mut calibrated = run.clone_with(&c.params);
        calibrated.robot.imu.bias_sigma = 1e-3;
        let last = calibrated.fused(Fusion::Ekf).last().unwrap().pose;
        assert!(
            (last.theta - run.end().theta).abs() < 0.02,
            "seed {seed}: {last:?}"
        );
    }
}

/// The baseline from the gyro's turn, with the wheels' radii
/// known: a robot whose contact points are 103 mm apart, calibrated from
/// the nominal 100 mm, comes out within 0.5 %.
#[test]
fn gyro_calibration_recovers_the_baseline() {
    let mut truth = RobotParams::db21m();
    truth.half_axle = 0.0515;
    let run = spins(&truth, 5);
    let c = calibrate_gyro(
        &run,
        &RobotParams::db21m(),
        calibration::gyro::Solve::Baseline,
    );
    let b = c.get(calibration::Param::Baseline).unwrap();
    assert!((b.value / 0.103 - 1.0).abs() < 5e-3, "baseline {b:?}");
    assert!(
        (b.value - 0.103).abs() < 3.0 * b.stderr.unwrap(),
        "baseline {b:?}"
    );
    assert!((c.params.baseline() - b.value).abs() < 1e-12);
    assert!((c.params.kinematics.baseline - b.value).abs() < 1e-12);
}

/// While the wheels are not trusted the heading's variance grows
/// with the gyro's noise and bias alone. After the rest, the gyro turns at
/// 1 rad/s while the wheels say the robot spins the other way: every window
/// is slip, the heading follows the gyro, and its variance is the same as
/// with no wheels at all (within 1 %); the slip is one stretch of about
/// 2 rad per second.
#[test]
fn untrusted_wheels_leave_the_heading_to_the_gyro() {
    let robot = RobotParams::db21m();
    let (rest, mut gyro) = at_rest(&robot.imu, 2.0, 3);
    let start = gyro.next_time();
    let samples = gyro.record(12.0, |u| u - start);
    // The wheels spin at −1 rad/s: L·ω of travel per second each.
    let per_step = robot.half_axle / 30.0;
    let wheels = (1..=300).map(|k| FusionInput::Wheels {
        t: 2.0 + k as f64 / 30.0,
        d_left: per_step,
        d_right: -per_step,
    });
    let mut both = GyroOdometry::new(&robot, Fusion::Ekf, GyroConfig::default());
    let mut alone = GyroOdometry::new(&robot, Fusion::Ekf, GyroConfig::default());
    let mut fused = Vec::new();
    for i in rest.iter() {
        both.push(*i, &mut |s| fused.push(s)).unwrap();
        alone.push(*i, &mut |_| {}).unwrap();
    }
    for i in merge_inputs(wheels, samples.iter().copied()) {
        both.push(i, &mut |s| fused.push(s)).unwrap();
        if let FusionInput::Gyro(_) = i {
            alone.push(i, &mut |_| {}).unwrap();
        }
    }
    let (vb, va) = (both.heading_variance(), alone.heading_variance());
    assert!(
        (vb / va - 1.0).abs() < 0.01,
        "with untrusted wheels {vb}, gyro alone {va}"
    );
    assert!((both.pose().theta - alone.pose().theta).abs() < 1e-6);
    let found = slips(&fused);
    assert_eq!(found.len(), 1, "{found:?}");
    let s = found[0];
    assert!((s.turn / (s.t1 - s.t0 + 0.1) - 2.0).abs() < 0.1, "{s:?}");
}

/// Ten minutes without a stop (after 2 s at rest), speed and turn rate
/// varying, read with the nominal robot by an uncalibrated one (right wheel
/// 3 % small, baseline 4 % wide): the last heading error of ticks alone,
/// of the filter, and its reported 1σ.
fn uncalibrated_run(cfg: GyroConfig, vary_speed: bool, rest: f64) -> (f64, f64, f64) {
    let nominal = imu_at_100_hz(RobotParams::db21m());
    let mut truth_robot = nominal.clone();
    truth_robot.wheel_radius_right *= 0.97;
    truth_robot.half_axle *= 1.04;
    let mut twists = vec![(rest, Twist2::new(0.0, 0.0))];
    for k in 0..600 {
        let t = k as f64;
        let v = 0.3
            + if vary_speed {
                0.15 * (0.05 * t).sin()
            } else {
                0.0
            };
        let w = (0.21 * t).sin() + 0.3 * (0.05 * t).sin();
        twists.push((1.0, Twist2::new(v, w)));
    }
    let mut run = GyroRun::new(&truth_robot, &twists, Vec::new(), 7);
    run.robot = nominal;
    let end = run.end();
    let last = *run.fused_with(Fusion::Ekf, cfg).last().unwrap();
    (
        run.ticks().theta - end.theta,
        last.pose.theta - end.theta,
        last.covariance[(2, 2)].sqrt(),
    )
}

/// Found with the report of a ten-minute log: wheels whose scales are not
/// the robot file's turn their heading by a rate that follows the speed,
/// which a filter without them in its state took for the gyro's bias,
/// ending 1.2 rad off (13 times its own σ). With the two scale errors in
/// the state (MODEL.md §12) the bias stays the one the standstill gave and
/// the heading ends within 0.1 rad, inside 3σ.
#[test]
fn uncalibrated_wheels_for_ten_minutes_are_not_taken_for_gyro_bias() {
    let (ticks, fused, sigma) = uncalibrated_run(GyroConfig::default(), true, 2.0);
    assert!(ticks.abs() > 10.0, "ticks {ticks}");
    assert!(fused.abs() < 0.1, "fused {fused} (σ {sigma})");
    assert!(fused.abs() < 3.0 * sigma, "fused {fused} σ {sigma}");
    // Without the scale errors (the filter as it was): the bias takes the
    // wheels' error, and the heading follows them.
    let rigid = GyroConfig {
        scale_sigma: 0.0,
        scale_walk: 0.0,
        ..GyroConfig::default()
    };
    let (_, fused, sigma) = uncalibrated_run(rigid, true, 2.0);
    assert!(
        fused.abs() > 0.5 && fused.abs() > 5.0 * sigma,
        "{fused} σ {sigma}"
    );
}

/// At one speed and without a stop, a scale error and the gyro's
/// bias turn the heading alike, and nothing tells them apart but their
/// priors: the heading's error is then large, and so is its reported σ.
#[test]
fn an_unobservable_bias_is_reported_as_such() {
    let (ticks, fused, sigma) = uncalibrated_run(GyroConfig::default(), false, 0.0);
    assert!(ticks.abs() > 10.0, "ticks {ticks}");
    assert!(sigma > 1.0, "σ {sigma}");
    assert!(fused.abs() < 3.0 * sigma, "fused {fused} σ {sigma}");
}
