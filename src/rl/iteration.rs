//! Multi-task policy iteration (docs/model.md §8): every step evaluates each task's current policy
//! on the same fixed samples, building the `lstd` statistics and running STL, SCMTL or
//! MCMTL over all tasks, or plain LSTD-Q on each (`lspi`, §11); the next policies are greedy
//! on the resulting Q-functions. For new tasks the evaluation can instead be the posterior
//! under the prior transferred from the training tasks' final fit (SCMTL's class or MCMTL's
//! mixture, docs/model.md §10.14), recomputed on the new tasks' statistics at every step.
//!
//! The one loop for every source of transitions: the built-in pendulum
//! ([`crate::rl::PendulumTask`]) and tasks read from files ([`FeaturedSamples`]) are both
//! [`LearningTask`]s. Synchronous: a caller observes each step through an
//! [`IterationObserver`] and MCMTL's sweeps through a [`McmtlObserver`]; either may cancel.

use std::ops::ControlFlow;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::inference::{
    EmSettings, Learner, McmtlFit, McmtlObserver, McmtlSettings, Method, NoObserver, Transfer,
    TransferFit,
};
use crate::model::{Hyperprior, LstdMoments, TaskStats};
use crate::rl::estimator::Estimator;
use crate::rl::lstd::{lstd_moments, lstd_weights, next_actions};
use crate::rl::mse::{MseReference, MseReport};
use crate::rl::policy::Policy;
use crate::rl::streams::{Purpose, stream_rng};
use crate::rl::transitions::{FeaturedSamples, LearningTask};

/// Settings of policy iteration.
#[derive(Debug, Clone)]
pub struct PolicyIterationSettings {
    /// Number of policy-iteration steps (paper: 10), ≥ 1.
    pub iterations: usize,
    /// γ ∈ [0, 1).
    pub gamma: f64,
    /// The hyper-prior ψ0 of every method.
    pub prior: Hyperprior,
    /// EM settings of STL and SCMTL.
    pub em: EmSettings,
    /// MCMTL settings (its own EM settings inside); `mcmtl.model` is the model of every
    /// method (STL and SCMTL too), so that they differ only in how classes are shared.
    pub mcmtl: McmtlSettings,
}

impl PolicyIterationSettings {
    /// Checks every field; errors name it and the allowed range. The prior's dimension is
    /// checked against the tasks' d by [`PolicyIteration::step`].
    pub fn validate(&self) -> Result<()> {
        if self.iterations == 0 {
            return Err(Error::invalid("iterations", "must be ≥ 1"));
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(Error::invalid(
                "gamma",
                format!("{} must be in [0, 1)", self.gamma),
            ));
        }
        self.em.validate()?;
        self.mcmtl.validate()
    }

    /// The settings of `method`'s learner: `mcmtl` for MCMTL; for STL and SCMTL the same with
    /// their own EM settings `em`.
    fn learner_settings(&self, method: Method) -> McmtlSettings {
        match method {
            Method::Mcmtl => self.mcmtl,
            Method::Stl | Method::Scmtl => McmtlSettings {
                em: self.em,
                ..self.mcmtl
            },
        }
    }
}

/// What the observer sees after each policy-iteration step.
#[derive(Debug, Clone, Copy)]
pub struct IterationReport<'a> {
    /// Step number, from 1.
    pub iteration: usize,
    /// Total steps.
    pub iterations: usize,
    /// The Q-function estimator.
    pub estimator: Estimator,
    /// ŵ_m of every task after this step's evaluation.
    pub weights: &'a [DVector<f64>],
    /// MCMTL's assignment after this step (`None` for the other estimators).
    pub assignment: Option<&'a [usize]>,
    /// MSE against the references, if references were given.
    pub mse: Option<MseReport>,
}

