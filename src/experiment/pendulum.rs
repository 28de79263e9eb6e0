//! `bmtl-tui reproduce pendulum` (SPEC §8, paper Fig. 5b/5c): runs of multi-task policy
//! iteration with STL, SCMTL and MCMTL on the same tasks and samples, in parallel over runs,
//! summarised as Markdown tables on stdout and JSON + CSV files.
//!
//! Every run is a pure function of the configuration and its seed (derived from `--seed` and
//! the run index), so the results do not depend on `--threads`.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::benchmark::{MeanSe, adjusted_rand_index};
use crate::env::{TaskClasses, default_classes};
use crate::error::{Error, Result};
use crate::inference::{GibbsState, NoObserver, mcmtl_with_assignment};
use crate::model::TaskStats;
use crate::rl::{
    EvaluationSettings, Method, NoIterationObserver, PendulumTask, Policy, PolicyIterationSettings,
    Purpose, balanced_steps, lstd_moments, next_actions, policy_iteration, stream_rng,
};

/// Which figure(s) to reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Figure {
    /// Balanced steps vs N at fixed M.
    #[value(name = "5b")]
    Fig5b,
    /// Area ratio vs M.
    #[value(name = "5c")]
    Fig5c,
    /// Both.
    All,
}

/// Flags of `bmtl-tui reproduce pendulum`.
#[derive(Debug, Clone, clap::Args)]
pub struct PendulumArgs {
    /// Figure to reproduce.
    #[arg(long, value_enum, default_value = "all")]
    pub figure: Figure,
    /// Independent runs (paper: 100; --quick: 4).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Tasks M of Fig. 5b.
    #[arg(long, default_value_t = 10)]
    pub tasks: usize,
    /// Samples per task N, comma-separated (--quick: 100,300,500).
    #[arg(long, value_delimiter = ',')]
    pub samples: Option<Vec<usize>>,
    /// Task counts M of Fig. 5c, comma-separated (--quick: 2,6,10).
    #[arg(long, value_delimiter = ',')]
    pub task_counts: Option<Vec<usize>>,
    /// Master seed; run r uses a seed derived from (seed, r).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Policy-iteration steps (paper: 10).
    #[arg(long, default_value_t = 10)]
    pub iterations: usize,
    /// Worker threads (default: all cores); results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory for pendulum.json and the CSV files.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A small configuration that finishes in a few minutes on 2 cores.
    #[arg(long)]
    pub quick: bool,
    /// Task classes JSON (default: the paper's two classes, assets/pendulum-classes.json).
    #[arg(long, value_name = "FILE")]
    pub task_classes: Option<PathBuf>,
}

/// The validated configuration of a reproduction, recorded in every output.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PendulumConfig {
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
    pub classes: TaskClasses,
    /// Evaluation episodes and cap.
    pub evaluation: EvaluationSettings,
}

