//! Many robots in one call: parameter sweeps and Monte Carlo runs.
//!
//! Every robot is simulated alone, its random parts seeded from the batch
//! seed and its index, so the results do not depend on how many threads run
//! them (with the `parallel` feature, on all cores through rayon). The
//! `kinematic` model with the `euler` integrator and no slip noise runs on a
//! vectorised path over many robots at once; the others step a
//! [`Simulator`] per robot.

use super::model::{Command, Imperfections, Model, ModelKind};
use super::options::{SimRefused, check_step};
use super::{SimError, Simulator};
use crate::Shown;
use crate::integrate::Integrator;
use crate::options::{Allowed, Opt, OptionError, limits};
use crate::params::RobotParams;
use crate::pose::{Pose2, Twist2};

/// One robot of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchRobot {
    /// Its (true) parameters.
    pub params: RobotParams,
    /// Its flaws.
    pub flaws: Imperfections,
}

/// What every robot of the batch does.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchSpec {
    /// The model.
    pub model: ModelKind,
    /// The integrator.
    pub integrator: Integrator,
    /// Time step, s.
    pub dt: f64,
    /// Number of steps.
    pub steps: u64,
    /// Commands `(t, command)`, each held until the next (at rest before
    /// the first).
    pub commands: Vec<(f64, Command)>,
    /// Batch seed; robot i is seeded from (seed, i).
    pub seed: u64,
}

/// A robot's state at the end of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchResult {
    /// Final pose.
    pub pose: Pose2,
    /// Final ground twist.
    pub twist: Twist2,
}

/// A batch, or a robot of it (by its index), that could not be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{error}", index.map_or(String::new(), |i| format!("robot {i}: ")))]
pub struct BatchError {
    /// The robot's index in the batch; `None` for the whole batch.
    pub index: Option<usize>,
    /// Why.
    pub error: SimError,
}

impl BatchSpec {
    /// The batch checked before any work, by the rules of a single run:
    /// the step and the duration within their ranges, dopri5's tolerance,
    /// at most [`limits::MAX_BATCH_WORK`] robot-steps, and every robot's
    /// flaws and stable step ([`check_step`]); an error names the robot.
    pub fn validate(&self, robots: &[BatchRobot]) -> Result<(), BatchError> {
        let whole = |e: SimRefused| BatchError {
            index: None,
            error: SimError::Refused(e),
        };
        Opt::Dt.check(self.dt).map_err(|e| whole(e.into()))?;
        let span = self.steps as f64 * self.dt;
        if self.steps == 0 || !Opt::Duration.range().expect("a range").contains(span) {
            return Err(whole(
                OptionError::new(
                    Opt::Steps,
                    format!(
                        "{} (of {} s: {} s)",
                        self.steps,
                        Shown(self.dt),
                        Shown(span)
                    ),
                    Allowed::Words("at least one step, and at most 1e9 s of them"),
                )
                .into(),
            ));
        }
        if let Integrator::Dopri5 { atol, rtol } = self.integrator {
            Opt::Tolerance.check(atol).map_err(|e| whole(e.into()))?;
            Opt::Tolerance.check(rtol).map_err(|e| whole(e.into()))?;
        }
        let work = self.steps as f64 * robots.len() as f64;
        if work > limits::MAX_BATCH_WORK {
            return Err(whole(SimRefused::TooMuchBatchWork {
                robots: robots.len(),
                steps: self.steps,
            }));
        }
        for (index, r) in robots.iter().enumerate() {
            let refused = |e: SimRefused| BatchError {
                index: Some(index),
                error: SimError::Refused(e),
            };
            r.flaws.validate().map_err(|e| refused(e.into()))?;
            check_step(self.model, &self.integrator, &r.params, self.dt).map_err(refused)?;
        }
        Ok(())
    }
}

/// Robots per unit of work.
const CHUNK: usize = 256;

/// The seed of robot `index` (SplitMix64 of the pair).
pub fn robot_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs every robot of `robots` as `spec` says; results in the same order.
pub fn simulate_batch(
    robots: &[BatchRobot],
    spec: &BatchSpec,
) -> Result<Vec<BatchResult>, BatchError> {
    spec.validate(robots)?;
    if spec
        .commands
        .iter()
        .any(|(t, c)| !t.is_finite() || !c.is_finite())
    {
        return Err(BatchError {
            index: None,
            error: SimError::NonFiniteCommand,
        });
    }
    let run_chunk = |(k, chunk): (usize, &[BatchRobot])| run_chunk(k * CHUNK, chunk, spec);
    #[cfg(feature = "parallel")]
    let parts: Vec<_> = {
        use rayon::prelude::*;
        robots
            .par_chunks(CHUNK)
            .enumerate()
            .map(run_chunk)
            .collect()
    };
    #[cfg(not(feature = "parallel"))]
    let parts: Vec<_> = robots.chunks(CHUNK).enumerate().map(run_chunk).collect();
    let mut out = Vec::with_capacity(robots.len());
    for part in parts {
        out.extend(part?);
    }
    Ok(out)
}

