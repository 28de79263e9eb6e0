//! One run of the pendulum reproduction (docs/model.md §8): the run's tasks, and per (M, N)
//! cell policy iteration with STL, SCMTL, MCMTL and plain LSTD-Q (`lspi`, §11), the
//! balanced-steps evaluation and the log joint of fixed partitions (a diagnostic). Used by
//! [`super::run`] and the benchmarks.

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::benchmark::adjusted_rand_index;
use crate::error::{Error, Result};
use crate::experiment::paper;
use crate::experiment::reproduce::pendulum::{PendulumSettings, TransferRun, run_transfer};
use crate::inference::{
    Gibbs, NoObserver, ResolvedPrior, log_joint_given_weights, partition_log_joint,
};
use crate::model::{FullFamily, TaskObs, TaskStats};
use crate::rl::{
    Estimator, EvaluationSettings, LearningTask, Method, PendulumTask, Policy, PolicyIteration,
    PolicyIterationSettings, Purpose, mean_over_tasks, stream_rng, task_moments,
};

/// The seed of run `run`.
pub fn run_seed(seed: u64, run: usize) -> u64 {
    stream_rng(seed, run as u64, Purpose::Run).random()
}

/// The log joint (docs/model.md §5, Gibbs trace) of fixed partitions of a cell's tasks, computed on
/// the statistics of policy-iteration step 1 (random policy, the same for every method), with
/// ŵ from EM per class of that partition — the quantity MCMTL's Gibbs sampler compares.
///
/// The `*_rank_n` fields are a diagnostic only, not what MCMTL uses: the same log joints with
/// each task's `n` replaced by `rank(C)` (≤ d = 30), the number of directions the `lstd`
/// projector `P⁻¹` keeps. With `n = N` the σ² part of the evidence sees N observations whose
/// residual `q` lives in at most d dimensions (docs/results.md, "Why MCMTL does not separate the classes").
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
    /// The empirical-Bayes hyper-prior scale s the partitions were scored under
    /// (docs/model.md §10.3); omitted under a fixed hyper-prior.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_scale: Option<f64>,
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
    /// Balanced steps averaged over tasks, for `lspi`.
    pub lspi: f64,
    /// K found by MCMTL in the last policy-iteration step.
    pub mcmtl_classes: usize,
    /// ARI of MCMTL's last assignment against the true classes.
    pub mcmtl_ari: f64,
    /// True classes present among the M tasks.
    pub true_classes: usize,
    /// Log joints of fixed partitions at step 1.
    pub log_joint: PartitionLogJoint,
    /// The empirical-Bayes scale s of MCMTL's last step (docs/model.md §10.3); omitted
    /// under a fixed hyper-prior.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_scale: Option<f64>,
    /// MCMTL's pooling strength κ of the returned classes at each policy-iteration step, in
    /// step order, under `class_means = pooled` (docs/model.md §10.13; 0 where it found one
    /// class); omitted otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pooling_strength: Vec<f64>,
}

/// One run: its seed and cells.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// Run index.
    pub run: usize,
    /// The run's seed.
    pub seed: u64,
    /// Its cells, in [`PendulumSettings::cells`] order.
    pub cells: Vec<CellResult>,
    /// Transfer to new tasks (the transfer figure only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transfer: Option<TransferRun>,
}

impl CellResult {
    /// The balanced steps of `estimator`.
    pub fn balanced(&self, estimator: impl Into<Estimator>) -> f64 {
        match estimator.into() {
            // The order of Method::ALL, in which `run_cell` fills the array.
            Estimator::Bayesian(method) => self.balanced[method.index()],
            Estimator::Lspi => self.lspi,
        }
    }
}

/// Runs one (M, N) cell: policy iteration with each estimator on the first M tasks with their
/// first N samples, then the balanced-steps evaluation (each task's own stream, the same for
/// every estimator).
pub fn run_cell(
    tasks: &[PendulumTask],
    settings: &PolicyIterationSettings,
    evaluation: &EvaluationSettings,
    seed: u64,
) -> Result<CellResult> {
    let single = SingleTask {
        stl: balanced_per_task(Method::Stl, tasks, settings, evaluation, seed)?,
        lspi: balanced_per_task(Estimator::Lspi, tasks, settings, evaluation, seed)?,
    };
    run_cell_given(tasks, settings, evaluation, seed, &single)
}