/// Watches policy iteration between steps; `Break` cancels ([`Error::Cancelled`]).
pub trait IterationObserver {
    /// Called after every policy-iteration step.
    fn on_iteration(&mut self, report: &IterationReport<'_>) -> ControlFlow<()>;
}

/// An observer that always continues.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoIterationObserver;

impl IterationObserver for NoIterationObserver {
    fn on_iteration(&mut self, _report: &IterationReport<'_>) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
}

/// Per-step summary kept in the result.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IterationSummary {
    /// Step number, from 1.
    pub iteration: usize,
    /// Number of classes: M for STL, 1 for SCMTL, K found by MCMTL.
    pub classes: usize,
    /// MSE against the references, if given.
    pub mse: Option<MseReport>,
    /// The empirical-Bayes hyper-prior scale chosen in this step (docs/model.md §10.3);
    /// `None` under a fixed hyper-prior.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_scale: Option<f64>,
}

/// The outcome of policy iteration.
#[derive(Debug, Clone)]
pub struct PolicyIterationResult {
    /// Final ŵ_m of every task; the final policies are greedy on them.
    pub weights: Vec<DVector<f64>>,
    /// One summary per step.
    pub summaries: Vec<IterationSummary>,
    /// MCMTL's fit of the last step (`None` for the other estimators).
    pub last_mcmtl: Option<McmtlFit>,
}

/// Policy iteration with one estimator over all tasks, one step at a time: the one loop that
/// `reproduce pendulum`, the dashboard and [`policy_iteration`] all step through.
///
/// Step 1 evaluates the random policy (`a'` from each task's [`Purpose::RandomNextActions`]
/// stream), step k ≥ 2 the greedy policy of step k − 1. MCMTL's sampler in step k uses the
/// stream `(seed, k, Purpose::Mcmtl)`, so a run is a pure function of tasks, settings and
/// seed, whoever drives it.
#[derive(Debug, Clone)]
pub struct PolicyIteration<'t, T> {
    tasks: &'t [T],
    estimator: Estimator,
    transfer: Option<&'t Transfer>,
    seed: u64,
    policies: Vec<Policy>,
    completed: usize,
}

/// The outcome of one policy-iteration step.
#[derive(Debug, Clone)]
pub struct Step {
    /// The estimator that evaluated.
    pub estimator: Estimator,
    /// Step number, from 1.
    pub iteration: usize,
    /// The `lstd` statistics the step evaluated, one per task.
    pub stats: Vec<TaskStats>,
    /// The policies the step evaluated, one per task.
    pub evaluated: Vec<Policy>,
    /// ŵ_m of every task after the evaluation.
    pub weights: Vec<DVector<f64>>,
    /// Number of classes: M for STL and lspi, 1 for SCMTL, K found by MCMTL.
    pub classes: usize,
    /// The empirical-Bayes hyper-prior scale s chosen for this step (docs/model.md §10.3),
    /// `None` under a fixed hyper-prior.
    pub prior_scale: Option<f64>,
    /// MCMTL's fit (`None` for the other estimators and under transfer).
    pub mcmtl: Option<McmtlFit>,
    /// Under transfer, each task's transferred posterior and class probabilities.
    pub transfer: Option<Vec<TransferFit>>,
}

impl<'t, T: LearningTask> PolicyIteration<'t, T> {
    /// Starts policy iteration with `estimator` on `tasks` (at least one, all with the same
    /// feature map's A and d) from the random policy.
    pub fn new(tasks: &'t [T], estimator: impl Into<Estimator>, seed: u64) -> Result<Self> {
        let Some(first) = tasks.first() else {
            return Err(Error::invalid("tasks", "need at least one task"));
        };
        let shape = |t: &T| (t.featured().actions(), t.featured().dim());
        if let Some(m) = tasks.iter().position(|t| shape(t) != shape(first)) {
            return Err(Error::invalid(
                format!("tasks[{m}]"),
                format!(
                    "(A, d) = {:?} differs from task 0's {:?}",
                    shape(&tasks[m]),
                    shape(first)
                ),
            ));
        }
        Ok(PolicyIteration {
            tasks,
            estimator: estimator.into(),
            transfer: None,
            seed,
            policies: vec![Policy::Random; tasks.len()],
            completed: 0,
        })
    }