fn run_chunk(
    first: usize,
    chunk: &[BatchRobot],
    spec: &BatchSpec,
) -> Result<Vec<BatchResult>, BatchError> {
    let fast = spec.model == ModelKind::Kinematic
        && spec.integrator == Integrator::Euler
        && chunk.iter().all(|r| r.flaws.slip_noise == 0.0);
    // Validate every robot as the simulator would.
    let sims: Vec<Simulator> = chunk
        .iter()
        .enumerate()
        .map(|(i, r)| {
            Simulator::new(
                &r.params,
                spec.model,
                spec.integrator,
                r.flaws,
                robot_seed(spec.seed, first + i),
            )
            .map_err(|error| BatchError {
                index: Some(first + i),
                error,
            })
        })
        .collect::<Result<_, _>>()?;
    if fast {
        return Ok(kinematic_chunk(chunk, spec));
    }
    sims.into_iter()
        .enumerate()
        .map(|(i, mut sim)| {
            let mut next = 0;
            for _ in 0..spec.steps {
                while next < spec.commands.len() && spec.commands[next].0 <= sim.time() + 1e-12 {
                    sim.command(spec.commands[next].1)
                        .map_err(|error| BatchError {
                            index: Some(first + i),
                            error,
                        })?;
                    next += 1;
                }
                sim.step(spec.dt).map_err(|error| BatchError {
                    index: Some(first + i),
                    error,
                })?;
            }
            let s = sim.sample();
            Ok(BatchResult {
                pose: s.pose,
                twist: s.twist,
            })
        })
        .collect()
}

/// The kinematic model under Euler for a chunk of robots, structure of
/// arrays: the same arithmetic as [`Simulator::step`] (the exact arc with a
/// cached heading rotation), laid out so that one step of all robots is a
/// loop the compiler vectorises.
fn kinematic_chunk(chunk: &[BatchRobot], spec: &BatchSpec) -> Vec<BatchResult> {
    let n = chunk.len();
    let models: Vec<Model> = chunk
        .iter()
        .map(|r| Model::new(ModelKind::Kinematic, &r.params, r.flaws))
        .collect();
    let (mut x, mut y, mut th) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut c, mut s) = (vec![1.0; n], vec![0.0; n]);
    // Per robot: travel and turn per step under the command in force.
    let (mut d, mut w) = (vec![0.0; n], vec![0.0; n]);
    let (mut v_now, mut w_now) = (vec![0.0; n], vec![0.0; n]);
    let set =
        |command: Command, d: &mut [f64], w: &mut [f64], v_now: &mut [f64], w_now: &mut [f64]| {
            for i in 0..n {
                let m = models[i].motion(&[0.0; 9], &models[i].actuation(command), [0.0; 2]);
                (v_now[i], w_now[i]) = (m.v, m.omega);
                (d[i], w[i]) = (m.v * spec.dt, m.omega * spec.dt);
            }
        };
    set(Command::STOP, &mut d, &mut w, &mut v_now, &mut w_now);
    let mut next = 0;
    let mut t = 0.0;
    let mut since_resync = 0u32;
    for _ in 0..spec.steps {
        let mut changed = None;
        while next < spec.commands.len() && spec.commands[next].0 <= t + 1e-12 {
            changed = Some(spec.commands[next].1);
            next += 1;
        }
        if let Some(command) = changed {
            set(command, &mut d, &mut w, &mut v_now, &mut w_now);
        }
        for i in 0..n {
            let (a, b) = crate::integrate::arc_series(w[i]);
            // Robots turning more than the series covers in one step take
            // the exact branch.
            let (a, b) = if crate::integrate::series_holds(w[i]) {
                (a, b)
            } else {
                crate::integrate::arc_trig(w[i])
            };
            let (cos_d, sin_d) = (1.0 - w[i] * b, w[i] * a);
            let (f, l) = (d[i] * a, d[i] * b);
            x[i] += c[i] * f - s[i] * l;
            y[i] += s[i] * f + c[i] * l;
            th[i] += w[i];
            let cn = c[i] * cos_d - s[i] * sin_d;
            s[i] = s[i] * cos_d + c[i] * sin_d;
            c[i] = cn;
        }
        since_resync += 1;
        if since_resync >= 1024 {
            since_resync = 0;
            for i in 0..n {
                (s[i], c[i]) = th[i].sin_cos();
            }
        }
        t += spec.dt;
    }
    (0..n)
        .map(|i| BatchResult {
            pose: Pose2::new(x[i], y[i], th[i]),
            twist: Twist2::new(v_now[i], w_now[i]),
        })
        .collect()
}
