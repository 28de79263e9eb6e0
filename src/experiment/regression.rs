//! `bmtl-tui reproduce regression`: the regression benchmark of the paper's §6.1 (SPEC §7).
//!
//! - E1: all tasks from one class; SCMTL vs STL over the (N, M) grid, for every class.
//! - E2: tasks from the four classes drawn uniformly; SCMTL, MCMTL and MCMTL given the true
//!   assignment ("oracle") vs STL; MCMTL's number of classes and adjusted Rand index.
//! - E3: after each symmetric run, new tasks (N = 20) transferred from M training tasks;
//!   SCMTL vs MCMTL transfer improvement over STL on the new task.
//!
//! Flow: [`RegressionArgs`] (clap) → [`RegressionArgs::plan`] (validated [`RegressionPlan`],
//! whose [`RegressionConfig`] is recorded in every output) → [`run_plan`] (parallel over
//! jobs with `std::thread::scope`) → [`RegressionReport`] (Markdown, JSON, CSV).
//!
//! Reproducibility (SPEC §9): each job uses only random streams derived from
//! `(seed, run, scope, purpose, index)`, and results are assembled by job index, so the
//! output is identical for every thread count.

mod jobs;
mod report;

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::benchmark::{FEATURE_DIM, TaskClasses};
use crate::error::{Error, Result};
use crate::inference::{EmSettings, InitialAssignment, McmtlSettings};
use crate::model::{Hyperprior, HyperpriorConfig};

pub use jobs::{FourClassCell, Job, JobContext, JobOutput, OneClassCell, TransferCell};
pub use report::{RegressionReport, ResultRow};

/// Which experiments to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExperimentChoice {
    /// One class: SCMTL vs STL.
    E1,
    /// Four classes: SCMTL, MCMTL, oracle vs STL.
    E2,
    /// Transfer to new tasks.
    E3,
    /// E1, E2 and E3.
    All,
}

/// Arguments of `bmtl-tui reproduce regression`.
#[derive(Debug, Clone, Args)]
pub struct RegressionArgs {
    /// Which experiment(s) to run.
    #[arg(long, value_enum, default_value_t = ExperimentChoice::All)]
    pub experiment: ExperimentChoice,
    /// Independent runs per cell [default: 100, or 8 with --quick].
    #[arg(long)]
    pub runs: Option<usize>,
    /// Samples per task N, comma-separated [default: 20,30,40,60,100, or 20,100 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_n: Option<Vec<usize>>,
    /// Tasks M, comma-separated [default: 20,40,60,80,100, or 20,60 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_m: Option<Vec<usize>>,
    /// Training tasks M of E3, comma-separated [default: 4,8,16,24,32, or 4,16,32 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_m_transfer: Option<Vec<usize>>,
    /// The seed of every random stream.
    #[arg(long, default_value_t = 2010)]
    pub seed: u64,
    /// Worker threads [default: all cores]; results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory for results.json and results.csv (created if missing).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A reduced grid and run count that still shows every claim of the paper.
    #[arg(long)]
    pub quick: bool,
    /// A task-classes JSON file instead of the built-in classes of SPEC §7.
    #[arg(long)]
    pub classes: Option<PathBuf>,
    /// New tasks per E3 run [default: 100, SPEC §7].
    #[arg(long)]
    pub transfer_tasks: Option<usize>,
    /// Gibbs sweeps per task and outer iteration [default: 100, the paper's Table 1].
    #[arg(long)]
    pub gibbs_per_task: Option<usize>,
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
}

/// EM settings as recorded in outputs.
#[derive(Debug, Clone, Serialize)]
pub struct EmConfig {
    /// ε_EM.
    pub tolerance: f64,
    /// The iteration cap.
    pub max_iterations: usize,
}

/// The full, resolved configuration of a run; with the seed it determines every number.
#[derive(Debug, Clone, Serialize)]
pub struct RegressionConfig {
    /// E1, E2, E3 in order.
    pub experiments: Vec<ExperimentChoice>,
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
    /// Whether `--quick` chose the defaults.
    pub quick: bool,
    /// Where the classes came from: `built-in` or the file path.
    pub classes_source: String,
    /// The task classes.
    pub classes: TaskClasses,
    /// The hyper-prior ψ0.
    pub hyperprior: HyperpriorConfig,
    /// MCMTL settings.
    pub mcmtl: McmtlConfig,
    /// EM settings.
    pub em: EmConfig,
}

