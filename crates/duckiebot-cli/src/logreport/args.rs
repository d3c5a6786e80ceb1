//! `duckiebot report`'s flags, and the files it reads and writes.

use crate::{CliError, RobotArgs};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct ReportArgs {
    /// Encoder log: CSV (`t,left,right` or `t,wheel,ticks`), a ROS 1 bag or
    /// an MCAP file; or two one-wheel CSV files, left then right.
    #[arg(required = true, num_args = 1..=2, value_name = "LOG")]
    pub(super) log: Vec<PathBuf>,
    /// Ground truth (CSV `t,x,y[,theta]`, or a bag or MCAP file's pose
    /// topic): errors over time.
    #[arg(long, value_name = "TRUTH")]
    pub(super) truth: Option<PathBuf>,
    /// An IMU log (CSV `t,gyro_z`, or a bag or MCAP file): gyro-aided
    /// odometry beside the wheels', slip shaded.
    #[arg(long, value_name = "IMU")]
    pub(super) imu: Option<PathBuf>,
    /// The IMU topic of LOG itself (a bag or MCAP file).
    #[arg(long, conflicts_with = "imu")]
    pub(super) gyro: bool,
    /// Calibrate the wheels against the truth (least squares, MODEL.md
    /// §9.2) and show the estimates with their uncertainty, and the
    /// odometry before and after.
    /// (The truth: --truth, or the log's own when it holds one.)
    #[arg(long)]
    pub(super) calibrate: bool,
    #[command(flatten)]
    pub(super) clock: crate::odometry::TruthClockArgs,
    /// The wheel odometry's pose step (MODEL.md §3).
    #[arg(long, default_value_t = duckiebot::options::defaults::METHOD, value_parser = crate::units::choice::<duckiebot::PoseStep>())]
    pub(super) method: duckiebot::PoseStep,
    /// Wheel noise k_r,k_l (m): the wheel odometry's covariance (MODEL.md
    /// §5), its 2σ ellipses drawn on the trajectory.
    #[arg(long, value_name = "KR,KL")]
    pub(super) covariance: Option<String>,
    /// Also print the analysis's document (docs/RESULTS.md: `log`,
    /// `origin`, `streams`, `methods`, `clock_offset` with a truth,
    /// `calibration` with --calibrate, `gyro` with an IMU, `warnings`) as
    /// one JSON object on standard output.
    #[arg(long)]
    pub(super) json: bool,
    /// Folder for report.html and its pictures.
    #[arg(long, value_name = "DIR")]
    pub(super) out: PathBuf,
    #[command(flatten)]
    pub(super) topics: crate::logs::TopicArgs,
    #[command(flatten)]
    pub(super) robot: RobotArgs,
}

impl ReportArgs {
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
        Ok(duckiebot_report::FILES
            .iter()
            .map(|f| self.out.join(f))
            .collect())
    }
}
