//! The dashboard's jobs. [`PendulumJob`]: M pendulum tasks from the SPEC §8 classes,
//! policy iteration in which every step evaluates STL, SCMTL and MCMTL side by side on the
//! same samples, with balanced steps and the MSE improvement over STL after every step.
//! [`RegressionJob`]: M tasks of the SPEC §7 benchmark fitted once by the three learners,
//! with the MSE against the true weights per true class.

use nalgebra::DVector;

use crate::benchmark::{self, ClassChoice, MseMetric, TaskGenerator, relative_improvement};
use crate::env::default_classes;
use crate::error::Result;
use crate::experiment::config::Scenario;
use crate::experiment::snapshot::{
    ClassMse, ClassRecord, Improvement, MethodScores, TaskParams, TaskRecord,
};
use crate::experiment::worker::{Job, Session, SessionObserver, Stop};
use crate::inference::{EmSettings, McmtlSettings, mcmtl, scmtl, stl};
use crate::model::{Hyperprior, TaskStats};
use crate::rl::{
    DISCOUNT, EvaluationSettings, GreedyPolicy, MseReference, MseSettings, PendulumTask, Policy,
    Purpose, balanced_steps, stream_rng, task_stats,
};

/// The job of a scenario; errors name `--scenario` and what is available.
pub fn job_for(scenario: Scenario) -> Result<Box<dyn Job>> {
    match scenario {
        Scenario::Pendulum => Ok(Box::new(PendulumJob::paper())),
        Scenario::Regression => Ok(Box::new(RegressionJob { test_points: 1000 })),
    }
}

/// Policy iteration on pendulum tasks with the three learners side by side.
#[derive(Debug, Clone)]
pub struct PendulumJob {
    /// Balanced-steps evaluation (paper: 30 episodes of at most 3000 steps).
    pub evaluation: EvaluationSettings,
    /// Reference sample and test set of the MSE (SPEC §8: 20 000 transitions).
    pub mse: MseSettings,
}

impl PendulumJob {
    /// The paper's evaluation and the SPEC §8 MSE reference.
    pub fn paper() -> Self {
        PendulumJob {
            evaluation: EvaluationSettings::default(),
            mse: MseSettings::default(),
        }
    }
}

/// The three learners, in chart order.
const STL: usize = 0;
const SCMTL: usize = 1;
const MCMTL: usize = 2;

