//! Multi-task policy iteration (docs/model.md §8): every step evaluates each task's current policy
//! on the same fixed samples, building the `lstd` statistics and running STL, SCMTL or
//! MCMTL over all tasks, or plain LSTD-Q on each (`lspi`, §11); the next policies are greedy
//! on the resulting Q-functions.
//!
//! Synchronous: a caller observes each step through an [`IterationObserver`] and MCMTL's
//! sweeps through a [`McmtlObserver`]; either may cancel.

use std::ops::ControlFlow;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::env::{PendulumClasses, PendulumParams};
use crate::error::{Error, Result};
use crate::inference::{
    ClassFit, EmSettings, McmtlFit, McmtlObserver, McmtlSettings, Method, mcmtl, scmtl_with,
    stl_with,
};
use crate::model::{Hyperprior, LstdMoments, TaskStats};
use crate::rl::evaluate::{EvaluationJob, EvaluationSettings, balanced_steps_batch};
use crate::rl::features::FEATURE_DIM;
use crate::rl::learner::Learner;
use crate::rl::lstd::{lstd_moments, lstd_weights, next_actions};
use crate::rl::mse::{MseReference, MseReport};
use crate::rl::policy::{GreedyPolicy, Policy};
use crate::rl::samples::{Transition, collect_samples};
use crate::rl::streams::{Purpose, stream_rng};

/// One pendulum task: its parameters, true class and fixed training samples.
#[derive(Debug, Clone)]
pub struct PendulumTask {
    /// Physical parameters.
    pub params: PendulumParams,
    /// Index of the class it was drawn from.
    pub class: usize,
    /// The `(s, a, r, s')` samples used in every policy-iteration step.
    pub samples: Vec<Transition>,
}

impl PendulumTask {
    /// Task `index` of a run: class and parameters from its [`Purpose::TaskDraw`] stream,
    /// `n` samples from its [`Purpose::Samples`] stream (so tasks and their sample prefixes
    /// do not depend on M or N).
    pub fn draw(classes: &PendulumClasses, seed: u64, index: u64, n: usize) -> Self {
        let (class, params) = classes.draw(&mut stream_rng(seed, index, Purpose::TaskDraw));
        let samples = collect_samples(&params, n, &mut stream_rng(seed, index, Purpose::Samples));
        PendulumTask {
            params,
            class,
            samples,
        }
    }

    /// The same task with only its first `n` samples (identical to drawing it with `n`).
    pub fn truncated(&self, n: usize) -> Self {
        PendulumTask {
            samples: self.samples[..n.min(self.samples.len())].to_vec(),
            ..self.clone()
        }
    }
}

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
    /// Checks every field; errors name it and the allowed range.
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
        if self.prior.dim() != FEATURE_DIM {
            return Err(Error::invalid(
                "prior",
                format!("dimension {} must be {FEATURE_DIM}", self.prior.dim()),
            ));
        }
        self.em.validate()?;
        self.mcmtl.validate()
    }
}

/// What the observer sees after each policy-iteration step.
#[derive(Debug, Clone, Copy)]
pub struct IterationReport<'a> {
    /// Step number, from 1.
    pub iteration: usize,
    /// Total steps.
    pub iterations: usize,
    /// The learner.
    pub learner: Learner,
    /// ŵ_m of every task after this step's evaluation.
    pub weights: &'a [DVector<f64>],
    /// MCMTL's assignment after this step (`None` for the other learners).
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
    /// Final ŵ_m of every task.
    pub weights: Vec<DVector<f64>>,
    /// The final greedy policies, one per task.
    pub policies: Vec<GreedyPolicy>,
    /// One summary per step.
    pub summaries: Vec<IterationSummary>,
    /// MCMTL's fit of the last step (`None` for the other learners).
    pub last_mcmtl: Option<McmtlFit>,
}

/// Policy iteration of one method over all tasks, one step at a time: the one loop that
/// `reproduce pendulum`, the dashboard and [`policy_iteration`] all step through.
///
/// Step 1 evaluates the random policy (`a'` from each task's [`Purpose::RandomNextActions`]
/// stream), step k ≥ 2 the greedy policy of step k − 1. MCMTL's sampler in step k uses the
/// stream `(seed, k, Purpose::Mcmtl)`, so a run is a pure function of tasks, settings and
/// seed, whoever drives it.
#[derive(Debug, Clone)]
pub struct PolicyIteration<'t> {
    tasks: &'t [PendulumTask],
    learner: Learner,
    seed: u64,
    policies: Vec<Policy>,
    completed: usize,
}

/// The outcome of one policy-iteration step.
#[derive(Debug, Clone)]
pub struct Step {
    /// The learner that evaluated.
    pub learner: Learner,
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
    /// MCMTL's fit (`None` for the other learners).
    pub mcmtl: Option<McmtlFit>,
}

