use approx::{abs_diff_eq, assert_abs_diff_eq};
use duckiebot::*;
use std::f64::consts::PI;
use std::ops::ControlFlow::Continue;

fn sim(kind: ModelKind, integrator: Integrator) -> Simulator {
    Simulator::new(
        &RobotParams::db21m(),
        kind,
        integrator,
        Imperfections::default(),
        1,
    )
    .unwrap()
}

#[test]
fn textbook_motor_poles_gain_and_steady_state() {
    // MODEL.md §7: poles −2.0025 and −9.9975, DC gain 0.0999 rad/s per V.
    let m = DcMotor::textbook();
    let [(p1, i1), (p2, i2)] = m.poles().unwrap();
    assert!(
        (p1 + 2.0025).abs() < 5e-5 && (p2 + 9.9975).abs() < 5e-5,
        "{p1} {p2}"
    );
    assert_eq!((i1, i2), (0.0, 0.0));
    assert_abs_diff_eq!(m.dc_gain(), 0.0999, epsilon = 5e-5);
    // Integrating the two equations gives the same steady state:
    // φ̇ = V/(R_a b/K_i + K_b).
    let f = |y: &[f64; 2]| {
        let (i, w) = (y[0], y[1]);
        [
            m.current_rate(2.0, i, w),
            m.shaft_torque(i, w) / m.rotor_inertia,
        ]
    };
    let mut y = [0.0, 0.0];
    for _ in 0..10_000 {
        y = rk4_step(f, &y, 1e-3);
    }
    assert_abs_diff_eq!(y[1], m.steady_speed(2.0), epsilon = 1e-9);
    assert_abs_diff_eq!(m.steady_speed(2.0), 2.0 * m.dc_gain(), epsilon = 1e-12);
    // The slower pole sets the response: at t = 1/2.0025 s the speed has
    // covered about 1 − 1/e of the way, less the fast pole's lag.
    assert!(
        DcMotor {
            inductance: 0.0,
            ..m
        }
        .poles()
        .is_none()
    );
}

#[test]
fn driver_maps_duty_to_pwm_with_its_dead_band() {
    let d = MotorDriver::default();
    assert_eq!(d.pwm(0.005), 0.0);
    assert_eq!(d.pwm(1.0), 255.0);
    assert_eq!(d.pwm(-0.5), (0.5f64 * 195.0 + 60.0).floor());
    assert_eq!(d.voltage(1.5), 5.0);
    assert!((d.voltage(-0.5) + 5.0 * 157.0 / 255.0).abs() < 1e-12);
    assert!((d.duty_for_voltage(d.voltage(0.6)) - 0.6).abs() < 1.0 / 195.0);
}

#[test]
fn chassis_without_forces_conserves_energy_and_decouples_at_c_zero() {
    let ph = RobotParams::db21m().physics;
    let inertia = ph.effective_inertia(0.0318, 0.05);
    fn f(c: Chassis, inertia: (f64, f64)) -> impl Fn(&[f64; 2]) -> [f64; 2] {
        move |y: &[f64; 2]| {
            let (dv, dw) = chassis_acceleration(&c, inertia, 0.05, y[0], y[1], 0.0, 0.0, 0.0);
            [dv, dw]
        }
    }
    let energy = |y: &[f64; 2]| 0.5 * inertia.0 * y[0] * y[0] + 0.5 * inertia.1 * y[1] * y[1];
    let c = Chassis {
        com_offset: 0.05,
        ..ph.chassis
    };
    let mut ode = Dopri5::new(1e-12, 1e-12);
    let y0 = [0.3, 2.0];
    let y = ode.advance(f(c, inertia), &y0, 5.0).unwrap();
    assert!(y[0] != y0[0], "with c ≠ 0 the velocities exchange energy");
    assert!((energy(&y) - energy(&y0)).abs() < 1e-9 * energy(&y0));
    let c0 = Chassis {
        com_offset: 0.0,
        ..ph.chassis
    };
    let y = ode.advance(f(c0, inertia), &y0, 5.0).unwrap();
    assert_eq!(y, y0, "c = 0: v and θ̇ decouple and stay");
}

