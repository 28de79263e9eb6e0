//! `reproduce pendulum` (docs/model.md §8, paper Fig. 5b/5c): runs of multi-task policy
//! iteration with STL, SCMTL and MCMTL on the same tasks and samples, in parallel over runs.
//!
//! Flow: [`PendulumConfig`] (raw, defaults from [`crate::experiment::paper`]) →
//! [`PendulumConfig::validate`] → [`PendulumSettings`] (recorded in every output) → [`run`]
//! (parallel over runs, [`run_one`] each) → [`PendulumReport`].
//!
//! Every run is a pure function of the settings and its seed (derived from the master seed
//! and the run index), so the results do not depend on the thread count, and a [`Shard`]
//! of the runs, merged with the other shards by [`merge`], gives the single run's report.

mod cells;
mod check;
mod figures;
mod report;
mod transfer;

use std::path::PathBuf;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::env::{PendulumClasses, default_classes};
use crate::error::{Error, Result};
use crate::experiment::files::read_json_file;
use crate::experiment::paper;
use crate::experiment::parallel::{ordered_map, resolve_threads};
use crate::experiment::reproduce::{
    Shard, ShardedSettings, at_least_one, grid, runs_in_range, sort_shards,
};
use crate::inference::AveragingSettings;
use crate::model::ModelSettings;
use crate::rl::EvaluationSettings;

pub use cells::{
    CellResult, PartitionLogJoint, RunResult, run_cell, run_one, run_seed, run_settings, run_tasks,
};
pub use report::PendulumReport;
pub use transfer::{TransferCell, TransferRun, TransferSettings, run_transfer};

/// Which figure(s) to reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Figure {
    /// Balanced steps vs N at fixed M.
    Fig5b,
    /// Area ratio vs M.
    Fig5c,
    /// Both.
    All,
    /// Transfer to new tasks (docs/model.md §10.14).
    Transfer,
}

impl Figure {
    /// Whether Fig. 5b is part of it.
    pub fn has_5b(self) -> bool {
        matches!(self, Figure::Fig5b | Figure::All)
    }

    /// Whether Fig. 5c is part of it.
    pub fn has_5c(self) -> bool {
        matches!(self, Figure::Fig5c | Figure::All)
    }
}

/// The raw configuration; `None` takes the paper's value ([`paper::PENDULUM_FULL`], or
/// [`paper::PENDULUM_QUICK`] when `quick`). Errors of [`PendulumConfig::validate`] name
/// these fields.
#[derive(Debug, Clone, PartialEq)]
pub struct PendulumConfig {
    /// Figure(s).
    pub figure: Figure,
    /// Independent runs.
    pub runs: Option<usize>,
    /// Tasks M of Fig. 5b.
    pub tasks: Option<usize>,
    /// Samples per task N (at least two values for Fig. 5c: its area spans them).
    pub samples: Option<Vec<usize>>,
    /// Task counts M of Fig. 5c.
    pub task_counts: Option<Vec<usize>>,
    /// Master seed; run r uses a seed derived from (seed, r).
    pub seed: u64,
    /// Policy-iteration steps.
    pub iterations: Option<usize>,
    /// Worker threads (all cores when `None`); results do not depend on it.
    pub threads: Option<usize>,
    /// The reduced defaults of [`paper::PENDULUM_QUICK`].
    pub quick: bool,
    /// A task-classes JSON file instead of the paper's two classes.
    pub task_classes: Option<PathBuf>,
    /// The model of every learner (docs/model.md §10).
    pub model: ModelSettings,
    /// Only this shard's block of runs (`None`: every run).
    pub shard: Option<Shard>,
    /// MCMTL's kept draws and point partition (docs/model.md §10.5).
    pub averaging: AveragingSettings,
    /// New tasks per run of the transfer figure.
    pub new_tasks: Option<usize>,
    /// Samples per new task of the transfer figure.
    pub new_samples: Option<Vec<usize>>,
}

impl Default for PendulumConfig {
    /// Both figures at paper scale, seed [`paper::SEED`].
    fn default() -> Self {
        PendulumConfig {
            figure: Figure::All,
            runs: None,
            tasks: None,
            samples: None,
            task_counts: None,
            seed: paper::SEED,
            iterations: None,
            threads: None,
            quick: false,
            task_classes: None,
            model: ModelSettings::paper(),
            shard: None,
            averaging: AveragingSettings::default(),
            new_tasks: None,
            new_samples: None,
        }
    }
}

/// The validated configuration of a reproduction, recorded in every output.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumSettings {
    /// Figure(s).
    pub figure: Figure,
    /// Runs.
    pub runs: usize,
    /// M of Fig. 5b.
    pub tasks: usize,
    /// N values, ascending.
    pub samples: Vec<usize>,
    /// M values of Fig. 5c, ascending.
    pub task_counts: Vec<usize>,
    /// Master seed.
    pub seed: u64,
    /// Policy-iteration steps.
    pub iterations: usize,
    /// Worker threads used.
    pub threads: usize,
    /// The task classes.
    pub classes: PendulumClasses,
    /// Evaluation episodes and cap.
    pub evaluation: EvaluationSettings,
    /// The model of every learner; omitted for the paper's model.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// The shard of the runs this report holds; omitted when it holds every run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
    /// MCMTL's kept draws and point partition.
    #[serde(default)]
    pub averaging: AveragingSettings,
    /// The new tasks of the transfer figure; omitted for the other figures.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<TransferSettings>,
}

impl ShardedSettings for PendulumSettings {
    fn shard(&self) -> Option<Shard> {
        self.shard
    }

    fn threads(&self) -> usize {
        self.threads
    }

