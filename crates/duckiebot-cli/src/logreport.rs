//! `duckiebot report LOG --out DIR`: one self-contained `report.html` (inline
//! SVG, no network) for any log the tool reads, with the pictures beside it.
//!
//! Three passes over the log, each streamed: the streams' timing (rates,
//! gaps, duplicates, back-steps) and the wheel speeds from the ticks; wheel
//! odometry; gyro-aided odometry when an IMU is given. What is drawn is
//! thinned to a few thousand points per line.

use crate::plot::{Rings, Series, Shade, ellipse, time_plot, trajectories_with};
use crate::report::{html_text, page_head, table};
use crate::{CliError, RobotArgs, errln};
use clap::Args;
use duckiebot::{Explain, FusedSample, OdometrySample, Pose2, Wheel};
use duckiebot_io::imulog::ImuSource;
use duckiebot_io::logfile::{Encoders, Imu, encoders_of, imu_of, open_encoders, open_imu};
use duckiebot_io::pipeline::{GyroSummary, PoseSink, run_gyro_odometry};
use duckiebot_io::{
    EncoderRow, EncoderSource, OdometryConfig, OdometrySummary, Stamp, Truth, run_odometry,
};
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ReportArgs {
    /// Encoder log: CSV (`t,left,right` or `t,wheel,ticks`), a ROS 1 bag or
    /// an MCAP file; or two one-wheel CSV files, left then right.
    #[arg(required = true, num_args = 1..=2, value_name = "LOG")]
    log: Vec<PathBuf>,
    /// Ground truth (CSV `t,x,y[,theta]`, or a bag or MCAP file's pose
    /// topic): errors over time.
    #[arg(long, value_name = "TRUTH")]
    truth: Option<PathBuf>,
    /// An IMU log (CSV `t,gyro_z`, or a bag or MCAP file): gyro-aided
    /// odometry beside the wheels', slip shaded.
    #[arg(long, value_name = "IMU")]
    imu: Option<PathBuf>,
    /// The IMU topic of LOG itself (a bag or MCAP file).
    #[arg(long, conflicts_with = "imu")]
    gyro: bool,
    /// Calibrate the wheels against the truth (least squares, MODEL.md
    /// §9.2) and show the estimates with their uncertainty, and the
    /// odometry before and after.
    #[arg(long, requires = "truth")]
    calibrate: bool,
    /// The truth's clock less the encoders', s, when known (by default it
    /// is estimated from the speeds).
    #[arg(
        long,
        requires = "truth",
        allow_negative_numbers = true,
        value_name = "S"
    )]
    time_offset: Option<f64>,
    /// How far to search for the clock offset, s.
    #[arg(
        long,
        default_value_t = duckiebot::options::defaults::MAX_OFFSET,
        allow_negative_numbers = true,
        value_name = "S"
    )]
    max_offset: f64,
    /// Folder for report.html and its pictures.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[command(flatten)]
    topics: crate::logs::TopicArgs,
    #[command(flatten)]
    robot: RobotArgs,
}

/// The files `report` writes in its folder.
const PICTURES: [&str; 6] = [
    "trajectory.svg",
    "error.svg",
    "heading.svg",
    "wheels.svg",
    "timing.svg",
    "heading_error.svg",
];

impl ReportArgs {
    /// The topics to read from LOG (see [`crate::logs::TopicArgs::for_log`]).
    fn log_selection(&self) -> duckiebot_io::log::Selection {
        let imu = self
            .imu
            .as_deref()
            .or(self.gyro.then_some(self.log[0].as_path()));
        self.topics
            .for_log(&self.log[0], self.truth.as_deref(), imu)
    }

    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.log.iter().map(PathBuf::as_path).collect();
        v.extend(self.truth.as_deref());
        v.extend(self.imu.as_deref());
        v.extend(self.robot.inputs());
        v
    }

    /// The files this writes.
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        duckiebot_io::output::check_dir(&self.out)?;
        Ok(std::iter::once("report.html")
            .chain(PICTURES)
            .map(|f| self.out.join(f))
            .collect())
    }
}

