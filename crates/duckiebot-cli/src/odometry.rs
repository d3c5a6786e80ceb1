//! `duckiebot odometry LOG`.

mod gyro;

use crate::units::Fixed;
use crate::{CliError, RobotArgs, errln};
use clap::Args;
use duckiebot::{Explain, Fusion, Pairing, PoseStep, WheelNoise};
use duckiebot_io::bagout::BagPoses;
use duckiebot_io::log::{Tick, is_log};
use duckiebot_io::logfile::{Encoders, open_encoders};
use duckiebot_io::mcapout::McapPoses;
use duckiebot_io::pipeline::PoseSink;
use duckiebot_io::poseout::PoseWriter;
use duckiebot_io::{
    EncoderCsv, EncoderSource, OdometryConfig, OdometrySummary, Output, OutputError, PipelineError,
    Truth, pose_header, run_odometry,
};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct OdometryArgs {
    /// Encoder log: a CSV file (`t,left,right` paired cumulative ticks, or
    /// `t,wheel,ticks` one row per encoder message), a ROS 1 bag or an MCAP
    /// file; or two one-wheel CSV files, left then right (`t,ticks`, or
    /// `rostopic echo -p` of each tick topic).
    #[arg(required = true, num_args = 1..=2, value_name = "LOG")]
    log: Vec<PathBuf>,
    #[command(flatten)]
    topics: crate::logs::TopicArgs,
    /// The pose step over each interval (MODEL.md §3).
    #[arg(long, default_value_t = duckiebot::options::defaults::METHOD, value_parser = crate::units::choice::<PoseStep>())]
    method: PoseStep,
    /// Output CSV `t,x,y,theta` (standard output when absent or `-`);
    /// `.mcap` writes poses (and a log's ticks) for Foxglove; `.bag` a ROS 1
    /// bag of nav_msgs/Odometry (pose, twist, covariance) on
    /// /<veh>/duckiebot_odometry/odom and the <veh>/odom → <veh>/footprint
    /// transform on /tf, as duckiebot-node publishes them.
    #[arg(long, value_name = "OUT.csv")]
    out: Option<PathBuf>,

    /// Ground truth (CSV `t,x,y[,theta]`, or a bag or MCAP file with a
    /// pose topic), for the final and RMS position error.
    #[arg(long, value_name = "TRUTH")]
    truth: Option<PathBuf>,
    #[command(flatten)]
    clock: TruthClockArgs,
    /// Wheel noise k_r,k_l (m): adds var_x,var_y,var_theta (MODEL.md §5).
    #[arg(long, value_name = "KR,KL")]
    covariance: Option<String>,
    /// For `t,wheel,ticks` logs: pair the wheels by interpolation (default)
    /// or by holding the other wheel's last count.
    #[arg(long, default_value_t = duckiebot::options::defaults::PAIRING, value_parser = crate::units::choice::<Pairing>())]
    pairing: Pairing,
    /// Longest silence of one wheel bridged by interpolation, s (at most 60).
    #[arg(long, default_value_t = duckiebot::options::defaults::MAX_GAP, allow_negative_numbers = true)]
    max_gap: f64,
    /// Gyro-aided odometry with this IMU log (MODEL.md §12): CSV
    /// `t,gyro_z` (rad/s, on the encoders' clock), or a bag or MCAP file
    /// with a sensor_msgs/Imu topic. Writes the gyro's bias and a `slip`
    /// column beside the covariance, and reports the slip.
    #[arg(long, value_name = "IMU")]
    imu: Option<PathBuf>,
    /// Gyro-aided odometry with the IMU topic of LOG itself (a bag or MCAP
    /// file).
    #[arg(long, conflicts_with = "imu")]
    gyro: bool,
    /// How gyro-aided odometry combines the gyro and the wheels: `ekf`, a
    /// Kalman filter with the gyro's bias in its state; or `gyrodometry`
    /// (Borenstein & Feng: the wheels' turn wherever it agrees with the
    /// gyro's). ekf (the default) is the better on the tests of MODEL.md
    /// §12.
    #[arg(long, value_name = "FUSION", value_parser = crate::units::choice::<Fusion>())]
    fusion: Option<Fusion>,
    /// Refuse a change of count that needs a faster wheel than this, rad/s
    /// (a counter reset, a corrupt message; a Duckiebot reaches about 19).
    #[arg(long, default_value_t = duckiebot::MAX_WHEEL_SPEED, allow_negative_numbers = true)]
    max_wheel_speed: f64,
    /// Also print the run's document (docs/RESULTS.md: `log`, `rows`,
    /// `t_first`, `t_last`, `duration`, `distance`, `final_pose`, `error`
    /// with --truth, `gyro` with an IMU) as one JSON object on standard
    /// output (the poses then need --out).
    #[arg(long)]
    json: bool,
    /// The largest `.bag` output: bytes, or with a unit (500MB, 4GiB; a
    /// bag holds about 900 bytes per estimate, 30 times a CSV row).
    #[arg(long, default_value_t = duckiebot::options::defaults::MAX_BAG_OUTPUT, value_parser = crate::units::parse_size, value_name = "BYTES")]
    max_output: u64,
    #[command(flatten)]
    robot: RobotArgs,
}

