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
    let errors = umbmark::simulate_runs(&truth, &believed, args.runs).map_err(|e| match e {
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
    errln!(
        "UMBmark, {} {} m squares each way steered by {}'s odometry: return errors' centres cw ({:.1}, {:.1}) mm, ccw ({:.1}, {:.1}) mm; E_max,syst {:.1} mm",
        args.runs,
        duckiebot::sim::scenario::SQUARE_SIDE,
        believed.name,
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
        duckiebot::sim::scenario::SQUARE_SIDE
    )
}