#[test]
fn pwm_step_responses_match_spec_8() {
    // From rest with u = (1, 1): v(t) = 0.6 (1 − e^(−5t)).
    let mut s = sim(ModelKind::Pwm, Integrator::Rk4);
    s.command(Command::Duty(1.0, 1.0)).unwrap();
    for k in 1..=100 {
        s.step(0.01).unwrap();
        let t = 0.01 * k as f64;
        assert!(
            (s.sample().twist.v - 0.6 * (1.0 - (-5.0 * t).exp())).abs() < 1e-7,
            "t = {t}"
        );
    }
    // With (−0.5, +0.5): ω(t) = 3.75 (1 − e^(−4t)), v = 0.
    let mut s = sim(ModelKind::Pwm, Integrator::Rk4);
    s.command(Command::Duty(-0.5, 0.5)).unwrap();
    for k in 1..=100 {
        s.step(0.01).unwrap();
        let t = 0.01 * k as f64;
        let w = s.sample().twist;
        assert!((w.omega - 3.75 * (1.0 - (-4.0 * t).exp())).abs() < 1e-7 && w.v.abs() < 1e-15);
    }
}

/// duckietown-world's DynamicModel, written out independently: forward
/// Euler on (v, ω) from the previous velocities, then the SE(2) exponential
/// with the new velocities over the step.
fn duckietown_world_step(q: Pose2, v: f64, w: f64, ul: f64, ur: f64, dt: f64) -> (Pose2, f64, f64) {
    let (ul, ur) = (ul.clamp(-1.0, 1.0), ur.clamp(-1.0, 1.0));
    let v1 = v + dt * (-5.0 * v + 1.5 * (ur + ul));
    let w1 = w + dt * (-4.0 * w + 15.0 * (ur - ul));
    let (d, th) = (v1 * dt, w1 * dt);
    let (fx, fy) = if th.abs() < 1e-12 {
        (d, 0.0)
    } else {
        (d * th.sin() / th, d * (1.0 - th.cos()) / th)
    };
    let (s, c) = q.theta.sin_cos();
    (
        Pose2::new(q.x + c * fx - s * fy, q.y + s * fx + c * fy, q.theta + th),
        v1,
        w1,
    )
}

#[test]
fn pwm_with_euler_reproduces_duckietown_world_step_for_step() {
    let mut s = sim(ModelKind::Pwm, Integrator::Euler);
    let (mut q, mut v, mut w) = (Pose2::default(), 0.0, 0.0);
    let dt = 1.0 / 30.0;
    for k in 0..300 {
        // Commands beyond ±1 are clipped.
        let (ul, ur) = if k < 100 {
            (0.8, 1.4)
        } else if k < 200 {
            (-0.3, 0.6)
        } else {
            (0.2, 0.2)
        };
        s.command(Command::Duty(ul, ur)).unwrap();
        s.step(dt).unwrap();
        (q, v, w) = duckietown_world_step(q, v, w, ul, ur, dt);
        let t = s.sample();
        // Equal but for rounding (the two evaluate the arc differently).
        assert!(
            t.pose.distance(&q) < 1e-11 && (t.pose.theta - q.theta).abs() < 1e-11,
            "step {k}"
        );
        assert!((t.twist.v - v).abs() < 1e-13 && (t.twist.omega - w).abs() < 1e-13);
    }
}

/// `pwm` with the DB18's 0.15 s delay is duckietown-world's
/// `ApplyDelay` over its DynamicModel, step for step: each step from t
/// records the command given, stamped t, and integrates with the recorded
/// command whose stamp is nearest to t + dt − delay (the later on a tie),
/// none before the first. Written here on step indices: at 30 Hz the delay
/// is 4.5 steps, so step k ≥ 4 uses step k − 3's command (a tie, the
/// later), and the steps before it none; at 100 Hz, step k ≥ 14 uses step
/// k − 14's.
#[test]
fn pwm_delay_is_duckietown_worlds_apply_delay() {
    for (dt, lag, first) in [(1.0 / 30.0, 3usize, 4usize), (0.01, 14, 14)] {
        let mut s = Simulator::new(
            &RobotParams::db18(),
            ModelKind::Pwm,
            Integrator::Euler,
            Imperfections::default(),
            1,
        )
        .unwrap();
        let command = |k: usize| match (k as f64 * dt) as u32 {
            0..3 => (0.8, 1.0),
            3..6 => (-0.4, 0.7),
            _ => (0.3 + 0.05 * (k % 7) as f64, 0.35),
        };
        let (mut q, mut v, mut w) = (Pose2::default(), 0.0, 0.0);
        let steps = (10.0 / dt).round() as usize;
        for k in 0..steps {
            let (ul, ur) = command(k);
            s.command(Command::Duty(ul, ur)).unwrap();
            s.step(dt).unwrap();
            let (ul, ur) = if k >= first {
                command(k - lag)
            } else {
                (0.0, 0.0)
            };
            (q, v, w) = duckietown_world_step(q, v, w, ul, ur, dt);
            let t = s.sample();
            assert!(
                t.pose.distance(&q) < 1e-9 && (t.pose.theta - q.theta).abs() < 1e-9,
                "dt {dt}, step {k}: {:?} vs {q:?}",
                t.pose
            );
        }
        // The delay mattered: the same commands undelayed end elsewhere.
        let mut undelayed = RobotParams::db18();
        undelayed.physics.identified.delay = 0.0;
        let mut u = Simulator::new(
            &undelayed,
            ModelKind::Pwm,
            Integrator::Euler,
            Imperfections::default(),
            1,
        )
        .unwrap();
        for k in 0..steps {
            let (ul, ur) = command(k);
            u.command(Command::Duty(ul, ur)).unwrap();
            u.step(dt).unwrap();
        }
        assert!(
            u.sample().pose.distance(&q) > 0.02,
            "{:?} vs {q:?}",
            u.sample().pose
        );
    }
}

