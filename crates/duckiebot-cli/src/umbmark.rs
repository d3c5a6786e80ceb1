//! `duckiebot umbmark`: the UMBmark procedure (MODEL.md §9.3) in
//! simulation, as it is done on a real robot: squares steered by the
//! robot's own dead reckoning, their return errors from the truth.

use crate::simulate::TrueGeometry;
use crate::{CliError, RobotArgs, errln};
use clap::Args;
use duckiebot::calibration::umbmark;
use duckiebot_io::simout::write_csv;
use std::path::{Path, PathBuf};

#[derive(Args)]
pub struct UmbmarkArgs {
    /// Runs each way (clockwise and counter-clockwise), 1 to 100.
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Where to write the return errors (CSV `direction,x,y`, as
    /// `calibrate umbmark --errors` reads them).
    #[arg(long, value_name = "FILE.csv")]
    out: PathBuf,
    /// The square's side, m (UMBmark's 4 m; two Duckietown tiles 1.17).
    #[arg(long, default_value_t = duckiebot::sim::scenario::SQUARE_SIDE, allow_negative_numbers = true)]
    side: f64,
    /// Seed of the random slip (each run draws its own from it).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Slip fractions of the true robot's left and right wheel, e.g. 0.02,0.
    #[arg(long, value_name = "L,R", allow_hyphen_values = true)]
    slip: Option<String>,
    /// Standard deviation of the random slip per 10 ms step: what makes
    /// runs differ as real ones do (0: every run alike).
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true)]
    slip_noise: f64,
    // The robot's true geometry; `--robot` is what its odometry believes.
    #[command(flatten)]
    geometry: TrueGeometry,
    #[command(flatten)]
    robot: RobotArgs,
}

impl UmbmarkArgs {
    /// The files this reads.
    pub fn inputs(&self) -> Vec<&Path> {
        self.robot.inputs()
    }

    /// The file this writes.
    pub fn outputs(&self) -> Vec<PathBuf> {
        vec![self.out.clone()]
    }
}

pub fn run(args: &UmbmarkArgs) -> Result<(), CliError> {
    if !(1..=100).contains(&args.runs) {
        return Err(CliError::input(anyhow::anyhow!(
            "--runs must be 1 to 100, got {}",
            args.runs
        )));
    }
    let believed = args.robot.load()?;
    let truth = args.geometry.apply(believed.clone())?;
    let opt = umbmark::RunsOptions {
        runs: args.runs,
        side: args.side,
        seed: args.seed,
        flaws: duckiebot::Imperfections {
            slip: args
                .slip
                .as_deref()
                .map(|s| crate::simulate::parse_pair("slip", s))
                .transpose()?
                .unwrap_or([0.0; 2]),
            slip_noise: args.slip_noise,
            ..Default::default()
        },
    };
    opt.validate().map_err(|e| CliError::explained(&e))?;
    let errors = umbmark::simulate_runs(&truth, &believed, &opt).map_err(|e| match e {
        // What it was given: exit 2.
        umbmark::RunsError::NotDriven { .. } => CliError::input(anyhow::anyhow!("{e}")),
        umbmark::RunsError::Sim(e) => {
            CliError::failure(anyhow::anyhow!("simulating the squares: {e}"))
        }
    })?;
    // As `calibrate umbmark --errors` reads them.
    write_csv(&args.out, "direction,x,y", |csv| {
        for e in &errors {
            csv.text(if e.clockwise { "cw" } else { "ccw" })
                .float(e.x)
                .float(e.y)
                .end()?;
        }
        Ok(())
    })?;
    let e_max = umbmark::e_max(&errors)?;
    let (cw, ccw) = umbmark::centres(&errors)?;
    // The robot that steered, as it was given: a preset by its name, a
    // file by its path (its own name inside may be a preset's).
    let steered = if duckiebot::RobotParams::preset(args.robot.robot()).is_some() {
        believed.name.clone()
    } else {
        format!("{} ({})", args.robot.robot(), believed.name)
    };
    errln!(
        "UMBmark, {} square{} of {} m each way (random slip σ {} per step, seed {}) steered by the odometry of {}: return errors' centres cw ({:.1}, {:.1}) mm, ccw ({:.1}, {:.1}) mm; E_max,syst {:.1} mm",
        args.runs,
        if args.runs == 1 { "" } else { "s" },
        duckiebot::Shown(args.side),
        duckiebot::Shown(args.slip_noise),
        args.seed,
        steered,
        1e3 * cw.0,
        1e3 * cw.1,
        1e3 * ccw.0,
        1e3 * ccw.1,
        1e3 * e_max
    )?;
    errln!(
        "wrote {}; try: duckiebot calibrate --out cal.toml umbmark --errors {} --side {}, then this again with --robot cal.toml",
        args.out.display(),
        args.out.display(),
        duckiebot::Shown(args.side)
    )
}
