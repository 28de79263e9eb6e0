//! `reproduce regression`: the regression benchmark of the paper's §6.1 (docs/model.md §7).
//!
//! - E1: all tasks from one class; SCMTL vs STL over the (N, M) grid, for every class.
//! - E2: tasks from the four classes drawn uniformly; SCMTL, MCMTL and MCMTL given the true
//!   assignment ("oracle") vs STL; MCMTL's number of classes and adjusted Rand index.
//! - E3: after each symmetric run, new tasks (N = 20) transferred from M training tasks;
//!   SCMTL vs MCMTL transfer improvement over STL on the new task.
//!
//! Flow: [`RegressionConfig`] (raw, defaults from [`crate::experiment::paper`]) →
//! [`RegressionConfig::validate`] → [`RegressionSettings`] (recorded in every output) →
//! [`run`] (parallel over [`Job`]s) → [`RegressionReport`].
//!
//! Reproducibility (docs/model.md §9): each job uses only random streams derived from
//! `(seed, run, scope, purpose, index)`, and results are assembled by job index, so the
//! output is identical for every thread count. So a [`Shard`] of the runs (`--shard I/N`)
//! computes exactly the single run's values of its runs, and [`merge`] reassembles the
//! shards' reports (read back from their `results.json`) into the single run's report.

mod check;
mod figures;
mod jobs;
mod report;

use std::path::PathBuf;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::benchmark::RegressionClasses;
use crate::error::{Error, Result};
use crate::experiment::files::read_json_file;
use crate::experiment::paper;
use crate::experiment::parallel::{ordered_map, resolve_threads};
use crate::experiment::reproduce::{
    Shard, ShardedSettings, at_least_one, grid, runs_in_range, sort_shards,
};
use crate::inference::{
    AveragingSettings, EmSettings, InitialAssignment, McmtlSettings, PointPartition, TransferMode,
};
use crate::model::{Hyperprior, HyperpriorConfig, ModelSettings};

pub use jobs::{FourClassCell, Job, JobContext, JobOutput, OneClassCell, TransferCell};
pub use report::{CellKey, ClassScope, Metric, RegressionReport, ResultRow};

/// One of the three regression experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Experiment {
    /// One class: SCMTL vs STL.
    E1,
    /// Four classes: SCMTL, MCMTL, oracle vs STL.
    E2,
    /// Transfer to new tasks.
    E3,
}

impl Experiment {
    /// E1, E2, E3.
    pub const ALL: [Experiment; 3] = [Experiment::E1, Experiment::E2, Experiment::E3];
}

impl std::fmt::Display for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Experiment::E1 => "e1",
            Experiment::E2 => "e2",
            Experiment::E3 => "e3",
        })
    }
}

/// The raw configuration; `None` takes the paper's value ([`paper::REGRESSION_FULL`], or
/// [`paper::REGRESSION_QUICK`] when `quick`). Errors of [`RegressionConfig::validate`] name
/// these fields.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionConfig {
    /// The experiments to run (order and repeats do not matter).
    pub experiments: Vec<Experiment>,
    /// Independent runs per cell.
    pub runs: Option<usize>,
    /// Samples per task N of E1/E2.
    pub grid_n: Option<Vec<usize>>,
    /// Tasks M of E1/E2.
    pub grid_m: Option<Vec<usize>>,
    /// Training tasks M of E3.
    pub grid_m_transfer: Option<Vec<usize>>,
    /// The seed of every random stream.
    pub seed: u64,
    /// Worker threads (all cores when `None`); results do not depend on it.
    pub threads: Option<usize>,
    /// The reduced defaults of [`paper::REGRESSION_QUICK`].
    pub quick: bool,
    /// A task-classes JSON file instead of the built-in classes of docs/model.md §7.
    pub classes: Option<PathBuf>,
    /// New tasks per E3 run.
    pub transfer_tasks: Option<usize>,
    /// Gibbs sweeps per task and outer iteration.
    pub gibbs_per_task: Option<usize>,
    /// The model of every learner (docs/model.md §10).
    pub model: ModelSettings,
    /// MCMTL's kept draws and point partition (docs/model.md §10.5).
    pub averaging: AveragingSettings,
    /// E3's MCMTL transfer.
    pub transfer: TransferMode,
    /// Only this shard's block of runs (`None`: every run).
    pub shard: Option<Shard>,
}