#[test]
fn pwm_actuation_delay_holds_the_command_back() {
    let mut s = Simulator::new(
        &RobotParams::db18(),
        ModelKind::Pwm,
        Integrator::Rk4,
        Imperfections::default(),
        1,
    )
    .unwrap();
    s.command(Command::Duty(1.0, 1.0)).unwrap();
    for _ in 0..14 {
        s.step(0.01).unwrap();
    }
    assert_eq!(s.sample().twist.v, 0.0, "nothing before 0.14 s");
    for _ in 0..16 {
        s.step(0.01).unwrap();
    }
    // duckietown-world's ApplyDelay rule: the step from 0.14 s to 0.15 s
    // ends 0.15 s after the command's stamp and uses it; so by 0.30 s the
    // command has acted for 0.16 s.
    let v = s.sample().twist.v;
    let expected = 0.6 * (1.0 - (-5.0f64 * 0.16).exp());
    assert!(
        abs_diff_eq!(v, expected, epsilon = 1e-7),
        "{v} vs {expected}"
    );
}

#[test]
fn db21m_dynamic_estimate_reproduces_the_identified_behaviour() {
    // 0.6 m/s at full duty within 5 %, a 0.2 s time constant within 10 %.
    let mut s = sim(ModelKind::Dynamic, Integrator::Rk4);
    s.command(Command::Duty(1.0, 1.0)).unwrap();
    let mut t63 = None;
    for _ in 0..400 {
        s.step(0.005).unwrap();
        if t63.is_none() && s.sample().twist.v >= (1.0 - (-1.0f64).exp()) * 0.6 {
            t63 = Some(s.time());
        }
    }
    let v = s.sample().twist.v;
    assert!((v - 0.6).abs() < 0.05 * 0.6, "{v}");
    let t63 = t63.unwrap();
    assert!((t63 - 0.2).abs() < 0.1 * 0.2, "{t63}");
    // The kinematic model at full duty runs at k·R with the preset's k, the
    // same 0.6 m/s (the node's default k = 27 would say 0.86 m/s, faster
    // than any DB21M: MODEL.md §8).
    let mut k = sim(ModelKind::Kinematic, Integrator::Euler);
    k.command(Command::Duty(1.0, 1.0)).unwrap();
    k.step(0.01).unwrap();
    assert!(
        (k.sample().twist.v - 0.6).abs() < 1e-4,
        "{}",
        k.sample().twist.v
    );
}

/// Error at t = 2 s of the dynamic model turning under full and 60 % duty,
/// against a tight Dormand–Prince reference.
fn dynamic_error(integrator: Integrator, dt: f64) -> f64 {
    let run = |integrator: Integrator, dt: f64| {
        let mut s = sim(ModelKind::Dynamic, integrator);
        s.command(Command::Duty(1.0, 0.6)).unwrap();
        for _ in 0..(2.0 / dt).round() as usize {
            s.step(dt).unwrap();
        }
        *s.state()
    };
    let reference = run(
        Integrator::Dopri5 {
            atol: 1e-13,
            rtol: 1e-13,
        },
        0.01,
    );
    let y = run(integrator, dt);
    (y[0] - reference[0]).hypot(y[1] - reference[1])
}

#[test]
fn integrators_converge_at_their_order() {
    let order = |i: Integrator, dt: f64| (dynamic_error(i, dt) / dynamic_error(i, dt / 2.0)).log2();
    let p_euler = order(Integrator::Euler, 0.01);
    eprintln!(
        "measured orders: euler {p_euler:.3}, rk4 {:.3}",
        order(Integrator::Rk4, 0.04)
    );
    assert!(
        abs_diff_eq!(p_euler, 1.0, epsilon = 0.15),
        "euler order {p_euler}"
    );
    let p_rk4 = order(Integrator::Rk4, 0.04);
    assert!(abs_diff_eq!(p_rk4, 4.0, epsilon = 0.4), "rk4 order {p_rk4}");
}

