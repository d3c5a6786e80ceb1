//! Built-in manoeuvres for the simulator.

use super::model::Command;
use crate::pose::{Pose2, Twist2, wrap_angle};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// A built-in manoeuvre. Each starts and ends with half a second at rest.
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
}

/// Every [`Scenario`].
pub const SCENARIOS: [Scenario; 7] = [
    Scenario::Straight,
    Scenario::Spin,
    Scenario::Circle,
    Scenario::SquareCw,
    Scenario::SquareCcw,
    Scenario::FigureEight,
    Scenario::Step,
];

/// Forward speed of the scenarios, m/s.
const SPEED: f64 = 0.3;
/// Side of the UMBmark square, m.
pub const SQUARE_SIDE: f64 = 4.0;
const REST: f64 = 0.5;

crate::choice!(Scenario, "scenario", SCENARIOS, [
    Straight => "straight",
    Spin => "spin",
    Circle => "circle",
    SquareCw => "square-cw",
    SquareCcw => "square-ccw",
    FigureEight => "figure-eight",
    Step => "step",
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
            // Four sides, four turns, and time for the controller to settle.
            Scenario::SquareCw | Scenario::SquareCcw => {
                4.0 * SQUARE_SIDE / SPEED + 4.0 * FRAC_PI_2 / 1.0 + 8.0
            }
        } + REST
    }

    /// A driver for this manoeuvre.
    pub fn driver(self) -> ScenarioDriver {
        ScenarioDriver {
            scenario: self,
            leg: Leg::Drive(0),
        }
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
        match self.scenario {
            Scenario::Straight if s < 5.0 => twist(SPEED, 0.0),
            Scenario::Spin if s < PI => twist(0.0, 2.0),
            Scenario::Circle if s < lap => twist(SPEED, SPEED / 0.5),
            Scenario::FigureEight if s < lap => twist(SPEED, SPEED / 0.5),
            Scenario::FigureEight if s < 2.0 * lap => twist(SPEED, -SPEED / 0.5),
            Scenario::Step if s < 2.0 => Command::Duty(1.0, 1.0),
            Scenario::SquareCw => self.square(pose, -1.0),
            Scenario::SquareCcw => self.square(pose, 1.0),
            _ => Command::STOP,
        }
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
