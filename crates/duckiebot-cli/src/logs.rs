//! `duckiebot logs info|export`: what a ROS bag holds, and the CSV files the
//! other commands read.

use crate::{CliError, errln, outln};
use clap::{Args, Subcommand};
use duckiebot_io::log::{Selection, extract, info};
use duckiebot_io::simout::{EVENTS_HEADER, POSE_HEADER, pose_row};
use std::path::{Path, PathBuf};

/// How logs are read, shared by every command that reads one: topic
/// choices for bags and MCAP files, and the unit of a CSV file's times.
#[derive(Args, Clone, Default)]
pub struct TopicArgs {
    /// Left encoder topic (default: found by type and name).
    #[arg(long)]
    pub left_topic: Option<String>,
    /// Right encoder topic.
    #[arg(long)]
    pub right_topic: Option<String>,
    /// Wheel command topic.
    #[arg(long)]
    pub cmd_topic: Option<String>,
    /// Ground-truth topic (geometry_msgs/PoseStamped, nav_msgs/Odometry, duckietown_msgs/Pose2DStamped).
    #[arg(long)]
    pub truth_topic: Option<String>,
    /// IMU topic (sensor_msgs/Imu; default: found by type).
    #[arg(long)]
    pub imu_topic: Option<String>,
    /// Use the recorder's receive times instead of the header stamps.
    #[arg(long)]
    pub use_receive_time: bool,
    /// Unit of a CSV file's `t` column (auto: seconds, and times that
    /// plainly are not are refused with the unit they look like).
    #[arg(long, default_value = "auto", value_name = "UNIT", value_parser = crate::units::choice::<duckiebot_io::TimeUnit>())]
    pub time_unit: duckiebot_io::TimeUnit,
}

impl TopicArgs {
    /// The topics to read from the encoder log `log`: `--truth-topic` and
    /// `--imu-topic` only where that log is also the truth's or the IMU's
    /// (they name topics of the file they are read from).
    pub fn for_log(&self, log: &Path, truth: Option<&Path>, imu: Option<&Path>) -> Selection {
        self.selection().for_log(log, truth, imu)
    }

    /// The ground truth at `path`, if given (a CSV file, or a bag's or
    /// MCAP file's pose topic), its warnings said.
    pub fn truth(&self, path: Option<&Path>) -> Result<Option<duckiebot_io::Truth>, CliError> {
        let Some(path) = path else {
            return Ok(None);
        };
        let (t, warnings) =
            duckiebot_io::logfile::read_truth(path, &self.selection(), self.time_unit)?;
        crate::console::warnings(warnings)?;
        Ok(Some(t))
    }

    pub fn selection(&self) -> Selection {
        Selection {
            left: self.left_topic.clone(),
            right: self.right_topic.clone(),
            cmd: self.cmd_topic.clone(),
            truth: self.truth_topic.clone(),
            imu: self.imu_topic.clone(),
            use_receive_time: self.use_receive_time,
            ..Selection::default()
        }
    }
}

#[derive(Subcommand)]
pub enum LogsCommand {
    /// Topics, types, counts, time span, rates and gaps of a bag.
    Info {
        /// A ROS 1 bag or an MCAP file.
        file: PathBuf,
        /// Print one JSON object: `file`, `topics` [{name, type, count,
        /// span (s), rate (1/s), max_gap (s)}].
        #[arg(long)]
        json: bool,
    },
    /// Write encoders.csv, commands.csv, truth.csv and imu.csv from a bag.
    Export {
        /// A ROS 1 bag or an MCAP file.
        file: PathBuf,
        /// Folder for the CSV files.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        topics: TopicArgs,
    },
}

/// The files `logs export` writes in its folder, those the log has
/// something for.
const EXPORTED: [&str; 4] = ["encoders.csv", "commands.csv", "truth.csv", "imu.csv"];

impl LogsCommand {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        match self {
            LogsCommand::Info { file, .. } | LogsCommand::Export { file, .. } => {
                vec![file.as_path()]
            }
        }
    }

    /// The files this writes (the folder must be one, or be creatable).
    pub fn outputs(&self) -> Result<Vec<PathBuf>, CliError> {
        Ok(match self {
            LogsCommand::Info { .. } => vec![],
            LogsCommand::Export { out, .. } => {
                duckiebot_io::output::check_dir(out)?;
                EXPORTED.iter().map(|f| out.join(f)).collect()
            }
        })
    }
}