/// How a truth's clock is put on the encoders': the same flags, and the same
/// rule ([`duckiebot_io::ClockOffset`]), for every command that compares
/// with a truth.
#[derive(Args)]
pub struct TruthClockArgs {
    /// The truth's clock less the encoders', s, when known (0 compares the
    /// stamps as they are; by default it is estimated from the speeds).
    #[arg(
        long,
        requires = "truth",
        allow_negative_numbers = true,
        value_name = "S"
    )]
    pub time_offset: Option<f64>,
    /// How far to search for the clock offset, s.
    #[arg(
        long,
        default_value_t = duckiebot::options::defaults::MAX_OFFSET,
        allow_negative_numbers = true,
        value_name = "S"
    )]
    pub max_offset: f64,
}

impl TruthClockArgs {
    /// The flags' values, checked against the library's bounds.
    fn check(&self) -> Result<(), CliError> {
        use duckiebot::options::Opt;
        if let Some(o) = self.time_offset {
            Opt::TimeOffset.check(o)?;
        }
        Opt::MaxOffset.check(self.max_offset)?;
        Ok(())
    }
}

/// The truth's clock against the encoders' for `odometry --truth`, by the
/// library's rule ([`duckiebot_io::logfile::truth_clock_of_logs`]).
fn clock_offset(
    args: &OdometryArgs,
    truth: &Truth,
    sel: &duckiebot_io::log::Selection,
    unit: duckiebot_io::TimeUnit,
    params: &duckiebot::RobotParams,
) -> Result<duckiebot_io::ClockOffset, CliError> {
    let c = &args.clock;
    c.check()?;
    Ok(duckiebot_io::logfile::truth_clock_of_logs(
        &args.log,
        sel,
        unit,
        truth,
        params,
        c.time_offset,
        c.max_offset,
        &crate::error::Flags,
    )?)
}

/// The run's document as `--json` prints it (docs/RESULTS.md).
pub(crate) fn document(
    log: &Path,
    summary: &OdometrySummary,
    clock_offset: Option<&duckiebot_io::ClockOffset>,
    gyro: Option<duckiebot_io::pipeline::GyroDocument<'_>>,
) -> Result<(), CliError> {
    let doc = duckiebot_io::pipeline::OdometryDocument {
        log: log.display().to_string(),
        summary,
        clock_offset,
        gyro,
    };
    crate::console::json_out(serde_json::to_value(doc).expect("a summary serializes"))
}

impl OdometryArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.log.iter().map(PathBuf::as_path).collect();
        v.extend(self.truth.as_deref());
        v.extend(self.imu.as_deref());
        v.extend(self.robot.inputs());
        v
    }

    /// The files this writes.
    pub fn outputs(&self) -> Vec<PathBuf> {
        self.out.iter().cloned().collect()
    }

    /// The container `--out` names by its extension, if any.
    fn container(&self) -> Option<Container<'_>> {
        let path = self.out.as_deref()?;
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "mcap" => Some(Container::Mcap(path)),
            "bag" => Some(Container::Bag(path)),
            _ => None,
        }
    }
}