impl Default for RegressionConfig {
    /// Every experiment at paper scale, seed [`paper::SEED`].
    fn default() -> Self {
        RegressionConfig {
            experiments: Experiment::ALL.to_vec(),
            runs: None,
            grid_n: None,
            grid_m: None,
            grid_m_transfer: None,
            seed: paper::SEED,
            threads: None,
            quick: false,
            classes: None,
            transfer_tasks: None,
            gibbs_per_task: None,
            model: ModelSettings::paper(),
            averaging: AveragingSettings::default(),
            transfer: TransferMode::default(),
            shard: None,
        }
    }
}

/// MCMTL settings as recorded in outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct McmtlConfig {
    /// τ.
    pub tau: f64,
    /// n_outer.
    pub n_outer: usize,
    /// Gibbs sweeps per outer iteration = gibbs_per_task × M.
    pub gibbs_per_task: usize,
    /// The initial assignment.
    pub init: InitialAssignment,
    /// The model of every learner; omitted for the paper's model.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// Burn-in fraction of the last outer iteration (docs/model.md §10.5).
    pub burn_in: f64,
    /// Thinning Δ of the kept draws.
    pub thin: usize,
    /// The returned partition.
    pub partition: PointPartition,
    /// E3's MCMTL transfer.
    pub transfer: TransferMode,
}

/// EM settings as recorded in outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmConfig {
    /// ε_EM.
    pub tolerance: f64,
    /// The iteration cap.
    pub max_iterations: usize,
}

/// The validated configuration of a run; with the seed it determines every number. It is
/// what `results.json` records and reads back ([`RegressionSettings::mcmtl_settings`] and
/// [`RegressionSettings::prior`] rebuild the learners' settings from it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressionSettings {
    /// E1, E2, E3 in order, each at most once.
    pub experiments: Vec<Experiment>,
    /// Independent runs.
    pub runs: usize,
    /// Samples per task of E1/E2, ascending.
    pub grid_n: Vec<usize>,
    /// Tasks of E1/E2, ascending.
    pub grid_m: Vec<usize>,
    /// Training tasks of E3, ascending.
    pub grid_m_transfer: Vec<usize>,
    /// New tasks per E3 run.
    pub transfer_tasks: usize,
    /// Samples per task in E3.
    pub transfer_samples: usize,
    /// Test inputs per run for the MSE.
    pub test_points: usize,
    /// The seed.
    pub seed: u64,
    /// Worker threads (does not affect results).
    pub threads: usize,
    /// Whether the `quick` defaults were used.
    pub quick: bool,
    /// Where the classes came from: `built-in` or the file path.
    pub classes_source: String,
    /// The task classes.
    pub classes: RegressionClasses,
    /// The hyper-prior ψ0.
    pub hyperprior: HyperpriorConfig,
    /// MCMTL settings.
    pub mcmtl: McmtlConfig,
    /// EM settings.
    pub em: EmConfig,
    /// The shard of the runs this report holds; omitted when it holds every run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<Shard>,
}

impl ShardedSettings for RegressionSettings {
    fn shard(&self) -> Option<Shard> {
        self.shard
    }

    fn threads(&self) -> usize {
        self.threads
    }

    fn whole(&self, threads: usize) -> Self {
        RegressionSettings {
            shard: None,
            threads,
            ..self.clone()
        }
    }
}

