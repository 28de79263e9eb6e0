//! One method's policy iteration on a [`LearnProblem`], one step at a time ([`MethodRun`]),
//! with what each step changed ([`StepRecord`]: classes, the fraction of greedy actions that
//! changed, ARI); and [`run_learn`], every method of the problem on the crate's parallel map.

use std::ops::ControlFlow;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::benchmark::adjusted_rand_index;
use crate::error::{Error, Result};
use crate::experiment::learn::LearnProblem;
use crate::experiment::parallel::ordered_map;
use crate::inference::{McmtlFit, McmtlObserver, Method, NoObserver};
use crate::model::TaskStats;
use crate::rl::{FeaturedSamples, PolicyIteration, PolicyIterationSettings, greedy_action};

/// What one policy-iteration step of one method produced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// The method.
    pub method: Method,
    /// Step number, from 1.
    pub iteration: usize,
    /// Number of classes: M for STL, 1 for SCMTL, K found by MCMTL.
    pub classes: usize,
    /// The fraction of all sample states (every task's s_n) whose greedy action differs from
    /// the previous step's greedy action; `None` at step 1, which evaluated the random policy.
    pub policy_change: Option<f64>,
    /// ARI of MCMTL's partition against the `class` column (MCMTL with classes only).
    pub ari: Option<f64>,
    /// The empirical-Bayes hyper-prior scale of the step (docs/model.md §10.3), if any.
    pub prior_scale: Option<f64>,
}

/// Watches a run step by step; `Break` cancels ([`Error::Cancelled`]).
pub trait LearnObserver {
    /// Called after every policy-iteration step of every method.
    fn on_step(&mut self, record: &StepRecord) -> ControlFlow<()>;
}

/// An observer that always continues.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoLearnObserver;

impl LearnObserver for NoLearnObserver {
    fn on_step(&mut self, _record: &StepRecord) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// The outcome of one method.
#[derive(Debug, Clone)]
pub struct MethodResult {
    /// The method.
    pub method: Method,
    /// Final ŵ_m of every task; its policy is greedy on them.
    pub weights: Vec<DVector<f64>>,
    /// Each task's class: m for STL, 0 for SCMTL, MCMTL's partition.
    pub classes: Vec<usize>,
    /// One record per step.
    pub records: Vec<StepRecord>,
    /// The final greedy action in every sample state, per task.
    pub greedy_actions: Vec<Vec<usize>>,
    /// MCMTL's fit of the last step.
    pub mcmtl: Option<McmtlFit>,
    /// The `lstd` statistics of the last step, one per task: new tasks transfer from the
    /// classes fitted on them (docs/model.md §10.14).
    pub stats: Vec<TaskStats>,
}

/// Every method's outcome, in the problem's method order.
#[derive(Debug, Clone)]
pub struct LearnResult {
    /// One per method.
    pub methods: Vec<MethodResult>,
}

/// Policy iteration of one method on a problem's tasks, driven step by step.
#[derive(Debug, Clone)]
pub struct MethodRun<'p> {
    problem: &'p LearnProblem,
    method: Method,
    run: PolicyIteration<'p, FeaturedSamples>,
    greedy: Option<Vec<Vec<usize>>>,
    records: Vec<StepRecord>,
    classes: Vec<usize>,
    weights: Vec<DVector<f64>>,
    mcmtl: Option<McmtlFit>,
    stats: Vec<TaskStats>,
}

impl<'p> MethodRun<'p> {
    /// Starts `method` on `problem` from the random policy.
    pub fn new(problem: &'p LearnProblem, method: Method) -> Result<Self> {
        Ok(MethodRun {
            problem,
            method,
            run: PolicyIteration::new(&problem.tasks, method, problem.seed)?,
            greedy: None,
            records: Vec::new(),
            classes: Vec::new(),
            weights: Vec::new(),
            mcmtl: None,
            stats: Vec::new(),
        })
    }

    /// Steps completed.
    pub fn completed(&self) -> usize {
        self.run.completed()
    }