#[test]
fn dopri5_meets_its_tolerance() {
    // pwm straight from rest: x(t) = 0.6 (t − (1 − e^(−5t))/5).
    let x = |t: f64| 0.6 * (t - (1.0 - (-5.0 * t).exp()) / 5.0);
    let mut last = f64::MAX;
    for tol in [1e-5, 1e-7, 1e-9] {
        let mut s = sim(
            ModelKind::Pwm,
            Integrator::Dopri5 {
                atol: tol,
                rtol: tol,
            },
        );
        s.command(Command::Duty(1.0, 1.0)).unwrap();
        for _ in 0..20 {
            s.step(0.1).unwrap();
        }
        let e = (s.sample().pose.x - x(2.0)).abs();
        assert!(e < 10.0 * tol, "tol {tol}: error {e}");
        assert!(e < last);
        last = e;
    }
}

/// Encoders from the simulator, read back by odometry with the
/// true parameters, are off by tick quantisation only: the error shrinks
/// when the encoder's resolution grows tenfold.
#[test]
fn simulated_encoders_give_odometry_at_quantisation_level() {
    let odometry_error = |kind: ModelKind, scenario: Scenario, ticks: u32, direction: Direction| {
        let p = RobotParams {
            ticks_per_revolution: ticks,
            ..RobotParams::db21m()
        };
        let mut s = Simulator::new(&p, kind, Integrator::Rk4, Imperfections::default(), 7).unwrap();
        let mut bank = EncoderBank::new(
            &p,
            &EncoderLog {
                direction,
                ..EncoderLog::default()
            },
            0.0,
        );
        let mut driver = scenario.driver();
        let (mut truth, mut events) = (Vec::new(), Vec::new());
        run(
            &mut s,
            &mut bank,
            scenario.duration(),
            0.005,
            |t, x| driver.step(t, &x.pose),
            |o| {
                match o {
                    Output::Truth(x) => truth.push(x),
                    Output::Encoder(e) => events.push(e),
                }
                Continue(())
            },
        )
        .unwrap();
        let est = dead_reckon(&p, PoseStep::Exact, Pairing::Interpolate, &events).unwrap();
        est.last()
            .unwrap()
            .pose
            .distance(&truth.last().unwrap().pose)
    };
    for (kind, scenario, direction) in [
        (
            ModelKind::Kinematic,
            Scenario::SquareCcw,
            Direction::LastCommand,
        ),
        (ModelKind::Dynamic, Scenario::Circle, Direction::LastCommand),
        (
            ModelKind::Dynamic,
            Scenario::SquareCw,
            Direction::Quadrature,
        ),
        (
            ModelKind::DcMotor,
            Scenario::FigureEight,
            Direction::LastCommand,
        ),
    ] {
        let coarse = odometry_error(kind, scenario, 135, direction);
        let fine = odometry_error(kind, scenario, 1350, direction);
        assert!(coarse < 6e-3, "{kind} {scenario}: {coarse}");
        assert!(fine < coarse / 3.0, "{kind} {scenario}: {fine} vs {coarse}");
    }
}

#[test]
fn a_single_channel_encoder_miscounts_a_coasting_wheel() {
    // Full speed ahead, then full reverse: the wheels keep turning forward
    // for a while and the driver counts those pulses backwards (MODEL.md §4).
    let p = RobotParams::db21m();
    let mut s = Simulator::new(
        &p,
        ModelKind::Dynamic,
        Integrator::Rk4,
        Imperfections::default(),
        1,
    )
    .unwrap();
    let mut bank = EncoderBank::new(&p, &EncoderLog::default(), 0.0);
    let mut events = Vec::new();
    run(
        &mut s,
        &mut bank,
        1.5,
        0.005,
        |t, _| {
            Continue(Some(if t < 1.0 {
                Command::Duty(1.0, 1.0)
            } else {
                Command::Duty(-1.0, -1.0)
            }))
        },
        |o| {
            if let Output::Encoder(e) = o {
                events.push(e)
            }
            Continue(())
        },
    )
    .unwrap();
    let ticks = events
        .iter()
        .rev()
        .find(|e| e.wheel == Wheel::Left)
        .unwrap()
        .count as f64;
    let counted = ticks * p.metres_per_tick().0;
    let travelled = s.state()[3] * p.wheel_radius_left;
    assert!(
        counted < travelled - 0.05,
        "counted {counted} m, travelled {travelled} m"
    );
}