/// The per-task balanced steps of the single-task estimators, in task order.
struct SingleTask {
    stl: Vec<f64>,
    lspi: Vec<f64>,
}

/// The balanced steps of each task after policy iteration with `estimator`, in task order.
fn balanced_per_task(
    estimator: impl Into<Estimator>,
    tasks: &[PendulumTask],
    settings: &PolicyIterationSettings,
    evaluation: &EvaluationSettings,
    seed: u64,
) -> Result<Vec<f64>> {
    let mut run = PolicyIteration::new(tasks, estimator, seed)?;
    run.run(settings, &mut NoObserver)?;
    Ok(run.balanced_steps_per_task(evaluation))
}

/// [`run_cell`] with the single-task estimators' per-task balanced steps already known
/// (`single.stl[m]`, `single.lspi[m]` for task m).
fn run_cell_given(
    tasks: &[PendulumTask],
    settings: &PolicyIterationSettings,
    evaluation: &EvaluationSettings,
    seed: u64,
    single: &SingleTask,
) -> Result<CellResult> {
    let stl = &single.stl;
    let mut balanced = [0.0; 3];
    balanced[Method::Stl.index()] = mean_over_tasks(stl);
    let mut last_mcmtl = None;
    let mut pooling_strength = Vec::new();
    // SCMTL's final policies and their balanced steps: where MCMTL ends with the same policy
    // (one class, as under the paper's model), its evaluation is SCMTL's.
    let mut scmtl: Vec<(Policy, f64)> = Vec::new();
    for method in [Method::Scmtl, Method::Mcmtl] {
        let mut run = PolicyIteration::new(tasks, method, seed)?;
        let mut last = None;
        for _ in 0..settings.iterations {
            let step = run.step(settings, &mut NoObserver)?;
            let pooling = step.mcmtl.as_ref().and_then(|fit| fit.pooling.as_ref());
            pooling_strength.extend(pooling.map(|p| p.strength));
            last = Some(step);
        }
        let per_task = run.balanced_steps_reusing(evaluation, &scmtl);
        balanced[method.index()] = mean_over_tasks(&per_task);
        if method == Method::Mcmtl {
            last_mcmtl = last;
        } else {
            scmtl = run.policies().iter().cloned().zip(per_task).collect();
        }
    }
    let prior_scale = last_mcmtl.as_ref().and_then(|step| step.prior_scale);
    let mcmtl_fit = last_mcmtl.and_then(|step| step.mcmtl);
    let truth: Vec<usize> = tasks.iter().map(|t| t.class).collect();
    // Method::ALL includes MCMTL, whose result always carries its last fit.
    let fit = mcmtl_fit
        .ok_or_else(|| Error::Internal("policy iteration with MCMTL returned no fit".into()))?;
    let mut distinct = truth.clone();
    distinct.sort_unstable();
    distinct.dedup();
    Ok(CellResult {
        tasks: tasks.len(),
        samples: tasks[0].samples.len(),
        balanced,
        lspi: mean_over_tasks(&single.lspi),
        mcmtl_classes: fit.classes.len(),
        mcmtl_ari: adjusted_rand_index(&fit.assignment, &truth)?,
        true_classes: distinct.len(),
        log_joint: partition_log_joints(tasks, settings, seed, &truth)?,
        prior_scale,
        pooling_strength,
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
        let moments = task_moments(task.featured(), &Policy::Random, seed, m, settings.gamma)?;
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
    if !settings.mcmtl.model.is_paper() {
        return model_partition_log_joints(&stats, &rank_stats, settings, truth);
    }
    let of = |stats: &[TaskStats], assignment: &[usize]| -> Result<(f64, f64)> {
        let fit = ResolvedPrior::paper(&settings.prior)?.fit_partition(
            stats,
            assignment,
            &settings.mcmtl.em,
        )?;
        let weights = fit.weights();
        let residuals = TaskStats::residuals(stats, &weights);
        let total_q = residuals.iter().sum();
        let obs: Vec<TaskObs> = (weights.into_iter().zip(stats).zip(residuals))
            .map(|((w, s), q)| TaskObs {
                w,
                n: s.n as f64,
                q,
            })
            .collect();
        let family = FullFamily::new(&settings.prior);
        let mut state = Gibbs::new(&family, &obs, assignment)?;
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
        prior_scale: None,
    })
}

/// [`PartitionLogJoint`] under an extended model (docs/model.md §10): the hyper-prior is
/// resolved once from the step-1 statistics (the empirical scale, if any, is recorded), then
/// each partition is fitted by EM per class and scored as the sampler scores it.
fn model_partition_log_joints(
    stats: &[TaskStats],
    rank_stats: &[TaskStats],
    settings: &PolicyIterationSettings,
    truth: &[usize],
) -> Result<PartitionLogJoint> {
    let (model, em, tau) = (
        &settings.mcmtl.model,
        &settings.mcmtl.em,
        settings.mcmtl.tau,
    );
    let resolved = ResolvedPrior::resolve(stats, &settings.prior, model, em)?;
    let rank_resolved = ResolvedPrior::resolve(rank_stats, &settings.prior, model, em)?;
    let one = vec![0; stats.len()];
    let singletons: Vec<usize> = (0..stats.len()).collect();
    let one_fit = resolved.fit_partition(stats, &one, em)?;
    let one_weights = one_fit.weights();
    let residual_one_class = TaskStats::residuals(stats, &one_weights).iter().sum();
    Ok(PartitionLogJoint {
        one_class: log_joint_given_weights(
            stats,
            &resolved,
            one_weights,
            &one_fit.assignment,
            tau,
        )?,
        true_classes: partition_log_joint(stats, &resolved, truth, em, tau)?,
        singletons: partition_log_joint(stats, &resolved, &singletons, em, tau)?,
        one_class_rank_n: partition_log_joint(rank_stats, &rank_resolved, &one, em, tau)?,
        true_classes_rank_n: partition_log_joint(rank_stats, &rank_resolved, truth, em, tau)?,
        residual_one_class,
        prior_scale: resolved.scale,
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

/// The policy-iteration settings of every run: the paper's, with the configured steps, model
/// and averaging.
pub fn run_settings(config: &PendulumSettings) -> Result<PolicyIterationSettings> {
    let mut settings = PolicyIterationSettings {
        iterations: config.iterations,
        ..paper::pendulum_policy_iteration()?
    };
    settings.mcmtl.model = config.model;
    settings.mcmtl.averaging = config.averaging;
    Ok(settings)
}

/// The largest task set of the run with seed `seed` (the largest M, each task with the
/// largest N); every cell takes a prefix of it.
pub fn run_tasks(config: &PendulumSettings, seed: u64) -> Vec<PendulumTask> {
    let cells = config.cells();
    let max_m = cells.iter().map(|c| c.0).max().unwrap_or(1);
    let max_n = cells.iter().map(|c| c.1).max().unwrap_or(1);
    (0..max_m)
        .map(|m| PendulumTask::draw(&config.classes, seed, m as u64, max_n))
        .collect()
}

/// One run: draws the largest task set once and evaluates every cell on its prefixes
/// (docs/model.md §9: a task's first N samples do not depend on N, nor its draw on M).
pub fn run_one(config: &PendulumSettings, run: usize) -> Result<RunResult> {
    let seed = run_seed(config.seed, run);
    let settings = run_settings(config)?;
    let cells = config.cells();
    let all = run_tasks(config, seed);
    // `lspi`, and STL under a fixed hyper-prior, on task m depend on task m alone (its
    // samples, policy and evaluation streams are indexed by m), so one run on the largest M
    // at each N serves every smaller M at that N, bit for bit.
    let fixed = settings.mcmtl.model.prior_is_fixed();
    let per_task = |estimator: Estimator, tasks: &[PendulumTask]| {
        balanced_per_task(estimator, tasks, &settings, &config.evaluation, seed)
    };
    // Per N: lspi on the largest M, and STL too under a fixed hyper-prior (else empty).
    let mut largest_at: BTreeMap<usize, SingleTask> = BTreeMap::new();
    let mut results = Vec::with_capacity(cells.len());
    for &(m, n) in &cells {
        let tasks: Vec<PendulumTask> = all[..m].iter().map(|t| t.truncated(n)).collect();
        let largest = match largest_at.entry(n) {
            Entry::Occupied(known) => known.into_mut(),
            Entry::Vacant(slot) => {
                let largest: Vec<PendulumTask> = all.iter().map(|t| t.truncated(n)).collect();
                slot.insert(SingleTask {
                    stl: if fixed {
                        per_task(Method::Stl.into(), &largest)?
                    } else {
                        Vec::new()
                    },
                    lspi: per_task(Estimator::Lspi, &largest)?,
                })
            }
        };
        let single = SingleTask {
            stl: if fixed {
                largest.stl[..m].to_vec()
            } else {
                per_task(Method::Stl.into(), &tasks)?
            },
            lspi: largest.lspi[..m].to_vec(),
        };
        results.push(run_cell_given(
            &tasks,
            &settings,
            &config.evaluation,
            seed,
            &single,
        )?);
    }
    let transfer = config
        .transfer
        .as_ref()
        .map(|t| run_transfer(config, t, &settings, seed))
        .transpose()?;
    Ok(RunResult {
        run,
        seed,
        cells: results,
        transfer,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::reproduce::pendulum::{Figure, PendulumConfig};
    use crate::rl::{GreedyPolicy, balanced_steps, lstd_moments, lstd_weights, next_actions};

    /// Plain LSTD-Q policy iteration on one task, written out without [`PolicyIteration`]:
    /// the same streams, `w = A⁺ b` each step, greedy policies, then the task's evaluation.
    fn lspi_by_hand(task: &PendulumTask, m: usize, seed: u64, config: &PendulumSettings) -> f64 {
        let mut policy = Policy::Random;
        for _ in 0..config.iterations {
            let mut rng = stream_rng(seed, m as u64, Purpose::RandomNextActions);
            let next = next_actions(task.featured(), &policy, &mut rng);
            let moments = lstd_moments(task.featured(), &next, crate::rl::DISCOUNT).unwrap();
            policy = Policy::Greedy(lstd_weights(&moments).unwrap());
        }
        let Policy::Greedy(w) = policy else {
            panic!("at least one step")
        };
        let greedy = GreedyPolicy::new(&w).unwrap();
        let mut rng = stream_rng(seed, m as u64, Purpose::Evaluation);
        balanced_steps(&task.params, &greedy, &config.evaluation, &mut rng)
    }

    #[test]
    fn every_cells_lspi_is_plain_lstd_q_policy_iteration_on_its_tasks() {
        let mut config = PendulumConfig {
            figure: Figure::Fig5c,
            runs: Some(1),
            samples: Some(vec![30, 60]),
            task_counts: Some(vec![1, 3]),
            seed: 5,
            iterations: Some(3),
            threads: Some(1),
            ..PendulumConfig::default()
        }
        .validate()
        .unwrap();
        config.evaluation = EvaluationSettings {
            episodes: 2,
            max_steps: 300,
        };
        let run = run_one(&config, 0).unwrap();
        let all = run_tasks(&config, run.seed);
        let mut any_balances = false;
        for cell in &run.cells {
            let per_task: Vec<f64> = all[..cell.tasks]
                .iter()
                .enumerate()
                .map(|(m, t)| lspi_by_hand(&t.truncated(cell.samples), m, run.seed, &config))
                .collect();
            any_balances |= per_task.iter().any(|&v| v > 0.0);
            assert_eq!(
                cell.balanced(Estimator::Lspi),
                mean_over_tasks(&per_task),
                "M = {}, N = {}",
                cell.tasks,
                cell.samples
            );
        }
        assert!(
            any_balances,
            "a test that compares zeros only proves little"
        );
    }
}
