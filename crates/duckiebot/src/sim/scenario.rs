//! Built-in manoeuvres for the simulator (MODEL.md §8.5): each a path in
//! time, followed by a controller on the true pose (the open-loop commands
//! alone on request), so that it does what its name says on every model.

use super::model::Command;
use crate::integrate::PoseStep;
use crate::pose::{Pose2, Twist2, wrap_angle};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A built-in manoeuvre. Each starts with half a second at rest and ends
/// with a second and a half holding its last pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// 5 s straight ahead at 0.3 m/s.
    Straight,
    /// One turn in place at 2 rad/s.
    Spin,
    /// One counter-clockwise loop of radius 0.5 m at 0.3 m/s.
    Circle,
    /// The 4 m UMBmark square (Borenstein & Feng), turning right at each
    /// corner, driven by a controller on the true pose.
    SquareCw,
    /// The same, turning left.
    SquareCcw,
    /// A loop of radius 0.5 m to the left, then one to the right.
    FigureEight,
    /// Full duty on both wheels for 2 s: a step response.
    Step,
    /// A motor step test: both wheels at duty 0.3, 0.6, 1.0, 0.005 (inside
    /// the dead band) and 0.45, a second each; `simulate` writes its
    /// `motor.csv` for `calibrate motor`.
    MotorStep,
}

/// Every [`Scenario`].
pub const SCENARIOS: [Scenario; 8] = [
    Scenario::Straight,
    Scenario::Spin,
    Scenario::Circle,
    Scenario::SquareCw,
    Scenario::SquareCcw,
    Scenario::FigureEight,
    Scenario::Step,
    Scenario::MotorStep,
];

/// The motor step test's duty cycles, a second each.
pub const MOTOR_STEPS: [f64; 5] = [0.3, 0.6, 1.0, 0.005, 0.45];

/// Forward speed of the scenarios, m/s.
const SPEED: f64 = 0.3;
/// Side of the UMBmark square, m.
pub const SQUARE_SIDE: f64 = 4.0;
const REST: f64 = 0.5;
/// Time at the end, holding the last pose, s.
const SETTLE: f64 = 1.5;
/// The tracking controller's gains (Kanayama et al. 1990): along the path
/// (1/s), across it (1/m²) and on the heading (1/s).
const GAINS: (f64, f64, f64) = (3.0, 60.0, 8.0);

crate::choice!(Scenario, "scenario", SCENARIOS, [
    Straight => "straight",
    Spin => "spin",
    Circle => "circle",
    SquareCw => "square-cw",
    SquareCcw => "square-ccw",
    FigureEight => "figure-eight",
    Step => "step",
    MotorStep => "motor-step",
]);

impl Scenario {
    /// How long the manoeuvre takes, rest included, s.
    pub fn duration(self) -> f64 {
        let lap = TAU * 0.5 / SPEED;
        REST + match self {
            Scenario::Straight => 5.0,
            Scenario::Spin => PI,
            Scenario::Circle => lap,
            Scenario::FigureEight => 2.0 * lap,
            Scenario::Step => 2.0,
            Scenario::MotorStep => MOTOR_STEPS.len() as f64,
            // Four sides, four turns and time for the controller to settle,
            // half as long again for the models that drive slower than
            // commanded (the identified model reaches 70 % of it).
            Scenario::SquareCw | Scenario::SquareCcw => {
                1.5 * (4.0 * SQUARE_SIDE / SPEED + 4.0 * FRAC_PI_2 / 1.0 + 8.0)
            }
        } + SETTLE
    }

    /// A driver for this manoeuvre, closing the loop on the true pose.
    pub fn driver(self) -> ScenarioDriver {
        ScenarioDriver {
            scenario: self,
            leg: Leg::Drive(0),
            open_loop: false,
            integral: 0.0,
            last: None,
        }
    }

    /// A driver that sends the manoeuvre's commands whatever the robot does
    /// (the squares excepted: they are defined by their corners).
    pub fn open_loop_driver(self) -> ScenarioDriver {
        ScenarioDriver {
            open_loop: true,
            ..self.driver()
        }
    }