#[test]
fn flaws_are_seeded_and_reproducible() {
    let flaws = Imperfections {
        slip: [0.02, 0.0],
        slip_noise: 0.01,
        missed_pulse: 0.01,
        torque_disturbance: 0.0,
    };
    let go = |seed: u64| {
        let p = RobotParams::db21m();
        let mut s =
            Simulator::new(&p, ModelKind::Kinematic, Integrator::Euler, flaws, seed).unwrap();
        let mut bank = EncoderBank::new(
            &p,
            &EncoderLog {
                seed,
                ..EncoderLog::default()
            },
            flaws.missed_pulse,
        );
        let mut events = Vec::new();
        run(
            &mut s,
            &mut bank,
            3.0,
            0.01,
            |_, _| Continue(Some(Command::Duty(0.5, 0.5))),
            |o| {
                if let Output::Encoder(e) = o {
                    events.push(e)
                }
                Continue(())
            },
        )
        .unwrap();
        (s.sample(), events)
    };
    assert_eq!(go(3), go(3));
    assert_ne!(go(3).1, go(4).1);
    // 2 % slip on the left wheel: its ground speed is lower, so the robot
    // turns left (counter-clockwise).
    assert!(go(3).0.pose.theta > 0.0);
}

#[test]
fn bad_steps_and_commands_are_refused() {
    let mut s = sim(ModelKind::Kinematic, Integrator::Euler);
    assert_eq!(s.step(0.0), Err(SimError::BadStep(0.0)));
    assert!(matches!(s.step(f64::NAN), Err(SimError::BadStep(_))));
    assert_eq!(
        s.command(Command::Duty(f64::NAN, 0.0)),
        Err(SimError::NonFiniteCommand)
    );
    assert!("warp".parse::<ModelKind>().is_err() && "loop".parse::<Scenario>().is_err());
    assert!("rk45".parse::<Integrator>().is_err());
    let flaws = Imperfections {
        slip: [1.0, 0.0],
        ..Imperfections::default()
    };
    assert!(
        Simulator::new(
            &RobotParams::db21m(),
            ModelKind::Kinematic,
            Integrator::Euler,
            flaws,
            1
        )
        .is_err()
    );
    let mut p = RobotParams::db21m();
    p.physics.chassis.mass = -1.0;
    assert!(matches!(
        Simulator::new(
            &p,
            ModelKind::Dynamic,
            Integrator::Euler,
            Imperfections::default(),
            1
        ),
        Err(SimError::Params(ParamError::NonPositive {
            field: "physics.chassis.mass",
            ..
        }))
    ));
}

#[test]
fn squares_close_and_spin_turns_once() {
    for (scenario, turn) in [(Scenario::SquareCcw, 1.0), (Scenario::SquareCw, -1.0)] {
        let mut s = sim(ModelKind::Kinematic, Integrator::Euler);
        let mut driver = scenario.driver();
        let mut bank = EncoderBank::new(&RobotParams::db21m(), &EncoderLog::default(), 0.0);
        run(
            &mut s,
            &mut bank,
            scenario.duration(),
            0.01,
            |t, x| driver.step(t, &x.pose),
            |_| Continue(()),
        )
        .unwrap();
        assert!(driver.done(), "{scenario}");
        let q = s.sample().pose;
        assert!(
            q.x.hypot(q.y) < 0.01 && (q.theta - turn * 1.5 * PI).abs() < 0.01,
            "{scenario}: {q:?}"
        );
    }
}

fn one_by_one(robots: &[BatchRobot], spec: &BatchSpec) -> Vec<BatchResult> {
    robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let seed = duckiebot::sim::batch::robot_seed(spec.seed, i);
            let mut s =
                Simulator::new(&r.params, spec.model, spec.integrator, r.flaws, seed).unwrap();
            let mut next = 0;
            for _ in 0..spec.steps {
                while next < spec.commands.len() && spec.commands[next].0 <= s.time() + 1e-12 {
                    s.command(spec.commands[next].1).unwrap();
                    next += 1;
                }
                s.step(spec.dt).unwrap();
            }
            let x = s.sample();
            BatchResult {
                pose: x.pose,
                twist: x.twist,
            }
        })
        .collect()
}