    fn whole(&self, threads: usize) -> Self {
        PendulumSettings {
            shard: None,
            threads,
            ..self.clone()
        }
    }
}

impl PendulumConfig {
    /// Resolves the defaults, reads the classes and checks every field.
    pub fn validate(&self) -> Result<PendulumSettings> {
        let scale = if self.quick {
            paper::PENDULUM_QUICK
        } else {
            paper::PENDULUM_FULL
        };
        let runs = runs_in_range(self.runs.unwrap_or(scale.runs), "runs")?;
        let iterations = at_least_one(
            self.iterations.unwrap_or(paper::POLICY_ITERATIONS),
            "iterations",
        )?;
        let tasks = at_least_one(self.tasks.unwrap_or(paper::PENDULUM_TASKS), "tasks")?;
        let samples = grid(self.samples.as_deref(), scale.samples, "samples")?;
        check_samples_span(self.figure, &samples, "samples")?;
        let task_counts = grid(
            self.task_counts.as_deref(),
            scale.task_counts,
            "task_counts",
        )?;
        let threads = resolve_threads(self.threads, "threads")?;
        let classes = match &self.task_classes {
            Some(path) => PendulumClasses::from_json(
                &read_json_file(path, "task_classes")?,
                &path.display().to_string(),
            )?,
            None => default_classes(),
        };
        Ok(PendulumSettings {
            figure: self.figure,
            runs,
            tasks,
            samples,
            task_counts,
            seed: self.seed,
            iterations,
            threads,
            classes,
            evaluation: EvaluationSettings::default(),
            model: {
                self.model.validate()?;
                self.model
            },
            shard: self.shard.map(|s| s.validate(runs)).transpose()?,
            averaging: {
                self.averaging.validate()?;
                self.averaging
            },
            transfer: self.transfer_settings()?,
        })
    }

    /// The new tasks of `--figure transfer`; `new_tasks` and `new_samples` belong to it alone.
    fn transfer_settings(&self) -> Result<Option<TransferSettings>> {
        if self.figure != Figure::Transfer {
            for (field, given) in [
                ("new_tasks", self.new_tasks.is_some()),
                ("new_samples", self.new_samples.is_some()),
            ] {
                if given {
                    return Err(Error::invalid(field, "applies to the transfer figure only"));
                }
            }
            return Ok(None);
        }
        let default = if self.quick {
            paper::PENDULUM_NEW_TASKS_QUICK
        } else {
            paper::PENDULUM_NEW_TASKS
        };
        Ok(Some(TransferSettings {
            new_tasks: at_least_one(self.new_tasks.unwrap_or(default), "new_tasks")?,
            new_samples: grid(
                self.new_samples.as_deref(),
                paper::PENDULUM_NEW_SAMPLES,
                "new_samples",
            )?,
        }))
    }
}

/// Checks that `samples` has the two values Fig. 5c's area spans when `figure` includes
/// it (Fig. 5b alone takes a single N); errors name `field`.
pub(crate) fn check_samples_span(figure: Figure, samples: &[usize], field: &str) -> Result<()> {
    if figure.has_5c() && samples.len() < 2 {
        return Err(Error::invalid(
            field,
            "needs at least two values for Fig. 5c (its area spans the N range)",
        ));
    }
    Ok(())
}

impl PendulumSettings {
    /// The (M, N) cells a run must compute, M then N ascending.
    pub fn cells(&self) -> Vec<(usize, usize)> {
        let mut ms: Vec<usize> = Vec::new();
        if self.figure.has_5b() {
            ms.push(self.tasks);
        }
        if self.figure.has_5c() {
            ms.extend(&self.task_counts);
        }
        ms.sort_unstable();
        ms.dedup();
        ms.iter()
            .flat_map(|&m| self.samples.iter().map(move |&n| (m, n)))
            .collect()
    }
}

/// Runs every run (or the shard's block of runs) on `settings.threads` workers;
/// `progress(done, total)` follows the runs. The report is identical for every thread count
/// (timing aside).
pub fn run(
    settings: &PendulumSettings,
    progress: impl FnMut(usize, usize) + Send,
) -> Result<PendulumReport> {
    let start = Instant::now();
    let runs: Vec<usize> = match settings.shard {
        Some(shard) => shard.runs(settings.runs).collect(),
        None => (0..settings.runs).collect(),
    };
    let runs = ordered_map(
        &runs,
        settings.threads,
        |_| 0,
        |&run| run_one(settings, run),
        progress,
    )?;
    Ok(PendulumReport {
        config: settings.clone(),
        wall_seconds: start.elapsed().as_secs_f64(),
        runs,
    })
}

/// Reassembles the shards `1..=N` of one reproduction (any order) into the report of a
/// single run: the same configuration (the first shard's thread count), every run in order,
/// and as wall time the sum of the shards'. Field `shard` names what does not fit: a report
/// without a shard, a missing or repeated shard, or configurations that differ.
pub fn merge(mut parts: Vec<PendulumReport>) -> Result<PendulumReport> {
    let config = sort_shards(&mut parts, |p| &p.config)?;
    let wall_seconds = parts.iter().map(|p| p.wall_seconds).sum();
    let runs: Vec<RunResult> = parts.into_iter().flat_map(|p| p.runs).collect();
    if !runs.iter().map(|r| r.run).eq(0..config.runs) {
        return Err(Error::invalid(
            "shard",
            format!("the shards do not hold runs 0..{} in order", config.runs),
        ));
    }
    Ok(PendulumReport {
        config,
        wall_seconds,
        runs,
    })
}

#[cfg(test)]
mod tests;