/// An output other than CSV.
#[derive(Clone, Copy)]
enum Container<'a> {
    /// Poses for Foxglove, with the log's ticks.
    Mcap(&'a Path),
    /// A ROS 1 bag: nav_msgs/Odometry and /tf.
    Bag(&'a Path),
}

pub fn run(args: &OdometryArgs) -> Result<(), CliError> {
    let params = args.robot.load()?;
    if args.json
        && args
            .out
            .as_deref()
            .is_none_or(duckiebot_io::output::is_stdout)
    {
        return Err(CliError::input(anyhow::anyhow!(
            "--json prints the summary on standard output: give --out for the poses"
        )));
    }
    let config = OdometryConfig {
        method: args.method,
        pairing: args.pairing,
        max_gap: args.max_gap,
        noise: args
            .covariance
            .as_deref()
            .map(WheelNoise::parse)
            .transpose()?,
        max_wheel_speed: args.max_wheel_speed,
        ..OdometryConfig::default_for(&params)
    };
    config.validate()?;
    let name = &args.log[0];
    let imu_path = args.imu.as_deref().or(args.gyro.then_some(name.as_path()));
    let (sel, unit) = (
        args.topics.for_log(name, args.truth.as_deref(), imu_path),
        args.topics.time_unit,
    );
    let truth = args.topics.truth(args.truth.as_deref())?;
    // The truth on the encoders' clock, by the rule every comparison keeps.
    let offset = match &truth {
        Some(t) => Some(clock_offset(args, t, &sel, unit, &params)?),
        None => None,
    };
    let truth = match (truth, &offset) {
        (Some(t), Some(o)) if o.value() != 0.0 => Some(t.shifted(o.value())),
        (t, _) => t,
    };
    let compared = truth.as_ref().zip(offset.as_ref());
    if let Some(imu) = imu_path {
        if args.gyro && !is_log(name) {
            return Err(CliError::input(anyhow::anyhow!(
                "--gyro reads the IMU topic of a bag or MCAP file, and {} is neither: give the IMU log with --imu",
                name.display()
            )));
        }
        return gyro::run(args, imu, &config, compared);
    }
    let unused: Vec<String> = [
        args.fusion.map(|_| "--fusion"),
        args.topics.imu_topic.as_ref().map(|_| "--imu-topic"),
    ]
    .into_iter()
    .flatten()
    .map(|flag| {
        format!("{flag} is for gyro-aided odometry: without --imu or --gyro it is not used")
    })
    .collect();
    crate::console::warnings(unused)?;
    let summary = match args.log.as_slice() {
        // One CSV file: streamed, with a progress bar on a terminal.
        [one] if !is_log(one) => {
            let file = duckiebot_io::input::open(one)?;
            let bar = crate::progress::bytes(
                file.metadata().map_or(0, |m| m.len()),
                one.display().to_string(),
            );
            let mut log = EncoderCsv::with_unit(bar.wrap_read(file), one, unit)?.whole_log()?;
            let summary = write_out(args, &mut log, &config, truth.as_ref())?;
            bar.finish_and_clear();
            summary
        }
        _ => {
            let (mut log, warnings) =
                open_encoders(&args.log, &sel, unit, config.params.ticks_per_revolution)?;
            crate::console::warnings(warnings)?;
            write_out(args, &mut log, &config, truth.as_ref())?
        }
    };
    report(name, &summary, compared)?;
    if args.json {
        document(name, &summary, offset.as_ref(), None)?;
    }
    Ok(())
}

/// Runs the wheel-only job from `log` into the output `--out` names.
fn write_out<L: AsTicks>(
    args: &OdometryArgs,
    log: &mut L,
    config: &OdometryConfig,
    truth: Option<&Truth>,
) -> Result<OdometrySummary, CliError> {
    let header = pose_header(config.noise.is_some());
    into_out(args, log, config, header, |log, out| {
        run_odometry(log, out, config, truth)
    })
}

/// Runs `job` on `log` into the output `--out` names: CSV (`header`, then
/// the rows, formatted on a thread of their own, so that writing overlaps
/// the work; standard output when there is no --out), MCAP (with the log's
/// ticks copied in) or a ROS 1 bag. A file appears whole, or not at all.
fn into_out<L: AsTicks, T>(
    args: &OdometryArgs,
    log: &mut L,
    config: &OdometryConfig,
    header: &str,
    job: impl FnOnce(&mut L, &mut dyn PoseSink) -> Result<T, PipelineError>,
) -> Result<T, CliError> {
    match args.container() {
        Some(Container::Mcap(path)) => {
            let names = args.robot.names()?;
            let mut out = McapPoses::create(
                path,
                &names,
                (&names.odometry(), &names.odom_frame()),
                config.params.ticks_per_revolution,
            )?;
            for &tick in log.ticks() {
                out.tick(tick).map_err(|e| OutputError::io(path, e))?;
            }
            let r = job(log, &mut out).map_err(|e| output_error(&args.log[0], path, e))?;
            out.commit()?;
            Ok(r)
        }
        Some(Container::Bag(path)) => {
            let mut out =
                BagPoses::create(path, &config.params, &args.robot.names()?, args.max_output)?;
            let r = job(log, &mut out).map_err(|e| output_error(&args.log[0], path, e))?;
            out.commit()?;
            Ok(r)
        }
        None => {
            let path = args.out.as_deref().unwrap_or(Path::new("-"));
            let mut out = PoseWriter::new(Output::create(path)?, header);
            let r = job(log, &mut out).map_err(|e| output_error(&args.log[0], path, e))?;
            out.finish()
                .map_err(|e| CliError::from(OutputError::io(path, e)))?
                .commit()?;
            Ok(r)
        }
    }
}

/// A failed run of `log` into `path`: a value the output cannot hold is
/// the input's fault (exit code 2, naming both), a failed write is not.
fn output_error(log: &Path, path: &Path, e: PipelineError) -> CliError {
    match e {
        PipelineError::Output(e) if e.kind() == std::io::ErrorKind::InvalidInput => {
            let why = duckiebot_io::error::note_of(&e)
                .map_or_else(|| e.to_string(), |n| n.explain(&crate::Flags));
            CliError::input(anyhow::anyhow!(
                "{} into {}: {why}",
                log.display(),
                path.display()
            ))
        }
        PipelineError::Output(e) => OutputError::io(path, e).into(),
        e => e.into(),
    }
}

/// An encoder source whose ticks can be copied into an MCAP output.
trait AsTicks: EncoderSource {
    /// The events held in memory (none for a streamed CSV).
    fn ticks(&self) -> &[Tick] {
        &[]
    }
}

impl<R: std::io::Read> AsTicks for EncoderCsv<R> {}

impl AsTicks for Encoders {
    fn ticks(&self) -> &[Tick] {
        match self {
            Encoders::Messages(m) => &m.events,
            _ => &[],
        }
    }
}

pub(crate) fn report(
    log: &Path,
    s: &OdometrySummary,
    compared: Option<(&Truth, &duckiebot_io::ClockOffset)>,
) -> Result<(), CliError> {
    let p = s.final_pose;
    errln!(
        "{}: {} rows, {} s to {} s; final pose x = {} m, y = {} m, theta = {} rad; distance {:.3} m",
        log.display(),
        s.rows,
        s.t_first,
        s.t_last,
        Fixed(p.x, 4),
        Fixed(p.y, 4),
        Fixed(p.theta, 4),
        s.distance
    )?;
    let Some((truth, offset)) = compared else {
        return Ok(());
    };
    errln!("truth: {}", offset.said(&crate::Flags))?;
    match &s.error {
        Some(e) if e.compared == 0 => {
            let (a, b) = truth.span();
            let miss = if a > s.t_last {
                a.seconds_since(s.t_last)
            } else {
                s.t_first.seconds_since(b)
            };
            errln!(
                "truth: no estimate falls inside the truth's time span: the truth runs {a} s to {b} s, the log {} s to {} s, {miss:.3} s apart (different clocks? a CSV in other units?)",
                s.t_first,
                s.t_last
            )
        }
        Some(e) => errln!(
            "truth: {} rows compared; final position error {:.2} mm, RMS {:.2} mm, max {:.2} mm",
            e.compared,
            e.final_error * 1e3,
            e.rms_error * 1e3,
            e.max_error * 1e3
        ),
        None => Ok(()),
    }
}