/// A validated plan: the configuration and the objects the jobs use.
#[derive(Debug, Clone)]
pub struct RegressionPlan {
    /// The configuration recorded in outputs.
    pub config: RegressionConfig,
    /// ψ0.
    pub prior: Hyperprior,
    /// MCMTL settings (τ = 3, n_outer = 10, gibbs_per_task = 100 unless overridden).
    pub mcmtl: McmtlSettings,
}

/// New tasks per E3 run by default (SPEC §7).
const TRANSFER_TASKS: usize = 100;
/// Samples per task in E3 (SPEC §7).
const TRANSFER_SAMPLES: usize = 20;
/// Test inputs per run (SPEC §7).
const TEST_POINTS: usize = 1000;

fn sorted_grid(values: Option<&Vec<usize>>, default: &[usize], field: &str) -> Result<Vec<usize>> {
    let mut grid = values.cloned().unwrap_or_else(|| default.to_vec());
    grid.sort_unstable();
    grid.dedup();
    if grid.is_empty() {
        return Err(Error::invalid(field, "needs at least one value"));
    }
    if grid[0] == 0 {
        return Err(Error::invalid(field, "values must be ≥ 1"));
    }
    Ok(grid)
}

impl RegressionArgs {
    /// Resolves defaults (full or `--quick`), reads the classes, validates everything.
    pub fn plan(&self) -> Result<RegressionPlan> {
        let quick = self.quick;
        let runs = self.runs.unwrap_or(if quick { 8 } else { 100 });
        if runs == 0 {
            return Err(Error::invalid("--runs", "must be ≥ 1"));
        }
        let (n_default, m_default, t_default): (&[usize], &[usize], &[usize]) = if quick {
            (&[20, 100], &[20, 60], &[4, 16, 32])
        } else {
            (
                &[20, 30, 40, 60, 100],
                &[20, 40, 60, 80, 100],
                &[4, 8, 16, 24, 32],
            )
        };
        let grid_n = sorted_grid(self.grid_n.as_ref(), n_default, "--grid-n")?;
        let grid_m = sorted_grid(self.grid_m.as_ref(), m_default, "--grid-m")?;
        let grid_m_transfer = sorted_grid(
            self.grid_m_transfer.as_ref(),
            t_default,
            "--grid-m-transfer",
        )?;
        let transfer_tasks = self.transfer_tasks.unwrap_or(TRANSFER_TASKS);
        if transfer_tasks == 0 {
            return Err(Error::invalid("--transfer-tasks", "must be ≥ 1"));
        }
        let threads = match self.threads {
            Some(0) => return Err(Error::invalid("--threads", "must be ≥ 1")),
            Some(t) => t,
            None => std::thread::available_parallelism().map_or(1, |n| n.get()),
        };
        let (classes, classes_source) = match &self.classes {
            None => (TaskClasses::spec_default()?, "built-in".to_string()),
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|e| {
                    Error::invalid("--classes", format!("cannot read {}: {e}", path.display()))
                })?;
                let classes = TaskClasses::from_json(&text).map_err(|e| {
                    Error::invalid(format!("--classes {}", path.display()), e.to_string())
                })?;
                (classes, path.display().to_string())
            }
        };
        // Table 1 of the paper: μ0 = 0, k0 = 1, ν0 = 6, Σ0 = 10·I, α0 = 2, β0 = 1.
        let prior = Hyperprior::isotropic(FEATURE_DIM, 1.0, 6.0, 10.0, 2.0, 1.0)?;
        let mut mcmtl = McmtlSettings::regression();
        if let Some(g) = self.gibbs_per_task {
            mcmtl.gibbs_per_task = g;
        }
        mcmtl
            .validate()
            .map_err(|e| Error::invalid("--gibbs-per-task", e.to_string()))?;
        let experiments = match self.experiment {
            ExperimentChoice::All => {
                vec![
                    ExperimentChoice::E1,
                    ExperimentChoice::E2,
                    ExperimentChoice::E3,
                ]
            }
            one => vec![one],
        };
        let config = RegressionConfig {
            experiments,
            runs,
            grid_n,
            grid_m,
            grid_m_transfer,
            transfer_tasks,
            transfer_samples: TRANSFER_SAMPLES,
            test_points: TEST_POINTS,
            seed: self.seed,
            threads,
            quick,
            classes_source,
            classes,
            hyperprior: HyperpriorConfig::from(&prior),
            mcmtl: McmtlConfig {
                tau: mcmtl.tau,
                n_outer: mcmtl.n_outer,
                gibbs_per_task: mcmtl.gibbs_per_task,
                init: mcmtl.init,
            },
            em: EmConfig {
                tolerance: mcmtl.em.tolerance,
                max_iterations: mcmtl.em.max_iterations,
            },
        };
        Ok(RegressionPlan {
            config,
            prior,
            mcmtl,
        })
    }
}

