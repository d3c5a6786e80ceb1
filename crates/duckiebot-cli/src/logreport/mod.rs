//! `duckiebot report LOG --out DIR`: one self-contained `report.html` (inline
//! SVG, no network) for any log the tool reads, with the pictures beside it.
//! The analysis, the pictures and the page are the library's
//! (`duckiebot_report`); this reads the flags and prints what it did.

mod args;

pub use args::ReportArgs;

use crate::{CliError, errln};
use duckiebot::Explain;
use duckiebot_report::{Progress, ReportInputs, ReportOptions};

pub fn run(args: &ReportArgs) -> Result<(), CliError> {
    let mut inputs = ReportInputs {
        log: args.log.clone(),
        truth: args.truth.clone(),
        topics: args.topics.selection(),
        time_unit: args.topics.time_unit,
        imu: args.imu.clone().or(args.gyro.then(|| args.log[0].clone())),
        params: args.robot.load()?,
        options: ReportOptions {
            calibrate: args.calibrate,
            time_offset: args.clock.time_offset,
            max_offset: args.clock.max_offset,
            method: args.method,
            covariance: args
                .covariance
                .as_deref()
                .map(duckiebot::WheelNoise::parse)
                .transpose()?,
        },
    };
    if let Some(topic) = inputs.find_own_truth()? {
        crate::console::notes(&[format!(
            "the truth is the log's own {topic} (give --truth for another)"
        )])?;
    }
    // The passes, then the pictures.
    let bar = crate::progress::stages(
        crate::progress::total_size(&args.inputs()),
        inputs.passes() as u64 + 1,
        format!("report on {}", args.log[0].display()),
    );
    let mut begun = false;
    // (A warning that cannot be printed, on a closed standard error, ends
    // the command once the analysis is back.)
    let mut told: Result<(), CliError> = Ok(());
    let mut say = |w: &str| {
        if told.is_ok() {
            told = crate::console::warnings([w]);
        }
    };
    let analysis = duckiebot_report::analyse(&inputs, &mut |p| match p {
        Progress::Pass(pass) => {
            if std::mem::replace(&mut begun, true) {
                bar.inc(1);
            }
            bar.set_message(pass);
        }
        Progress::Warning(w) => say(w),
        Progress::NotCalibrated(e) => say(&format!("not calibrated: {}", e.explain(&crate::Flags))),
    })?;
    told?;
    bar.inc(1);
    bar.set_message("pictures");
    let rendered = analysis.render(&crate::Flags)?;
    bar.finish_and_clear();
    let index = rendered.write(&args.out)?;
    if args.json {
        let doc = serde_json::to_value(analysis.document(&crate::Flags))
            .map_err(|e| CliError::failure(anyhow::anyhow!("the report's document: {e}")))?;
        crate::console::json_out(doc)?;
    }
    errln!(
        "wrote {} ({} kB) and {} pictures beside it",
        index.display(),
        rendered.html.len() / 1000,
        rendered.pictures.len()
    )
}