/// The most points a line keeps; beyond, every other is dropped (and the
/// stride doubled) as more come.
const MAX_POINTS: usize = 4000;

/// A line thinned as it streams (see [`MAX_POINTS`]).
#[derive(Default)]
struct Thin<T> {
    points: Vec<T>,
    stride: usize,
    seen: usize,
}

impl<T> Thin<T> {
    fn push(&mut self, p: T) {
        let stride = self.stride.max(1);
        if self.seen.is_multiple_of(stride) {
            self.points.push(p);
            if self.points.len() >= 2 * MAX_POINTS {
                let mut k = 0;
                self.points.retain(|_| {
                    k += 1;
                    k % 2 == 1
                });
                self.stride = stride * 2;
            }
        }
        self.seen += 1;
    }
}

/// The estimates of one method, thinned: (stamp, pose, covariance, slip).
#[derive(Default)]
struct Poses {
    rows: Thin<(Stamp, Pose2, Option<duckiebot::Covariance3>, bool)>,
}

impl PoseSink for Poses {
    fn pose(
        &mut self,
        t: Stamp,
        s: &OdometrySample,
        covariance: Option<duckiebot::Covariance3>,
    ) -> std::io::Result<()> {
        self.rows.push((t, s.pose, covariance, false));
        Ok(())
    }

    fn fused(&mut self, t: Stamp, s: &FusedSample) -> std::io::Result<()> {
        self.rows.push((t, s.pose, Some(s.covariance), s.slip));
        Ok(())
    }
}

/// One stream's timing (MODEL.md §4, §11).
struct Stream {
    name: String,
    count: u64,
    first: Option<Stamp>,
    last: Option<Stamp>,
    /// Messages per one-second bin, from the first.
    bins: std::collections::BTreeMap<i64, u64>,
    gaps: u64,
    longest_gap: f64,
    duplicates: u64,
    back_steps: u64,
    previous: Option<(Stamp, i64)>,
}

/// A gap: longer than this between two messages of one stream, s.
const GAP: f64 = 0.25;

