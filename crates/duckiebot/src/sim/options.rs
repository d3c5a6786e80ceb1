//! A simulation's options and its plan, checked before any work (MODEL.md
//! §8.5, §14): the one set of rules behind `duckiebot simulate` and the
//! Python package's `simulate` and `simulate_batch`.

use super::model::{Imperfections, ModelKind, TimeConstant};
use super::plan::RunPlan;
use crate::integrate::{Integrator, IntegratorKind};
use crate::options::{Explain, Opt, OptionError, Plain, Remedy, defaults, limits};
use crate::params::RobotParams;
use std::fmt;

/// What a simulation is asked to do, as every front-end gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// The model.
    pub model: ModelKind,
    /// Its integrator.
    pub integrator: IntegratorKind,
    /// dopri5's absolute and relative tolerance.
    pub tolerance: f64,
    /// Time step, s.
    pub dt: f64,
    /// Length of the run, s (`None`: the scenario's, or the commands').
    pub duration: Option<f64>,
    /// Truth rows per second.
    pub truth_rate: f64,
    /// Encoder messages per second per wheel.
    pub encoder_rate: f64,
    /// The robot's flaws.
    pub flaws: Imperfections,
    /// The most steps the run may take.
    pub max_steps: u64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            model: defaults::MODEL,
            integrator: defaults::INTEGRATOR,
            tolerance: defaults::TOLERANCE,
            dt: defaults::DT,
            duration: None,
            truth_rate: defaults::TRUTH_RATE,
            encoder_rate: defaults::ENCODER_RATE,
            flaws: Imperfections::default(),
            max_steps: limits::MAX_STEPS,
        }
    }
}

/// A run sized and checked: what to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPlan {
    /// Its length, s.
    pub duration: f64,
    /// Its steps.
    pub steps: u64,
    /// Its rows.
    pub rows: RunPlan,
    /// The integrator.
    pub integrator: Integrator,
}

impl SimOptions {
    /// Each option within what it takes ([`Opt::range`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        Opt::Tolerance.check(self.tolerance)?;
        Opt::Dt.check(self.dt)?;
        Opt::Duration.check_opt(self.duration)?;
        Opt::TruthRate.check(self.truth_rate)?;
        Opt::EncoderRate.check(self.encoder_rate)?;
        self.flaws.validate()
    }

    /// The integrator the options name.
    pub fn integrator(&self) -> Integrator {
        Integrator::of(self.integrator, self.tolerance)
    }

    /// The run for `params`: `span` is what drives it (a scenario's
    /// duration, or the commands' span from their first stamp), used
    /// unless a duration is given. Refused, before any work, when an
    /// option is out of range, nothing would be simulated, the steps exceed
    /// `max_steps`, or the step is beyond the integrator's stability on
    /// this model.
    pub fn plan(&self, params: &RobotParams, span: f64) -> Result<SimPlan, SimRefused> {
        self.validate()?;
        let duration = match self.duration {
            Some(d) => d,
            None if span > 0.0 && span.is_finite() => span,
            None => return Err(SimRefused::NoSpan),
        };
        if self.dt > duration {
            return Err(SimRefused::StepLongerThanRun {
                dt: self.dt,
                duration,
            });
        }
        let rows = RunPlan::new(duration, self.dt, self.truth_rate, self.encoder_rate)
            .with_imu(params.imu.rate_hz);
        if rows.steps > self.max_steps as f64 {
            return Err(SimRefused::TooManySteps {
                steps: rows.steps,
                limit: self.max_steps,
            });
        }
        let integrator = self.integrator();
        check_step(self.model, &integrator, params, self.dt)?;
        Ok(SimPlan {
            duration,
            steps: rows.steps as u64,
            rows,
            integrator,
        })
    }
}

/// What a simulation did, as one document (docs/RESULTS.md): what
/// `duckiebot simulate --json` prints (with the `files` it wrote) and the
/// Python package's `simulate` returns beside its arrays.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimSummary {
    /// The model.
    pub model: &'static str,
    /// The integrator.
    pub integrator: &'static str,
    /// Steps taken.
    pub steps: u64,
    /// The step, s.
    pub dt: f64,
    /// The run's length, s.
    pub duration: f64,
    /// The true pose at the end.
    pub final_pose: crate::Pose2,
    /// The true path's length, m.
    pub distance: f64,
    /// A scenario's laps begun (one, unless `--duration` repeats it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub laps: Option<u32>,
}

