//! [`PendulumJob`]: M pendulum tasks from the classes of docs/model.md §8, policy iteration
//! in which every step evaluates STL, SCMTL, MCMTL and plain LSTD-Q (`lspi`) side by side on
//! the same samples, with balanced steps and the MSE improvement over STL after every step;
//! new tasks asked for meanwhile are learnt between the steps ([`NewTasks`]).

use crate::dashboard::config::JobConfig;
use crate::dashboard::jobs::{NewTasks, SessionObserver, fit_record};
use crate::dashboard::snapshot::{Improvement, MethodScores, TaskParams, TaskRecord, Update};
use crate::dashboard::worker::{Interlude, Job, Session, Stop};
use crate::env::default_classes;
use crate::error::Error;
use crate::experiment::paper;
use crate::inference::{EmSettings, McmtlSettings, Method, NoObserver};
use crate::rl::{
    Estimator, EvaluationSettings, MseReference, MseSettings, PendulumTask, PolicyIteration,
    PolicyIterationSettings,
};

/// Policy iteration on pendulum tasks with the four learners side by side.
#[derive(Debug, Clone)]
pub struct PendulumJob {
    /// Balanced-steps evaluation (paper: 30 episodes of at most 3000 steps).
    pub evaluation: EvaluationSettings,
    /// Reference sample and test set of the MSE (docs/model.md §8: 20 000 transitions).
    pub mse: MseSettings,
    /// The new tasks asked for (`n` in the dashboard), learnt with the run's settings.
    pub new_tasks: NewTasks,
}

impl PendulumJob {
    /// The paper's evaluation and the docs/model.md §8 MSE reference; new tasks get
    /// MCMTL's classes, the dashboard's.
    pub fn paper() -> Self {
        PendulumJob {
            evaluation: EvaluationSettings::default(),
            mse: MseSettings::default(),
            new_tasks: NewTasks::new(Method::Mcmtl),
        }
    }
}

/// What the snapshot records of a task before the first sweep.
fn task_record(task: &PendulumTask) -> TaskRecord {
    TaskRecord {
        true_class: task.class,
        class: None,
        params: Some(TaskParams::from(&task.params)),
        weights: Vec::new(),
    }
}

/// The policy-iteration settings of a run of `config` (τ as it starts).
fn settings(config: &JobConfig) -> crate::Result<PolicyIterationSettings> {
    Ok(PolicyIterationSettings {
        iterations: config.policy_iterations,
        prior: config.hyperprior.validate()?,
        em: EmSettings::default(),
        mcmtl: McmtlSettings {
            tau: config.tau,
            n_outer: config.n_outer,
            gibbs_per_task: config.gibbs_per_task,
            model: config.model,
            ..McmtlSettings::pendulum()
        },
        ..paper::pendulum_policy_iteration()?
    })
}

impl Job for PendulumJob {
    fn run(&mut self, session: &mut Session) -> std::result::Result<(), Stop> {
        let seed = session.seed();
        let config = session.config().clone();
        let classes = default_classes();
        // Task m's parameters and samples come from its own streams: the same tasks for
        // every N, and the first N samples are shared by every larger N (docs/model.md §9).
        let tasks: Vec<PendulumTask> = (0..config.tasks)
            .map(|m| PendulumTask::draw(&classes, seed, m as u64, config.samples_per_task))
            .collect();
        session.emit(Update::Tasks(tasks.iter().map(task_record).collect()));
        let references: Vec<MseReference> = tasks
            .iter()
            .enumerate()
            .map(|(m, t)| MseReference::new(&t.params, &self.mse, seed, m as u64))
            .collect();
        let base = settings(&config)?;
        let truth = tasks.iter().map(|t| t.class).collect();
        self.new_tasks
            .start(seed, classes.clone(), base.clone(), self.evaluation, truth);
        // Each learner draws from streams of its own (docs/model.md §9): lspi beside the
        // three Bayesian learners leaves their numbers as they were.
        let [stl, scmtl, mcmtl, lspi] =
            Estimator::ALL.map(|estimator| PolicyIteration::new(&tasks, estimator, seed));
        let mut runs = [stl?, scmtl?, mcmtl?, lspi?];
        for k in 1..=config.policy_iterations {
            session.emit(Update::PolicyIteration(k));
            session.boundary_with(&mut self.new_tasks)?;
            let mut settings = base.clone();
            settings.mcmtl.tau = session.config().tau;
            let [stl, scmtl, mcmtl, lspi] = &mut runs;
            stl.step(&settings, &mut NoObserver)?;
            session.boundary_with(&mut self.new_tasks)?;
            let scmtl_step = scmtl.step(&settings, &mut NoObserver)?;
            session.boundary_with(&mut self.new_tasks)?;
            settings.mcmtl.tau = session.config().tau;
            let mut observer = SessionObserver::serving(session, k, &mut self.new_tasks);
            let result = mcmtl.step(&settings, &mut observer);
            let mcmtl_step = observer.finish(result)?;
            let fit = mcmtl_step
                .mcmtl
                .as_ref()
                .ok_or_else(|| Error::Internal("an MCMTL step returned no fit".into()))?;
            session.emit(Update::Fit(fit_record(fit, &mcmtl_step.weights)));
            session.boundary_with(&mut self.new_tasks)?;
            lspi.step(&settings, &mut NoObserver)?;
            session.boundary_with(&mut self.new_tasks)?;
            let improvement = Improvement {
                iteration: k,
                scmtl: scmtl_step.mse(&references, &settings)?.improvement,
                mcmtl: mcmtl_step.mse(&references, &settings)?.improvement,
            };
            let mut scores = [0.0; 4];
            for (score, run) in scores.iter_mut().zip(&runs) {
                *score = run.mean_balanced_steps(&self.evaluation);
                session.boundary_with(&mut self.new_tasks)?;
            }
            let scores = MethodScores {
                iteration: k,
                stl: scores[Method::Stl.index()],
                scmtl: scores[Method::Scmtl.index()],
                mcmtl: scores[Method::Mcmtl.index()],
                lspi: Some(scores[Estimator::Lspi.index()]),
            };
            session.emit(Update::Scores {
                scores,
                improvement,
            });
            self.new_tasks
                .train_step(session, k, [scmtl_step, mcmtl_step]);
        }
        Ok(())
    }

    fn interlude(&mut self) -> Option<&mut dyn Interlude> {
        Some(&mut self.new_tasks)
    }
}
