//! [`RegressionJob`]: M tasks of the benchmark of docs/model.md §7 fitted once by STL, SCMTL
//! and MCMTL, with the MSE against the true weights per true class.

use crate::benchmark::{self, ClassChoice, MseMetric, TaskGenerator, relative_improvement};
use crate::dashboard::jobs::{SessionObserver, fit_record};
use crate::dashboard::snapshot::{ClassMse, Improvement, TaskRecord, Update};
use crate::dashboard::worker::{Job, Session, Stop};
use crate::inference::{Learner, McmtlSettings, mcmtl};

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
        let records = tasks
            .iter()
            .map(|t| TaskRecord {
                true_class: t.class,
                class: None,
                params: None,
                weights: Vec::new(),
            })
            .collect();
        session.emit(Update::Tasks(records));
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
        session.emit(Update::Fit(fit_record(&fit, &mcmtl_weights)));
        let class_mse = (0..classes.len())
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
        session.emit(Update::ClassMse {
            class_mse,
            improvement: Improvement {
                iteration: 1,
                scmtl: relative_improvement(stl, scmtl),
                mcmtl: relative_improvement(stl, mcmtl),
            },
        });
        Ok(())
    }
}