impl SimPlan {
    /// The document of this run of `options`, which ended at `end` after
    /// `distance` m, `ended_at` s after its start (a scenario may end
    /// before the plan: when its motion is over), `laps` of a scenario.
    pub fn summary(
        &self,
        options: &SimOptions,
        end: crate::Pose2,
        distance: f64,
        ended_at: f64,
        laps: Option<u32>,
    ) -> SimSummary {
        let steps = ((ended_at / options.dt).round() as u64).min(self.steps);
        SimSummary {
            model: options.model.name(),
            integrator: self.integrator.name(),
            steps,
            dt: options.dt,
            duration: steps as f64 * options.dt,
            laps,
            // (−0 written as 0.)
            final_pose: crate::Pose2::new(end.x + 0.0, end.y + 0.0, end.theta + 0.0),
            distance,
        }
    }

    /// The error of a run of `options` on `params` that diverged at `at` s.
    pub fn diverged(
        &self,
        options: &SimOptions,
        params: &RobotParams,
        at: f64,
        error: &super::SimError,
    ) -> SimRefused {
        SimRefused::Diverged {
            at,
            error: error.to_string(),
            dt: options.dt,
            fastest: options.model.shortest_time_constant(params),
            robot: params.name.clone(),
        }
    }

    /// Refuses a run whose output (`bytes`, estimated) exceeds `limit`,
    /// the value of `option` (`max_output` for files, `max_memory` for
    /// arrays).
    pub fn check_size(&self, bytes: f64, limit: u64, option: Opt) -> Result<(), SimRefused> {
        if bytes > limit as f64 {
            return Err(SimRefused::TooLarge {
                bytes,
                limit,
                rows: self.rows,
                option,
            });
        }
        Ok(())
    }
}

impl Imperfections {
    /// Each flaw within what it takes ([`Opt::range`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        Opt::Slip.check(self.slip[0])?;
        Opt::Slip.check(self.slip[1])?;
        Opt::SlipNoise.check(self.slip_noise)?;
        Opt::MissedPulse.check(self.missed_pulse)?;
        Opt::TorqueDisturbance.check(self.torque_disturbance)?;
        Ok(())
    }
}

impl RunPlan {
    /// What the run's arrays hold, bytes: 64 per truth row, 32 per encoder
    /// message, 16 per IMU sample.
    pub fn array_bytes(&self) -> f64 {
        64.0 * self.truth_rows + 32.0 * self.events + 16.0 * self.imu_rows
    }
}

/// Refuses a step `integrator` cannot take stably on `model` for
/// `params`: above its stability limit times the model's shortest time
/// constant.
pub fn check_step(
    model: ModelKind,
    integrator: &Integrator,
    params: &RobotParams,
    dt: f64,
) -> Result<(), SimRefused> {
    let (Some(limit), Some(fastest)) = (
        integrator.stability_limit(),
        model.shortest_time_constant(params),
    ) else {
        return Ok(());
    };
    if dt > limit * fastest.seconds {
        return Err(SimRefused::Unstable {
            dt,
            model,
            integrator: *integrator,
            fastest,
            limit,
        });
    }
    Ok(())
}

/// Why a simulation was refused before it ran.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SimRefused {
    /// An option out of range.
    Option(OptionError),
    /// Commands that span no time, and no duration given.
    NoSpan,
    /// A step longer than the run.
    StepLongerThanRun {
        /// s.
        dt: f64,
        /// s.
        duration: f64,
    },
    /// More steps than allowed.
    TooManySteps {
        /// Steps asked for.
        steps: f64,
        /// The limit.
        limit: u64,
    },
    /// A batch of more robot-steps than allowed.
    TooMuchBatchWork {
        /// Robots.
        robots: usize,
        /// Steps of each.
        steps: u64,
    },
    /// A step beyond the integrator's stability.
    Unstable {
        /// s.
        dt: f64,
        /// The model.
        model: ModelKind,
        /// The integrator.
        integrator: Integrator,
        /// The model's shortest time constant.
        fastest: TimeConstant,
        /// The integrator's stability limit, in time constants.
        limit: f64,
    },
    /// The run diverged (found only while running).
    Diverged {
        /// When, s.
        at: f64,
        /// What the simulator said.
        error: String,
        /// The step, s.
        dt: f64,
        /// The model's shortest time constant, if it has one.
        fastest: Option<TimeConstant>,
        /// The robot's name.
        robot: String,
    },
    /// More output than allowed.
    TooLarge {
        /// Estimated, bytes.
        bytes: f64,
        /// The limit, bytes.
        limit: u64,
        /// The run's rows.
        rows: RunPlan,
        /// The option that sets the limit.
        option: Opt,
    },
}

