//! [`RegressionJob`]: M tasks of the benchmark of docs/model.md §7 fitted once by STL, SCMTL
//! and MCMTL, with the MSE against the true weights per true class.

use nalgebra::DVector;

use crate::benchmark::{
    self, ClassChoice, MseMetric, RegressionTask, TaskGenerator, relative_improvement,
};
use crate::dashboard::config::JobConfig;
use crate::dashboard::jobs::{SessionObserver, fit_record};
use crate::dashboard::snapshot::{ClassMse, Improvement, TaskRecord, Update};
use crate::dashboard::worker::{Job, Session, Stop};
use crate::inference::{Learner, McmtlFit, McmtlSettings, mcmtl};
use crate::model::{Hyperprior, TaskStats};

/// One fit of the regression benchmark (docs/model.md §7) by STL, SCMTL and MCMTL.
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
        let classes = benchmark::RegressionClasses::spec_default()?;
        let generator = TaskGenerator::new(&classes, seed, 0, 0, ClassChoice::Uniform)?;
        let tasks = generator.tasks(config.tasks, config.samples_per_task);
        let stats = benchmark::regression_stats(&tasks)?;
        session.emit(Update::Tasks(task_records(&tasks)));
        session.emit(Update::PolicyIteration(1));
        session.boundary()?;
        let em_settings = McmtlSettings {
            model: config.model,
            ..McmtlSettings::regression()
        };
        let learner = Learner::new(&prior, &em_settings);
        let stl_weights = learner.stl(&stats)?.weights();
        let scmtl_weights = learner.scmtl(&stats)?.weights();
        session.boundary()?;
        let fit = fit_mcmtl(session, &config, &prior, &stats, seed)?;
        let mcmtl_weights = fit.weights();
        let metric = MseMetric::new(&benchmark::test_inputs(seed, 0, self.test_points))?;
        session.emit(Update::Fit(fit_record(&fit, &mcmtl_weights)));
        let mse = Mse {
            tasks: &tasks,
            metric: &metric,
            weights: [&stl_weights, &scmtl_weights, &mcmtl_weights],
        };
        session.emit(mse.update(classes.len()));
        Ok(())
    }
}

/// The tasks as the dashboard first sees them: their true classes, nothing fitted yet.
fn task_records(tasks: &[RegressionTask]) -> Vec<TaskRecord> {
    tasks
        .iter()
        .map(|t| TaskRecord {
            true_class: t.class,
            class: None,
            params: None,
            weights: Vec::new(),
        })
        .collect()
}

/// Fits MCMTL to `stats` on the Gibbs stream of `seed`, reporting to `session` as it goes; τ is
/// the session's at the start of the fit.
fn fit_mcmtl(
    session: &mut Session,
    config: &JobConfig,
    prior: &Hyperprior,
    stats: &[TaskStats],
    seed: u64,
) -> std::result::Result<McmtlFit, Stop> {
    let settings = McmtlSettings {
        tau: session.config().tau,
        n_outer: config.n_outer,
        gibbs_per_task: config.gibbs_per_task,
        model: config.model,
        ..McmtlSettings::regression()
    };
    let mut rng = benchmark::StreamId {
        seed,
        run: 0,
        scope: 0,
        purpose: benchmark::StreamPurpose::Gibbs,
        index: 0,
    }
    .rng();
    let mut observer = SessionObserver::new(session, 1);
    let result = mcmtl(stats, prior, &settings, &mut rng, &mut observer);
    observer.finish(result)
}

/// The MSE of STL's, SCMTL's and MCMTL's weights against the true weights of the tasks.
struct Mse<'a> {
    tasks: &'a [RegressionTask],
    metric: &'a MseMetric,
    weights: [&'a Vec<DVector<f64>>; 3],
}

impl Mse<'_> {
    /// The mean MSE of STL, SCMTL and MCMTL over the tasks `members`.
    fn mean(&self, members: &[usize]) -> [f64; 3] {
        self.weights.map(|w| {
            let total: f64 = members
                .iter()
                .map(|&m| self.metric.mse(&self.tasks[m].weights, &w[m]))
                .sum();
            total / members.len().max(1) as f64
        })
    }

    /// The MSE per true class (of `n_classes`) and the improvements over STL on all tasks.
    fn update(&self, n_classes: usize) -> Update {
        let tasks = self.tasks;
        let class_mse = (0..n_classes)
            .map(|c| {
                let members: Vec<usize> =
                    (0..tasks.len()).filter(|&m| tasks[m].class == c).collect();
                let [stl, scmtl, mcmtl] = self.mean(&members);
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
        let [stl, scmtl, mcmtl] = self.mean(&all);
        Update::ClassMse {
            class_mse,
            improvement: Improvement {
                iteration: 1,
                scmtl: relative_improvement(stl, scmtl),
                mcmtl: relative_improvement(stl, mcmtl),
            },
        }
    }
}
