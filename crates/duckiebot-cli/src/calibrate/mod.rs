//! `duckiebot calibrate METHOD …`: estimates, standard errors, residuals,
//! and files the robot can load.

mod args;
mod methods;
mod result;

pub use args::CalibrateArgs;

use crate::CliError;

pub fn run(args: &CalibrateArgs) -> Result<(), CliError> {
    let robot = args.robot.load()?;
    // Long logs take a while to read and fit: a bar on a terminal.
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        1,
        "calibrating".into(),
    );
    bar.set_message("reading the logs and fitting");
    let result = methods::run_method(args, &robot);
    bar.finish_and_clear();
    let c = result?;
    result::report_calibration(args, &robot, c)
}