impl Stream {
    fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            count: 0,
            first: None,
            last: None,
            bins: Default::default(),
            gaps: 0,
            longest_gap: 0.0,
            duplicates: 0,
            back_steps: 0,
            previous: None,
        }
    }

    /// One message at `t` carrying `value` (a count; 0 where none).
    fn push(&mut self, t: Stamp, value: i64, origin: Stamp) {
        self.count += 1;
        self.first.get_or_insert(t);
        self.last = Some(self.last.map_or(t, |l| l.max(t)));
        *self
            .bins
            .entry(t.seconds_since(origin).floor() as i64)
            .or_default() += 1;
        if let Some((pt, pv)) = self.previous {
            let dt = t.seconds_since(pt);
            if dt < 0.0 {
                self.back_steps += 1;
            } else if dt == 0.0 && value == pv {
                self.duplicates += 1;
            } else if dt > GAP {
                self.gaps += 1;
                self.longest_gap = self.longest_gap.max(dt);
            }
        }
        self.previous = Some((t, value));
    }

    fn rate(&self) -> f64 {
        match (self.first, self.last) {
            (Some(a), Some(b)) if b > a => (self.count - 1) as f64 / b.seconds_since(a),
            _ => 0.0,
        }
    }

    fn series(&self, k: usize) -> Series<'_> {
        Series::nth(
            k,
            &self.name,
            self.bins
                .iter()
                .map(|(&s, &n)| (s as f64 + 0.5, n as f64))
                .collect(),
        )
    }
}

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    // The log (and the IMU) are read in several passes: a pipe gives one.
    for path in args
        .log
        .iter()
        .map(PathBuf::as_path)
        .chain(args.imu.as_deref())
    {
        if !std::fs::metadata(path).is_ok_and(|m| m.is_file()) && path.exists() {
            return Err(CliError::input(anyhow::anyhow!(
                "{}: report reads its logs several times, and this is not a regular file (a pipe or a device): save it to a file first",
                path.display()
            )));
        }
    }
    let params = args.robot.load()?;
    if args.gyro && !duckiebot_io::log::is_log(&args.log[0]) {
        return Err(CliError::input(anyhow::anyhow!(
            "--gyro reads the IMU topic of a bag or MCAP file, and {} is neither: give the IMU log with --imu",
            args.log[0].display()
        )));
    }
    if let Some(o) = args.time_offset {
        duckiebot::Opt::TimeOffset.check(o)?;
    }
    duckiebot::Opt::MaxOffset.check(args.max_offset)?;
    let truth = args.topics.truth(args.truth.as_deref())?;
    let imu_path = args
        .imu
        .as_deref()
        .or(args.gyro.then_some(args.log[0].as_path()));
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        if imu_path.is_some() { 4 } else { 3 },
        format!("report on {}", args.log[0].display()),
    );
    bar.set_message("timing and wheel speeds");
    let sources = Sources::new(args)?;
    // Pass 1: timing and wheel speeds.
    let (origin, streams, speeds) = timing(&mut sources.encoders()?, &params)?;
    let mut streams = streams;
    // A log's wheel commands, as the wheel speeds the duty mapping asks for.
    let commands: Vec<(f64, duckiebot::WheelSpeeds)> = match &sources.log {
        Some(x) => x
            .commands
            .iter()
            .map(|c| {
                (
                    c.t.seconds_since(origin),
                    params.kinematics.wheel_speeds_from_duty(c.duty),
                )
            })
            .collect(),
        None => Vec::new(),
    };
    if let Some(path) = imu_path {
        let mut imu = sources.imu(path)?;
        let mut s = Stream::new("IMU");
        while let Some(r) = imu.next_sample()? {
            s.push(r.t, 0, origin);
        }
        streams.push(s);
    }
    bar.inc(1);
    bar.set_message("wheel odometry");
    // The truth's clock against the encoders', as calibration finds it.
    use duckiebot::calibration::least_squares;
    let (offset, calibration) = match &truth {
        Some(t) => {
            let (angles, first) =
                duckiebot_io::read_wheel_angles(&mut sources.encoders()?, &params)?;
            let track = t.track(first);
            let opt = least_squares::Options {
                offset: args.time_offset,
                max_offset: args.max_offset,
                ..least_squares::Options::default()
            };
            let offset = match opt.offset {
                Some(o) => Ok(o),
                None => least_squares::correlate_offset(&angles, &track, &params, opt.max_offset)
                    .map_err(|e| e.explain(&crate::Flags)),
            };
            // A calibration that fails leaves the rest of the report: its
            // section says why.
            let calibration = args.calibrate.then(|| {
                least_squares::calibrate(&params, &angles, &track, &opt)
                    .map_err(|e| e.explain(&crate::Flags))
            });
            if let Some(Err(e)) = &calibration {
                crate::console::warnings(vec![format!("not calibrated: {e}")])?;
            }
            (Some(offset), calibration)
        }
        None => (None, None),
    };
    // The truth on the encoders' clock, by the offset given or found.
    let truth = match (truth, &offset) {
        (Some(t), Some(Ok(o))) if *o != 0.0 => Some(t.shifted(*o)),
        (t, _) => t,
    };
    // Pass 2: wheel odometry.
    let config = OdometryConfig {
        params: params.clone(),
        method: duckiebot::PoseStep::Exact,
        pairing: duckiebot::Pairing::Interpolate,
        max_gap: 0.5,
        noise: None,
        max_wheel_speed: duckiebot::MAX_WHEEL_SPEED,
    };
    let mut wheels = Poses::default();
    let summary = run_odometry(
        &mut sources.encoders()?,
        &mut wheels,
        &config,
        truth.as_ref(),
    )?;
    bar.inc(1);
    bar.set_message("gyro-aided odometry");
    // With the calibrated robot.
    let calibrated = match &calibration {
        Some(Ok(c)) => {
            let mut log = sources.encoders()?;
            let mut poses = Poses::default();
            let config = OdometryConfig {
                params: c.params.clone(),
                ..config.clone()
            };
            let s = run_odometry(&mut log, &mut poses, &config, truth.as_ref())?;
            Some((poses, s))
        }
        _ => None,
    };
    // Pass 3: gyro-aided.
    let gyro = match imu_path {
        Some(path) => {
            let (mut log, mut imu) = (sources.encoders()?, sources.imu(path)?);
            let mut poses = Poses::default();
            let (s, g) = run_gyro_odometry(
                &mut log,
                &mut imu,
                &mut poses,
                &config,
                duckiebot::Fusion::Ekf,
                truth.as_ref(),
            )?;
            crate::console::warnings(g.warnings.clone())?;
            Some((poses, s, g))
        }
        None => None,
    };
    bar.inc(1);
    bar.set_message("pictures");
    let page = Page {
        log: &args.log[0],
        params: &params,
        origin,
        truth: truth.as_ref(),
        wheels: (&wheels, &summary),
        gyro: gyro.as_ref().map(|(p, s, g)| (p, s, g)),
        streams: &streams,
        speeds: &speeds,
        commands: &commands,
        offset,
        offset_given: args.time_offset.is_some(),
        calibration: calibration.as_ref().map(|c| {
            c.as_ref()
                .map(|c| (c, calibrated.as_ref().expect("run")))
                .map_err(String::as_str)
        }),
    };
    let (html, pictures) = page
        .render()
        .map_err(|e| CliError::failure(anyhow::anyhow!("plotting: {e}")))?;
    bar.finish_and_clear();
    duckiebot_io::output::prepare_dir(&args.out)?;
    // The pictures and the page appear together, or none of them.
    let index = args.out.join("report.html");
    let mut files: Vec<(PathBuf, &[u8])> = pictures
        .iter()
        .map(|(name, svg)| (args.out.join(name), svg.as_bytes()))
        .collect();
    files.push((index.clone(), html.as_bytes()));
    duckiebot_io::output::write_files(&files)?;
    errln!(
        "wrote {} ({} kB) and {} pictures beside it",
        index.display(),
        html.len() / 1000,
        pictures.len()
    )
}