impl RegressionConfig {
    /// Resolves the defaults, reads the classes and checks every field.
    pub fn validate(&self) -> Result<RegressionSettings> {
        let scale = if self.quick {
            paper::REGRESSION_QUICK
        } else {
            paper::REGRESSION_FULL
        };
        let runs = runs_in_range(self.runs.unwrap_or(scale.runs), "runs")?;
        let grid_n = grid(self.grid_n.as_deref(), scale.grid_n, "grid_n")?;
        let grid_m = grid(self.grid_m.as_deref(), scale.grid_m, "grid_m")?;
        let grid_m_transfer = grid(
            self.grid_m_transfer.as_deref(),
            scale.grid_m_transfer,
            "grid_m_transfer",
        )?;
        let transfer_tasks = at_least_one(
            self.transfer_tasks.unwrap_or(paper::TRANSFER_TASKS),
            "transfer_tasks",
        )?;
        let threads = resolve_threads(self.threads, "threads")?;
        let mut experiments = self.experiments.clone();
        experiments.sort_unstable();
        experiments.dedup();
        if experiments.is_empty() {
            return Err(Error::invalid(
                "experiments",
                "needs at least one of e1, e2, e3",
            ));
        }
        let (classes, classes_source) = match &self.classes {
            None => (RegressionClasses::spec_default()?, "built-in".to_string()),
            Some(path) => {
                let text = read_json_file(path, "classes")?;
                let classes = RegressionClasses::from_json(&text).map_err(|e| {
                    Error::invalid(format!("classes {}", path.display()), e.to_string())
                })?;
                (classes, path.display().to_string())
            }
        };
        let prior = paper::REGRESSION_PRIOR.hyperprior()?;
        let mut mcmtl = paper::regression_mcmtl();
        if let Some(g) = self.gibbs_per_task {
            mcmtl.gibbs_per_task = g;
        }
        mcmtl.model = self.model;
        mcmtl.averaging = self.averaging;
        mcmtl.validate()?;
        Ok(RegressionSettings {
            experiments,
            runs,
            grid_n,
            grid_m,
            grid_m_transfer,
            transfer_tasks,
            transfer_samples: paper::TRANSFER_SAMPLES,
            test_points: paper::TEST_POINTS,
            seed: self.seed,
            threads,
            quick: self.quick,
            classes_source,
            classes,
            hyperprior: HyperpriorConfig::from(&prior),
            mcmtl: McmtlConfig {
                tau: mcmtl.tau,
                n_outer: mcmtl.n_outer,
                gibbs_per_task: mcmtl.gibbs_per_task,
                init: mcmtl.init,
                model: mcmtl.model,
                burn_in: mcmtl.averaging.burn_in,
                thin: mcmtl.averaging.thin,
                partition: mcmtl.averaging.point,
                transfer: self.transfer,
            },
            em: EmConfig {
                tolerance: mcmtl.em.tolerance,
                max_iterations: mcmtl.em.max_iterations,
            },
            shard: self.shard.map(|s| s.validate(runs)).transpose()?,
        })
    }
}

impl RegressionSettings {
    /// The EM settings of STL, SCMTL and the oracle.
    pub fn em(&self) -> EmSettings {
        EmSettings {
            tolerance: self.em.tolerance,
            max_iterations: self.em.max_iterations,
        }
    }

    /// The MCMTL settings recorded in [`RegressionSettings::mcmtl`] (EM settings inside).
    pub fn mcmtl_settings(&self) -> McmtlSettings {
        let m = &self.mcmtl;
        McmtlSettings {
            tau: m.tau,
            n_outer: m.n_outer,
            gibbs_per_task: m.gibbs_per_task,
            init: m.init,
            em: self.em(),
            model: m.model,
            averaging: AveragingSettings {
                burn_in: m.burn_in,
                thin: m.thin,
                point: m.partition,
            },
        }
    }

    /// ψ0, validated from [`RegressionSettings::hyperprior`].
    pub fn prior(&self) -> Result<Hyperprior> {
        self.hyperprior.validate()
    }

