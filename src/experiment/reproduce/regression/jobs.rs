//! The units of work of the regression experiments (docs/model.md §7): one job is one run of E1 for
//! one class and one N, one run of E2 for one N, or one run of E3. A job reads only the
//! random streams derived from `(seed, run, …)` (docs/model.md §9), so its output does not depend on
//! which thread runs it or in what order.

use nalgebra::DVector;

use crate::benchmark::{
    ClassChoice, MseMetric, RegressionClasses, RegressionTask, StreamId, StreamPurpose,
    TaskGenerator, adjusted_rand_index, regression_stats, relative_improvement, test_inputs,
};
use crate::error::Result;
use crate::inference::{
    AveragedTransfer, EmSettings, Learner, McmtlFit, McmtlSettings, NoObserver, PointPartition,
    ResolvedPrior, TransferClass, TransferFit, TransferMode, is_papers_model, mcmtl,
    new_task_posterior, refit_partition, transfer_mcmtl,
};
use crate::model::{Hyperprior, ModelPrior, TaskStats};

/// Stream scope of E1's tasks of class c is `E1_SCOPE + c`.
const E1_SCOPE: u64 = 1;
/// Stream scope of E2's tasks, which are also E3's training tasks.
const E2_SCOPE: u64 = 1000;
/// Stream scope of E3's new (test) tasks.
const E3_NEW_SCOPE: u64 = 2000;

/// Everything a job needs, shared read-only by all workers.
#[derive(Debug, Clone)]
pub struct JobContext<'a> {
    /// The task classes.
    pub classes: &'a RegressionClasses,
    /// The hyper-prior ψ0.
    pub prior: &'a Hyperprior,
    /// EM settings (STL, SCMTL, oracle).
    pub em: EmSettings,
    /// MCMTL settings (their `averaging.point` is E2's and E3's partition).
    pub mcmtl: McmtlSettings,
    /// E3's MCMTL transfer.
    pub transfer: TransferMode,
    /// The experiment seed.
    pub seed: u64,
    /// Numbers of training tasks of E1/E2, ascending.
    pub grid_m: &'a [usize],
    /// Numbers of training tasks of E3, ascending.
    pub grid_m_transfer: &'a [usize],
    /// Test inputs per run.
    pub test_points: usize,
    /// New tasks per E3 run.
    pub transfer_tasks: usize,
    /// Samples per task in E3 (training and new tasks).
    pub transfer_samples: usize,
}

/// One unit of work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Job {
    /// E1: all tasks from `class`, N = `n`, every M of the grid.
    OneClass {
        /// Class index.
        class: usize,
        /// Run index.
        run: usize,
        /// Samples per task.
        n: usize,
    },
    /// E2: tasks from all classes, N = `n`, every M of the grid.
    FourClasses {
        /// Run index.
        run: usize,
        /// Samples per task.
        n: usize,
    },
    /// E3: transfer to new tasks, every M of the transfer grid.
    Transfer {
        /// Run index.
        run: usize,
    },
}

/// E1 result of one cell of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneClassCell {
    /// Relative improvement of SCMTL over STL.
    pub scmtl: f64,
}

/// E2 result of one cell of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FourClassCell {
    /// Relative improvement of SCMTL over STL.
    pub scmtl: f64,
    /// Relative improvement of MCMTL (its point partition) over STL.
    pub mcmtl: f64,
    /// Relative improvement of MCMTL with the last draw's partition (the paper's) over STL.
    pub mcmtl_last_draw: f64,
    /// Relative improvement of MCMTL given the true assignment over STL.
    pub oracle: f64,
    /// Number of classes MCMTL found.
    pub classes_found: usize,
    /// Adjusted Rand index of MCMTL's assignment against the true classes.
    pub ari: f64,
}

/// E3 result of one M of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransferCell {
    /// Relative improvement of SCMTL transfer over STL on the new tasks.
    pub scmtl: f64,
    /// Relative improvement of MCMTL transfer (the context's partition and transfer) over
    /// STL on the new tasks.
    pub mcmtl: f64,
    /// The same for the paper's MCMTL: last-draw partition, last-draw transfer.
    pub mcmtl_last_draw: f64,
    /// Fraction of new tasks that MCMTL put in a training class whose majority true class
    /// is the new task's class (averaged: the mean probability of joining such a class).
    pub joined_true_class: f64,
    /// The same for the paper's MCMTL.
    pub joined_true_class_last_draw: f64,
}

