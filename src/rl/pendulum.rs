//! The built-in pendulum as a source of learning tasks (docs/model.md §8): a task's
//! parameters, true class and samples under the Lagoudakis–Parr features, and the
//! balanced-steps score of policy iteration's current policies, which needs the simulator.
//!
//! Learning itself is the generic [`PolicyIteration`]; only the evaluation here is the
//! pendulum's own (its fixed-size [`GreedyPolicy`] and the lockstep simulator).

use crate::env::{PendulumClasses, PendulumParams};
use crate::error::{Error, Result};
use crate::rl::evaluate::{EvaluationJob, EvaluationSettings, balanced_steps_batch};
use crate::rl::iteration::PolicyIteration;
use crate::rl::policy::{GreedyPolicy, Policy};
use crate::rl::samples::{Transition, collect_samples};
use crate::rl::streams::{Purpose, stream_rng};
use crate::rl::transitions::{FeaturedSamples, LearningTask};

/// One pendulum task: its parameters, true class and fixed training samples.
#[derive(Debug, Clone)]
pub struct PendulumTask {
    /// Physical parameters.
    pub params: PendulumParams,
    /// Index of the class it was drawn from.
    pub class: usize,
    /// The `(s, a, r, s')` samples used in every policy-iteration step.
    pub samples: Vec<Transition>,
    featured: FeaturedSamples,
}

impl PendulumTask {
    /// A task with the given parameters, class and samples.
    pub fn new(params: PendulumParams, class: usize, samples: Vec<Transition>) -> Self {
        let featured = FeaturedSamples::pendulum(&samples);
        PendulumTask {
            params,
            class,
            samples,
            featured,
        }
    }

    /// Task `index` of a run: class and parameters from its [`Purpose::TaskDraw`] stream,
    /// `n` samples from its [`Purpose::Samples`] stream (so tasks and their sample prefixes
    /// do not depend on M or N).
    pub fn draw(classes: &PendulumClasses, seed: u64, index: u64, n: usize) -> Self {
        let (class, params) = classes.draw(&mut stream_rng(seed, index, Purpose::TaskDraw));
        Self::with_samples(params, class, seed, index, n)
    }

    /// [`PendulumTask::draw`] from class `class` of `classes` (an index below their
    /// number; field `class` otherwise): its parameters from the same stream.
    pub fn draw_in_class(
        classes: &PendulumClasses,
        class: usize,
        seed: u64,
        index: u64,
        n: usize,
    ) -> Result<Self> {
        let Some(chosen) = classes.classes.get(class) else {
            return Err(Error::invalid(
                "class",
                format!(
                    "{} is not a class: there are {}",
                    class + 1,
                    classes.classes.len()
                ),
            ));
        };
        let params = chosen.draw(&mut stream_rng(seed, index, Purpose::TaskDraw));
        Ok(Self::with_samples(params, class, seed, index, n))
    }

    /// The task of `params` and `class` with `n` samples from its [`Purpose::Samples`]
    /// stream.
    fn with_samples(params: PendulumParams, class: usize, seed: u64, index: u64, n: usize) -> Self {
        let samples = collect_samples(&params, n, &mut stream_rng(seed, index, Purpose::Samples));
        PendulumTask::new(params, class, samples)
    }

    /// The same task with only its first `n` samples (identical to drawing it with `n`).
    pub fn truncated(&self, n: usize) -> Self {
        PendulumTask {
            samples: self.samples[..n.min(self.samples.len())].to_vec(),
            featured: self.featured.truncated(n),
            ..self.clone()
        }
    }
}

impl LearningTask for PendulumTask {
    fn featured(&self) -> &FeaturedSamples {
        &self.featured
    }
}

/// The mean of per-task values, summed in task order (the order
/// [`PolicyIteration::mean_balanced_steps`] sums in, so a mean of a cached prefix is bit for
/// bit the mean policy iteration on that prefix would report).
pub fn mean_over_tasks(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

impl PolicyIteration<'_, PendulumTask> {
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
        // Per task: its known score, or `None` with its policy queued for evaluation. A
        // random policy scores 0; so would weights that are no pendulum policy, which
        // policy iteration on pendulum tasks (d = 30, finite weights) never returns.
        let mut to_evaluate: Vec<(usize, GreedyPolicy)> = Vec::new();
        let mut score_of = |m: usize, policy: &Policy| match policy {
            Policy::Random => Some(0.0),
            Policy::Greedy(_) if known.get(m).is_some_and(|(seen, _)| seen.bits_eq(policy)) => {
                known.get(m).map(|(_, value)| *value)
            }
            Policy::Greedy(weights) => match GreedyPolicy::new(weights) {
                Ok(greedy) => {
                    to_evaluate.push((m, greedy));
                    None
                }
                Err(_) => Some(0.0),
            },
        };
        let scores: Vec<Option<f64>> = self
            .policies()
            .iter()
            .enumerate()
            .map(|(m, policy)| score_of(m, policy))
            .collect();
        let jobs = to_evaluate.iter().map(|(m, policy)| EvaluationJob {
            params: &self.tasks()[*m].params,
            policy,
            rng: stream_rng(self.seed(), *m as u64, Purpose::Evaluation),
        });
        let mut evaluated = balanced_steps_batch(jobs, evaluation).into_iter();
        scores
            .into_iter()
            .map(|score| score.or_else(|| evaluated.next()).unwrap_or(0.0))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::{Method, NoObserver};
    use crate::rl::iteration::tests::{small_settings, table_2};
    use crate::rl::{NoIterationObserver, balanced_steps, policy_iteration};

    fn nominal_task(n: usize, seed: u64) -> PendulumTask {
        let params = PendulumParams::NOMINAL;
        let samples = collect_samples(&params, n, &mut stream_rng(seed, 0, Purpose::Samples));
        PendulumTask::new(params, 0, samples)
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
            &GreedyPolicy::new(&result.weights[0]).unwrap(),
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
        let known = [(policies[0].clone(), -7.0), (Policy::Greedy(weights), -7.0)];
        let reused = run.balanced_steps_reusing(&evaluation, &known);
        assert_eq!(reused, [-7.0, fresh[1]]);
        assert_eq!(run.balanced_steps_reusing(&evaluation, &[]), fresh);
        let tasks_alone = [tasks[1].clone()];
        let alone = PolicyIteration::new(&tasks_alone, Method::Stl, 5).unwrap();
        assert_eq!(alone.balanced_steps_per_task(&evaluation), [0.0]);
    }

    #[test]
    fn a_truncated_task_equals_the_task_drawn_with_fewer_samples() {
        let classes = crate::env::default_classes();
        let long = PendulumTask::draw(&classes, 3, 1, 120);
        let short = PendulumTask::draw(&classes, 3, 1, 40);
        let cut = long.truncated(40);
        assert_eq!(cut.samples, short.samples);
        assert_eq!(cut.featured(), short.featured());
    }
}
