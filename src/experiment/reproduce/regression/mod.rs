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
//! output is identical for every thread count.

mod figures;
mod jobs;
mod report;

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;

use crate::benchmark::RegressionClasses;
use crate::error::{Error, Result};
use crate::experiment::paper;
use crate::experiment::parallel::{ordered_map, resolve_threads};
use crate::experiment::reproduce::{at_least_one, grid};
use crate::inference::{
    AveragingSettings, EmSettings, InitialAssignment, McmtlSettings, PointPartition, TransferMode,
};
use crate::model::{Hyperprior, HyperpriorConfig, ModelSettings};

pub use jobs::{FourClassCell, Job, JobContext, JobOutput, OneClassCell, TransferCell};
pub use report::{CellKey, ClassScope, Metric, RegressionReport, ResultRow};

/// One of the three regression experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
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
        }
    }
}

/// MCMTL settings as recorded in outputs.
#[derive(Debug, Clone, Serialize)]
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
    #[serde(skip_serializing_if = "ModelSettings::is_paper")]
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
#[derive(Debug, Clone, Serialize)]
pub struct EmConfig {
    /// ε_EM.
    pub tolerance: f64,
    /// The iteration cap.
    pub max_iterations: usize,
}

/// The validated configuration of a run; with the seed it determines every number.
#[derive(Debug, Clone, Serialize)]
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
    /// ψ0, validated.
    #[serde(skip)]
    pub prior: Hyperprior,
    /// MCMTL settings, validated (EM settings inside).
    #[serde(skip)]
    pub mcmtl_settings: McmtlSettings,
}

impl RegressionConfig {
    /// Resolves the defaults, reads the classes and checks every field.
    pub fn validate(&self) -> Result<RegressionSettings> {
        let scale = if self.quick {
            paper::REGRESSION_QUICK
        } else {
            paper::REGRESSION_FULL
        };
        let runs = at_least_one(self.runs.unwrap_or(scale.runs), "runs")?;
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
        let threads = resolve_threads(self.threads)?;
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
                let text = std::fs::read_to_string(path).map_err(|e| {
                    Error::invalid("classes", format!("cannot read {}: {e}", path.display()))
                })?;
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
        if !self.model.is_paper() && experiments.contains(&Experiment::E3) {
            return Err(Error::invalid(
                "experiments",
                "E3 (transfer) is implemented for the paper's model only; choose E1 or E2",
            ));
        }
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
            prior,
            mcmtl_settings: mcmtl,
        })
    }
}

impl RegressionSettings {
    /// The EM settings of STL, SCMTL and the oracle.
    pub fn em(&self) -> EmSettings {
        self.mcmtl_settings.em
    }

    /// What every job reads.
    pub fn context(&self) -> JobContext<'_> {
        JobContext {
            classes: &self.classes,
            prior: &self.prior,
            em: self.em(),
            mcmtl: self.mcmtl_settings,
            transfer: self.mcmtl.transfer,
            seed: self.seed,
            grid_m: &self.grid_m,
            grid_m_transfer: &self.grid_m_transfer,
            test_points: self.test_points,
            transfer_tasks: self.transfer_tasks,
            transfer_samples: self.transfer_samples,
        }
    }

    /// Every job, in the canonical order used to assemble results (experiment, run, class, N).
    pub fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for experiment in &self.experiments {
            for run in 0..self.runs {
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
    let ctx = settings.context();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::temp_dir;

    #[test]
    fn defaults_are_the_paper_scale_and_quick_is_smaller() {
        let full = RegressionConfig::default().validate().unwrap();
        assert_eq!(full.runs, 100);
        assert_eq!(full.grid_n, [20, 30, 40, 60, 100]);
        assert_eq!(full.grid_m, [20, 40, 60, 80, 100]);
        assert_eq!(full.mcmtl.gibbs_per_task, 100);
        assert_eq!(full.hyperprior.nu0, 6.0);
        assert_eq!(full.seed, 2010);
        let quick = RegressionConfig {
            quick: true,
            grid_n: Some(vec![30, 20, 20]),
            experiments: vec![Experiment::E2, Experiment::E1, Experiment::E2],
            ..RegressionConfig::default()
        }
        .validate()
        .unwrap();
        assert!(quick.runs < full.runs);
        assert_eq!(quick.grid_n, [20, 30]);
        assert_eq!(quick.experiments, [Experiment::E1, Experiment::E2]);
    }

    #[test]
    fn bad_fields_are_rejected_with_the_field_name() {
        type Spoil = fn(&mut RegressionConfig);
        let cases: [(&str, Spoil); 7] = [
            ("runs", |c| c.runs = Some(0)),
            ("grid_m", |c| c.grid_m = Some(vec![0, 20])),
            ("threads", |c| c.threads = Some(0)),
            ("transfer_tasks", |c| c.transfer_tasks = Some(0)),
            ("gibbs_per_task", |c| c.gibbs_per_task = Some(0)),
            ("experiments", |c| c.experiments.clear()),
            ("classes", |c| {
                c.classes = Some("/nonexistent/classes.json".into())
            }),
        ];
        for (field, spoil) in cases {
            let mut config = RegressionConfig::default();
            spoil(&mut config);
            let err = config.validate().unwrap_err();
            assert!(
                matches!(&err, Error::Invalid(s) if s.field == field),
                "{field}: {err}"
            );
        }
    }

    #[test]
    fn a_bad_classes_file_is_rejected_naming_the_field() {
        let dir = temp_dir();
        let path = dir.path().join("bad.json");
        let text = crate::benchmark::DEFAULT_CLASSES_JSON
            .replace("[5, -20, 0, 0, -10, 20]", "[5, -20, 0, 0, -10]");
        std::fs::write(&path, text).unwrap();
        let err = RegressionConfig {
            classes: Some(path),
            ..RegressionConfig::default()
        }
        .validate()
        .unwrap_err();
        assert!(
            err.to_string()
                .ends_with("classes[3].mean: expected 6 numbers, got 5"),
            "{err}"
        );
    }

    #[test]
    fn jobs_cover_every_experiment_run_and_n() {
        let settings = RegressionConfig {
            runs: Some(3),
            grid_n: Some(vec![20, 40]),
            grid_m: Some(vec![5]),
            grid_m_transfer: Some(vec![4]),
            ..RegressionConfig::default()
        }
        .validate()
        .unwrap();
        // E1: 4 classes × 3 runs × 2 N; E2: 3 runs × 2 N; E3: 3 runs.
        assert_eq!(settings.jobs().len(), 24 + 6 + 3);
    }
}