    /// Its path: the pose and twist at `s` seconds after the start (the
    /// first rest), held at the end; `None` for the squares (driven corner
    /// to corner) and the step (a duty command).
    pub fn reference(self, s: f64) -> Option<(Pose2, Twist2)> {
        let lap = TAU * 0.5 / SPEED;
        let segments: &[(f64, f64, f64)] = match self {
            Scenario::Straight => &[(5.0, SPEED, 0.0)],
            Scenario::Spin => &[(PI, 0.0, 2.0)],
            Scenario::Circle => &[(lap, SPEED, SPEED / 0.5)],
            Scenario::FigureEight => &[(lap, SPEED, SPEED / 0.5), (lap, SPEED, -SPEED / 0.5)],
            _ => return None,
        };
        let mut pose = Pose2::default();
        let mut t = s.max(0.0);
        for &(length, v, w) in segments {
            let d = t.min(length);
            pose = PoseStep::Exact.apply(pose, v * d, w * d);
            if t <= length {
                return Some((pose, Twist2::new(v, w)));
            }
            t -= length;
        }
        Some((pose, Twist2::new(0.0, 0.0)))
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Leg {
    /// Driving side k towards corner k.
    Drive(usize),
    /// Turning in place at corner k to face side k + 1.
    Turn(usize),
    Done,
}

/// Gives a scenario's command at each instant; for the squares, a simple
/// controller on the true pose, as an operator would drive it.
#[derive(Debug, Clone)]
pub struct ScenarioDriver {
    scenario: Scenario,
    leg: Leg,
    open_loop: bool,
    /// The along-path error's integral (m·s) and the time of the last
    /// command.
    integral: f64,
    last: Option<f64>,
}

impl ScenarioDriver {
    /// The command at time `t` (s) with the robot at `pose`.
    pub fn command(&mut self, t: f64, pose: &Pose2) -> Command {
        let twist = |v: f64, w: f64| Command::Twist(Twist2::new(v, w));
        let lap = TAU * 0.5 / SPEED;
        let s = t - REST;
        if s < 0.0 {
            return Command::STOP;
        }
        let dt = (t - self.last.replace(t).unwrap_or(t)).max(0.0);
        if !self.open_loop
            && let Some((goal, feed)) = self.scenario.reference(s)
        {
            return Command::Twist(track(pose, &goal, feed, &mut self.integral, dt));
        }
        match self.scenario {
            Scenario::Straight if s < 5.0 => twist(SPEED, 0.0),
            Scenario::Spin if s < PI => twist(0.0, 2.0),
            Scenario::Circle if s < lap => twist(SPEED, SPEED / 0.5),
            Scenario::FigureEight if s < lap => twist(SPEED, SPEED / 0.5),
            Scenario::FigureEight if s < 2.0 * lap => twist(SPEED, -SPEED / 0.5),
            Scenario::Step if s < 2.0 => Command::Duty(1.0, 1.0),
            Scenario::MotorStep if s < MOTOR_STEPS.len() as f64 => {
                let u = MOTOR_STEPS[s as usize];
                Command::Duty(u, u)
            }
            Scenario::SquareCw => self.square(pose, -1.0),
            Scenario::SquareCcw => self.square(pose, 1.0),
            _ => Command::STOP,
        }
    }

    /// Whether it closes the loop on the true pose.
    pub fn closed_loop(&self) -> bool {
        (!self.open_loop && self.scenario.reference(0.0).is_some())
            || matches!(self.scenario, Scenario::SquareCw | Scenario::SquareCcw)
    }

    /// Whether a square has been completed.
    pub fn done(&self) -> bool {
        self.leg == Leg::Done
    }

    /// `turn` +1 turns left at the corners, −1 right.
    fn square(&mut self, pose: &Pose2, turn: f64) -> Command {
        let side_heading = |k: usize| turn * FRAC_PI_2 * k as f64;
        let corner = |k: usize| -> (f64, f64) {
            let pts = [(1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)];
            let (x, y) = pts[k];
            (SQUARE_SIDE * x, SQUARE_SIDE * y * turn)
        };
        loop {
            match self.leg {
                Leg::Done => return Command::STOP,
                Leg::Drive(k) => {
                    let (cx, cy) = corner(k);
                    let h = side_heading(k);
                    // Distance left along the side, and the bearing to the corner.
                    let along = (cx - pose.x) * h.cos() + (cy - pose.y) * h.sin();
                    if along <= 0.002 {
                        self.leg = if k == 3 { Leg::Done } else { Leg::Turn(k) };
                        continue;
                    }
                    let bearing = (cy - pose.y).atan2(cx - pose.x);
                    let e = wrap_angle(bearing - pose.theta);
                    let v = SPEED * (along / 0.15).clamp(0.1, 1.0) * e.cos().max(0.0);
                    let w = (3.0 * e).clamp(-2.0, 2.0);
                    return Command::Twist(Twist2::new(v, w));
                }
                Leg::Turn(k) => {
                    let e = wrap_angle(side_heading(k + 1) - pose.theta);
                    if e.abs() < 0.002 {
                        self.leg = Leg::Drive(k + 1);
                        continue;
                    }
                    let w = (3.0 * e).clamp(-1.0, 1.0);
                    let w = if w.abs() < 0.2 { 0.2 * w.signum() } else { w };
                    return Command::Twist(Twist2::new(0.0, w));
                }
            }
        }
    }
}

/// Kanayama's tracking law with integral action along the path: the twist
/// that brings `pose` onto the path point `goal` moving at `feed`. With the
/// error (e_x, e_y, e_θ) in the robot's frame and the along-path error's
/// integral I_x (which takes up what the model's actual speed lacks of the
/// commanded, so the robot is not left behind), v = v_r cos e_θ + k_x e_x +
/// k_i I_x and ω = ω_r + v_r (k_y e_y + k_θ sin e_θ); at rest on the path
/// (a turn in place, the final hold) v = k_x e_x and ω = ω_r + 3 e_θ.
fn track(pose: &Pose2, goal: &Pose2, feed: Twist2, integral: &mut f64, dt: f64) -> Twist2 {
    let (kx, ky, kt) = GAINS;
    let ki = 1.5;
    let Pose2 {
        x: ex,
        y: ey,
        theta: et,
    } = pose.relative(goal);
    let (v, w) = if feed.v != 0.0 {
        // (Bounded, so that a robot held back cannot wind it up.)
        *integral = (*integral + ex * dt).clamp(-0.05, 0.05);
        // Neither wheel is driven backwards along a forward path: a
        // single-channel encoder would count a wheel that coasts on
        // against its command the wrong way (|ω| ≤ 2v/b for b up to
        // 0.1 m).
        let v = (feed.v * et.cos() + kx * ex + ki * *integral).max(0.0);
        let w = feed.omega + feed.v * (ky * ey + kt * et.sin());
        (v, w.clamp(-20.0 * v, 20.0 * v))
    } else if feed.omega != 0.0 {
        // A turn in place (gentler than on the path: a delayed model, the
        // DB18's 0.15 s, rings at k_θ).
        (kx * ex, feed.omega + 3.0 * et)
    } else if ex.hypot(ey) < 0.03 {
        // The hold at the end, on the end point (after a spin): the heading
        // in place.
        (0.0, 3.0 * et)
    } else {
        // The hold at the end, short of it: onto the last pose without
        // reversing a wheel that may still coast on (a single-channel
        // encoder would count it the wrong way): forwards only, turning as
        // the wheels allow. A robot that overshot stays where it stopped.
        let v = (kx * ex).max(0.0);
        (v, (3.0 * et).clamp(-20.0 * v, 20.0 * v))
    };
    Twist2::new(v.clamp(-0.5, 0.5), w.clamp(-6.0, 6.0))
}