impl PendulumArgs {
    /// Applies `--quick` and the defaults, and checks every flag.
    pub fn validate(&self) -> Result<PendulumConfig> {
        let (runs, samples, counts) = if self.quick {
            (4, vec![100, 300, 500], vec![2, 6, 10])
        } else {
            (
                100,
                vec![100, 200, 300, 400, 500],
                (1..=10).map(|k| 2 * k).collect(),
            )
        };
        let runs = self.runs.unwrap_or(runs);
        let mut samples = self.samples.clone().unwrap_or(samples);
        let mut task_counts = self.task_counts.clone().unwrap_or(counts);
        samples.sort_unstable();
        samples.dedup();
        task_counts.sort_unstable();
        task_counts.dedup();
        if runs == 0 {
            return Err(Error::invalid("--runs", "must be ≥ 1"));
        }
        if self.iterations == 0 {
            return Err(Error::invalid("--iterations", "must be ≥ 1"));
        }
        if self.tasks == 0 {
            return Err(Error::invalid("--tasks", "must be ≥ 1"));
        }
        if samples.len() < 2 || samples[0] == 0 {
            return Err(Error::invalid(
                "--samples",
                "needs at least two values, each ≥ 1 (the area spans the N range)",
            ));
        }
        if task_counts.is_empty() || task_counts[0] == 0 {
            return Err(Error::invalid("--task-counts", "needs values ≥ 1"));
        }
        let threads = match self.threads {
            Some(0) => return Err(Error::invalid("--threads", "must be ≥ 1")),
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let classes = match &self.task_classes {
            Some(path) => TaskClasses::from_file(path)?,
            None => default_classes(),
        };
        Ok(PendulumConfig {
            figure: self.figure,
            runs,
            tasks: self.tasks,
            samples,
            task_counts,
            seed: self.seed,
            iterations: self.iterations,
            threads,
            classes,
            evaluation: EvaluationSettings::default(),
        })
    }
}

impl PendulumConfig {
    /// The (M, N) cells a run must compute.
    fn cells(&self) -> Vec<(usize, usize)> {
        let mut ms: Vec<usize> = Vec::new();
        if self.figure != Figure::Fig5c {
            ms.push(self.tasks);
        }
        if self.figure != Figure::Fig5b {
            ms.extend(&self.task_counts);
        }
        ms.sort_unstable();
        ms.dedup();
        ms.iter()
            .flat_map(|&m| self.samples.iter().map(move |&n| (m, n)))
            .collect()
    }
}

/// The seed of run `run`.
pub fn run_seed(seed: u64, run: usize) -> u64 {
    stream_rng(seed, run as u64, Purpose::Run).random()
}

/// The log joint (SPEC §5, Gibbs trace) of fixed partitions of a cell's tasks, computed on
/// the statistics of policy-iteration step 1 (random policy, the same for every method), with
/// ŵ from EM per class of that partition — the quantity MCMTL's Gibbs sampler compares.
///
/// The `*_rank_n` fields are a diagnostic only, not what MCMTL uses: the same log joints with
/// each task's `n` replaced by `rank(C)` (≤ d = 30), the number of directions the `lstd`
/// projector `P⁻¹` keeps. With `n = N` the σ² part of the evidence sees N observations whose
/// residual `q` lives in at most d dimensions (see README, "Why MCMTL does not separate the classes").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PartitionLogJoint {
    /// All tasks in one class.
    pub one_class: f64,
    /// The true classes.
    pub true_classes: f64,
    /// Every task alone.
    pub singletons: f64,
    /// All tasks in one class, `n = rank(C)`.
    pub one_class_rank_n: f64,
    /// The true classes, `n = rank(C)`.
    pub true_classes_rank_n: f64,
    /// Mean over tasks of Σ q_m(ŵ_m) under the one-class partition (compare with β0).
    pub residual_one_class: f64,
}

/// One (M, N) cell of one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CellResult {
    /// M.
    pub tasks: usize,
    /// N.
    pub samples: usize,
    /// Balanced steps averaged over tasks, for STL, SCMTL, MCMTL.
    pub balanced: [f64; 3],
    /// K found by MCMTL in the last policy-iteration step.
    pub mcmtl_classes: usize,
    /// ARI of MCMTL's last assignment against the true classes.
    pub mcmtl_ari: f64,
    /// True classes present among the M tasks.
    pub true_classes: usize,
    /// Log joints of fixed partitions at step 1.
    pub log_joint: PartitionLogJoint,
}

/// One run: its seed and cells.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// Run index.
    pub run: usize,
    /// The run's seed.
    pub seed: u64,
    /// Its cells, in [`PendulumConfig`] cell order.
    pub cells: Vec<CellResult>,
}

/// Everything a reproduction produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PendulumReport {
    /// The configuration, seed included.
    pub config: PendulumConfig,
    /// Wall time in seconds.
    pub wall_seconds: f64,
    /// Every run.
    pub runs: Vec<RunResult>,
}