impl Job for PendulumJob {
    fn run(&mut self, session: &mut Session) -> std::result::Result<(), Stop> {
        let seed = session.seed();
        let config = session.config().clone();
        let prior = config.hyperprior.validate()?;
        let classes = default_classes();
        // Task m's parameters and samples come from its own streams: the same tasks for
        // every N, and the first N samples are shared by every larger N (SPEC §9).
        let tasks: Vec<PendulumTask> = (0..config.tasks)
            .map(|m| PendulumTask::draw(&classes, seed, m as u64, config.samples_per_task))
            .collect();
        session.snapshot_mut().tasks = tasks
            .iter()
            .map(|t| TaskRecord {
                true_class: t.class,
                class: None,
                params: Some(TaskParams {
                    pole_mass: t.params.pole_mass,
                    pole_length: t.params.pole_length,
                    cart_mass: t.params.cart_mass,
                    noise: t.params.noise,
                }),
                weights: Vec::new(),
            })
            .collect();
        session.publish_now();
        let references: Vec<MseReference> = tasks
            .iter()
            .enumerate()
            .map(|(m, t)| MseReference::new(&t.params, &self.mse, seed, m as u64))
            .collect();
        let em = EmSettings::default();
        let mut policies: [Vec<Policy>; 3] =
            std::array::from_fn(|_| vec![Policy::Random; tasks.len()]);
        for k in 1..=config.policy_iterations {
            let progress = &mut session.snapshot_mut().progress;
            progress.policy_iteration = k;
            progress.mcmtl_iteration = 0;
            session.sweep_boundary()?;
            let stats = |method: usize| -> Result<Vec<TaskStats>> {
                tasks
                    .iter()
                    .zip(&policies[method])
                    .enumerate()
                    .map(|(m, (task, policy))| task_stats(task, policy, seed, m, DISCOUNT))
                    .collect()
            };
            let stl_stats = stats(STL)?;
            let stl_weights = stl_means(&stl_stats, &prior, &em)?;
            session.sweep_boundary()?;
            let scmtl_stats = stats(SCMTL)?;
            let scmtl_weights: Vec<DVector<f64>> = scmtl(&scmtl_stats, &prior, &em)?
                .tasks
                .into_iter()
                .map(|t| t.mean)
                .collect();
            session.sweep_boundary()?;
            let mcmtl_stats = stats(MCMTL)?;
            let settings = McmtlSettings {
                tau: session.config().tau,
                n_outer: config.n_outer,
                gibbs_per_task: config.gibbs_per_task,
                ..McmtlSettings::pendulum()
            };
            let mut rng = stream_rng(seed, k as u64, Purpose::Mcmtl);
            let mut observer = SessionObserver::new(session, k);
            let result = mcmtl(&mcmtl_stats, &prior, &settings, &mut rng, &mut observer);
            let fit = observer.finish(result)?;
            let mcmtl_weights = fit.weights();
            let snapshot = session.snapshot_mut();
            snapshot.set_assignment(&fit.assignment);
            for (record, w) in snapshot.tasks.iter_mut().zip(&mcmtl_weights) {
                record.weights = w.iter().copied().collect();
            }
            snapshot.classes = class_records(&fit);
            session.sweep_boundary()?;
            let improvement = Improvement {
                iteration: k,
                scmtl: mse_improvement(
                    &scmtl_weights,
                    &scmtl_stats,
                    &policies[SCMTL],
                    &references,
                    &prior,
                    &em,
                )?,
                mcmtl: mse_improvement(
                    &mcmtl_weights,
                    &mcmtl_stats,
                    &policies[MCMTL],
                    &references,
                    &prior,
                    &em,
                )?,
            };
            let weights = [stl_weights, scmtl_weights, mcmtl_weights];
            let mut scores = [0.0; 3];
            for (method, w) in weights.iter().enumerate() {
                let greedy = w
                    .iter()
                    .map(GreedyPolicy::new)
                    .collect::<Result<Vec<_>>>()?;
                scores[method] = self.mean_balanced_steps(&tasks, &greedy, seed);
                policies[method] = greedy.into_iter().map(Policy::Greedy).collect();
                session.sweep_boundary()?;
            }
            let snapshot = session.snapshot_mut();
            snapshot.balanced_steps.push(MethodScores {
                iteration: k,
                stl: scores[STL],
                scmtl: scores[SCMTL],
                mcmtl: scores[MCMTL],
            });
            snapshot.mse_improvement.push(improvement);
            session.publish_now();
        }
        Ok(())
    }
}

/// One fit of the regression benchmark (SPEC §7) by STL, SCMTL and MCMTL.
#[derive(Debug, Clone)]
pub struct RegressionJob {
    /// Number of test inputs `x ~ U[−1, 1]` of the MSE.
    pub test_points: usize,
}