    /// The records so far.
    pub fn records(&self) -> &[StepRecord] {
        &self.records
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The last step's ŵ_m of every task (empty before the first step).
    pub fn weights(&self) -> &[DVector<f64>] {
        &self.weights
    }

    /// MCMTL's fit of the last step (MCMTL after a step only).
    pub fn mcmtl_fit(&self) -> Option<&McmtlFit> {
        self.mcmtl.as_ref()
    }

    /// One step with the problem's settings.
    pub fn step(&mut self, mcmtl_observer: &mut impl McmtlObserver) -> Result<StepRecord> {
        let settings = self.problem.settings.clone();
        self.step_with(&settings, mcmtl_observer)
    }

    /// One step with `settings` (which may differ between steps: a front end's τ).
    pub fn step_with(
        &mut self,
        settings: &PolicyIterationSettings,
        mcmtl_observer: &mut impl McmtlObserver,
    ) -> Result<StepRecord> {
        let step = self.run.step(settings, mcmtl_observer)?;
        let greedy = all_greedy_actions(&self.problem.tasks, &step.weights);
        let policy_change = self
            .greedy
            .as_ref()
            .map(|before| changed_fraction(before, &greedy));
        let classes = match &step.mcmtl {
            Some(fit) => fit.assignment.clone(),
            None if self.method == Method::Stl => (0..step.weights.len()).collect(),
            None => vec![0; step.weights.len()],
        };
        let ari = match (&step.mcmtl, self.problem.true_classes()) {
            (Some(fit), Some(truth)) => Some(adjusted_rand_index(&fit.assignment, &truth)?),
            _ => None,
        };
        let record = StepRecord {
            method: self.method,
            iteration: step.iteration,
            classes: step.classes,
            policy_change,
            ari,
            prior_scale: step.prior_scale,
        };
        self.records.push(record);
        self.greedy = Some(greedy);
        self.classes = classes;
        self.weights = step.weights;
        self.mcmtl = step.mcmtl;
        self.stats = step.stats;
        Ok(record)
    }

    /// The outcome after the steps taken (at least one).
    pub fn finish(self) -> Result<MethodResult> {
        let greedy_actions = self
            .greedy
            .ok_or_else(|| Error::invalid("iterations", "must be ≥ 1"))?;
        Ok(MethodResult {
            method: self.method,
            weights: self.weights,
            classes: self.classes,
            records: self.records,
            greedy_actions,
            mcmtl: self.mcmtl,
            stats: self.stats,
        })
    }
}

/// The greedy action of `weights` in every sample state s_n of `task`.
pub fn greedy_actions(task: &FeaturedSamples, weights: &DVector<f64>) -> Vec<usize> {
    (0..task.len())
        .map(|i| greedy_action(weights.as_slice(), task.block(i)))
        .collect()
}

/// [`greedy_actions`] of every task under its weights.
pub(crate) fn all_greedy_actions(
    tasks: &[FeaturedSamples],
    weights: &[DVector<f64>],
) -> Vec<Vec<usize>> {
    tasks
        .iter()
        .zip(weights)
        .map(|(task, w)| greedy_actions(task, w))
        .collect()
}

/// The fraction of entries that differ, over all tasks.
pub(crate) fn changed_fraction(before: &[Vec<usize>], after: &[Vec<usize>]) -> f64 {
    let (changed, total) = before
        .iter()
        .zip(after)
        .flat_map(|(b, a)| b.iter().zip(a))
        .fold((0usize, 0usize), |(c, t), (b, a)| {
            (c + usize::from(b != a), t + 1)
        });
    changed as f64 / total.max(1) as f64
}

/// Runs every method of `problem` for its settings' steps on `threads` workers (the methods
/// in parallel; each is a pure function of problem and seed, so the result does not depend
/// on the thread count). `observer` sees every step of every method, in the order they
/// finish, one call at a time.
pub fn run_learn(
    problem: &LearnProblem,
    threads: usize,
    observer: &mut (impl LearnObserver + Send),
) -> Result<LearnResult> {
    let observer = std::sync::Mutex::new(observer);
    let methods = ordered_map(
        &problem.methods,
        threads,
        |m| match m {
            Method::Mcmtl => 2,
            _ => 1,
        },
        |&method| {
            let mut run = MethodRun::new(problem, method)?;
            for _ in 0..problem.settings.iterations {
                let record = run.step(&mut NoObserver)?;
                let flow = observer
                    .lock()
                    .map_err(|_| Error::Internal("a learn observer panicked".into()))?
                    .on_step(&record);
                if flow.is_break() {
                    return Err(Error::Cancelled);
                }
            }
            run.finish()
        },
        |_, _| {},
    )?;
    Ok(LearnResult { methods })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changed_fraction_counts_over_all_tasks() {
        let before = vec![vec![0, 1, 1], vec![2]];
        let after = vec![vec![0, 0, 1], vec![1]];
        assert_eq!(changed_fraction(&before, &after), 0.5);
        assert_eq!(changed_fraction(&before, &before), 0.0);
    }
}