    /// What every job reads, with `prior` = [`RegressionSettings::prior`].
    pub fn context<'a>(&'a self, prior: &'a Hyperprior) -> JobContext<'a> {
        JobContext {
            classes: &self.classes,
            prior,
            em: self.em(),
            mcmtl: self.mcmtl_settings(),
            transfer: self.mcmtl.transfer,
            seed: self.seed,
            grid_m: &self.grid_m,
            grid_m_transfer: &self.grid_m_transfer,
            test_points: self.test_points,
            transfer_tasks: self.transfer_tasks,
            transfer_samples: self.transfer_samples,
        }
    }

    /// The runs this configuration computes: the shard's block, or every run.
    pub fn run_indices(&self) -> std::ops::Range<usize> {
        match self.shard {
            Some(shard) => shard.runs(self.runs),
            None => 0..self.runs,
        }
    }

    /// Every job of [`RegressionSettings::run_indices`], in the canonical order used to
    /// assemble results (experiment, run, class, N).
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for experiment in &self.experiments {
            for run in self.run_indices() {
                match experiment {
                    Experiment::E1 => {
                        for class in 0..self.classes.len() {
                            for &n in &self.grid_n {
                                jobs.push(Job::OneClass { class, run, n });
                            }
                        }
                    }
                    Experiment::E2 => {
                        for &n in &self.grid_n {
                            jobs.push(Job::FourClasses { run, n });
                        }
                    }
                    Experiment::E3 => jobs.push(Job::Transfer { run }),
                }
            }
        }
        jobs
    }
}

/// Runs every job on `settings.threads` workers and assembles the report;
/// `progress(done, total)` follows the jobs. Results do not depend on the thread count.
pub fn run(
    settings: &RegressionSettings,
    progress: impl FnMut(usize, usize) + Send,
) -> Result<RegressionReport> {
    let start = Instant::now();
    let prior = settings.prior()?;
    let ctx = settings.context(&prior);
    let outputs = ordered_map(
        &settings.jobs(),
        settings.threads,
        |job| job.cost(&ctx),
        |job| job.run(&ctx),
        progress,
    )?;
    Ok(RegressionReport::new(
        settings,
        &outputs,
        start.elapsed().as_secs_f64(),
    ))
}

/// Reassembles the shards `1..=N` of one reproduction (any order) into the report of a
/// single run: the same configuration (the first shard's thread count), each row's values of
/// every shard in run order with the summary recomputed from them, and as wall time the sum
/// of the shards'. Field `shard` names what does not fit: a report without a shard, a
/// missing or repeated shard, configurations that differ, or a shard whose rows do not hold
/// the values of its runs.
pub fn merge(mut parts: Vec<RegressionReport>) -> Result<RegressionReport> {
    let config = sort_shards(&mut parts, |p| &p.config)?;
    let mut rows: Vec<ResultRow> = parts[0]
        .rows
        .iter()
        .map(|r| ResultRow {
            values: Vec::with_capacity(config.runs),
            ..r.clone()
        })
        .collect();
    for part in &parts {
        let shard = part.config.shard.unwrap_or(Shard { index: 1, count: 1 });
        let runs = shard.runs(config.runs).len();
        let fits = part.rows.len() == rows.len()
            && rows
                .iter()
                .zip(&part.rows)
                .all(|(row, p)| row.key() == p.key() && p.values.len() == runs);
        if !fits {
            return Err(Error::invalid(
                "shard",
                format!(
                    "shard {}/{} does not hold {runs} values in each cell of the other shards",
                    shard.index, shard.count
                ),
            ));
        }
        for (row, p) in rows.iter_mut().zip(&part.rows) {
            row.values.extend(&p.values);
        }
    }
    for row in &mut rows {
        row.summary = MeanSe::of(&row.values);
    }
    Ok(RegressionReport {
        config,
        wall_seconds: parts.iter().map(|p| p.wall_seconds).sum(),
        rows,
    })
}

#[cfg(test)]
mod tests;
