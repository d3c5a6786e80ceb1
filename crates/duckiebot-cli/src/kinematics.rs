//! `duckiebot kinematics forward|inverse`.

use crate::{CliError, finite, outln};
use clap::Subcommand;
use duckiebot::{DutyCycles, Icc, RobotParams, Twist2, WheelSpeeds, forward, icc};
use serde_json::json;

#[derive(Subcommand)]
pub enum Direction {
    /// Twist (v, ω) -> duty cycles and wheel speeds, as the kinematics node does.
    Inverse {
        /// Forward speed, m/s.
        #[arg(long, allow_negative_numbers = true)]
        v: f64,
        /// Yaw rate, rad/s (counter-clockwise positive).
        #[arg(long, allow_negative_numbers = true)]
        omega: f64,
    },
    /// Duty cycles (or wheel speeds) -> twist and ICC.
    Forward {
        /// Left duty cycle in [-1, 1] (rad/s with --wheel-speed).
        #[arg(long, allow_negative_numbers = true)]
        left: f64,
        /// Right duty cycle in [-1, 1] (rad/s with --wheel-speed).
        #[arg(long, allow_negative_numbers = true)]
        right: f64,
        /// Read --left and --right as wheel speeds in rad/s.
        #[arg(long)]
        wheel_speed: bool,
    },
}

pub fn run(p: &RobotParams, direction: &Direction, json: bool) -> Result<(), CliError> {
    let map = &p.kinematics;
    let (requested, duty, saturated) = match *direction {
        Direction::Inverse { v, omega } => {
            let cmd = map.duty_from_twist(Twist2::new(finite("v", v)?, finite("omega", omega)?));
            // A wheel asked to turn slower than the motors' offset cannot:
            // its duty is 0 and it stops (MODEL.md §8.3).
            for (wheel, speed, u) in [
                ("left", cmd.wheel_speeds.left, cmd.duty.left),
                ("right", cmd.wheel_speeds.right, cmd.duty.right),
            ] {
                if speed != 0.0 && u == 0.0 {
                    crate::console::warnings(vec![format!(
                        "the {wheel} wheel cannot turn as slowly as {speed:.3} rad/s (the motors' offset is {} rad/s): its duty is 0 and it stops",
                        map.offset
                    )])?;
                }
            }
            (Some(Twist2::new(v, omega)), cmd.duty, cmd.saturated)
        }
        Direction::Forward {
            left,
            right,
            wheel_speed,
        } => {
            let (left, right) = (finite("left", left)?, finite("right", right)?);
            let unclamped = if wheel_speed {
                map.duty_from_wheel_speeds(WheelSpeeds::new(left, right))
            } else {
                DutyCycles { left, right }
            };
            let duty = unclamped.clamped(map.limit);
            (None, duty, duty != unclamped)
        }
    };
    // The twist the node means by these duty cycles: its own wheels and
    // baseline (the robot's own, once calibrated: MODEL.md §8).
    let node = RobotParams {
        wheel_radius_left: map.radius,
        wheel_radius_right: map.radius,
        half_axle: 0.5 * map.baseline,
        ..p.clone()
    };
    let wheels = map.wheel_speeds_from_duty(duty);
    let twist = forward(&node, wheels);
    let centre = icc(&node, wheels);
    let d = centre.distance(node.half_axle);
    if json {
        let mut obj = json!({
            "v": twist.v,
            "omega": twist.omega,
            "duty_left": duty.left,
            "duty_right": duty.right,
            "wheel_speed_left": wheels.left,
            "wheel_speed_right": wheels.right,
            "saturated": saturated,
            "icc": { "kind": centre.kind(), "d": d },
        });
        if let Some(r) = requested {
            obj["v_requested"] = json!(r.v);
            obj["omega_requested"] = json!(r.omega);
        }
        crate::console::json_out(obj)?;
    } else {
        if let Some(r) = requested {
            outln!(
                "requested     v = {} m/s, omega = {} rad/s",
                duckiebot::Shown(r.v),
                duckiebot::Shown(r.omega)
            )?;
        }
        outln!(
            "duty cycles   left = {:.5}, right = {:.5}{}",
            duty.left,
            duty.right,
            if saturated { "  (clamped)" } else { "" }
        )?;
        outln!(
            "wheel speeds  left = {:.4} rad/s, right = {:.4} rad/s",
            wheels.left,
            wheels.right
        )?;
        outln!(
            "twist         v = {:.6} m/s, omega = {:.6} rad/s",
            twist.v,
            twist.omega
        )?;
        outln!("ICC           {}", describe(&centre, d))?;
    }
    Ok(())
}

fn describe(c: &Icc, d: Option<f64>) -> String {
    match c {
        Icc::AtRest => "none: at rest".into(),
        Icc::Straight => "none: straight line".into(),
        Icc::SpinAboutAxle => "spin in place about the axle midpoint (d = 0)".into(),
        Icc::PivotLeftWheel => format!(
            "pivot on the left wheel (d = {:+.4} m)",
            d.unwrap_or_default()
        ),
        Icc::PivotRightWheel => format!(
            "pivot on the right wheel (d = {:+.4} m)",
            d.unwrap_or_default()
        ),
        Icc::Radius { d } => format!(
            "{:.4} m to the {} (radius of the path of A)",
            d.abs(),
            if *d > 0.0 { "left" } else { "right" }
        ),
    }
}