    /// Starts policy iteration on new `tasks` whose every evaluation is the posterior under
    /// `transfer` (docs/model.md §10.14): each step's weights are the transferred means on that
    /// step's statistics, and MCMTL's class probabilities are recomputed from them. The
    /// estimator reported is the transfer's method; nothing is drawn from the sampler's stream.
    pub fn transferred(tasks: &'t [T], transfer: &'t Transfer, seed: u64) -> Result<Self> {
        let mut run = Self::new(tasks, transfer.method(), seed)?;
        run.transfer = Some(transfer);
        Ok(run)
    }

    /// The Q-function estimator of every step.
    pub fn estimator(&self) -> Estimator {
        self.estimator
    }

    /// The tasks.
    pub fn tasks(&self) -> &'t [T] {
        self.tasks
    }

    /// The seed of the run's streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Steps completed so far.
    pub fn completed(&self) -> usize {
        self.completed
    }

    /// The current policies: random before the first step, then greedy on the last step's
    /// Q-functions.
    pub fn policies(&self) -> &[Policy] {
        &self.policies
    }

    /// Runs `settings.iterations` steps ([`PolicyIteration::step`]) and returns the last.
    pub fn run(
        &mut self,
        settings: &PolicyIterationSettings,
        mcmtl_observer: &mut impl McmtlObserver,
    ) -> Result<Step> {
        let mut last = self.step(settings, mcmtl_observer)?;
        for _ in 1..settings.iterations {
            last = self.step(settings, mcmtl_observer)?;
        }
        Ok(last)
    }

    /// Evaluates the current policies with `settings` (which may change between steps: the
    /// dashboard's τ) and moves to the greedy policies of the result.
    pub fn step(
        &mut self,
        settings: &PolicyIterationSettings,
        mcmtl_observer: &mut impl McmtlObserver,
    ) -> Result<Step> {
        settings.validate()?;
        let d = self.tasks[0].featured().dim();
        if settings.prior.dim() != d {
            return Err(Error::invalid(
                "prior",
                format!(
                    "dimension {} must be the feature dimension d = {d}",
                    settings.prior.dim()
                ),
            ));
        }
        let iteration = self.completed + 1;
        let moments = self
            .tasks
            .iter()
            .zip(&self.policies)
            .enumerate()
            .map(|(m, (task, policy))| {
                task_moments(task.featured(), policy, self.seed, m, settings.gamma)
            })
            .collect::<Result<Vec<LstdMoments>>>()?;
        let stats = moments
            .iter()
            .map(LstdMoments::stats)
            .collect::<Result<Vec<TaskStats>>>()?;
        let mut transferred = None;
        let Evaluation {
            weights,
            classes,
            prior_scale,
            mcmtl: fit,
        } = match (self.transfer, self.estimator) {
            (Some(transfer), _) => {
                let fits = transfer.transfer_all(&stats)?;
                let evaluation = Evaluation {
                    weights: fits.iter().map(|f| f.mean.clone()).collect(),
                    classes: fits.first().map_or(0, |f| f.classes.len()),
                    prior_scale: None,
                    mcmtl: None,
                };
                transferred = Some(fits);
                evaluation
            }
            (None, Estimator::Lspi) => Evaluation {
                weights: moments.iter().map(lstd_weights).collect::<Result<_>>()?,
                classes: self.tasks.len(),
                prior_scale: None,
                mcmtl: None,
            },
            (None, Estimator::Bayesian(method)) => {
                let mut rng = stream_rng(self.seed, iteration as u64, Purpose::Mcmtl);
                evaluate(method, &stats, settings, &mut rng, mcmtl_observer)?
            }
        };
        if weights.iter().flatten().any(|w| !w.is_finite()) {
            return Err(Error::non_finite("Q-function weights"));
        }
        let greedy = weights.iter().cloned().map(Policy::Greedy).collect();
        let evaluated = std::mem::replace(&mut self.policies, greedy);
        self.completed = iteration;
        Ok(Step {
            estimator: self.estimator,
            iteration,
            stats,
            evaluated,
            weights,
            classes,
            prior_scale,
            mcmtl: fit,
            transfer: transferred,
        })
    }
}