/// What a job produces, with the cell keys of its job: one cell per M of its grid.
#[derive(Debug, Clone, PartialEq)]
pub enum JobOutput {
    /// From [`Job::OneClass`].
    OneClass {
        /// Class index.
        class: usize,
        /// Samples per task.
        n: usize,
        /// One cell per M of the E1/E2 grid.
        cells: Vec<OneClassCell>,
    },
    /// From [`Job::FourClasses`].
    FourClasses {
        /// Samples per task.
        n: usize,
        /// One cell per M of the E1/E2 grid.
        cells: Vec<FourClassCell>,
    },
    /// From [`Job::Transfer`]: one cell per M of the transfer grid.
    Transfer(Vec<TransferCell>),
}

impl Job {
    /// Runs the job.
    pub fn run(&self, ctx: &JobContext<'_>) -> Result<JobOutput> {
        match *self {
            Job::OneClass { class, run, n } => one_class(ctx, class, run, n),
            Job::FourClasses { run, n } => four_classes(ctx, run, n),
            Job::Transfer { run } => transfer(ctx, run),
        }
    }

    /// A rough relative cost, used to start the heaviest jobs first (MCMTL's Gibbs
    /// sampling costs ∝ M² per outer iteration).
    pub fn cost(&self, ctx: &JobContext<'_>) -> usize {
        let squares = |grid: &[usize]| grid.iter().map(|m| m * m).sum::<usize>();
        match self {
            Job::OneClass { .. } => ctx.grid_m.iter().sum(),
            Job::FourClasses { .. } => squares(ctx.grid_m),
            Job::Transfer { .. } => squares(ctx.grid_m_transfer) + ctx.transfer_tasks,
        }
    }
}

fn metric(ctx: &JobContext<'_>, run: usize) -> Result<MseMetric> {
    MseMetric::new(&test_inputs(ctx.seed, run as u64, ctx.test_points))
}

fn truths(tasks: &[RegressionTask]) -> Vec<&DVector<f64>> {
    tasks.iter().map(|t| &t.weights).collect()
}

/// The settings of STL and SCMTL: MCMTL's, with their own EM settings.
fn em_settings(ctx: &JobContext<'_>) -> McmtlSettings {
    McmtlSettings {
        em: ctx.em,
        ..ctx.mcmtl
    }
}

fn stl_weights(ctx: &JobContext<'_>, stats: &[TaskStats]) -> Result<Vec<DVector<f64>>> {
    let settings = em_settings(ctx);
    Ok(Learner::new(ctx.prior, &settings).stl(stats)?.weights())
}

fn scmtl_weights(ctx: &JobContext<'_>, stats: &[TaskStats]) -> Result<Vec<DVector<f64>>> {
    let settings = em_settings(ctx);
    Ok(Learner::new(ctx.prior, &settings).scmtl(stats)?.weights())
}

fn max_m(grid: &[usize]) -> usize {
    grid.iter().copied().max().unwrap_or(0)
}

fn gibbs_stream(ctx: &JobContext<'_>, run: usize, n: usize, m: usize) -> StreamId {
    StreamId {
        seed: ctx.seed,
        run: run as u64,
        scope: E2_SCOPE,
        purpose: StreamPurpose::Gibbs,
        index: ((n as u64) << 32) | m as u64,
    }
}