/// The report's inputs for each pass: a CSV file read again (streamed); a
/// bag or MCAP file decoded once, its messages handed to every pass.
struct Sources<'a> {
    args: &'a ReportArgs,
    /// The encoder log's extraction, when it is a bag or MCAP file.
    log: Option<duckiebot_io::log::Extract>,
}

impl<'a> Sources<'a> {
    fn new(args: &'a ReportArgs) -> Result<Self, CliError> {
        let log = match args.log.as_slice() {
            [one] if duckiebot_io::log::is_log(one) => {
                let x = duckiebot_io::log::extract(one, &args.log_selection())?;
                crate::console::warnings(x.warnings.clone())?;
                Some(x)
            }
            _ => None,
        };
        Ok(Self { args, log })
    }

    /// (A CSV file's opening says nothing: its warnings are a log's.)
    fn encoders(&self) -> Result<Encoders, CliError> {
        let a = self.args;
        Ok(match &self.log {
            Some(x) => encoders_of(x, &a.log[0])?,
            None => open_encoders(&a.log, &a.log_selection(), a.topics.time_unit)?.0,
        })
    }

    /// The IMU log at `path`: the encoder log's own topic, or a file.
    fn imu(&self, path: &Path) -> Result<Imu, CliError> {
        let a = self.args;
        Ok(match &self.log {
            Some(x) if path == a.log[0] => imu_of(x, path)?,
            _ => open_imu(path, &a.topics.selection(), a.topics.time_unit)?.0,
        })
    }
}

/// Wheel speeds (rad/s) over time, per wheel, thinned.
type Speeds = [Thin<(f64, f64)>; 2];