impl Step {
    /// The transfer of this step's fit to new tasks (docs/model.md §10.14): the training
    /// tasks' classes as this step found them, on this step's statistics. SCMTL's fit is
    /// recomputed from the statistics (EM draws nothing, so it is the step's own); STL,
    /// `lspi` and a step that was itself transferred are refused (field `estimator`).
    pub fn transfer(&self, settings: &PolicyIterationSettings) -> Result<Transfer> {
        match (self.estimator, &self.transfer) {
            (Estimator::Bayesian(method), None) => {
                transfer_of(method, &self.stats, self.mcmtl.as_ref(), settings)
            }
            _ => Err(Error::invalid(
                "estimator",
                format!(
                    "{} on the training tasks has no classes to transfer; use scmtl or mcmtl",
                    self.estimator
                ),
            )),
        }
    }

    /// The MSE of this step's weights and of STL's on the same statistics against the
    /// reference LSTD weights of the evaluated policies (docs/model.md §8).
    ///
    /// # Formula
    ///
    /// `improvement = (Σ_m MSE_STL,m − Σ_m MSE_method,m) / Σ_m MSE_STL,m`; the reported MSEs
    /// are the task means.
    pub fn mse(
        &self,
        references: &[MseReference],
        settings: &PolicyIterationSettings,
    ) -> Result<MseReport> {
        if references.len() != self.weights.len() {
            return Err(Error::invalid(
                "references",
                format!(
                    "{} references for {} tasks",
                    references.len(),
                    self.weights.len()
                ),
            ));
        }
        let stl = match self.estimator {
            Estimator::Bayesian(Method::Stl) => None,
            // STL draws nothing from the stream.
            _ => Some(
                evaluate(
                    Method::Stl,
                    &self.stats,
                    settings,
                    &mut stream_rng(0, 0, Purpose::Mcmtl),
                    &mut NoObserver,
                )?
                .weights,
            ),
        };
        let stl = stl.as_ref().unwrap_or(&self.weights);
        let (mut method_mse, mut stl_mse) = (0.0, 0.0);
        for (m, reference) in references.iter().enumerate() {
            let w_ref = reference.reference_weights(&self.evaluated[m], settings.gamma)?;
            method_mse += reference.mse(&self.weights[m], &w_ref);
            stl_mse += reference.mse(&stl[m], &w_ref);
        }
        let count = references.len() as f64;
        Ok(MseReport {
            method: method_mse / count,
            stl: stl_mse / count,
            improvement: (stl_mse - method_mse) / stl_mse,
        })
    }
}

/// Runs all `settings.iterations` steps of [`PolicyIteration`] with one estimator.
///
/// With `references` (one per task), each step also reports the MSE against reference LSTD
/// weights under the same policy, for the method and for STL on the same statistics.
pub fn policy_iteration<T: LearningTask>(
    tasks: &[T],
    estimator: impl Into<Estimator>,
    settings: &PolicyIterationSettings,
    seed: u64,
    references: Option<&[MseReference]>,
    observer: &mut impl IterationObserver,
    mcmtl_observer: &mut impl McmtlObserver,
) -> Result<PolicyIterationResult> {
    let mut run = PolicyIteration::new(tasks, estimator, seed)?;
    let mut summaries = Vec::with_capacity(settings.iterations);
    let mut last = None;
    for _ in 0..settings.iterations {
        let step = run.step(settings, mcmtl_observer)?;
        let mse = references.map(|r| step.mse(r, settings)).transpose()?;
        let report = IterationReport {
            iteration: step.iteration,
            iterations: settings.iterations,
            estimator: run.estimator(),
            weights: &step.weights,
            assignment: step.mcmtl.as_ref().map(|f| f.assignment.as_slice()),
            mse,
        };
        if observer.on_iteration(&report).is_break() {
            return Err(Error::Cancelled);
        }
        summaries.push(IterationSummary {
            iteration: step.iteration,
            classes: step.classes,
            mse,
            prior_scale: step.prior_scale,
        });
        last = Some(step);
    }
    let last = last.ok_or_else(|| Error::invalid("iterations", "must be ≥ 1"))?;
    Ok(PolicyIterationResult {
        weights: last.weights,
        summaries,
        last_mcmtl: last.mcmtl,
    })
}