/// Runs one (M, N) cell: policy iteration with each method on the first M tasks with their
/// first N samples, then the balanced-steps evaluation (each task's own stream, the same for
/// every method).
pub fn run_cell(
    tasks: &[PendulumTask],
    settings: &PolicyIterationSettings,
    evaluation: &EvaluationSettings,
    seed: u64,
) -> Result<CellResult> {
    let mut balanced = [0.0; 3];
    let mut mcmtl_fit = None;
    for (slot, method) in Method::ALL.iter().enumerate() {
        let result = policy_iteration(
            tasks,
            *method,
            settings,
            seed,
            None,
            &mut NoIterationObserver,
            &mut NoObserver,
        )?;
        let total: f64 = tasks
            .iter()
            .zip(&result.policies)
            .enumerate()
            .map(|(m, (task, policy))| {
                let mut rng = stream_rng(seed, m as u64, Purpose::Evaluation);
                balanced_steps(&task.params, policy, evaluation, &mut rng)
            })
            .sum();
        balanced[slot] = total / tasks.len() as f64;
        if *method == Method::Mcmtl {
            mcmtl_fit = result.last_mcmtl;
        }
    }
    let truth: Vec<usize> = tasks.iter().map(|t| t.class).collect();
    // Method::ALL includes MCMTL, whose result always carries its last fit.
    let fit = mcmtl_fit.ok_or_else(|| Error::invalid("method", "MCMTL returned no fit"))?;
    let mut distinct = truth.clone();
    distinct.sort_unstable();
    distinct.dedup();
    Ok(CellResult {
        tasks: tasks.len(),
        samples: tasks[0].samples.len(),
        balanced,
        mcmtl_classes: fit.classes.len(),
        mcmtl_ari: adjusted_rand_index(&fit.assignment, &truth)?,
        true_classes: distinct.len(),
        log_joint: partition_log_joints(tasks, settings, seed, &truth)?,
    })
}

/// See [`PartitionLogJoint`].
fn partition_log_joints(
    tasks: &[PendulumTask],
    settings: &PolicyIterationSettings,
    seed: u64,
    truth: &[usize],
) -> Result<PartitionLogJoint> {
    let mut stats = Vec::with_capacity(tasks.len());
    let mut ranks = Vec::with_capacity(tasks.len());
    for (m, task) in tasks.iter().enumerate() {
        let mut rng = stream_rng(seed, m as u64, Purpose::RandomNextActions);
        let next = next_actions(&task.samples, &Policy::Random, &mut rng);
        let moments = lstd_moments(&task.samples, &next, settings.gamma)?;
        ranks.push(symmetric_rank(&moments.c));
        stats.push(moments.stats()?);
    }
    let rank_stats: Vec<TaskStats> = stats
        .iter()
        .zip(&ranks)
        .map(|(s, &rank)| TaskStats {
            n: rank,
            ..s.clone()
        })
        .collect();
    let of = |stats: &[TaskStats], assignment: &[usize]| -> Result<(f64, f64)> {
        let fit = mcmtl_with_assignment(stats, &settings.prior, assignment, &settings.mcmtl.em)?;
        let weights = fit.weights();
        let residuals: Vec<f64> = stats
            .iter()
            .zip(&weights)
            .map(|(s, w)| s.residual(w))
            .collect();
        let total_q = residuals.iter().sum();
        let samples = stats.iter().map(|s| s.n as f64).collect();
        let state = GibbsState::new(&settings.prior, weights, samples, residuals, assignment)?;
        Ok((state.log_joint(settings.mcmtl.tau), total_q))
    };
    let one = vec![0; tasks.len()];
    let singletons: Vec<usize> = (0..tasks.len()).collect();
    let (one_class, residual_one_class) = of(&stats, &one)?;
    Ok(PartitionLogJoint {
        one_class,
        true_classes: of(&stats, truth)?.0,
        singletons: of(&stats, &singletons)?.0,
        one_class_rank_n: of(&rank_stats, &one)?.0,
        true_classes_rank_n: of(&rank_stats, truth)?.0,
        residual_one_class,
    })
}

/// Numerical rank of a symmetric PSD matrix, with the threshold of
/// [`crate::math::pseudo_inverse_sym`] (`d · ε · max λ`).
fn symmetric_rank(c: &nalgebra::DMatrix<f64>) -> usize {
    let eig = nalgebra::SymmetricEigen::new(c.clone());
    let max = eig.eigenvalues.iter().fold(0.0_f64, |m, &v| m.max(v.abs()));
    let tol = c.nrows() as f64 * f64::EPSILON * max;
    eig.eigenvalues.iter().filter(|&&v| v > tol).count()
}

