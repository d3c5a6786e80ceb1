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

/// The paths' speed-up from rest and slow-down to rest, s: the twist along
/// the path grows and falls linearly over them (the path's shape is kept:
/// v and ω scale together), so that a robot with a motor's lag follows it
/// into its end instead of coasting past (MODEL.md §8.5).
const RAMP_UP: f64 = 0.5;
/// See [`RAMP_UP`].
const RAMP_DOWN: f64 = 1.0;

impl Scenario {
    /// The path's segments (duration at full speed s, v m/s, ω rad/s), or
    /// none for the squares and the steps.
    fn segments(self) -> &'static [(f64, f64, f64)] {
        const LAP: f64 = TAU * 0.5 / SPEED;
        match self {
            Scenario::Straight => &[(5.0, SPEED, 0.0)],
            Scenario::Spin => &[(PI, 0.0, 2.0)],
            Scenario::Circle => &[(LAP, SPEED, SPEED / 0.5)],
            Scenario::FigureEight => &[(LAP, SPEED, SPEED / 0.5), (LAP, SPEED, -SPEED / 0.5)],
            _ => &[],
        }
    }

    /// How long the path takes from its first motion to its last, s
    /// (its segments at full speed, and the ramps' half).
    fn path_time(self) -> f64 {
        let full: f64 = self.segments().iter().map(|s| s.0).sum();
        full + 0.5 * (RAMP_UP + RAMP_DOWN)
    }

    /// Where along the path's segments (s at full speed) the robot is `s`
    /// seconds after its start, and the speed factor there (0 to 1).
    fn progress(self, s: f64) -> (f64, f64) {
        let full: f64 = self.segments().iter().map(|s| s.0).sum();
        let end = self.path_time();
        if s <= 0.0 {
            (0.0, 0.0)
        } else if s < RAMP_UP {
            (s * s / (2.0 * RAMP_UP), s / RAMP_UP)
        } else if s < end - RAMP_DOWN {
            (s - 0.5 * RAMP_UP, 1.0)
        } else if s < end {
            let left = end - s;
            (full - left * left / (2.0 * RAMP_DOWN), left / RAMP_DOWN)
        } else {
            (full, 0.0)
        }
    }

    /// How long the manoeuvre takes, rest included, s.
    pub fn duration(self) -> f64 {
        REST + match self {
            Scenario::Straight | Scenario::Spin | Scenario::Circle | Scenario::FigureEight => {
                self.path_time()
            }
            Scenario::Step => 2.0,
            Scenario::MotorStep => MOTOR_STEPS.len() as f64,
            // Four sides, four turns and time for the controller to settle,
            // half as long again for the models that drive slower than
            // commanded (the identified model reaches 70 % of it).
            Scenario::SquareCw | Scenario::SquareCcw => {
                Self::square_time(SQUARE_SIDE) - REST - SETTLE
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
            last_pose: None,
            lead: 0.0,
            lap_start: 0.0,
            origin: Pose2::default(),
            laps: 1,
            repeat: false,
            done_at: None,
            side: SQUARE_SIDE,
        }
    }

    /// How long a square of `side` m may take at most, rest and settle
    /// included, s: its sides at the scenarios' speed and its turns, half
    /// as long again for the models that drive slower than commanded.
    pub fn square_time(side: f64) -> f64 {
        REST + 1.5 * (4.0 * side / SPEED + 4.0 * FRAC_PI_2 / 1.0 + 8.0) + SETTLE
    }

    /// A driver for a robot that follows its commands `lag` seconds late
    /// ([`super::ModelKind::actuation_lag`]): the twist it feeds forward is
    /// the path's that far ahead, so the robot ends on the path's end
    /// rather than coasting past it.
    pub fn driver_for(self, lag: f64) -> ScenarioDriver {
        ScenarioDriver {
            lead: if lag.is_finite() {
                lag.clamp(0.0, 2.0)
            } else {
                0.0
            },
            ..self.driver()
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

    /// The driver a run of `kind` on `params` takes: led by the model's
    /// lag ([`Scenario::driver_for`]), closing the loop unless `open_loop`;
    /// a run given its own `duration` repeats the manoeuvre over it
    /// (each lap from where the last ended), one without ends with its
    /// motion ([`ScenarioDriver::over`]).
    pub fn driver_on(
        self,
        kind: super::ModelKind,
        params: &crate::RobotParams,
        open_loop: bool,
        duration: Option<f64>,
    ) -> ScenarioDriver {
        ScenarioDriver {
            open_loop,
            repeat: duration.is_some(),
            ..self.driver_for(kind.actuation_lag(params))
        }
    }

    /// Its path: the pose and twist at `s` seconds after the start (the
    /// first rest), held at the end; `None` for the squares (driven corner
    /// to corner) and the steps (duty commands). The twist rises from rest
    /// and falls back to it over the ramps.
    pub fn reference(self, s: f64) -> Option<(Pose2, Twist2)> {
        let segments = self.segments();
        if segments.is_empty() {
            return None;
        }
        let (mut t, factor) = self.progress(s);
        let mut pose = Pose2::default();
        for &(length, v, w) in segments {
            let d = t.min(length);
            pose = PoseStep::Exact.apply(pose, v * d, w * d);
            if t < length {
                return Some((pose, Twist2::new(factor * v, factor * w)));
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
    /// The pose at the last command (to tell a robot at rest).
    last_pose: Option<Pose2>,
    /// How far ahead along the path the twist fed forward is taken, s.
    lead: f64,
    /// The lap under way: when it began (s) and the pose it began from
    /// (the frame its path and corners are drawn in), and how many began.
    lap_start: f64,
    origin: Pose2,
    laps: u32,
    /// Whether a lap that is over begins again (`--duration` beyond one).
    repeat: bool,
    /// When a square was completed, s (its lap's settle runs from there).
    done_at: Option<f64>,
    /// A square's side, m.
    side: f64,
}

impl ScenarioDriver {
    /// What a run of this driver that ended at `ended_at` s did, in words:
    /// "the circle's motion ended at 13.2 s, …", or "3 whole laps of the
    /// circle and part of another in 40.0 s, each from where the last
    /// ended" (a repeating driver's last lap is the one the run's duration
    /// cut).
    /// The run's duration option is spelled by `naming`.
    pub fn said(&self, ended_at: f64, naming: &dyn crate::Naming) -> String {
        let name = self.scenario;
        let duration = naming.name(crate::Opt::Duration);
        match (self.repeat, self.laps) {
            (false, _) => format!(
                "the {name}'s motion ended at {ended_at:.1} s, the settle after it included ({duration} repeats it)"
            ),
            (true, 1) => format!(
                "part of one lap of the {name} in {ended_at:.1} s ({duration} ends it first)"
            ),
            (true, n) => format!(
                "{} whole lap{} of the {name} and part of another in {ended_at:.1} s, each from where the last ended",
                n - 1,
                if n == 2 { "" } else { "s" }
            ),
        }
    }

    /// This driver with squares of `side` m (UMBmark's is 4 m; two
    /// Duckietown tiles, 1.17 m).
    pub fn with_side(self, side: f64) -> Self {
        Self { side, ..self }
    }

    /// How many laps of the manoeuvre have begun (1 at the start).
    pub fn laps(&self) -> u32 {
        self.laps
    }

    /// Whether the manoeuvre is over at `t`: its motion and the settle
    /// after it done (a square once completed, the rest at their planned
    /// end). A repeating driver is never over: it begins a new lap, from
    /// `pose`, instead.
    pub fn over(&mut self, t: f64, pose: &Pose2) -> bool {
        let local = t - self.lap_start;
        let end = match self.scenario {
            Scenario::SquareCw | Scenario::SquareCcw => match self.done_at {
                Some(done) => done - self.lap_start + SETTLE,
                None => return false,
            },
            s => s.duration(),
        };
        if local + 1e-9 < end {
            return false;
        }
        if !self.repeat {
            return true;
        }
        // A new lap, from here: the settings kept, the progress reset.
        *self = Self {
            lap_start: t,
            origin: *pose,
            laps: self.laps + 1,
            ..Self {
                open_loop: self.open_loop,
                lead: self.lead,
                repeat: self.repeat,
                side: self.side,
                ..self.scenario.driver()
            }
        };
        false
    }

    /// What a run asks before each step ([`super::run`]): the command at
    /// `t`, or the end of the run once the manoeuvre is over.
    pub fn step(&mut self, t: f64, pose: &Pose2) -> std::ops::ControlFlow<(), Option<Command>> {
        if self.over(t, pose) {
            std::ops::ControlFlow::Break(())
        } else {
            std::ops::ControlFlow::Continue(Some(self.command(t, pose)))
        }
    }

    /// The command at time `t` (s) with the robot at `pose`; a lap after
    /// the first is drawn from the pose it began at.
    pub fn command(&mut self, t: f64, pose: &Pose2) -> Command {
        let pose = &self.origin.relative(pose);
        let t = t - self.lap_start;
        let c = self.lap_command(t, pose);
        if self.done_at.is_none() && self.leg == Leg::Done {
            self.done_at = Some(t + self.lap_start);
        }
        c
    }

    fn lap_command(&mut self, t: f64, pose: &Pose2) -> Command {
        let s = t - REST;
        if s < 0.0 {
            return Command::STOP;
        }
        let dt = (t - self.last.replace(t).unwrap_or(t)).max(0.0);
        // The twist fed forward is the path's the robot's lag ahead: a
        // robot that follows its command that late then moves as the path
        // does.
        let ahead = self.scenario.reference(s + self.lead).map(|r| r.1);
        if !self.open_loop
            && let (Some((goal, _)), Some(feed)) = (self.scenario.reference(s), ahead)
        {
            // (A spin turns in place all along: so may its hold.)
            let stopped = self.stopped(pose, dt) || self.scenario == Scenario::Spin;
            return Command::Twist(track(pose, &goal, feed, &mut self.integral, dt, stopped));
        }
        // Open loop: the path's own twist, as fed forward.
        if let Some(feed) = ahead {
            return Command::Twist(feed);
        }
        match self.scenario {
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

    /// Whether the robot has come to rest since the last command (under
    /// 5 mm/s and 0.05 rad/s).
    fn stopped(&mut self, pose: &Pose2, dt: f64) -> bool {
        let before = self.last_pose.replace(*pose);
        before.is_some_and(|b| {
            dt > 0.0
                && b.distance(pose) < 0.005 * dt
                && wrap_angle(pose.theta - b.theta).abs() < 0.05 * dt
        })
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
            (self.side * x, self.side * y * turn)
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
fn track(
    pose: &Pose2,
    goal: &Pose2,
    feed: Twist2,
    integral: &mut f64,
    dt: f64,
    stopped: bool,
) -> Twist2 {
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
    } else if stopped {
        // The hold at the end, the robot at rest: onto the last pose
        // forwards only, the heading in place (no wheel rolls on that a
        // command against it would count the wrong way).
        ((kx * ex).max(0.0), 3.0 * et)
    } else {
        // The hold at the end while the robot still rolls: onto the last
        // pose forwards only, turning as the wheels allow without driving
        // either against its roll (a single-channel encoder would count it
        // the wrong way).
        let v = (kx * ex).max(0.0);
        (v, (3.0 * et).clamp(-20.0 * v, 20.0 * v))
    };
    Twist2::new(v.clamp(-0.5, 0.5), w.clamp(-6.0, 6.0))
}
