//! The dashboard's jobs: [`PendulumJob`] (policy iteration with the three learners side by
//! side, docs/model.md §8) and [`RegressionJob`] (the benchmark of docs/model.md §7 fitted
//! once), [`TransitionsJob`] (`learn`'s policy iteration on the tasks of a transitions CSV,
//! docs/learn.md), the [`SessionObserver`] their MCMTL runs report through, and what they
//! share.
//! Jobs compute and emit [`crate::dashboard::snapshot::Update`]s; they never write a
//! snapshot.

#[cfg(test)]
pub(crate) mod fake;
mod new_tasks;
mod observer;
mod pendulum;
mod regression;
mod transitions;

pub use new_tasks::NewTasks;
pub use observer::SessionObserver;
pub use pendulum::PendulumJob;
pub use regression::RegressionJob;
pub use transitions::TransitionsJob;

use crate::dashboard::config::Scenario;
use crate::dashboard::snapshot::{ClassRecord, FitRecord};
use crate::dashboard::worker::Job;
use crate::error::{Error, Result};
use crate::experiment::paper;
use crate::inference::Method;

/// The job of a built-in scenario, the pendulum's new tasks transferred to from
/// `transfer_from`'s classes; errors name `--scenario` and what is available (a
/// `transitions` run is built from its file, [`TransitionsJob::new`]).
pub fn job_for(scenario: Scenario, transfer_from: Method) -> Result<Box<dyn Job>> {
    match scenario {
        Scenario::Pendulum => Ok(Box::new(PendulumJob {
            new_tasks: NewTasks::new(transfer_from),
            ..PendulumJob::paper()
        })),
        Scenario::Regression => Ok(Box::new(RegressionJob {
            test_points: paper::TEST_POINTS,
        })),
        Scenario::Transitions => Err(Error::invalid(
            "scenario",
            "transitions runs on a file: give --transitions FILE",
        )),
    }
}