impl Job for RegressionJob {
    fn run(&mut self, session: &mut Session) -> std::result::Result<(), Stop> {
        let seed = session.seed();
        let config = session.config().clone();
        let prior = config.hyperprior.validate()?;
        let classes = benchmark::TaskClasses::spec_default()?;
        let generator = TaskGenerator::new(&classes, seed, 0, 0, ClassChoice::Uniform)?;
        let tasks = generator.tasks(config.tasks, config.samples_per_task);
        let stats = benchmark::task_stats(&tasks)?;
        session.snapshot_mut().tasks = tasks
            .iter()
            .map(|t| TaskRecord {
                true_class: t.class,
                class: None,
                params: None,
                weights: Vec::new(),
            })
            .collect();
        session.snapshot_mut().progress.policy_iteration = 1;
        session.sweep_boundary()?;
        let em = EmSettings::default();
        let stl_weights = stl_means(&stats, &prior, &em)?;
        let scmtl_weights: Vec<DVector<f64>> = scmtl(&stats, &prior, &em)?
            .tasks
            .into_iter()
            .map(|t| t.mean)
            .collect();
        session.sweep_boundary()?;
        let settings = McmtlSettings {
            tau: session.config().tau,
            n_outer: config.n_outer,
            gibbs_per_task: config.gibbs_per_task,
            ..McmtlSettings::regression()
        };
        let mut rng = benchmark::StreamId {
            seed,
            run: 0,
            scope: 0,
            purpose: benchmark::Purpose::Gibbs,
            index: 0,
        }
        .rng();
        let mut observer = SessionObserver::new(session, 1);
        let result = mcmtl(&stats, &prior, &settings, &mut rng, &mut observer);
        let fit = observer.finish(result)?;
        let mcmtl_weights = fit.weights();
        let metric = MseMetric::new(&benchmark::test_inputs(seed, 0, self.test_points))?;
        let weights = [&stl_weights, &scmtl_weights, &mcmtl_weights];
        let mean_mse = |members: &[usize]| -> [f64; 3] {
            weights.map(|w| {
                let total: f64 = members
                    .iter()
                    .map(|&m| metric.mse(&tasks[m].weights, &w[m]))
                    .sum();
                total / members.len().max(1) as f64
            })
        };
        let snapshot = session.snapshot_mut();
        snapshot.set_assignment(&fit.assignment);
        for (record, w) in snapshot.tasks.iter_mut().zip(&mcmtl_weights) {
            record.weights = w.iter().copied().collect();
        }
        snapshot.classes = class_records(&fit);
        snapshot.class_mse = (0..classes.len())
            .map(|c| {
                let members: Vec<usize> =
                    (0..tasks.len()).filter(|&m| tasks[m].class == c).collect();
                let [stl, scmtl, mcmtl] = mean_mse(&members);
                ClassMse {
                    class: c,
                    tasks: members.len(),
                    stl,
                    scmtl,
                    mcmtl,
                }
            })
            .collect();
        let all: Vec<usize> = (0..tasks.len()).collect();
        let [stl, scmtl, mcmtl] = mean_mse(&all);
        snapshot.mse_improvement.push(Improvement {
            iteration: 1,
            scmtl: relative_improvement(stl, scmtl),
            mcmtl: relative_improvement(stl, mcmtl),
        });
        session.publish_now();
        Ok(())
    }
}

/// The snapshot records of MCMTL's classes.
fn class_records(fit: &crate::inference::McmtlFit) -> Vec<ClassRecord> {
    fit.classes
        .iter()
        .map(|c| ClassRecord {
            members: c.members.clone(),
            mu: c.fit.params.mean.iter().copied().collect(),
            sigma2: c.fit.params.noise_var,
        })
        .collect()
}

impl PendulumJob {
    /// Balanced steps of each task's greedy policy, averaged over tasks (SPEC §8); task m's
    /// episodes use its evaluation stream, so every method meets the same start states.
    fn mean_balanced_steps(
        &self,
        tasks: &[PendulumTask],
        policies: &[GreedyPolicy],
        seed: u64,
    ) -> f64 {
        let total: f64 = tasks
            .iter()
            .zip(policies)
            .enumerate()
            .map(|(m, (task, policy))| {
                let mut rng = stream_rng(seed, m as u64, Purpose::Evaluation);
                balanced_steps(&task.params, policy, &self.evaluation, &mut rng)
            })
            .sum();
        total / tasks.len() as f64
    }
}

/// STL's posterior means, one task at a time.
fn stl_means(
    stats: &[TaskStats],
    prior: &Hyperprior,
    em: &EmSettings,
) -> Result<Vec<DVector<f64>>> {
    Ok(stl(stats, prior, em)?
        .into_iter()
        .map(|mut fit| fit.tasks.swap_remove(0).mean)
        .collect())
}

