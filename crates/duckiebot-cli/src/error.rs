//! The command's errors: each with its exit code, the library's facts
//! worded with the command's flags ([`Flags`]).

use duckiebot::{Explain, Naming, Opt, OptionError};
use duckiebot_io::{InputError, OutputError, PipelineError};

/// The command's spelling of an option: `--max-gap`.
pub struct Flags;

impl Naming for Flags {
    fn name(&self, opt: Opt) -> String {
        match opt {
            // The command has one limit of output for every job.
            Opt::MaxMemory => "--max-output".into(),
            o => format!("--{}", o.key().replace('_', "-")),
        }
    }
}

/// An error with the exit code it deserves.
#[derive(Debug)]
pub struct CliError {
    pub(crate) code: u8,
    pub(crate) error: anyhow::Error,
}

impl CliError {
    /// Bad usage or input: exit code 2.
    pub fn input(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 2,
            error: error.into(),
        }
    }

    /// Bad usage or input the library explains: exit code 2, its remedies
    /// worded with the command's flags.
    pub fn explained(e: &dyn Explain) -> Self {
        Self::input(anyhow::anyhow!(e.explain(&Flags)))
    }

    /// Anything else that failed: exit code 1.
    pub fn failure(error: impl Into<anyhow::Error>) -> Self {
        Self {
            code: 1,
            error: error.into(),
        }
    }

    /// A failed write of `what` (exit 1, a writer's refusal, such as a bag
    /// past its limit, worded with the flags), or a closed pipe (exit 0,
    /// quietly).
    pub fn output_of(what: &str, error: std::io::Error) -> Self {
        if let Some(note) = duckiebot_io::error::note_of(&error) {
            return Self::failure(anyhow::anyhow!("{what}: {}", note.explain(&Flags)));
        }
        let broken = error.kind() == std::io::ErrorKind::BrokenPipe;
        Self {
            code: if broken { 0 } else { 1 },
            error: anyhow::anyhow!("{what}: {error}"),
        }
    }
}

/// The library's errors that explain themselves: bad input, exit 2.
macro_rules! explained {
    ($($t:ty),+) => {$(
        impl From<$t> for CliError {
            fn from(e: $t) -> Self {
                Self::explained(&e)
            }
        }
    )+};
}

explained!(
    InputError,
    OptionError,
    duckiebot::calibration::CalibrationError,
    duckiebot::SimRefused
);

impl From<PipelineError> for CliError {
    fn from(e: PipelineError) -> Self {
        match e {
            PipelineError::Input(e) => e.into(),
            PipelineError::Output(e) => Self::output_of("writing the output", e),
        }
    }
}

impl From<duckiebot_report::ReportError> for CliError {
    fn from(e: duckiebot_report::ReportError) -> Self {
        use duckiebot_report::ReportError as R;
        match e {
            R::Option(e) => e.into(),
            R::Input(e) => e.into(),
            R::Pipeline(e) => e.into(),
            R::Output(e) => e.into(),
            R::Logs(_) | R::NoTruth => Self::input(e),
            R::Plot(_) => Self::failure(e),
        }
    }
}

impl From<OutputError> for CliError {
    fn from(e: OutputError) -> Self {
        match e {
            OutputError::Refused { .. } => Self::input(e),
            _ if e.is_refused_input() => Self::input(e),
            _ if e.is_broken_pipe() => Self {
                code: 0,
                error: e.into(),
            },
            OutputError::Io { .. } => Self::failure(e),
        }
    }
}

/// Refuses a non-finite number given on the command line.
pub fn finite(name: &str, v: f64) -> Result<f64, CliError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CliError::input(anyhow::anyhow!(
            "--{name} must be a finite number, got {}",
            duckiebot::Shown(v)
        )))
    }
}