#[test]
fn batch_equals_robots_run_one_by_one() {
    let robots = duckiebot::workload::batch_robots(600); // three chunks
    // The vectorised kinematic path.
    let spec = duckiebot::workload::batch_spec(500);
    let batch = simulate_batch(&robots, &spec).unwrap();
    let single = one_by_one(&robots, &spec);
    assert_eq!(batch.len(), robots.len());
    assert_eq!(single.len(), robots.len());
    for (a, b) in batch.iter().zip(single) {
        assert!(a.pose.distance(&b.pose) < 1e-12 && (a.pose.theta - b.pose.theta).abs() < 1e-12);
        assert_eq!(a.twist, b.twist);
    }
    // The general path, with seeded slip noise.
    let noisy: Vec<_> = robots[..40]
        .iter()
        .map(|r| BatchRobot {
            flaws: Imperfections {
                slip_noise: 0.01,
                ..r.flaws
            },
            ..r.clone()
        })
        .collect();
    let spec = BatchSpec {
        model: ModelKind::Dynamic,
        integrator: Integrator::Rk4,
        ..duckiebot::workload::batch_spec(200)
    };
    assert_eq!(
        simulate_batch(&noisy, &spec).unwrap(),
        one_by_one(&noisy, &spec)
    );
    // Robots differ: a larger left wheel turns the robot right.
    assert!(batch[599].pose.theta < batch[0].pose.theta);
}

#[cfg(feature = "parallel")]
#[test]
fn batch_results_do_not_depend_on_the_thread_count() {
    let robots: Vec<_> = duckiebot::workload::batch_robots(1000)
        .into_iter()
        .map(|r| BatchRobot {
            flaws: Imperfections {
                slip_noise: 0.005,
                ..r.flaws
            },
            ..r
        })
        .collect();
    let spec = duckiebot::workload::batch_spec(100);
    let on = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| simulate_batch(&robots, &spec).unwrap())
    };
    assert_eq!(on(1), on(2));
    assert_eq!(on(1), on(3));
}

#[test]
fn batch_refuses_bad_robots_by_index() {
    let mut robots = duckiebot::workload::batch_robots(300);
    robots[270].params.half_axle = 0.0;
    let e = simulate_batch(&robots, &duckiebot::workload::batch_spec(10)).unwrap_err();
    assert_eq!(e.index, Some(270));
    let spec = BatchSpec {
        dt: -1.0,
        ..duckiebot::workload::batch_spec(10)
    };
    assert!(matches!(
        simulate_batch(&robots[..1], &spec),
        Err(BatchError {
            error: SimError::Refused(SimRefused::Option(OptionError {
                option: Opt::Dt,
                ..
            })),
            ..
        })
    ));
    // A step beyond the model's stability is refused for the robot whose
    // time constants it exceeds, before any work (not run to 10^9 m).
    let spec = BatchSpec {
        model: ModelKind::Pwm,
        integrator: Integrator::Rk4,
        dt: 1.0,
        ..duckiebot::workload::batch_spec(10)
    };
    let e = simulate_batch(&robots[..3], &spec).unwrap_err();
    assert_eq!(e.index, Some(0));
    assert!(
        matches!(&e.error, SimError::Refused(SimRefused::Unstable { dt, .. }) if *dt == 1.0),
        "{e}"
    );
}

#[test]
fn time_constants_bound_the_explicit_step() {
    // The stability bound the CLI enforces, checked against the model
    // itself: a step 10 % below the limit settles, 10 % above it diverges.
    let p = RobotParams::db21m();
    for kind in [ModelKind::Pwm, ModelKind::DcMotor, ModelKind::Dynamic] {
        let fastest = kind.shortest_time_constant(&p).unwrap().seconds;
        for integrator in [Integrator::Euler, Integrator::Rk4] {
            let limit = integrator.stability_limit().unwrap() * fastest;
            let run = |dt: f64| {
                let mut s = sim(kind, integrator);
                s.command(Command::Duty(0.8, 0.8)).unwrap();
                let mut peak: f64 = 0.0;
                for _ in 0..400 {
                    if s.step(dt).is_err() {
                        return f64::INFINITY;
                    }
                    peak = peak.max(s.sample().twist.v.abs());
                }
                peak
            };
            let (stable, unstable) = (run(0.9 * limit), run(1.1 * limit));
            // About 0.48 m/s at 80 % duty; a diverging run grows without bound.
            assert!(
                stable < 1.0,
                "{kind} {}: {stable} at 0.9×",
                integrator.name()
            );
            assert!(
                unstable > 10.0,
                "{kind} {}: {unstable} at 1.1×",
                integrator.name()
            );
        }
    }
}

#[test]
fn the_db21m_estimates_speed_time_constant_is_the_identified_one() {
    // The DB21M estimate's speed response is the identified 0.2 s (MODEL.md §8).
    let p = RobotParams::db21m();
    let tau_v = ModelKind::Dynamic.time_constants(&p)[0];
    assert!(
        abs_diff_eq!(tau_v.seconds, 0.2, epsilon = 0.01),
        "{tau_v:?}"
    );
}