pub fn run(cmd: &LogsCommand) -> Result<(), CliError> {
    match cmd {
        LogsCommand::Info { file, json } => {
            let (topics, warnings) = info(file)?;
            crate::console::warnings(warnings)?;
            let span_rate = |t: &duckiebot_io::log::Topic| match t.span {
                Some((a, b)) if b > a => {
                    let span = b.seconds_since(a);
                    (span, (t.count as f64 - 1.0) / span)
                }
                _ => (0.0, 0.0),
            };
            if *json {
                let topics: Vec<serde_json::Value> = topics
                    .iter()
                    .map(|t| {
                        let (span, rate) = span_rate(t);
                        serde_json::json!({
                            "name": t.name, "type": t.msg_type, "count": t.count,
                            "span": span, "rate": rate, "max_gap": t.max_gap,
                        })
                    })
                    .collect();
                let v = serde_json::json!({ "file": file.display().to_string(), "topics": topics });
                return crate::console::json_out(v);
            }
            outln!("{}: {} topics", file.display(), topics.len())?;
            outln!(
                "{:<48} {:<38} {:>7} {:>9} {:>8} {:>9}",
                "topic",
                "type",
                "count",
                "span s",
                "rate Hz",
                "max gap s"
            )?;
            for t in &topics {
                let (span, rate) = span_rate(t);
                outln!(
                    "{:<48} {:<38} {:>7} {:>9.3} {:>8.2} {:>9.3}",
                    t.name,
                    t.msg_type,
                    t.count,
                    span,
                    rate,
                    t.max_gap
                )?;
            }
            Ok(())
        }
        LogsCommand::Export { file, out, topics } => {
            let bar = crate::progress::stages(
                crate::progress::total_size(&[file.as_path()]),
                2,
                format!("export of {}", file.display()),
            );
            bar.set_message("reading the log");
            let x = extract(file, &topics.selection());
            bar.inc(1);
            bar.set_message("writing the CSV files");
            let x = x?;
            crate::console::warnings(x.warnings.clone())?;
            x.require_any(file)?;
            // The truth by the one rule of a truth's rows (two poses at one
            // stamp refused, as odometry and calibrate refuse them).
            duckiebot_io::Truth::from_poses(file, x.truth.iter().map(|p| (p.t, p.pose)))?;
            use duckiebot_io::imulog::{imu_header, imu_rows};
            // Only what this log has: a file of another name (a user's own
            // truth.csv) is never touched, and an earlier export's file
            // this log has nothing for is removed at the commit.
            let counts = [x.events.len(), x.commands.len(), x.truth.len(), x.imu.len()];
            let names = EXPORTED
                .iter()
                .zip(counts)
                .filter(|(_, n)| *n > 0)
                .map(|(name, _)| *name);
            let mut set = duckiebot_io::FileSet::new(out, "export", names)?;
            if !x.events.is_empty() {
                set.csv("encoders.csv", EVENTS_HEADER, |w| {
                    for e in &x.events {
                        w.stamp(e.t).text(e.wheel.name()).int(e.count).end()?;
                    }
                    Ok(())
                })?;
            }
            if !x.commands.is_empty() {
                set.csv("commands.csv", "t,left,right", |w| {
                    for c in &x.commands {
                        w.stamp(c.t).float(c.duty.left).float(c.duty.right).end()?;
                    }
                    Ok(())
                })?;
            }
            if !x.truth.is_empty() {
                set.csv("truth.csv", POSE_HEADER, |w| {
                    for p in &x.truth {
                        pose_row(w, p.t, &p.pose)?;
                    }
                    Ok(())
                })?;
            }
            if !x.imu.is_empty() {
                set.csv("imu.csv", imu_header(&x.imu), |w| imu_rows(w, &x.imu))?;
            }
            let done = set.commit()?;
            let mut notes: Vec<String> = done
                .removed
                .iter()
                .map(|p| {
                    format!(
                        "removed {} (an earlier run's; this log has none)",
                        p.display()
                    )
                })
                .collect();
            notes.extend(done.kept.iter().map(|p| {
                format!(
                    "left {} as it is: an earlier run's, changed since or behind a link; this log has none",
                    p.display()
                )
            }));
            bar.finish_and_clear();
            for note in &notes {
                errln!("{note}")?;
            }
            for (name, topic) in x.topics.roles() {
                errln!("{name:<14} {}", topic.unwrap_or("(none)"))?;
            }
            for note in x.encoder_note.iter().chain(&x.truth_note) {
                errln!("note: {note}")?;
            }
            errln!(
                "wrote {} encoder events, {} commands, {} truth poses, {} IMU samples to {}",
                x.events.len(),
                x.commands.len(),
                x.truth.len(),
                x.imu.len(),
                out.display()
            )
        }
    }
}