/// One run: draws the largest task set once and evaluates every cell on its prefixes
/// (SPEC §9: a task's first N samples do not depend on N, nor its draw on M).
pub fn run_one(config: &PendulumConfig, run: usize) -> Result<RunResult> {
    let seed = run_seed(config.seed, run);
    let settings = PolicyIterationSettings {
        iterations: config.iterations,
        ..PolicyIterationSettings::paper()?
    };
    let cells = config.cells();
    let max_m = cells.iter().map(|c| c.0).max().unwrap_or(1);
    let max_n = cells.iter().map(|c| c.1).max().unwrap_or(1);
    let all: Vec<PendulumTask> = (0..max_m)
        .map(|m| PendulumTask::draw(&config.classes, seed, m as u64, max_n))
        .collect();
    let cells = cells
        .iter()
        .map(|&(m, n)| {
            let tasks: Vec<PendulumTask> = all[..m].iter().map(|t| t.truncated(n)).collect();
            run_cell(&tasks, &settings, &config.evaluation, seed)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(RunResult { run, seed, cells })
}

/// Runs every run on `config.threads` scoped threads (runs handed out by an atomic
/// counter, results stored by run index, so the report is identical for any thread count).
/// A progress line goes to stderr if it is a terminal.
pub fn reproduce(config: &PendulumConfig) -> Result<PendulumReport> {
    let start = Instant::now();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<Result<RunResult>>>> =
        Mutex::new((0..config.runs).map(|_| None).collect());
    let show = std::io::stderr().is_terminal();
    std::thread::scope(|scope| {
        for _ in 0..config.threads.min(config.runs) {
            scope.spawn(|| {
                loop {
                    let run = next.fetch_add(1, Ordering::Relaxed);
                    if run >= config.runs {
                        break;
                    }
                    let result = run_one(config, run);
                    let failed = result.is_err();
                    if let Ok(mut slots) = slots.lock() {
                        slots[run] = Some(result);
                    }
                    let finished = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if show {
                        eprint!(
                            "\rpendulum: {finished}/{} runs, {:.0} s",
                            config.runs,
                            start.elapsed().as_secs_f64()
                        );
                    }
                    if failed {
                        next.store(config.runs, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    if show {
        eprintln!();
    }
    let slots = slots
        .into_inner()
        .map_err(|_| Error::non_finite("a worker thread panicked"))?;
    let runs = slots
        .into_iter()
        .flatten()
        .collect::<Result<Vec<RunResult>>>()?;
    Ok(PendulumReport {
        config: config.clone(),
        wall_seconds: start.elapsed().as_secs_f64(),
        runs,
    })
}

/// Area under a piecewise-linear curve (trapezoid rule).
fn area(xs: &[usize], ys: &[f64]) -> f64 {
    xs.windows(2)
        .zip(ys.windows(2))
        .map(|(x, y)| (x[1] - x[0]) as f64 * (y[0] + y[1]) / 2.0)
        .sum()
}

impl PendulumReport {
    fn cell_values(&self, m: usize, n: usize, f: impl Fn(&CellResult) -> f64) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.cells.iter().find(|c| c.tasks == m && c.samples == n))
            .map(f)
            .collect()
    }

    /// Fig. 5b rows: (N, [STL, SCMTL, MCMTL] balanced steps).
    pub fn fig5b(&self) -> Vec<(usize, [MeanSe; 3])> {
        let m = self.config.tasks;
        self.config
            .samples
            .iter()
            .map(|&n| {
                let row =
                    std::array::from_fn(|k| MeanSe::of(&self.cell_values(m, n, |c| c.balanced[k])));
                (n, row)
            })
            .collect()
    }

    /// Fig. 5c rows: (M, [SCMTL, MCMTL] area ratio `(A_X − A_STL)/A_STL`).
    pub fn fig5c(&self) -> Vec<(usize, [MeanSe; 2])> {
        let ns = &self.config.samples;
        self.config
            .task_counts
            .iter()
            .map(|&m| {
                let ratio = |k: usize| {
                    let per_run: Vec<f64> = self
                        .runs
                        .iter()
                        .map(|r| {
                            let curve = |k: usize| -> Vec<f64> {
                                ns.iter()
                                    .map(|&n| {
                                        r.cells
                                            .iter()
                                            .find(|c| c.tasks == m && c.samples == n)
                                            .map_or(f64::NAN, |c| c.balanced[k])
                                    })
                                    .collect()
                            };
                            let stl = area(ns, &curve(0));
                            (area(ns, &curve(k)) - stl) / stl
                        })
                        .collect();
                    MeanSe::of(&per_run)
                };
                (m, [ratio(1), ratio(2)])
            })
            .collect()
    }

    /// The Markdown summary printed on stdout.
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Inverted pendulum (SPEC §8)\n\nruns = {}, seed = {}, policy-iteration steps = {}, threads = {}, wall time = {:.1} s\n",
            c.runs, c.seed, c.iterations, c.threads, self.wall_seconds
        );
        if c.figure != Figure::Fig5c {
            let _ = writeln!(
                s,
                "## Fig. 5b — balanced steps (mean ± s.e. over runs), M = {}\n\n| N | STL | SCMTL | MCMTL |\n|---|---|---|---|",
                c.tasks
            );
            for (n, row) in self.fig5b() {
                let _ = writeln!(
                    s,
                    "| {n} | {:.1} ± {:.1} | {:.1} ± {:.1} | {:.1} ± {:.1} |",
                    row[0].mean, row[0].se, row[1].mean, row[1].se, row[2].mean, row[2].se
                );
            }
            s.push('\n');
        }
        if c.figure != Figure::Fig5b {
            let _ = writeln!(
                s,
                "## Fig. 5c — area ratio (A_X − A_STL)/A_STL over N ∈ [{}, {}]\n\n| M | SCMTL | MCMTL |\n|---|---|---|",
                c.samples[0],
                c.samples[c.samples.len() - 1]
            );
            for (m, row) in self.fig5c() {
                let _ = writeln!(
                    s,
                    "| {m} | {:.3} ± {:.3} | {:.3} ± {:.3} |",
                    row[0].mean, row[0].se, row[1].mean, row[1].se
                );
            }
            s.push('\n');
        }
        let _ = writeln!(
            s,
            "## MCMTL classes (last policy-iteration step) and log joint of fixed partitions (step 1)\n\nLast three columns: diagnostic with n = rank(C) instead of N (not what MCMTL uses); Σq is the one-class residual sum (β0 = 0.75).\n\n| M | N | true classes | K found | ARI | ln p(one class) | ln p(true) | ln p(singletons) | runs with true > one | Σq | ln p(one), n=rank | ln p(true), n=rank |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        let cells: BTreeSet<(usize, usize)> = self
            .runs
            .iter()
            .flat_map(|r| r.cells.iter().map(|c| (c.tasks, c.samples)))
            .collect();
        for &(m, n) in &cells {
            let f = |g: &dyn Fn(&CellResult) -> f64| MeanSe::of(&self.cell_values(m, n, g)).mean;
            let wins = self
                .cell_values(m, n, |c| {
                    (c.log_joint.true_classes > c.log_joint.one_class) as u8 as f64
                })
                .iter()
                .sum::<f64>();
            let _ = writeln!(
                s,
                "| {m} | {n} | {:.2} | {:.2} | {:.3} | {:.1} | {:.1} | {:.1} | {wins:.0}/{} | {:.3} | {:.1} | {:.1} |",
                f(&|c| c.true_classes as f64),
                f(&|c| c.mcmtl_classes as f64),
                f(&|c| c.mcmtl_ari),
                f(&|c| c.log_joint.one_class),
                f(&|c| c.log_joint.true_classes),
                f(&|c| c.log_joint.singletons),
                self.runs.len(),
                f(&|c| c.log_joint.residual_one_class),
                f(&|c| c.log_joint.one_class_rank_n),
                f(&|c| c.log_joint.true_classes_rank_n),
            );
        }
        s
    }

    /// Writes `pendulum.json` (configuration, seed, every run) and `fig5b.csv`,
    /// `fig5c.csv`, `cells.csv` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let io = |e: std::io::Error| Error::invalid("--out", format!("{}: {e}", dir.display()));
        std::fs::create_dir_all(dir).map_err(io)?;
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid("--out", format!("serialising the report: {e}")))?;
        std::fs::write(dir.join("pendulum.json"), json).map_err(io)?;
        let header = format!("# seed={} runs={}\n", self.config.seed, self.config.runs);
        let mut b = format!("{header}samples,method,mean,se\n");
        for (n, row) in self.fig5b() {
            for (k, method) in Method::ALL.iter().enumerate() {
                let _ = writeln!(b, "{n},{method},{},{}", row[k].mean, row[k].se);
            }
        }
        let mut c = format!("{header}tasks,method,area_ratio_mean,area_ratio_se\n");
        for (m, row) in self.fig5c() {
            for (k, method) in [Method::Scmtl, Method::Mcmtl].iter().enumerate() {
                let _ = writeln!(c, "{m},{method},{},{}", row[k].mean, row[k].se);
            }
        }
        let mut cells = format!(
            "{header}run,run_seed,tasks,samples,stl,scmtl,mcmtl,mcmtl_classes,mcmtl_ari,true_classes,ln_joint_one,ln_joint_true,ln_joint_singletons,sum_q_one,ln_joint_one_rank_n,ln_joint_true_rank_n\n"
        );
        for r in &self.runs {
            for x in &r.cells {
                let _ = writeln!(
                    cells,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    r.run,
                    r.seed,
                    x.tasks,
                    x.samples,
                    x.balanced[0],
                    x.balanced[1],
                    x.balanced[2],
                    x.mcmtl_classes,
                    x.mcmtl_ari,
                    x.true_classes,
                    x.log_joint.one_class,
                    x.log_joint.true_classes,
                    x.log_joint.singletons,
                    x.log_joint.residual_one_class,
                    x.log_joint.one_class_rank_n,
                    x.log_joint.true_classes_rank_n
                );
            }
        }
        if self.config.figure != Figure::Fig5c {
            std::fs::write(dir.join("fig5b.csv"), b).map_err(io)?;
        }
        if self.config.figure != Figure::Fig5b {
            std::fs::write(dir.join("fig5c.csv"), c).map_err(io)?;
        }
        std::fs::write(dir.join("cells.csv"), cells).map_err(io)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny(threads: usize) -> PendulumConfig {
        let mut config = PendulumArgs {
            figure: Figure::Fig5b,
            runs: Some(2),
            tasks: 2,
            samples: Some(vec![20, 40]),
            task_counts: None,
            seed: 9,
            iterations: 1,
            threads: Some(threads),
            out: None,
            quick: false,
            task_classes: None,
        }
        .validate()
        .unwrap();
        config.evaluation = EvaluationSettings {
            episodes: 2,
            max_steps: 200,
        };
        config
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let one = reproduce(&tiny(1)).unwrap();
        let two = reproduce(&tiny(2)).unwrap();
        let cells = |r: &PendulumReport| serde_json::to_string(&r.runs).unwrap();
        assert_eq!(cells(&one), cells(&two));
        assert!(one.markdown().contains("| 40 |"));
    }

    #[test]
    fn area_is_the_trapezoid_rule() {
        assert_eq!(area(&[100, 200, 400], &[1.0, 3.0, 3.0]), 200.0 + 600.0);
    }

    #[test]
    fn bad_flags_are_rejected() {
        let mut args = PendulumArgs {
            figure: Figure::All,
            runs: Some(0),
            tasks: 10,
            samples: None,
            task_counts: None,
            seed: 0,
            iterations: 10,
            threads: None,
            out: None,
            quick: true,
            task_classes: None,
        };
        assert!(
            args.validate()
                .unwrap_err()
                .to_string()
                .starts_with("--runs")
        );
        args.runs = None;
        args.samples = Some(vec![100]);
        assert!(
            args.validate()
                .unwrap_err()
                .to_string()
                .starts_with("--samples")
        );
    }
}