/// A preset is one robot: every model of it holds the steady forward speed
/// its duty map says, k·u·R (0.6 m/s at full duty), within 2 % at duties
/// from 0.3 (below, the driver's integer PWM levels are coarse).
#[test]
fn every_model_of_a_preset_holds_its_map_s_steady_speed() {
    for name in PRESET_NAMES {
        let p = RobotParams::preset(name).unwrap();
        for kind in MODELS {
            for u in [0.3, 0.45, 0.6, 1.0] {
                let mut s =
                    Simulator::new(&p, kind, Integrator::Rk4, Imperfections::default(), 1).unwrap();
                s.command(Command::Duty(u, u)).unwrap();
                for _ in 0..600 {
                    s.step(0.005).unwrap();
                }
                let want = p.kinematics.k * u * p.wheel_radius_left;
                let got = s.sample().twist.v;
                assert!(
                    (got / want - 1.0).abs() < 0.02,
                    "{name} {kind} u = {u}: {got} m/s, the map says {want}"
                );
            }
        }
    }
}

/// The dynamic DB21M's pose at the end of `scenario` driven by `driver`
/// (its commands whatever the robot does).
fn dynamic_end(scenario: Scenario, mut driver: ScenarioDriver) -> Pose2 {
    let p = RobotParams::db21m();
    let mut sim = Simulator::new(
        &p,
        ModelKind::Dynamic,
        Integrator::Rk4,
        Imperfections::default(),
        1,
    )
    .unwrap();
    let dt = 0.005;
    for k in 0..(scenario.duration() / dt) as usize {
        let c = driver.command(k as f64 * dt, &sim.sample().pose);
        sim.command(c).unwrap();
        sim.step(dt).unwrap();
    }
    sim.sample().pose
}

/// Open loop, the dynamic DB21M's spin turns once, within 6 % (its chassis
/// lags the wheels a little); through the node's k = 27 against motors
/// that do not reach it, it turned 11.7 rad.
#[test]
fn open_loop_the_dynamic_spin_turns_once() {
    let p = RobotParams::db21m();
    let driver = Scenario::Spin.driver_on(ModelKind::Dynamic, &p, true, None);
    let turn = dynamic_end(Scenario::Spin, driver).theta;
    assert!((turn / std::f64::consts::TAU - 1.0).abs() < 0.06, "{turn}");
}

/// Open loop, the dynamic model's circle does not close.
#[test]
fn open_loop_the_dynamic_models_circle_does_not_close() {
    let driver = Scenario::Circle.open_loop_driver();
    assert!(!driver.closed_loop());
    // The wheels' speeds are the map's, but the chassis turns slower than
    // they say (measured: 4.84 of 6.28 rad), so the loop falls short.
    let end = dynamic_end(Scenario::Circle, driver);
    assert!(
        end.theta < 0.85 * std::f64::consts::TAU && end.distance(&Pose2::default()) > 0.3,
        "open loop: {end:?}"
    );
}

/// duckietown-world's initial condition (q0, v0) at t0: the `pwm` model
/// started at (1, 2, π/2) moving at 0.5 m/s, no command: the first Euler
/// step takes v to 0.5·(1 − 5·dt) and moves the robot that far along +y;
/// the clock starts at t0.
#[test]
fn a_run_starts_where_duckietown_world_starts() {
    let mut s = Simulator::new(
        &RobotParams::db18(),
        ModelKind::Pwm,
        Integrator::Euler,
        Imperfections::default(),
        1,
    )
    .unwrap();
    let q0 = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    s.start_at(10.0, q0, Twist2::new(0.5, 0.0)).unwrap();
    assert_eq!(s.sample().twist, Twist2::new(0.5, 0.0));
    s.step(0.01).unwrap();
    let t = s.sample();
    assert!((t.t - 10.01).abs() < 1e-12);
    assert!((t.twist.v - 0.475).abs() < 1e-15, "{}", t.twist.v);
    assert!(
        (t.pose.x - 1.0).abs() < 1e-15 && (t.pose.y - 2.00475).abs() < 1e-15,
        "{:?}",
        t.pose
    );
}