impl<'t> PolicyIteration<'t> {
    /// Starts policy iteration of `learner` on `tasks` (at least one) from the random policy.
    pub fn new(tasks: &'t [PendulumTask], learner: impl Into<Learner>, seed: u64) -> Result<Self> {
        if tasks.is_empty() {
            return Err(Error::invalid("tasks", "need at least one task"));
        }
        Ok(PolicyIteration {
            tasks,
            learner: learner.into(),
            seed,
            policies: vec![Policy::Random; tasks.len()],
            completed: 0,
        })
    }

    /// The learner.
    pub fn learner(&self) -> Learner {
        self.learner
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

    /// Evaluates the current policies with `settings` (which may change between steps: the
    /// dashboard's τ) and moves to the greedy policies of the result.
    pub fn step(
        &mut self,
        settings: &PolicyIterationSettings,
        mcmtl_observer: &mut impl McmtlObserver,
    ) -> Result<Step> {
        settings.validate()?;
        let iteration = self.completed + 1;
        let moments = self
            .tasks
            .iter()
            .zip(&self.policies)
            .enumerate()
            .map(|(m, (task, policy))| task_moments(task, policy, self.seed, m, settings.gamma))
            .collect::<Result<Vec<LstdMoments>>>()?;
        let stats = moments
            .iter()
            .map(LstdMoments::stats)
            .collect::<Result<Vec<TaskStats>>>()?;
        let model = &settings.mcmtl.model;
        let (weights, classes, prior_scale, fit) = match self.learner {
            Learner::Lspi => {
                let weights = moments.iter().map(lstd_weights).collect::<Result<_>>()?;
                (weights, self.tasks.len(), None, None)
            }
            Learner::Bayesian(Method::Stl) => {
                let fits = stl_with(&stats, &settings.prior, model, &settings.em)?;
                let scale = fits.first().and_then(|f| f.prior_scale);
                let means = fits.into_iter().flat_map(ClassFit::means).collect();
                (means, self.tasks.len(), scale, None)
            }
            Learner::Bayesian(Method::Scmtl) => {
                let fit = scmtl_with(&stats, &settings.prior, model, &settings.em)?;
                let scale = fit.prior_scale;
                (fit.means(), 1, scale, None)
            }
            Learner::Bayesian(Method::Mcmtl) => {
                let mut rng = stream_rng(self.seed, iteration as u64, Purpose::Mcmtl);
                let fit = mcmtl(
                    &stats,
                    &settings.prior,
                    &settings.mcmtl,
                    &mut rng,
                    mcmtl_observer,
                )?;
                (fit.weights(), fit.classes.len(), fit.prior_scale, Some(fit))
            }
        };
        let greedy = weights
            .iter()
            .map(|w| GreedyPolicy::new(w).map(Policy::Greedy))
            .collect::<Result<Vec<_>>>()?;
        let evaluated = std::mem::replace(&mut self.policies, greedy);
        self.completed = iteration;
        Ok(Step {
            learner: self.learner,
            iteration,
            stats,
            evaluated,
            weights,
            classes,
            prior_scale,
            mcmtl: fit,
        })
    }

    /// Balanced steps of each task's current policy, averaged over tasks (docs/model.md
    /// §8); task m's episodes use its [`Purpose::Evaluation`] stream, so every method
    /// meets the same start states. The random policy before the first step scores 0.
    ///
    /// The greedy tasks run in lockstep ([`balanced_steps_batch`]); each task's score is the
    /// one [`crate::rl::balanced_steps`] gives it alone, and the scores are summed in task order.
    pub fn mean_balanced_steps(&self, evaluation: &EvaluationSettings) -> f64 {
        mean_over_tasks(&self.balanced_steps_per_task(evaluation))
    }

    /// The balanced steps of each task's current policy, in task order; their mean is
    /// [`PolicyIteration::mean_balanced_steps`].
    pub fn balanced_steps_per_task(&self, evaluation: &EvaluationSettings) -> Vec<f64> {
        self.balanced_steps_reusing(evaluation, &[])
    }

    /// [`PolicyIteration::balanced_steps_per_task`], taking task m's value from `known[m]`
    /// (a policy and its balanced steps on the same tasks and seed, e.g. another method's)
    /// when task m's policy is that policy bit for bit: the evaluation is a function of the
    /// task, its stream and the policy, so the value is the one evaluating would give. The
    /// other greedy tasks run in lockstep ([`balanced_steps_batch`]).
    pub fn balanced_steps_reusing(
        &self,
        evaluation: &EvaluationSettings,
        known: &[(Policy, f64)],
    ) -> Vec<f64> {
        // Per task: its known score, or the job that computes it (`None` for a random policy).
        let known_score = |m: usize, greedy: &GreedyPolicy| match known.get(m) {
            Some((Policy::Greedy(seen), value)) if seen.bits_eq(greedy) => Some(*value),
            _ => None,
        };
        let scores: Vec<Option<f64>> = self
            .policies
            .iter()
            .enumerate()
            .map(|(m, policy)| match policy {
                Policy::Greedy(greedy) => known_score(m, greedy),
                Policy::Random => Some(0.0),
            })
            .collect();
        let jobs = self
            .tasks
            .iter()
            .zip(&self.policies)
            .zip(&scores)
            .enumerate()
            .filter_map(|(m, ((task, policy), score))| match (policy, score) {
                (Policy::Greedy(greedy), None) => Some(EvaluationJob {
                    params: &task.params,
                    policy: greedy,
                    rng: stream_rng(self.seed, m as u64, Purpose::Evaluation),
                }),
                _ => None,
            });
        let mut evaluated = balanced_steps_batch(jobs, evaluation).into_iter();
        scores
            .into_iter()
            .map(|score| score.or_else(|| evaluated.next()).unwrap_or(0.0))
            .collect()
    }
}

/// The mean of per-task values, summed in task order (the order
/// [`PolicyIteration::mean_balanced_steps`] sums in, so a mean of a cached prefix is bit for
/// bit the mean policy iteration on that prefix would report).
pub fn mean_over_tasks(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

impl Step {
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
        let stl = match self.learner {
            Learner::Bayesian(Method::Stl) => None,
            _ => Some(
                stl_with(
                    &self.stats,
                    &settings.prior,
                    &settings.mcmtl.model,
                    &settings.em,
                )?
                .into_iter()
                .flat_map(ClassFit::means)
                .collect(),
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

/// Runs all `settings.iterations` steps of [`PolicyIteration`] with one learner.
///
/// With `references` (one per task), each step also reports the MSE against reference LSTD
/// weights under the same policy, for the method and for STL on the same statistics.
pub fn policy_iteration(
    tasks: &[PendulumTask],
    learner: impl Into<Learner>,
    settings: &PolicyIterationSettings,
    seed: u64,
    references: Option<&[MseReference]>,
    observer: &mut impl IterationObserver,
    mcmtl_observer: &mut impl McmtlObserver,
) -> Result<PolicyIterationResult> {
    let mut run = PolicyIteration::new(tasks, learner, seed)?;
    let mut summaries = Vec::with_capacity(settings.iterations);
    let mut last = None;
    for _ in 0..settings.iterations {
        let step = run.step(settings, mcmtl_observer)?;
        let mse = references.map(|r| step.mse(r, settings)).transpose()?;
        let report = IterationReport {
            iteration: step.iteration,
            iterations: settings.iterations,
            learner: run.learner(),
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
    let policies = run
        .policies()
        .iter()
        .filter_map(|p| match p {
            Policy::Greedy(g) => Some(*g),
            Policy::Random => None,
        })
        .collect();
    Ok(PolicyIterationResult {
        weights: last.weights,
        policies,
        summaries,
        last_mcmtl: last.mcmtl,
    })
}

/// The `lstd` statistics of task `m`'s samples under `policy`; a random policy draws its
/// next actions from the task's [`Purpose::RandomNextActions`] stream, so step 1 sees the
/// same statistics for every method.
pub fn task_stats(
    task: &PendulumTask,
    policy: &Policy,
    seed: u64,
    m: usize,
    gamma: f64,
) -> Result<TaskStats> {
    task_moments(task, policy, seed, m, gamma)?.stats()
}

/// The LSTD moments behind [`task_stats`], from the same next actions.
pub fn task_moments(
    task: &PendulumTask,
    policy: &Policy,
    seed: u64,
    m: usize,
    gamma: f64,
) -> Result<LstdMoments> {
    let mut rng = stream_rng(seed, m as u64, Purpose::RandomNextActions);
    let next = next_actions(&task.samples, policy, &mut rng);
    lstd_moments(&task.samples, &next, gamma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::NoObserver;
    use crate::rl::{EvaluationSettings, MseSettings, balanced_steps};

    /// The paper's Table 2 settings, written out here because rl sits below the
    /// experiment layer that owns the presets (`experiment::paper` pins the same numbers).
    fn table_2() -> PolicyIterationSettings {
        PolicyIterationSettings {
            iterations: 10,
            gamma: crate::rl::DISCOUNT,
            prior: Hyperprior::isotropic(FEATURE_DIM, 1.0, 30.0, 30.0, 1.1, 0.75).unwrap(),
            em: EmSettings::default(),
            mcmtl: McmtlSettings::pendulum(),
        }
    }

    fn nominal_task(n: usize, seed: u64) -> PendulumTask {
        let params = PendulumParams::NOMINAL;
        PendulumTask {
            params,
            class: 0,
            samples: collect_samples(&params, n, &mut stream_rng(seed, 0, Purpose::Samples)),
        }
    }

    /// docs/model.md §8 / LSPI: on the nominal task, policy iteration from 2000 random-episode
    /// samples finds a policy that balances for (close to) the full 3000 steps.
    #[test]
    fn stl_policy_iteration_balances_the_nominal_task() {
        let settings = table_2();
        let tasks = [nominal_task(2000, 11)];
        let result = policy_iteration(
            &tasks,
            Method::Stl,
            &settings,
            11,
            None,
            &mut NoIterationObserver,
            &mut NoObserver,
        )
        .unwrap();
        let steps = balanced_steps(
            &tasks[0].params,
            &result.policies[0],
            &EvaluationSettings::default(),
            &mut stream_rng(11, 0, Purpose::Evaluation),
        );
        assert!(steps > 2500.0, "balanced steps {steps}");
    }

    #[test]
    fn balanced_steps_are_reused_only_for_the_same_policy_bit_for_bit() {
        let tasks = [nominal_task(100, 5), nominal_task(100, 6)];
        let evaluation = EvaluationSettings {
            episodes: 2,
            max_steps: 50,
        };
        let mut run = PolicyIteration::new(&tasks, Method::Stl, 5).unwrap();
        let step = run.step(&small_settings(), &mut NoObserver).unwrap();
        let fresh = run.balanced_steps_per_task(&evaluation);
        let policies = run.policies().to_vec();
        // A marker value is taken for task 0, whose policy matches; task 1's known policy
        // differs in one weight's sign bit (−0.0 for 0.0 would do too), so it is evaluated.
        let mut weights = step.weights[1].clone();
        weights[0] = -weights[0];
        let changed = Policy::Greedy(GreedyPolicy::new(&weights).unwrap());
        let known = [(policies[0], -7.0), (changed, -7.0)];
        let reused = run.balanced_steps_reusing(&evaluation, &known);
        assert_eq!(reused, [-7.0, fresh[1]]);
        assert_eq!(run.balanced_steps_reusing(&evaluation, &[]), fresh);
    }

    fn small_settings() -> PolicyIterationSettings {
        let mut settings = table_2();
        settings.iterations = 3;
        settings.mcmtl.n_outer = 2;
        settings.mcmtl.gibbs_per_task = 2;
        settings
    }

    fn two_tasks() -> Vec<PendulumTask> {
        let classes = crate::env::default_classes();
        (0..3)
            .map(|m| PendulumTask::draw(&classes, 4, m, 150))
            .collect()
    }

    struct Recorder {
        seen: Vec<(usize, Option<MseReport>)>,
        stop_after: usize,
    }

    impl IterationObserver for Recorder {
        fn on_iteration(&mut self, report: &IterationReport<'_>) -> ControlFlow<()> {
            self.seen.push((report.iteration, report.mse));
            if report.iteration >= self.stop_after {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        }
    }

    #[test]
    fn same_seed_same_result_and_observer_sees_every_step() {
        let tasks = two_tasks();
        let settings = small_settings();
        let run = |seed| {
            let mut rec = Recorder {
                seen: Vec::new(),
                stop_after: usize::MAX,
            };
            let r = policy_iteration(
                &tasks,
                Method::Mcmtl,
                &settings,
                seed,
                None,
                &mut rec,
                &mut NoObserver,
            )
            .unwrap();
            (r.weights, rec.seen.len())
        };
        let (a, steps) = run(1);
        assert_eq!(steps, 3);
        assert_eq!(a, run(1).0);
        assert_ne!(a, run(2).0);
    }

    #[test]
    fn mse_is_reported_and_zero_improvement_for_stl_and_cancel_stops() {
        let tasks = two_tasks();
        let settings = small_settings();
        let mse = MseSettings {
            reference_samples: 2000,
            test_states: 50,
        };
        let refs: Vec<MseReference> = tasks
            .iter()
            .enumerate()
            .map(|(m, t)| MseReference::new(&t.params, &mse, 4, m as u64))
            .collect();
        let mut rec = Recorder {
            seen: Vec::new(),
            stop_after: 2,
        };
        let err = policy_iteration(
            &tasks,
            Method::Stl,
            &settings,
            4,
            Some(&refs),
            &mut rec,
            &mut NoObserver,
        )
        .unwrap_err();
        assert_eq!(err, Error::Cancelled);
        assert_eq!(rec.seen.len(), 2);
        for (_, report) in rec.seen {
            let report = report.unwrap();
            assert!(report.stl.is_finite() && report.stl > 0.0);
            assert_eq!(report.improvement, 0.0);
        }
        let reference = refs[0].reference_weights(&Policy::Random, 0.9).unwrap();
        assert_eq!(refs[0].mse(&reference, &reference), 0.0);
    }
}