/// Pass 1: the streams' timing and each wheel's speed from its ticks.
fn timing(
    log: &mut impl EncoderSource,
    params: &duckiebot::RobotParams,
) -> Result<(Stamp, Vec<Stream>, Speeds), CliError> {
    let alpha = std::f64::consts::TAU / f64::from(params.ticks_per_revolution);
    let mut streams = vec![Stream::new("left encoder"), Stream::new("right encoder")];
    let mut speeds: Speeds = Default::default();
    let mut last: [Option<(Stamp, i64)>; 2] = [None, None];
    let mut origin = None;
    let paired = log.format() == duckiebot_io::LogFormat::Paired;
    if paired {
        streams = vec![Stream::new("encoders (paired)")];
    }
    let mut speed = |w: usize, t: Stamp, n: i64, origin: Stamp| {
        if let Some((pt, pn)) = last[w] {
            let dt = t.seconds_since(pt);
            if dt > 0.0 {
                speeds[w].push((t.seconds_since(origin), (n - pn) as f64 * alpha / dt));
            }
        }
        last[w] = Some((t, n));
    };
    while let Some(row) = log.next_row()? {
        let t = row.t();
        let o = *origin.get_or_insert(t);
        match row {
            EncoderRow::Paired { left, right, .. } => {
                streams[0].push(t, left.wrapping_add(right), o);
                speed(0, t, left, o);
                speed(1, t, right, o);
            }
            EncoderRow::Event { wheel, ticks, .. } => {
                let w = usize::from(wheel == Wheel::Right);
                streams[w].push(t, ticks, o);
                speed(w, t, ticks, o);
            }
        }
    }
    let origin = origin.ok_or_else(|| {
        CliError::input(anyhow::anyhow!(
            "{}: no rows: the log has a header only",
            log.file().display()
        ))
    })?;
    Ok((origin, streams, speeds))
}

/// The pictures by file name, SVG text.
type Pictures = Vec<(&'static str, String)>;

/// What the page shows.
struct Page<'a> {
    log: &'a Path,
    params: &'a duckiebot::RobotParams,
    origin: Stamp,
    truth: Option<&'a Truth>,
    wheels: (&'a Poses, &'a OdometrySummary),
    gyro: Option<(&'a Poses, &'a OdometrySummary, &'a GyroSummary)>,
    streams: &'a [Stream],
    speeds: &'a Speeds,
    /// The log's commands as wheel speeds (rad/s), held until the next.
    commands: &'a [(f64, duckiebot::WheelSpeeds)],
    /// The truth's clock less the encoders', s, or why it was not found.
    offset: Option<Result<f64, String>>,
    /// Whether the offset was given (--time-offset) rather than found.
    offset_given: bool,
    /// With --calibrate: the calibration and the odometry of its robot, or
    /// why it failed.
    calibration: Option<Result<Calibrated<'a>, &'a str>>,
}

/// A calibration and the odometry of its robot.
type Calibrated<'a> = (
    &'a duckiebot::calibration::Calibration,
    &'a (Poses, OdometrySummary),
);