fn one_class(ctx: &JobContext<'_>, class: usize, run: usize, n: usize) -> Result<JobOutput> {
    let generator = TaskGenerator::new(
        ctx.classes,
        ctx.seed,
        run as u64,
        E1_SCOPE + class as u64,
        ClassChoice::Fixed(class),
    )?;
    let tasks = generator.tasks(max_m(ctx.grid_m), n);
    let stats = regression_stats(&tasks)?;
    let metric = metric(ctx, run)?;
    let truth = truths(&tasks);
    // STL treats each task alone, so one fit per task serves every M.
    let stl_w = stl_weights(ctx, &stats)?;
    let cells = ctx
        .grid_m
        .iter()
        .map(|&m| {
            let scmtl_w = scmtl_weights(ctx, &stats[..m])?;
            let base = metric.mean_mse(&truth[..m], &stl_w[..m]);
            Ok(OneClassCell {
                scmtl: relative_improvement(base, metric.mean_mse(&truth[..m], &scmtl_w)),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(JobOutput::OneClass { class, n, cells })
}

fn four_classes(ctx: &JobContext<'_>, run: usize, n: usize) -> Result<JobOutput> {
    let generator = TaskGenerator::new(
        ctx.classes,
        ctx.seed,
        run as u64,
        E2_SCOPE,
        ClassChoice::Uniform,
    )?;
    let tasks = generator.tasks(max_m(ctx.grid_m), n);
    let stats = regression_stats(&tasks)?;
    let labels: Vec<usize> = tasks.iter().map(|t| t.class).collect();
    let metric = metric(ctx, run)?;
    let truth = truths(&tasks);
    let stl_w = stl_weights(ctx, &stats)?;
    let cells = ctx
        .grid_m
        .iter()
        .map(|&m| {
            let (stats, truth, labels) = (&stats[..m], &truth[..m], &labels[..m]);
            let base = metric.mean_mse(truth, &stl_w[..m]);
            let scmtl_w = scmtl_weights(ctx, stats)?;
            let mut rng = gibbs_stream(ctx, run, n, m).rng();
            let fit = mcmtl(stats, ctx.prior, &ctx.mcmtl, &mut rng, &mut NoObserver)?;
            let last = last_draw_fit(ctx, stats, &fit)?;
            let last = last.as_ref().unwrap_or(&fit);
            let oracle = ResolvedPrior::paper(ctx.prior)?.fit_partition(stats, labels, &ctx.em)?;
            Ok(FourClassCell {
                scmtl: relative_improvement(base, metric.mean_mse(truth, &scmtl_w)),
                mcmtl: relative_improvement(base, metric.mean_mse(truth, &fit.weights())),
                mcmtl_last_draw: relative_improvement(
                    base,
                    metric.mean_mse(truth, &last.weights()),
                ),
                oracle: relative_improvement(base, metric.mean_mse(truth, &oracle.weights())),
                classes_found: fit.classes.len(),
                ari: adjusted_rand_index(&fit.assignment, labels)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(JobOutput::FourClasses { n, cells })
}

/// The paper's fit (the last draw's partition) when the point partition may differ from it;
/// `None` when `fit` is that fit already.
fn last_draw_fit(
    ctx: &JobContext<'_>,
    stats: &[TaskStats],
    fit: &McmtlFit,
) -> Result<Option<McmtlFit>> {
    match (ctx.mcmtl.averaging.point, fit.kept.last_draw()) {
        (PointPartition::Binder, Some(last)) if last != fit.assignment => {
            refit_partition(stats, ctx.prior, &ctx.mcmtl, fit, last).map(Some)
        }
        _ => Ok(None),
    }
}

/// The probability that a transferred task joined a class whose majority true class is
/// `truth` (a new class never counts).
fn joined(classes: &[TransferClass], labels: &[usize], n_classes: usize, truth: usize) -> f64 {
    classes
        .iter()
        .filter(|c| !c.members.is_empty())
        .filter(|c| majority_true_class(&c.members, labels, n_classes) == truth)
        .map(|c| c.probability)
        .sum()
}

/// The true class held by most members of each fitted class (ties to the lowest label).
fn majority_true_class(members: &[usize], labels: &[usize], n_classes: usize) -> usize {
    let mut counts = vec![0usize; n_classes];
    for &t in members {
        counts[labels[t]] += 1;
    }
    let best = counts.iter().copied().max().unwrap_or(0);
    counts.iter().position(|&c| c == best).unwrap_or(0)
}

fn transfer(ctx: &JobContext<'_>, run: usize) -> Result<JobOutput> {
    let n = ctx.transfer_samples;
    let train_generator = TaskGenerator::new(
        ctx.classes,
        ctx.seed,
        run as u64,
        E2_SCOPE,
        ClassChoice::Uniform,
    )?;
    let train = train_generator.tasks(max_m(ctx.grid_m_transfer), n);
    let train_stats = regression_stats(&train)?;
    let labels: Vec<usize> = train.iter().map(|t| t.class).collect();
    let new_generator = TaskGenerator::new(
        ctx.classes,
        ctx.seed,
        run as u64,
        E3_NEW_SCOPE,
        ClassChoice::Uniform,
    )?;
    let new_tasks = new_generator.tasks(ctx.transfer_tasks, n);
    let new_stats = regression_stats(&new_tasks)?;
    let metric = metric(ctx, run)?;
    let base = metric.mean_mse(&truths(&new_tasks), &stl_weights(ctx, &new_stats)?);
    let new = NewTasks {
        tasks: &new_tasks,
        stats: &new_stats,
        metric: &metric,
        base,
    };
    let cells = ctx
        .grid_m_transfer
        .iter()
        .map(|&m| transfer_cell(ctx, run, m, &train_stats[..m], &labels[..m], &new))
        .collect::<Result<Vec<_>>>()?;
    Ok(JobOutput::Transfer(cells))
}

/// The new tasks of one run: their truth and statistics, the run's MSE and STL's MSE on them.
struct NewTasks<'a> {
    tasks: &'a [RegressionTask],
    stats: &'a [TaskStats],
    metric: &'a MseMetric,
    base: f64,
}

/// E3 at M training tasks: SCMTL's transfer, MCMTL's (the context's partition and transfer)
/// and the paper's (last draw), each under the run's model (docs/model.md §6, §10.12).
fn transfer_cell(
    ctx: &JobContext<'_>,
    run: usize,
    m: usize,
    train_stats: &[TaskStats],
    labels: &[usize],
    new: &NewTasks<'_>,
) -> Result<TransferCell> {
    let (metric, base) = (new.metric, new.base);
    let new_stats = new.stats;
    let new_truth = truths(new.tasks);
    let settings = em_settings(ctx);
    let single = Learner::new(ctx.prior, &settings)
        .scmtl(train_stats)?
        .classes
        .remove(0)
        .fit
        .params
        .prepare()?;
    let estimation = ModelPrior::new(ctx.prior, ctx.mcmtl.model.estimation())?;
    let transfers = McmtlTransfers::fit(ctx, run, m, train_stats, new_stats)?;
    let n_classes = ctx.classes.len();
    let mut scmtl_w = Vec::with_capacity(new_stats.len());
    let (mut mcmtl_w, mut last_w) = (Vec::new(), Vec::new());
    let (mut joined_mc, mut joined_last) = (0.0, 0.0);
    for (j, (stats, task)) in new_stats.iter().zip(new.tasks).enumerate() {
        scmtl_w.push(new_task_posterior(&single, stats, &estimation, &ctx.em)?.mean);
        let (paper, moved) = transfers.task(ctx, run, m, j, stats, train_stats)?;
        joined_last += joined(&paper.classes, labels, n_classes, task.class);
        joined_mc += joined(&moved.classes, labels, n_classes, task.class);
        last_w.push(paper.mean);
        mcmtl_w.push(moved.mean);
    }
    let count = new_stats.len().max(1) as f64;
    Ok(TransferCell {
        scmtl: relative_improvement(base, metric.mean_mse(&new_truth, &scmtl_w)),
        mcmtl: relative_improvement(base, metric.mean_mse(&new_truth, &mcmtl_w)),
        mcmtl_last_draw: relative_improvement(base, metric.mean_mse(&new_truth, &last_w)),
        joined_true_class: joined_mc / count,
        joined_true_class_last_draw: joined_last / count,
    })
}

/// MCMTL's fit on the training tasks of one E3 cell, with the transfers to the new tasks
/// that do not need a stream of their own.
struct McmtlTransfers {
    /// The symmetric MCMTL fit.
    fit: McmtlFit,
    /// The fit refitted on the last draw's partition, where the model asks for one.
    last_draw: Option<McmtlFit>,
    /// The context's transfer from `fit`, unless it is the paper's last-draw transfer.
    averaged: Option<Vec<TransferFit>>,
    /// The mixture transfer from the last draw, for models other than the paper's.
    last_mixture: Option<Vec<TransferFit>>,
}

impl McmtlTransfers {
    /// Fits MCMTL on `train_stats` and computes the mixture transfers to `new_stats`.
    fn fit(
        ctx: &JobContext<'_>,
        run: usize,
        m: usize,
        train_stats: &[TaskStats],
        new_stats: &[TaskStats],
    ) -> Result<Self> {
        let n = ctx.transfer_samples;
        // The symmetric MCMTL fit uses E2's stream for (N, M): it is the E2 fit whenever
        // (N, M) is also an E2 cell.
        let mut rng = gibbs_stream(ctx, run, n, m).rng();
        let fit = mcmtl(
            train_stats,
            ctx.prior,
            &ctx.mcmtl,
            &mut rng,
            &mut NoObserver,
        )?;
        let last_draw = last_draw_fit(ctx, train_stats, &fit)?;
        let papers = is_papers_model(&ctx.mcmtl.model);
        let mixture = |fit: &McmtlFit, kept: bool| -> Result<Vec<TransferFit>> {
            let mixture = if kept {
                AveragedTransfer::new(fit, train_stats, ctx.prior, &ctx.mcmtl)?
            } else {
                AveragedTransfer::of_partition(fit, train_stats, ctx.prior, &ctx.mcmtl)?
            };
            mixture.transfer_all(new_stats)
        };
        let averaged = match ctx.transfer {
            TransferMode::Averaged => Some(mixture(&fit, true)?),
            TransferMode::LastDraw if !papers => Some(mixture(&fit, false)?),
            TransferMode::LastDraw => None,
        };
        let last_mixture = if papers {
            None
        } else {
            Some(mixture(last_draw.as_ref().unwrap_or(&fit), false)?)
        };
        Ok(McmtlTransfers {
            fit,
            last_draw,
            averaged,
            last_mixture,
        })
    }

    /// The last draw's fit: the refitted one if any, else the symmetric fit.
    fn last(&self) -> &McmtlFit {
        self.last_draw.as_ref().unwrap_or(&self.fit)
    }

    /// The transfers to new task `j` (statistics `stats`): the paper's from the last draw,
    /// and MCMTL's.
    fn task(
        &self,
        ctx: &JobContext<'_>,
        run: usize,
        m: usize,
        j: usize,
        stats: &TaskStats,
        train_stats: &[TaskStats],
    ) -> Result<(TransferFit, TransferFit)> {
        let stream = StreamId {
            seed: ctx.seed,
            run: run as u64,
            scope: E3_NEW_SCOPE,
            purpose: StreamPurpose::Transfer,
            index: ((m as u64) << 32) | j as u64,
        };
        // The paper's last-draw transfer from `from`, each on a fresh copy of the stream.
        let last_draw = |from: &McmtlFit| {
            transfer_mcmtl(
                from,
                train_stats,
                ctx.prior,
                stats,
                &ctx.mcmtl,
                &mut stream.rng(),
            )
        };
        let last = self.last();
        let paper = match &self.last_mixture {
            Some(fits) => fits[j].clone(),
            None => last_draw(last)?,
        };
        let moved = match &self.averaged {
            Some(fits) => fits[j].clone(),
            None if std::ptr::eq(last, &self.fit) => paper.clone(),
            None => last_draw(&self.fit)?,
        };
        Ok((paper, moved))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::InitialAssignment;

    #[test]
    fn majority_class_breaks_ties_to_the_lowest_label() {
        let labels = [2, 2, 1, 1, 0];
        assert_eq!(majority_true_class(&[0, 1, 2], &labels, 3), 2);
        assert_eq!(majority_true_class(&[0, 2], &labels, 3), 1);
        assert_eq!(majority_true_class(&[4], &labels, 3), 0);
    }

    #[test]
    fn one_class_job_improves_on_stl_and_is_reproducible() {
        let classes = RegressionClasses::spec_default().unwrap();
        let prior = crate::experiment::paper::REGRESSION_PRIOR
            .hyperprior()
            .unwrap();
        let grid = [10];
        let ctx = JobContext {
            classes: &classes,
            prior: &prior,
            em: EmSettings::default(),
            mcmtl: McmtlSettings {
                init: InitialAssignment::Singletons,
                ..McmtlSettings::regression()
            },
            transfer: TransferMode::Averaged,
            seed: 5,
            grid_m: &grid,
            grid_m_transfer: &grid,
            test_points: 200,
            transfer_tasks: 5,
            transfer_samples: 20,
        };
        let job = Job::OneClass {
            class: 0,
            run: 0,
            n: 20,
        };
        let out = job.run(&ctx).unwrap();
        assert_eq!(out, job.run(&ctx).unwrap());
        let JobOutput::OneClass { cells, .. } = out else {
            panic!("wrong output kind")
        };
        assert!(cells[0].scmtl > 0.0, "{:?}", cells);
    }
}