/// Relative MSE improvement of `weights` over STL fitted to the same statistics.
///
/// # Formula
///
/// `(MSE_STL − MSE_method) / MSE_STL`, each MSE averaged over tasks, the MSE of a task
/// against the reference LSTD weights of the policy being evaluated (SPEC §7, §8).
fn mse_improvement(
    weights: &[DVector<f64>],
    stats: &[TaskStats],
    policies: &[Policy],
    references: &[MseReference],
    prior: &Hyperprior,
    em: &EmSettings,
) -> Result<f64> {
    let baseline = stl_means(stats, prior, em)?;
    let (mut method_mse, mut stl_mse) = (0.0, 0.0);
    for (m, reference) in references.iter().enumerate() {
        let w_ref = reference.reference_weights(&policies[m], DISCOUNT)?;
        method_mse += reference.mse(&weights[m], &w_ref);
        stl_mse += reference.mse(&baseline[m], &w_ref);
    }
    Ok((stl_mse - method_mse) / stl_mse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::config::RunConfig;
    use crate::experiment::snapshot::{RunState, Snapshot};
    use crate::experiment::worker::{Command, WorkerHandle};
    use std::time::Duration;

    fn small_job() -> PendulumJob {
        PendulumJob {
            evaluation: EvaluationSettings {
                episodes: 2,
                max_steps: 100,
            },
            mse: MseSettings {
                reference_samples: 300,
                test_states: 20,
            },
        }
    }

    fn run(seed: u64, commands: &[Command]) -> Snapshot {
        let (mut config, _) = RunConfig {
            tasks: Some(3),
            samples_per_task: Some(60),
            ..RunConfig::default()
        }
        .validate()
        .unwrap();
        config.policy_iterations = 2;
        config.n_outer = 1;
        config.gibbs_per_task = 2;
        let worker =
            WorkerHandle::spawn(Box::new(small_job()), config, seed, std::env::temp_dir()).unwrap();
        for command in commands {
            worker.send(command.clone());
        }
        loop {
            let snapshot = worker
                .snapshots()
                .recv_timeout(Duration::from_secs(20))
                .expect("the small job finishes");
            if matches!(snapshot.state, RunState::Done | RunState::Error) {
                let mut snapshot = *snapshot;
                snapshot.elapsed_seconds = 0.0;
                return snapshot;
            }
        }
    }

    #[test]
    fn pendulum_job_is_a_pure_function_of_its_seed() {
        let a = run(4, &[]);
        assert_eq!(a.state, RunState::Done, "{:?}", a.error);
        assert_eq!(a, run(4, &[]));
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
        assert_ne!(a.tasks, run(5, &[]).tasks);
    }

    #[test]
    fn tau_set_before_the_first_sweep_is_used_and_logged() {
        let a = run(4, &[Command::SetTau(7.0)]);
        assert_eq!(a.config.tau, 7.0);
        assert_eq!(a.events[0].command, Command::SetTau(7.0));
        assert_eq!(a.events[0].sweep, 0);
    }

    #[test]
    fn a_new_sample_count_reruns_the_same_tasks_and_keeps_history() {
        let (mut config, _) = RunConfig {
            tasks: Some(3),
            samples_per_task: Some(60),
            ..RunConfig::default()
        }
        .validate()
        .unwrap();
        config.policy_iterations = 1;
        config.n_outer = 1;
        config.gibbs_per_task = 1;
        let worker =
            WorkerHandle::spawn(Box::new(small_job()), config, 2, std::env::temp_dir()).unwrap();
        let wait_done = |n: usize| loop {
            let s = worker
                .snapshots()
                .recv_timeout(Duration::from_secs(20))
                .expect("the small job finishes");
            if s.state == RunState::Done && s.config.samples_per_task == n {
                return *s;
            }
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
        assert_eq!(second.events[0].command, Command::SetSamples(110));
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
            let job = job_for(Scenario::Regression).unwrap();
            let worker = WorkerHandle::spawn(job, config.clone(), 1, std::env::temp_dir()).unwrap();
            loop {
                let s = worker
                    .snapshots()
                    .recv_timeout(Duration::from_secs(20))
                    .expect("the regression job finishes");
                if matches!(s.state, RunState::Done | RunState::Error) {
                    let mut s = *s;
                    s.elapsed_seconds = 0.0;
                    return s;
                }
            }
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