impl Page<'_> {
    /// The methods drawn: label and poses.
    fn methods(&self) -> Vec<(&'static str, &Poses)> {
        let mut v = vec![("wheel odometry (exact)", self.wheels.0)];
        if let Some(Ok((_, (p, _)))) = self.calibration {
            v.push(("wheel odometry, calibrated", p));
        }
        if let Some((p, _, _)) = self.gyro {
            v.push(("gyro-aided (ekf)", p));
        }
        v
    }

    /// The truth's pose at `t` in the frame the estimates start in (the
    /// truth's pose at the log's first row), as the summary compares.
    fn truth_at(&self, t: Stamp) -> Option<Pose2> {
        let truth = self.truth?;
        let origin = truth
            .pose_at(self.origin)
            .unwrap_or_else(|| truth.first_pose());
        truth.pose_at(t).map(|p| origin.relative(&p))
    }

    fn secs(&self, t: Stamp) -> f64 {
        t.seconds_since(self.origin)
    }

    /// The slip stretches, s from the log's start.
    fn slips(&self) -> Vec<(f64, f64)> {
        self.gyro.map_or(Vec::new(), |(_, _, g)| {
            g.slips
                .iter()
                .map(|&(a, b, _)| (self.secs(a), self.secs(b).max(self.secs(a) + 0.05)))
                .collect()
        })
    }

    fn render(&self) -> Result<(String, Pictures), String> {
        let mut pictures = Vec::new();
        let methods = self.methods();
        let slips = self.slips();
        let shade = || {
            Some(Shade {
                label: "slip (gyro ≠ wheels)",
                spans: &slips,
            })
        };
        // Trajectory.
        let mut paths = Vec::new();
        if let Some(truth) = self.truth {
            let mut thin = Thin::default();
            for (k, t) in truth.stamps().iter().enumerate() {
                if k % (truth.len() / MAX_POINTS).max(1) == 0
                    && let Some(p) = self.truth_at(*t)
                {
                    thin.push((p.x, p.y));
                }
            }
            paths.push(Series::truth("truth", thin.points));
        }
        for (k, (label, poses)) in methods.iter().enumerate() {
            paths.push(Series::nth(
                k,
                label,
                poses.rows.points.iter().map(|r| (r.1.x, r.1.y)).collect(),
            ));
        }
        // 2σ ellipses of the gyro-aided estimate's position, a dozen along it.
        let rings = self.gyro.map(|(poses, _, _)| {
            let rows = &poses.rows.points;
            let step = (rows.len() / 12).max(1);
            Rings {
                label: "2σ ellipses (gyro-aided)",
                color: crate::plot::PALETTE[1],
                rings: rows
                    .iter()
                    .step_by(step)
                    .filter_map(|r| r.2.map(|c| (r.1, c)))
                    .map(|(p, c)| {
                        let xy = [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]];
                        ellipse(p.x, p.y, xy, 2.0)
                    })
                    .collect(),
            }
        });
        pictures.push((
            "trajectory.svg",
            trajectories_with(
                &format!("{}: trajectory", self.log.display()),
                &paths,
                rings,
            )?,
        ));
        // Heading over time.
        let mut heading = Vec::new();
        for (k, (label, poses)) in methods.iter().enumerate() {
            heading.push(Series::nth(
                k,
                label,
                poses
                    .rows
                    .points
                    .iter()
                    .map(|r| (self.secs(r.0), r.1.theta))
                    .collect(),
            ));
        }
        pictures.push((
            "heading.svg",
            time_plot("heading", "θ (rad)", &heading, shade(), false)?,
        ));
        // Errors against the truth.
        if self.truth.is_some() {
            let mut position = Vec::new();
            let mut theta = Vec::new();
            let has_heading = self.truth.is_some_and(Truth::has_heading);
            for (k, (label, poses)) in methods.iter().enumerate() {
                let mut p = Vec::new();
                let mut h = Vec::new();
                for r in &poses.rows.points {
                    if let Some(q) = self.truth_at(r.0) {
                        p.push((self.secs(r.0), 1e3 * r.1.distance(&q)));
                        h.push((self.secs(r.0), duckiebot::wrap_angle(r.1.theta - q.theta)));
                    }
                }
                position.push(Series::nth(k, label, p));
                theta.push(Series::nth(k, label, h));
            }
            pictures.push((
                "error.svg",
                time_plot(
                    "position error against the truth",
                    "error (mm)",
                    &position,
                    shade(),
                    true,
                )?,
            ));
            if has_heading {
                pictures.push((
                    "heading_error.svg",
                    time_plot(
                        "heading error against the truth",
                        "error (rad)",
                        &theta,
                        shade(),
                        false,
                    )?,
                ));
            }
        }
        // Wheel speeds.
        let mut wheels = vec![
            Series::nth(0, "left wheel", self.speeds[0].points.clone()),
            Series::nth(1, "right wheel", self.speeds[1].points.clone()),
        ];
        if !self.commands.is_empty() {
            // Held until the next: a step line.
            let steps = |f: fn(&duckiebot::WheelSpeeds) -> f64| {
                let mut v = Vec::with_capacity(2 * self.commands.len());
                for pair in self.commands.windows(2) {
                    let ((t0, w0), (t1, _)) = (pair[0], pair[1]);
                    v.extend([(t0, f(&w0)), (t1, f(&w0))]);
                }
                if let Some(&(t, w)) = self.commands.last() {
                    v.push((t, f(&w)));
                }
                v
            };
            wheels.push(Series::nth(2, "left command", steps(|w| w.left)));
            wheels.push(Series::nth(3, "right command", steps(|w| w.right)));
        }
        pictures.push((
            "wheels.svg",
            time_plot(
                "wheel speeds from the ticks",
                "φ̇ (rad/s)",
                &wheels,
                shade(),
                false,
            )?,
        ));
        // Timing.
        let rates: Vec<Series<'_>> = self
            .streams
            .iter()
            .enumerate()
            .map(|(k, s)| s.series(k))
            .collect();
        pictures.push((
            "timing.svg",
            time_plot(
                "messages per second, each stream",
                "rate (1/s)",
                &rates,
                shade(),
                true,
            )?,
        ));
        Ok((self.html(&pictures), pictures))
    }

    fn html(&self, pictures: &Pictures) -> String {
        let svg = |name: &str| {
            pictures
                .iter()
                .find(|p| p.0 == name)
                .map_or(String::new(), |p| p.1.clone())
        };
        let mut h = page_head("duckiebot report");
        h += &format!(
            "<h1>duckiebot report: {}</h1>",
            html_text(&self.log.display().to_string())
        );
        // Summary.
        let (_, ws) = self.wheels;
        h += "<h2 id=\"summary\">Summary</h2><table><tr><th>method</th><th>rows</th><th>duration (s)</th><th>distance (m)</th><th>final x (m)</th><th>final y (m)</th><th>final θ (rad)</th><th>final error (mm)</th><th>RMS error (mm)</th><th>max error (mm)</th></tr>";
        let mut row = |label: &str, s: &OdometrySummary| {
            let p = s.final_pose;
            // (No estimate inside the truth's span: nothing compared.)
            let e = s.error.filter(|e| e.compared > 0).map_or(
                ["–".to_owned(), "–".to_owned(), "–".to_owned()],
                |e| [e.final_error, e.rms_error, e.max_error].map(|v| format!("{:.1}", v * 1e3)),
            );
            h += &format!(
                "<tr><td>{label}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                s.rows,
                s.t_last.seconds_since(s.t_first),
                s.distance,
                p.x + 0.0,
                p.y + 0.0,
                p.theta + 0.0,
                e[0],
                e[1],
                e[2]
            );
        };
        row("wheel odometry (exact)", ws);
        if let Some(Ok((_, (_, cs)))) = self.calibration {
            row("wheel odometry, calibrated", cs);
        }
        if let Some((_, gs, _)) = self.gyro {
            row("gyro-aided (ekf)", gs);
        }
        h += "</table>";
        let p = self.params;
        h += &format!(
            "<p>Robot: {} — R<sub>l</sub> {} m, R<sub>r</sub> {} m, baseline {} m, {} ticks per revolution.</p>",
            html_text(&p.name),
            p.wheel_radius_left,
            p.wheel_radius_right,
            p.baseline(),
            p.ticks_per_revolution
        );
        if let Some(Err(why)) = self.calibration {
            h += &format!(
                "<h2 id=\"calibration\">Calibration</h2><p>Least squares against the truth (MODEL.md §9.2) failed: {}</p>",
                html_text(why)
            );
        }
        if let Some(Ok((c, _))) = self.calibration {
            h += "<h2 id=\"calibration\">Calibration</h2><p>Least squares against the truth (MODEL.md §9.2); the robot before is the one given, after is the calibrated one (its odometry is in the summary and the pictures).</p>";
            let before = |k: duckiebot::calibration::Param| match k {
                duckiebot::calibration::Param::WheelRadiusLeft => Some(p.wheel_radius_left),
                duckiebot::calibration::Param::WheelRadiusRight => Some(p.wheel_radius_right),
                duckiebot::calibration::Param::Baseline => Some(p.baseline()),
                duckiebot::calibration::Param::WheelRatio => {
                    Some(p.wheel_radius_right / p.wheel_radius_left)
                }
                _ => None,
            };
            let rows: Vec<Vec<String>> = c
                .estimates
                .iter()
                .map(|e| {
                    vec![
                        e.key().to_string(),
                        before(e.param).map_or("–".into(), |b| format!("{b:.6}")),
                        format!("{:.6}", e.value),
                        e.stderr.map_or("–".into(), |s| format!("{s:.2e}")),
                        e.unit.to_string(),
                    ]
                })
                .collect();
            h += &table(&["parameter", "before", "after", "± (1σ)", "unit"], &rows);
            for n in &c.notes {
                h += &format!("<p>{}</p>", html_text(n));
            }
        }
        h += "<h2 id=\"trajectory\">Trajectory</h2>";
        h += &svg("trajectory.svg");
        if self.truth.is_some() {
            h += "<h2 id=\"errors\">Errors against the truth</h2>";
            h += &svg("error.svg");
            h += &svg("heading_error.svg");
        }
        h += "<h2 id=\"heading\">Heading</h2>";
        h += &svg("heading.svg");
        h += "<h2 id=\"wheels\">Wheel speeds</h2>";
        h += &svg("wheels.svg");
        h += "<h2 id=\"timing\">Message timing</h2><table><tr><th>stream</th><th>messages</th><th>rate (1/s)</th><th>gaps &gt; 0.25 s</th><th>longest gap (s)</th><th>duplicates</th><th>back-steps</th></tr>";
        for s in self.streams {
            h += &format!(
                "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
                html_text(&s.name),
                s.count,
                s.rate(),
                s.gaps,
                s.longest_gap,
                s.duplicates,
                s.back_steps
            );
        }
        h += "</table>";
        match &self.offset {
            Some(Ok(o)) if self.offset_given => {
                h += &format!(
                    "<p>The truth's clock is {:.3} s ahead of the encoders' (given with <code>--time-offset</code>); the errors above compare the truth moved onto the encoders' clock by it.</p>",
                    o + 0.0
                )
            }
            Some(Ok(o)) => {
                h += &format!(
                    "<p>The truth's clock is {:.2} s ahead of the encoders' (their speeds cross-correlated, to 20 ms; <code>calibrate least-squares</code> refines it); the errors above compare the truth moved onto the encoders' clock by it (give <code>--time-offset</code> to set it).</p>",
                    o + 0.0
                )
            }
            Some(Err(e)) => {
                h += &format!(
                    "<p>The clock offset to the truth was not found: {}.</p>",
                    html_text(e)
                )
            }
            None => {}
        }
        h += &svg("timing.svg");
        if let Some((_, _, g)) = self.gyro {
            h += &format!(
                "<h2 id=\"slip\">Slip</h2><p>{} stretches where the gyro and the wheels disagree beyond their noise (shaded on every time plot); the gyro's bias at the end {:.5} ± {:.5} rad/s.</p>",
                g.slips.len() as u64 + g.more_slips,
                g.bias.0,
                g.bias.1
            );
            let rows: Vec<Vec<String>> = g
                .slips
                .iter()
                .take(200)
                .map(|&(a, b, turn)| {
                    vec![
                        format!("{:.3}", self.secs(a)),
                        format!("{:.3}", self.secs(b)),
                        format!("{turn:+.3}"),
                    ]
                })
                .collect();
            if !rows.is_empty() {
                h += &table(
                    &["from (s)", "to (s)", "turn the wheels missed (rad)"],
                    &rows,
                );
            }
        }
        h += "</body></html>\n";
        h
    }
}
