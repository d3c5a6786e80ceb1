//! `duckiebot report LOG --out DIR`: one self-contained `report.html` (inline
//! SVG, no network) for any log the tool reads, with the pictures beside it.
//! The analysis, the pictures and the page are the library's
//! (`duckiebot_report`); this reads the flags and prints what it did.

mod args;

pub use args::ReportArgs;

use crate::{CliError, errln};
use duckiebot::Explain;
use duckiebot_report::{ReportInputs, ReportOptions, STAGES};

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let inputs = ReportInputs {
        log: args.log.clone(),
        truth: args.truth.clone(),
        topics: args.topics.selection(),
        time_unit: args.topics.time_unit,
        imu: args.imu.clone().or(args.gyro.then(|| args.log[0].clone())),
        params: args.robot.load()?,
        options: ReportOptions {
            calibrate: args.calibrate,
            time_offset: args.time_offset,
            max_offset: args.max_offset,
        },
    };
    let stages = if inputs.imu.is_some() { 4 } else { 3 };
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        stages,
        format!("report on {}", args.log[0].display()),
    );
    let mut begun = 0;
    let analysis = duckiebot_report::analyse(&inputs, &mut |stage| {
        // (Without an IMU, its stage is skipped.)
        if begun > 0 && (stage != STAGES[2] || stages == 4) {
            bar.inc(1);
        }
        begun += 1;
        bar.set_message(stage);
    })?;
    crate::console::warnings(&analysis.warnings)?;
    if let Some(Err(e)) = &analysis.calibration {
        crate::console::warnings([format!("not calibrated: {}", e.explain(&crate::Flags))])?;
    }
    if stages == 4 {
        bar.inc(1);
    }
    bar.set_message(STAGES[3]);
    let rendered = analysis.render(&crate::Flags)?;
    bar.finish_and_clear();
    if args.json {
        let doc = serde_json::to_value(analysis.document(&crate::Flags))
            .map_err(|e| CliError::failure(anyhow::anyhow!("the report's document: {e}")))?;
        crate::console::json_out(doc)?;
    }
    let index = rendered.write(&args.out)?;
    errln!(
        "wrote {} ({} kB) and {} pictures beside it",
        index.display(),
        rendered.html.len() / 1000,
        rendered.pictures.len()
    )
}