/// The transfer of `method`'s fit on one step's statistics `stats` to new tasks
/// (docs/model.md §10.14): MCMTL's `fit` of that step, or SCMTL's recomputed from `stats` (EM
/// draws nothing, so it is the step's own). STL is refused (field `estimator`).
pub fn transfer_of(
    method: Method,
    stats: &[TaskStats],
    mcmtl: Option<&McmtlFit>,
    settings: &PolicyIterationSettings,
) -> Result<Transfer> {
    let learner = settings.learner_settings(method);
    let scmtl;
    let fit = match (method, mcmtl) {
        (Method::Mcmtl, Some(fit)) => fit,
        (Method::Scmtl, _) => {
            scmtl = Learner::new(&settings.prior, &learner).scmtl(stats)?;
            &scmtl
        }
        _ => {
            return Err(Error::invalid(
                "estimator",
                format!(
                    "{method} on the training tasks has no classes to transfer; use scmtl or mcmtl"
                ),
            ));
        }
    };
    Transfer::new(method, fit, stats, &settings.prior, &learner)
}

/// What one evaluation step found.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// ŵ_m of every task.
    pub weights: Vec<DVector<f64>>,
    /// Number of classes: M for STL, 1 for SCMTL, K found by MCMTL.
    pub classes: usize,
    /// The empirical-Bayes hyper-prior scale, `None` under a fixed hyper-prior.
    pub prior_scale: Option<f64>,
    /// MCMTL's fit (`None` for STL/SCMTL).
    pub mcmtl: Option<McmtlFit>,
}

/// The weights of every task from one step's statistics under `method`: the one place
/// policy iteration calls inference. Only MCMTL draws from `rng`.
pub fn evaluate(
    method: Method,
    stats: &[TaskStats],
    settings: &PolicyIterationSettings,
    rng: &mut impl rand::Rng,
    mcmtl_observer: &mut impl McmtlObserver,
) -> Result<Evaluation> {
    let learner_settings = settings.learner_settings(method);
    let fit =
        Learner::new(&settings.prior, &learner_settings).fit(method, stats, rng, mcmtl_observer)?;
    Ok(Evaluation {
        weights: fit.weights(),
        classes: fit.classes.len(),
        prior_scale: fit.prior_scale,
        mcmtl: (method == Method::Mcmtl).then_some(fit),
    })
}

/// The LSTD moments of task `m`'s samples under `policy`; a random policy draws its next
/// actions from the task's [`Purpose::RandomNextActions`] stream, so step 1 sees the same
/// moments for every method.
pub fn task_moments(
    task: &FeaturedSamples,
    policy: &Policy,
    seed: u64,
    m: usize,
    gamma: f64,
) -> Result<LstdMoments> {
    let mut rng = stream_rng(seed, m as u64, Purpose::RandomNextActions);
    let next = next_actions(task, policy, &mut rng);
    lstd_moments(task, &next, gamma)
}

/// The `lstd` statistics of [`task_moments`].
pub fn task_stats(
    task: &impl LearningTask,
    policy: &Policy,
    seed: u64,
    m: usize,
    gamma: f64,
) -> Result<TaskStats> {
    task_moments(task.featured(), policy, seed, m, gamma)?.stats()
}

#[cfg(test)]
pub(crate) mod tests;
