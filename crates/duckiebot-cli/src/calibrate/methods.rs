//! Running each calibration method on its inputs: the logs read (encoder
//! angles, IMU samples, truth, return errors, motor steps) and fitted.

use super::args::{CalibrateArgs, Method};
use crate::CliError;
use duckiebot::RobotParams;
use duckiebot::calibration::{Calibration, gain_trim, least_squares, two_step, umbmark};
use duckiebot_io::logfile::{open_encoders, read_truth};
use duckiebot_io::{Stamp, read_return_errors, read_wheel_angles};
use std::path::{Path, PathBuf};

/// An encoder log (CSV, bag, MCAP, or two one-wheel files) as wheel
/// angles, in seconds from its first stamp (returned too).
fn angles(
    paths: &[PathBuf],
    args: &CalibrateArgs,
    p: &RobotParams,
    (truth, imu): (Option<&Path>, Option<&Path>),
) -> Result<(duckiebot::calibration::WheelAngles, Stamp), CliError> {
    let sel = args.topics.for_log(&paths[0], truth, imu);
    let (mut log, warnings) =
        open_encoders(paths, &sel, args.topics.time_unit, p.ticks_per_revolution)?;
    crate::console::warnings(warnings)?;
    Ok(read_wheel_angles(&mut log, p)?)
}

/// An IMU log's samples, in seconds from `origin` (the encoder log's
/// first stamp), its warnings said.
fn imu_samples(
    path: &Path,
    args: &CalibrateArgs,
    origin: Stamp,
) -> Result<Vec<duckiebot::ImuSample>, CliError> {
    let (samples, warnings) = duckiebot_io::logfile::imu_samples(
        path,
        &args.topics.selection(),
        args.topics.time_unit,
        origin,
    )?;
    crate::console::warnings(warnings)?;
    Ok(samples)
}

/// Runs the method `args` names on its inputs.
pub(super) fn run_method(
    args: &CalibrateArgs,
    robot: &RobotParams,
) -> Result<Calibration, CliError> {
    let robot = robot.clone();
    let failed = CliError::from;
    let c = match &args.method {
        Method::LeastSquares {
            encoders,
            truth,
            time_offset,
            estimate_offset: _,
            max_offset,
            marker,
            travel,
            turn,
            max_window,
        } => {
            let opt = least_squares::Options {
                offset: *time_offset,
                max_offset: *max_offset,
                marker: match marker.as_deref() {
                    None => None,
                    Some([x, y]) => Some((*x, *y)),
                    Some(other) => {
                        return Err(CliError::input(anyhow::anyhow!(
                            "--marker takes two numbers, forward and left of the axle midpoint in metres (e.g. 0.03,-0.01), got {}",
                            other.len()
                        )));
                    }
                },
                travel: *travel,
                turn: *turn,
                max_window: *max_window,
                ..least_squares::Options::default()
            };
            opt.validate()?;
            let (angles, origin) = angles(encoders, args, &robot, (Some(truth), None))?;
            let (truth, warnings) =
                read_truth(truth, &args.topics.selection(), args.topics.time_unit)?;
            crate::console::warnings(warnings)?;
            truth
                .least_squares(&robot, &angles, origin, &opt)
                .map_err(failed)?
        }
        Method::Umbmark { errors, side } => {
            let runs = read_return_errors(duckiebot_io::input::open(errors)?, errors)?;
            umbmark::calibrate(&robot, &runs, *side).map_err(failed)?
        }
        Method::TwoStep {
            straight,
            distance,
            drift,
            spin,
            angle,
        } => {
            let m = two_step::Measured {
                distance: *distance,
                drift: *drift,
                angle: *angle,
            };
            m.validate()?;
            two_step::calibrate(
                &robot,
                &angles(std::slice::from_ref(straight), args, &robot, (None, None))?.0,
                &angles(std::slice::from_ref(spin), args, &robot, (None, None))?.0,
                &m,
            )
            .map_err(failed)?
        }
        Method::Motor { log, voltage } => {
            let samples = duckiebot_io::read_motor_log(
                duckiebot_io::input::open(log)?,
                log,
                &robot,
                if *voltage {
                    duckiebot_io::MotorCommand::Voltage
                } else {
                    duckiebot_io::MotorCommand::Duty
                },
                args.topics.time_unit,
            )?;
            duckiebot::calibration::motor::calibrate(&robot, &samples, *voltage).map_err(failed)?
        }
        Method::Gyro {
            encoders,
            imu,
            baseline,
        } => {
            use duckiebot::calibration::gyro;
            if imu.is_none() && !duckiebot_io::log::is_log(&encoders[0]) {
                return Err(CliError::input(anyhow::anyhow!(
                    "{} is a CSV file, which holds no IMU: give the IMU log with --imu (or a bag or MCAP file with a sensor_msgs/Imu topic as --encoders)",
                    encoders[0].display()
                )));
            }
            let path = imu.as_deref().unwrap_or(encoders[0].as_path());
            let (angles, origin) = angles(encoders, args, &robot, (None, Some(path)))?;
            let samples = imu_samples(path, args, origin)?;
            let opt = gyro::Options {
                solve: if *baseline {
                    gyro::Solve::Baseline
                } else {
                    gyro::Solve::Scale
                },
                ..gyro::Options::default()
            };
            gyro::calibrate(&robot, &angles, &samples, &opt).map_err(failed)?
        }
        Method::GainTrim {
            speed,
            duration,
            x,
            y,
        } => {
            let run = gain_trim::Run {
                speed: *speed,
                duration: *duration,
                x: *x,
                y: *y,
            };
            gain_trim::calibrate(&robot, &run).map_err(failed)?
        }
    };
    Ok(c)
}
