//! `duckiebot simulate`: a model driven by a scenario or a commands file;
//! writes the truth, the encoder events and a picture.
//!
//! Before anything runs, the run is sized: steps, encoder messages, truth
//! rows and bytes of output, each against a limit the user can lift
//! (`--max-steps`, `--max-output`), and the step against the model's
//! shortest time constant.

mod args;

use crate::plot::{Series, time_plot, trajectories};
use crate::units::Fixed;
use crate::{CliError, errln};
use anyhow::anyhow;
pub(crate) use args::parse_pair;
use args::{PICTURES, Setup, bad, io_failure};
pub use args::{SimulateArgs, TrueGeometry};
use duckiebot::{Command, EncoderBank, Opt, Schedule, Simulator, TruthSample};
use duckiebot_io::logfile::read_schedule;
use duckiebot_io::simout::{RecordError, SimOutputs, record};
use duckiebot_io::simout::{SimFormat, estimated_bytes};
use duckiebot_io::{Stamp, write_file};
use std::ops::ControlFlow;

pub fn run_simulate(args: &SimulateArgs) -> Result<(), CliError> {
    let Setup {
        params,
        options,
        log,
    } = args.setup()?;
    let (schedule, origin) = match &args.commands {
        Some(path) => {
            let s = read_schedule(
                path,
                &args.topics.selection(),
                args.input,
                args.topics.time_unit,
            )?;
            crate::console::warnings(s.warnings)?;
            (Some(Schedule::new(s.rows)), s.origin)
        }
        None => (None, Stamp::default()),
    };
    if args.scenario == Some(duckiebot::Scenario::MotorStep)
        && args.model == duckiebot::ModelKind::Kinematic
    {
        return Err(bad(
            "the kinematic model has no motor dynamics to identify (its wheels take each speed at once): use --model dc-motor or dynamic for a motor step test".into(),
        ));
    }
    if args.open_loop && args.scenario.is_none() {
        return Err(bad(
            "--open-loop is for --scenario: commands from a file are sent as they are".into(),
        ));
    }
    let span = match (&schedule, args.scenario) {
        (Some(s), _) => s.last_time(),
        (None, Some(s)) => s.duration(),
        // clap's "drive" group requires one of the two.
        (None, None) => return Err(bad("give --scenario NAME or --commands FILE".into())),
    };
    let plan = options.plan(&params, span)?;
    plan.check_size(
        estimated_bytes(&plan.rows, args.format()),
        args.max_output,
        Opt::MaxOutput,
    )?;
    let (duration, dt, steps) = (plan.duration, options.dt, plan.steps);
    let mut sim = Simulator::new(
        &params,
        args.model,
        plan.integrator,
        options.flaws,
        args.seed,
    )
    .map_err(CliError::input)?;
    let mut bank = EncoderBank::new(&params, &log, options.flaws.missed_pulse);
    let format = args.format();
    // Duckietown's wheel commands are duty cycles: a run driven by
    // voltages writes none into a bag.
    let duty = args.commands.is_none() || args.input != duckiebot_io::CommandInput::Voltage;
    let names = args.robot.names()?;
    let mut outputs = if format == SimFormat::Mcap {
        SimOutputs::mcap(&args.out, &names, params.ticks_per_revolution)?
    } else if format == SimFormat::Bag {
        SimOutputs::bag(
            &args.out,
            &names,
            params.ticks_per_revolution,
            duty,
            args.max_output,
        )?
    } else {
        // A motor step test also writes what `calibrate motor` reads.
        let motor = (args.scenario == Some(duckiebot::Scenario::MotorStep)).then_some(matches!(
            args.model,
            duckiebot::ModelKind::DcMotor | duckiebot::ModelKind::Dynamic
        ));
        SimOutputs::csv(&args.out, motor, &PICTURES.map(|p| p.1))?
    };
    let what = args.scenario.map_or_else(
        || {
            args.commands
                .as_ref()
                .map_or(String::new(), |p| p.display().to_string())
        },
        |s| s.to_string(),
    );
    let bar = crate::progress::steps(steps, format!("{} {}", args.model, what));
    // A scenario ends when its motion does; --duration repeats it instead.
    let mut driver = args
        .scenario
        .map(|s| s.driver_on(args.model, &params, args.open_loop, args.duration));
    let steering = driver
        .as_ref()
        .map(|d| match (d.closed_loop(), args.open_loop) {
            (true, false) => {
                "; steered on the true pose along its path (--open-loop: the raw commands)"
            }
            (true, true) => {
                "; the squares steer by their corners on the true pose, --open-loop or not"
            }
            (false, _) => "; open loop: its commands, whatever the robot did",
        });
    let mut schedule = schedule;
    let commands = |t: f64, truth: &TruthSample| -> ControlFlow<(), Option<Command>> {
        match (driver.as_mut(), schedule.as_mut()) {
            (Some(d), _) => d.step(t, &truth.pose),
            (None, Some(s)) => ControlFlow::Continue(s.at(t)),
            (None, None) => ControlFlow::Continue(None),
        }
    };
    let result = record(
        &mut sim,
        &mut bank,
        duration,
        dt,
        commands,
        &mut outputs,
        &mut duckiebot::GyroSim::new(&params.imu, 0.0, args.seed),
        &args.believed()?,
        origin,
        args.truth_rate,
        |n| bar.set_position(n),
    );
    bar.finish_and_clear();
    if driver.as_ref().is_some_and(|d| {
        matches!(
            args.scenario,
            Some(duckiebot::Scenario::SquareCw | duckiebot::Scenario::SquareCcw)
        ) && !d.done()
    }) {
        crate::console::warnings(vec![format!(
            "the square was not finished in {duration} s: give a longer --duration"
        )])?;
    }
    let rec = match result {
        Ok(rec) => rec,
        Err(RecordError::Write(e)) => return Err(io_failure(&args.out, e)),
        // A run that diverges does so because of what it was given: a
        // step too long for the model's time constants, or its physics.
        Err(RecordError::Sim(e)) => {
            return Err(CliError::explained(&plan.diverged(
                &options,
                &params,
                sim.time(),
                &e,
            )));
        }
    };
    let plotting = |e: String| CliError::failure(anyhow!("plotting: {e}"));
    let odometry: Vec<(f64, f64)> = rec.odometry.iter().map(|p| (p.1, p.2)).collect();
    let svg = trajectories(
        &format!("{what}: {} model, {}", args.model, params.name),
        &[
            Series::truth("truth", rec.path),
            Series::nth(0, "odometry of its encoders", odometry),
        ],
    )
    .map_err(plotting)?;
    let speeds = time_plot(
        "the truth's speed and yaw rate",
        "v (m/s), ω (rad/s)",
        &[
            Series::nth(
                0,
                "v (m/s)",
                rec.motion.iter().map(|m| (m.0, m.1)).collect(),
            ),
            Series::nth(
                1,
                "ω (rad/s)",
                rec.motion.iter().map(|m| (m.0, m.2)).collect(),
            ),
        ],
        None,
        false,
    )
    .map_err(plotting)?;
    let heading = time_plot(
        "the truth's heading",
        "θ (rad)",
        &[Series::nth(
            0,
            "θ",
            rec.motion.iter().map(|m| (m.0, m.3)).collect(),
        )],
        None,
        false,
    )
    .map_err(plotting)?;
    let svgs = [svg, speeds, heading];
    // Beside an MCAP file, each picture on its own; in a folder, with the
    // rest of the set.
    let svg_path = if format != SimFormat::Csv {
        outputs.commit(&[])?;
        for ((ext, _), svg) in PICTURES.iter().zip(&svgs) {
            write_file(&args.out.with_extension(ext), svg.as_bytes())?;
        }
        args.out.with_extension(PICTURES[0].0)
    } else {
        let more: Vec<(&str, &[u8])> = PICTURES
            .iter()
            .zip(&svgs)
            .map(|((_, name), svg)| (*name, svg.as_bytes()))
            .collect();
        outputs.commit(&more)?;
        args.out.join(PICTURES[0].1)
    };
    let q = rec.end.pose;
    if args.json {
        let mut files: Vec<String> = args
            .outputs()?
            .iter()
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .collect();
        files.sort();
        let mut v = serde_json::to_value(plan.summary(
            &options,
            q,
            rec.distance,
            rec.end.t,
            driver.as_ref().map(|d| d.laps()),
        ))
        .expect("a summary serializes");
        v["files"] = serde_json::json!(files);
        crate::console::json_out(v)?;
    }
    let laps = driver
        .as_ref()
        .map(|d| format!("; {}", d.said(rec.end.t, &crate::Flags)));
    errln!(
        "{} model, {}, {} steps of {} s: final pose x = {} m, y = {} m, theta = {} rad; distance {:.3} m{}{}",
        args.model,
        plan.integrator.name(),
        (rec.end.t / dt).round() as u64,
        dt,
        Fixed(q.x, 4),
        Fixed(q.y, 4),
        Fixed(q.theta, 4),
        rec.distance,
        steering.unwrap_or(""),
        laps.unwrap_or_default()
    )?;
    if format == SimFormat::Mcap {
        errln!(
            "wrote {} (truth as foxglove.PoseInFrame on {}, the encoder ticks on {} and {}, the IMU on {}) and {}",
            args.out.display(),
            names.truth(),
            names.ticks(duckiebot::Wheel::Left),
            names.ticks(duckiebot::Wheel::Right),
            names.imu(),
            svg_path.display()
        )
    } else if format == SimFormat::Bag {
        errln!(
            "wrote {} (a robot's ROS 1 bag: the encoder ticks on {} and {}, the IMU on {}, {}the truth as geometry_msgs/PoseStamped on {}; `rosbag play` feeds duckiebot-node with it) and {}",
            args.out.display(),
            names.ticks(duckiebot::Wheel::Left),
            names.ticks(duckiebot::Wheel::Right),
            names.imu(),
            if duty {
                format!("the wheel commands on {}, ", names.wheels_cmd())
            } else {
                String::new()
            },
            names.truth(),
            svg_path.display()
        )
    } else {
        let motor = if args.scenario == Some(duckiebot::Scenario::MotorStep) {
            format!(
                ",motor.csv}}; try: duckiebot calibrate motor --log {}/motor.csv",
                args.out.display()
            )
        } else {
            "}".into()
        };
        errln!(
            "wrote {}/{{truth.csv,encoders.csv,imu.csv,trajectory.svg,speed.svg,heading.svg{motor}",
            args.out.display()
        )
    }
}