/// What the snapshot records of an MCMTL fit: its partition, co-clustering matrix and
/// classes, with the tasks' posterior mean weights.
pub(super) fn fit_record(
    fit: &crate::inference::McmtlFit,
    weights: &[nalgebra::DVector<f64>],
) -> FitRecord {
    let p = fit.kept.co_clustering();
    FitRecord {
        assignment: fit.assignment.clone(),
        co_clustering: p.row_iter().map(|r| r.iter().copied().collect()).collect(),
        weights: weights
            .iter()
            .map(|w| w.iter().copied().collect())
            .collect(),
        classes: fit
            .classes
            .iter()
            .map(|c| ClassRecord {
                members: c.members.clone(),
                mu: c.fit.params.mean.iter().copied().collect(),
                sigma2: c.fit.params.noise_var,
            })
            .collect(),
        pooling_strength: fit.pooling.as_ref().map(|p| p.strength),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dashboard::config::{JobConfig, RunConfig};
    use crate::dashboard::protocol::{Command, Pace};
    use crate::dashboard::snapshot::{LogKind, RunState, Snapshot};
    use crate::dashboard::worker::WorkerHandle;
    use crate::rl::{EvaluationSettings, MseSettings};
    use crate::testing::{finished, wait_for_snapshot};
    use std::time::Duration;

    /// Three pendulum tasks of 60 samples, one outer MCMTL iteration.
    pub(crate) fn tiny_config(policy_iterations: usize, gibbs_per_task: usize) -> JobConfig {
        let (mut config, _) = RunConfig {
            tasks: Some(3),
            samples_per_task: Some(60),
            ..RunConfig::default()
        }
        .validate()
        .unwrap();
        config.policy_iterations = policy_iterations;
        config.n_outer = 1;
        config.gibbs_per_task = gibbs_per_task;
        config
    }

    pub(crate) fn small_job() -> PendulumJob {
        PendulumJob {
            evaluation: EvaluationSettings {
                episodes: 2,
                max_steps: 100,
            },
            mse: MseSettings {
                reference_samples: 300,
                test_states: 20,
            },
            new_tasks: NewTasks::new(Method::Mcmtl),
        }
    }

    fn run(seed: u64, pace: Pace, commands: &[Command]) -> Snapshot {
        let config = tiny_config(2, 2);
        let worker = WorkerHandle::spawn_queued(
            Box::new(small_job()),
            config,
            seed,
            pace,
            std::env::temp_dir(),
            commands,
        )
        .unwrap();
        let mut snapshot = wait_for_snapshot(&worker, Duration::from_secs(20), finished);
        snapshot.elapsed_seconds = 0.0;
        snapshot
    }

    #[test]
    fn pendulum_job_is_a_pure_function_of_its_seed() {
        let a = run(4, Pace::Full, &[]);
        assert_eq!(a.state, RunState::Done, "{:?}", a.error);
        assert_eq!(
            a,
            run(4, Pace::PerSecond(2000), &[]),
            "the same at any pace"
        );
        assert_eq!(a.balanced_steps.len(), 2);
        assert_eq!(a.mse_improvement.len(), 2);
        // 2 policy iterations × 1 outer × gibbs_per_task 2 × M 3 sweeps.
        assert_eq!(a.gibbs_trace.len(), 12);
        assert!(
            a.tasks
                .iter()
                .all(|t| t.class.is_some() && t.weights.len() == 30)
        );
        assert!(
            a.balanced_steps
                .iter()
                .all(|b| (0.0..=100.0).contains(&b.mcmtl))
        );
        assert_ne!(a.tasks, run(5, Pace::Full, &[]).tasks);
        let logged: Vec<usize> = a
            .log
            .iter()
            .filter_map(|e| match &e.kind {
                LogKind::BalancedSteps(b) => Some(b.iteration),
                _ => None,
            })
            .collect();
        assert_eq!(logged, [1, 2], "each step's balanced steps are logged");
    }

    #[test]
    fn tau_set_before_the_first_sweep_is_used_and_logged() {
        let a = run(4, Pace::Full, &[Command::SetTau(7.0)]);
        assert_eq!(a.config.tau, 7.0);
        let log: Vec<_> = a
            .log
            .iter()
            .filter(|e| matches!(e.kind, LogKind::Command { .. }))
            .collect();
        assert_eq!(log.len(), 1);
        assert_eq!(log[0].sweep, 0);
        assert_eq!(a.commands().next().unwrap().0, Some(&Command::SetTau(7.0)));
    }

    #[test]
    fn a_new_sample_count_reruns_the_same_tasks_and_keeps_history() {
        let config = tiny_config(1, 1);
        let job = Box::new(small_job());
        let worker = WorkerHandle::spawn(job, config, 2, Pace::Full, std::env::temp_dir()).unwrap();
        let wait_done = |n: usize| {
            wait_for_snapshot(&worker, Duration::from_secs(20), |s| {
                s.state == RunState::Done && s.config.samples_per_task == n
            })
        };
        let first = wait_done(60);
        worker.send(Command::SetSamples(110));
        let second = wait_done(110);
        let params = |s: &Snapshot| {
            s.tasks
                .iter()
                .map(|t| (t.true_class, t.params))
                .collect::<Vec<_>>()
        };
        assert_eq!(params(&first), params(&second), "same tasks for every N");
        let ns: Vec<usize> = second.history.iter().map(|h| h.samples_per_task).collect();
        assert_eq!(ns, [60, 110]);
        assert_eq!(
            second.commands().last().unwrap().0,
            Some(&Command::SetSamples(110))
        );
    }

    #[test]
    fn regression_job_reports_mse_per_true_class() {
        let (mut config, _) = RunConfig {
            scenario: Some(Scenario::Regression),
            tasks: Some(8),
            samples_per_task: Some(20),
            ..RunConfig::default()
        }
        .validate()
        .unwrap();
        assert_eq!((config.tau, config.policy_iterations), (3.0, 1));
        config.n_outer = 2;
        config.gibbs_per_task = 5;
        let run = || {
            let job = job_for(Scenario::Regression, Method::Mcmtl).unwrap();
            let worker =
                WorkerHandle::spawn(job, config.clone(), 1, Pace::Full, std::env::temp_dir())
                    .unwrap();
            let mut s = wait_for_snapshot(&worker, Duration::from_secs(20), finished);
            s.elapsed_seconds = 0.0;
            s
        };
        let a = run();
        assert_eq!(a.state, RunState::Done, "{:?}", a.error);
        assert_eq!(a, run(), "a pure function of the seed");
        let counted: usize = a.class_mse.iter().map(|c| c.tasks).sum();
        assert_eq!(counted, 8);
        assert!(a.class_mse.iter().all(|c| c.stl >= 0.0 && c.mcmtl >= 0.0));
        assert_eq!(a.gibbs_trace.len(), 2 * 5 * 8);
        assert_eq!(a.mse_improvement.len(), 1);
        assert!(a.tasks.iter().all(|t| t.params.is_none()));
    }
}
