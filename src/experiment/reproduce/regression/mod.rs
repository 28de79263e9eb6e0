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
mod tests {
    use super::*;
    use crate::experiment::reproduce::{AnyReport, Report};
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
        let cases: [(&str, Spoil); 8] = [
            ("runs", |c| c.runs = Some(0)),
            ("grid_m", |c| c.grid_m = Some(vec![0, 20])),
            ("threads", |c| c.threads = Some(0)),
            ("transfer_tasks", |c| c.transfer_tasks = Some(0)),
            ("gibbs_per_task", |c| c.gibbs_per_task = Some(0)),
            ("experiments", |c| c.experiments.clear()),
            ("shard", |c| {
                c.shard = Some(Shard {
                    index: 1,
                    count: 101,
                })
            }),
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

    /// Every experiment on a grid of one cell each, small enough for a debug build.
    fn tiny(shard: Option<Shard>) -> RegressionSettings {
        RegressionConfig {
            runs: Some(4),
            grid_n: Some(vec![20]),
            grid_m: Some(vec![4]),
            grid_m_transfer: Some(vec![4]),
            transfer_tasks: Some(2),
            gibbs_per_task: Some(2),
            threads: Some(1),
            seed: 3,
            shard,
            ..RegressionConfig::default()
        }
        .validate()
        .unwrap()
    }

    /// Runs shard `index` of `count` and reads it back from its results.json.
    fn shard_through_json(index: usize, count: usize) -> RegressionReport {
        let part = run(&tiny(Some(Shard { index, count })), |_, _| {}).unwrap();
        let dir = temp_dir();
        part.write(dir.path()).unwrap();
        match AnyReport::read(&dir.path().join("results.json")).unwrap() {
            AnyReport::Regression(report) => *report,
            other => panic!("read back as {}", other.kind()),
        }
    }

    #[test]
    fn three_shards_merged_are_the_single_run_byte_for_byte() {
        let whole = run(&tiny(None), |_, _| {}).unwrap();
        let mut parts: Vec<RegressionReport> =
            [3, 1, 2].map(|index| shard_through_json(index, 3)).into();
        assert_eq!(parts[1].rows[0].values.len(), 1, "shard 1/3 holds run 0");
        for part in &parts {
            // Runs are seeded by their index: a shard's values are the single run's.
            let runs = part.config.run_indices();
            assert_eq!(part.rows.len(), whole.rows.len());
            for (row, all) in part.rows.iter().zip(&whole.rows) {
                assert_eq!(row.values, all.values[runs.clone()], "{:?}", row.key());
            }
        }
        let mut merged = merge(parts.clone()).unwrap();
        merged.wall_seconds = whole.wall_seconds;
        let (a, b) = (temp_dir(), temp_dir());
        whole.write(a.path()).unwrap();
        merged.write(b.path()).unwrap();
        let names = |dir: &std::path::Path| {
            let mut names: Vec<_> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect();
            names.sort();
            names
        };
        let files = names(a.path());
        assert_eq!(files, names(b.path()));
        // results.json, .csv and .md, manifest.json, and five figures as SVG and PNG.
        assert_eq!(files.len(), 4 + 2 * 5, "{files:?}");
        for name in files {
            let left = std::fs::read(a.path().join(&name)).unwrap();
            let right = std::fs::read(b.path().join(&name)).unwrap();
            assert!(left == right, "{name:?} differs");
        }
        parts[0].rows[0].values.pop();
        let err = merge(parts.clone()).unwrap_err().to_string();
        assert!(
            err.starts_with("shard: shard 3/3 does not hold 2 values"),
            "{err}"
        );
    }

    #[test]
    fn shards_that_do_not_add_up_are_not_merged() {
        let report = |shard| RegressionReport::new(&tiny(shard), &[], 1.0);
        let shard = |index| report(Some(Shard { index, count: 3 }));
        let err = |parts| merge(parts).unwrap_err().to_string();
        let missing = err(vec![shard(1), shard(3)]);
        assert!(
            missing.starts_with("shard: need each of shards"),
            "{missing}"
        );
        let repeated = err(vec![shard(1), shard(2), shard(2), shard(3)]);
        assert!(repeated.ends_with("got 1/3, 2/3, 2/3, 3/3"), "{repeated}");
        let mut other = shard(2);
        other.config.seed += 1;
        assert!(err(vec![shard(1), other, shard(3)]).contains("different configurations"));
        assert!(err(vec![report(None)]).contains("not a shard"));
        assert!(err(vec![]).contains("nothing to merge"));
        let mut threads = shard(2);
        threads.config.threads += 1;
        assert!(
            merge(vec![shard(1), threads, shard(3)]).is_ok(),
            "threads may differ"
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
        let last = RegressionSettings {
            shard: Some(Shard { index: 2, count: 2 }),
            ..settings
        };
        // Shard 2/2 of 3 runs: runs 1 and 2 only.
        assert_eq!(last.jobs().len(), 16 + 4 + 2);
        assert!(last.jobs().iter().all(|job| match *job {
            Job::OneClass { run, .. } | Job::FourClasses { run, .. } | Job::Transfer { run } =>
                run >= 1,
        }));
    }
}