#[test]
fn a_model_without_a_velocity_state_refuses_a_moving_start() {
    let q0 = Pose2::new(1.0, 2.0, std::f64::consts::FRAC_PI_2);
    let mut k = Simulator::new(
        &RobotParams::db18(),
        ModelKind::Kinematic,
        Integrator::Euler,
        Imperfections::default(),
        1,
    )
    .unwrap();
    assert!(k.start_at(0.0, q0, Twist2::new(0.1, 0.0)).is_err());
    assert!(k.start_at(0.0, q0, Twist2::new(0.0, 0.0)).is_ok());
    assert!(k.start_at(f64::NAN, q0, Twist2::new(0.0, 0.0)).is_err());
}

/// duckietown-world's ApplyDelay at 30 Hz and 0.15 s, counted on
/// the real package (duckietown-world-daffy 6.4.3, 300 steps): steps 0–3
/// get no command, step 4 command 0, and of the 296 steps from 4 on, 251
/// apply the command 4 steps back and 45 the one 3 steps back (its summed
/// clock and exact comparisons break the half-step ties). Read off a model
/// whose speed grows by dt times the right duty applied, each command
/// carrying its index.
#[test]
fn duckietown_worlds_delay_lags_as_the_real_package_does() {
    let p = IdentifiedModel {
        u1: 0.0,
        w1: 0.0,
        alpha_u: 1.0,
        alpha_w: 0.0,
        delay: 0.15,
        ..IdentifiedModel::default()
    };
    let dt = 1.0 / 30.0;
    let mut s = DtwState::new(0.0, 0.0, 0.0, (1.0, 0.0), 0.0, 0.0);
    let mut lags = std::collections::BTreeMap::new();
    for k in 0..300usize {
        let next = s.integrate(&p, dt, [0.0, k as f64 / 1000.0]);
        let applied = ((next.v - s.v) / dt * 1000.0).round();
        if k < 4 {
            assert_eq!(applied, 0.0, "step {k}");
        } else {
            *lags.entry(k - applied as usize).or_insert(0) += 1;
        }
        if k == 4 {
            assert_eq!(applied, 0.0);
        }
        s = next;
    }
    assert_eq!(lags, [(3, 45), (4, 251)].into_iter().collect());
    assert!((s.t - 10.0).abs() < 1e-12);
}

/// The nominal model from rest at full duty: v = 0.3·(u_r + u_l) in steady
/// state, ω = 3.75·(u_r − u_l); a straight run's heading stays 0 and the
/// rotation a rotation.
#[test]
fn duckietown_world_model_reaches_its_steady_state() {
    let p = IdentifiedModel::default();
    let mut s = DtwState::new(0.0, 0.0, 0.0, (1.0, 0.0), 0.0, 0.0);
    for _ in 0..3000 {
        s = s.integrate(&p, 0.01, [1.0, 1.0]);
    }
    assert!((s.v - 0.6).abs() < 1e-12 && s.omega == 0.0 && s.theta() == 0.0);
    for _ in 0..3000 {
        s = s.integrate(&p, 0.01, [0.2, 0.6]);
    }
    assert!(
        (s.v - 0.24).abs() < 1e-9 && (s.omega - 1.5).abs() < 1e-9,
        "{s:?}"
    );
    let (c, sn) = s.rotation;
    assert!((c * c + sn * sn - 1.0).abs() < 1e-12);
}

#[test]
fn duckietown_world_model_clips_commands_beyond_one() {
    // Commands beyond ±1 are clipped.
    let p = IdentifiedModel::default();
    let a = DtwState::new(0.0, 0.0, 0.0, (1.0, 0.0), 0.0, 0.0).integrate(&p, 0.01, [3.0, 3.0]);
    let b = DtwState::new(0.0, 0.0, 0.0, (1.0, 0.0), 0.0, 0.0).integrate(&p, 0.01, [1.0, 1.0]);
    assert_eq!(a, b);
}

#[test]
fn a_run_ends_after_the_step_its_output_breaks_on() {
    let p = RobotParams::db21m();
    let mut s = Simulator::new(
        &p,
        ModelKind::Kinematic,
        Integrator::Rk4,
        Imperfections::default(),
        1,
    )
    .unwrap();
    let mut bank = EncoderBank::new(&p, &EncoderLog::default(), 0.0);
    let mut truths = 0;
    run(
        &mut s,
        &mut bank,
        1000.0,
        0.01,
        |_, _| Continue(Some(Command::Duty(0.5, 0.5))),
        |o| {
            if let Output::Truth(_) = o {
                truths += 1;
            }
            if truths == 10 {
                std::ops::ControlFlow::Break(())
            } else {
                Continue(())
            }
        },
    )
    .unwrap();
    // The first sample and nine steps: 0.09 s of the 1000 asked.
    assert_eq!(truths, 10);
    assert!((s.time() - 0.09).abs() < 1e-9, "{}", s.time());
}