impl Explain for SimRefused {
    fn facts(&self) -> String {
        use crate::Shown;
        match self {
            SimRefused::Option(e) => e.facts(),
            SimRefused::NoSpan => {
                "the commands span no time (one row, or all at one instant)".into()
            }
            SimRefused::StepLongerThanRun { dt, duration } => format!(
                "a step of {} s is longer than the run ({} s): nothing would be simulated",
                Shown(*dt),
                Shown(*duration)
            ),
            SimRefused::TooManySteps { steps, limit } => format!(
                "this run would take {} steps (its duration over the step), more than the limit of {limit}",
                Shown(*steps)
            ),
            SimRefused::TooMuchBatchWork { robots, steps } => format!(
                "{robots} robots × {steps} steps is more than {:e} robot-steps (minutes of work): split the batch",
                limits::MAX_BATCH_WORK
            ),
            SimRefused::Unstable {
                dt,
                model,
                integrator,
                fastest,
                limit,
            } => format!(
                "a step of {dt} s is too long for {} on the {model} model: its shortest time constant is {} ({:.4} s), and {} is stable only for steps up to {limit} times that ({:.4} s); {:.2e} s or less (a tenth of the time constant) is accurate, or dopri5 chooses its own steps",
                integrator.name(),
                fastest.what,
                fastest.seconds,
                integrator.name(),
                limit * fastest.seconds,
                fastest.seconds / 10.0
            ),
            SimRefused::Diverged {
                at,
                error,
                dt,
                fastest,
                robot,
            } => match fastest {
                Some(c) if *dt > c.seconds / 10.0 => format!(
                    "the simulation diverged at t = {at:.3} s ({error}): the model's shortest time constant is {} ({:.4} s), and {:.2e} s or less is a step it takes",
                    c.what,
                    c.seconds,
                    c.seconds / 10.0
                ),
                _ => format!(
                    "the simulation diverged at t = {at:.3} s ({error}): the step is well inside the model's time constants: the robot's physics ({robot}) make this model blow up; check its [physics] values"
                ),
            },
            SimRefused::TooLarge {
                bytes, limit, rows, ..
            } => format!(
                "this run would give about {} ({} truth rows, {} encoder messages, {} IMU samples), more than the limit of {}",
                show_size(*bytes),
                Shown(rows.truth_rows),
                Shown(rows.events),
                Shown(rows.imu_rows),
                show_size(*limit as f64)
            ),
        }
    }

    fn remedies(&self) -> &[Remedy] {
        match self {
            SimRefused::Option(_)
            | SimRefused::StepLongerThanRun { .. }
            | SimRefused::TooMuchBatchWork { .. } => &[],
            SimRefused::NoSpan => &[Remedy::Give(Opt::Duration)],
            SimRefused::TooManySteps { .. } => &[
                Remedy::Raise(Opt::Dt),
                Remedy::Lower(Opt::Duration),
                Remedy::Raise(Opt::MaxSteps),
            ],
            SimRefused::Unstable { .. } => &[
                Remedy::Lower(Opt::Dt),
                Remedy::Set(Opt::Integrator, "dopri5"),
            ],
            SimRefused::Diverged { dt, fastest, .. } => match fastest {
                Some(c) if *dt > c.seconds / 10.0 => &[
                    Remedy::Lower(Opt::Dt),
                    Remedy::Set(Opt::Integrator, "dopri5"),
                ],
                _ => &[],
            },
            SimRefused::TooLarge { option, .. } => match option {
                Opt::MaxMemory => &[
                    Remedy::Lower(Opt::TruthRate),
                    Remedy::Lower(Opt::EncoderRate),
                    Remedy::Lower(Opt::Duration),
                    Remedy::Raise(Opt::MaxMemory),
                ],
                _ => &[
                    Remedy::Lower(Opt::TruthRate),
                    Remedy::Lower(Opt::EncoderRate),
                    Remedy::Lower(Opt::Duration),
                    Remedy::Raise(Opt::MaxOutput),
                ],
            },
        }
    }

    fn option(&self) -> Option<&OptionError> {
        match self {
            SimRefused::Option(e) => Some(e),
            _ => None,
        }
    }
}

impl fmt::Display for SimRefused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.explain(&Plain))
    }
}

impl std::error::Error for SimRefused {}

impl From<OptionError> for SimRefused {
    fn from(e: OptionError) -> Self {
        SimRefused::Option(e)
    }
}

/// A size for messages: `2.0 GB`, `512 MB`, `800 B`, `8e301 B`.
fn show_size(b: f64) -> String {
    if b >= 1e15 {
        format!("{b:.1e} B")
    } else if b >= 1e12 {
        format!("{:.1} TB", b / 1e12)
    } else if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.0} MB", b / 1e6)
    } else {
        format!("{b:.0} B")
    }
}