impl RegressionPlan {
    /// The EM settings of STL, SCMTL and the oracle.
    pub fn em(&self) -> EmSettings {
        self.mcmtl.em
    }

    fn context(&self) -> JobContext<'_> {
        let c = &self.config;
        JobContext {
            classes: &c.classes,
            prior: &self.prior,
            em: self.em(),
            mcmtl: self.mcmtl,
            seed: c.seed,
            grid_m: &c.grid_m,
            grid_m_transfer: &c.grid_m_transfer,
            test_points: c.test_points,
            transfer_tasks: c.transfer_tasks,
            transfer_samples: c.transfer_samples,
        }
    }

    /// Every job of the plan, in the canonical order used to assemble results.
    pub fn jobs(&self) -> Vec<Job> {
        let c = &self.config;
        let mut jobs = Vec::new();
        for experiment in &c.experiments {
            for run in 0..c.runs {
                match experiment {
                    ExperimentChoice::E1 => {
                        for class in 0..c.classes.len() {
                            for &n in &c.grid_n {
                                jobs.push(Job::OneClass { class, run, n });
                            }
                        }
                    }
                    ExperimentChoice::E2 => {
                        for &n in &c.grid_n {
                            jobs.push(Job::FourClasses { run, n });
                        }
                    }
                    ExperimentChoice::E3 => jobs.push(Job::Transfer { run }),
                    ExperimentChoice::All => {}
                }
            }
        }
        jobs
    }
}

/// Runs every job of the plan on `config.threads` workers; `progress(done, total)` is called
/// on the calling thread after each job. Results do not depend on the thread count.
pub fn run_plan(
    plan: &RegressionPlan,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<(Job, JobOutput)>> {
    let ctx = plan.context();
    let jobs = plan.jobs();
    // Heaviest first, so that the last jobs to finish are short ones.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(jobs[i].cost(&ctx)));
    let next = AtomicUsize::new(0);
    let mut outputs: Vec<Option<Result<JobOutput>>> = vec![None; jobs.len()];
    let workers = plan.config.threads.min(jobs.len()).max(1);
    std::thread::scope(|scope| {
        let (sender, receiver) = mpsc::channel();
        for _ in 0..workers {
            let sender = sender.clone();
            let (ctx, jobs, order, next) = (&ctx, &jobs, &order, &next);
            scope.spawn(move || {
                loop {
                    let slot = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&index) = order.get(slot) else { break };
                    let result = jobs[index].run(ctx);
                    let failed = result.is_err();
                    if sender.send((index, result)).is_err() || failed {
                        // Stop handing out work once anything failed.
                        next.store(order.len(), Ordering::Relaxed);
                        break;
                    }
                }
            });
        }
        drop(sender);
        let mut done = 0;
        for (index, result) in receiver {
            outputs[index] = Some(result);
            done += 1;
            progress(done, jobs.len());
        }
    });
    // Report the first failure in canonical order, for a deterministic message.
    if let Some(e) = outputs.iter().flatten().find_map(|r| r.as_ref().err()) {
        return Err(e.clone());
    }
    jobs.into_iter()
        .zip(outputs)
        .map(|(job, output)| match output {
            Some(Ok(out)) => Ok((job, out)),
            // Unreachable: workers stop early only after a failure, returned above.
            _ => Err(Error::Cancelled),
        })
        .collect()
}

/// A one-line progress bar on stderr, drawn only when stderr is a terminal.
struct ProgressBar {
    enabled: bool,
    start: Instant,
}

impl ProgressBar {
    fn new() -> Self {
        ProgressBar {
            enabled: std::io::stderr().is_terminal(),
            start: Instant::now(),
        }
    }

    fn update(&self, done: usize, total: usize) {
        if !self.enabled {
            return;
        }
        const WIDTH: usize = 30;
        let filled = WIDTH * done / total.max(1);
        let elapsed = self.start.elapsed().as_secs_f64();
        let eta = if done == 0 {
            0.0
        } else {
            elapsed * (total - done) as f64 / done as f64
        };
        let mut err = std::io::stderr().lock();
        // Progress is best effort: a failed write to stderr must not stop the experiment.
        let _ = write!(
            err,
            "\r[{}{}] {done}/{total} jobs, {elapsed:.0}s elapsed, ~{eta:.0}s left ",
            "#".repeat(filled),
            ".".repeat(WIDTH - filled)
        );
        if done == total {
            let _ = writeln!(err);
        }
        let _ = err.flush();
    }
}

/// The whole command: plan, run with a progress bar, print Markdown tables to stdout and
/// write `results.json` / `results.csv` to `--out`.
pub fn reproduce(args: &RegressionArgs) -> Result<RegressionReport> {
    let plan = args.plan()?;
    let bar = ProgressBar::new();
    let start = Instant::now();
    let outputs = run_plan(&plan, |done, total| bar.update(done, total))?;
    let report = RegressionReport::new(&plan.config, &outputs, start.elapsed().as_secs_f64());
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{}", report.markdown())
        .map_err(|e| Error::invalid("stdout", format!("cannot write: {e}")))?;
    if let Some(dir) = &args.out {
        report.write_files(dir)?;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct TestCli {
        #[command(flatten)]
        args: RegressionArgs,
    }

    fn parse(line: &str) -> RegressionArgs {
        TestCli::try_parse_from(std::iter::once("test").chain(line.split_whitespace()))
            .unwrap()
            .args
    }

    #[test]
    fn defaults_are_the_paper_scale_and_quick_is_smaller() {
        let full = parse("").plan().unwrap().config;
        assert_eq!(full.runs, 100);
        assert_eq!(full.grid_n, [20, 30, 40, 60, 100]);
        assert_eq!(full.grid_m, [20, 40, 60, 80, 100]);
        assert_eq!(full.mcmtl.gibbs_per_task, 100);
        assert_eq!(full.hyperprior.nu0, 6.0);
        let quick = parse("--quick --grid-n 30,20,20").plan().unwrap().config;
        assert!(quick.runs < full.runs);
        assert_eq!(quick.grid_n, [20, 30]);
    }

    #[test]
    fn bad_arguments_are_rejected_with_the_flag_name() {
        for (line, flag) in [
            ("--runs 0", "--runs"),
            ("--grid-m 0,20", "--grid-m"),
            ("--threads 0", "--threads"),
            ("--transfer-tasks 0", "--transfer-tasks"),
            ("--gibbs-per-task 0", "--gibbs-per-task"),
            ("--classes /nonexistent/classes.json", "--classes"),
        ] {
            let err = parse(line).plan().unwrap_err().to_string();
            assert!(err.starts_with(flag), "{line}: {err}");
        }
    }

    #[test]
    fn a_bad_classes_file_is_rejected_naming_the_field() {
        let dir = std::env::temp_dir().join(format!("bmtl-classes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json");
        let text = crate::benchmark::DEFAULT_CLASSES_JSON
            .replace("[5, -20, 0, 0, -10, 20]", "[5, -20, 0, 0, -10]");
        std::fs::write(&path, text).unwrap();
        let err = parse(&format!("--classes {}", path.display()))
            .plan()
            .unwrap_err();
        assert!(
            err.to_string()
                .ends_with("classes[3].mean: expected 6 numbers, got 5"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn jobs_cover_every_experiment_run_and_n() {
        let plan = parse("--runs 3 --grid-n 20,40 --grid-m 5 --grid-m-transfer 4")
            .plan()
            .unwrap();
        let jobs = plan.jobs();
        // E1: 4 classes × 3 runs × 2 N; E2: 3 runs × 2 N; E3: 3 runs.
        assert_eq!(jobs.len(), 24 + 6 + 3);
    }
}
