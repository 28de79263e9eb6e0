//! [`TransitionsJob`]: `bmtl-tui learn`'s run in the dashboard — the tasks of a transitions
//! CSV, validated as `learn` validates them ([`LearnConfig::validate`]) and stepped through
//! the same [`MethodRun`] for STL, SCMTL and MCMTL, with the policy change of every step in
//! place of the pendulum's balanced steps (there is no simulator to score a policy in, nor
//! a true Q-function to measure an MSE against).
//!
//! N (`]` / `[`) takes the first N transitions of each task (all of a task with fewer): the
//! run is then `learn` on a file of those rows with the same flags, A fixed to the whole
//! file's.

use crate::dashboard::config::{FileTask, JobConfig, Scenario, TransitionsSource};
use crate::dashboard::jobs::{SessionObserver, fit_record};
use crate::dashboard::snapshot::{PolicyChange, TaskRecord, Update};
use crate::dashboard::worker::{Job, Session, Stop};
use crate::error::{Error, Result};
use crate::experiment::learn::csv::TransitionsFile;
use crate::experiment::learn::{FeatureChoice, LearnConfig, LearnProblem, MethodRun};
use crate::inference::{Method, NoObserver};
use crate::model::HyperpriorConfig;

/// `learn` on the tasks of a transitions file, step by step.
#[derive(Debug, Clone)]
pub struct TransitionsJob {
    file: TransitionsFile,
    config: LearnConfig,
    origin: String,
}

impl TransitionsJob {
    /// The job of `learn`'s settings on `file` (read from `path`; `features` names the
    /// `--features` choice), and its first run's settings: `config`'s τ, model and steps,
    /// N the largest task's transitions (every transition of every task). Errors are
    /// `learn`'s, from [`LearnConfig::validate`] on the whole file.
    pub fn new(
        file: TransitionsFile,
        config: LearnConfig,
        path: &str,
        features: &str,
    ) -> Result<(Self, JobConfig)> {
        let origin = format!("--transitions {path}");
        let problem = config.validate(&file, &origin)?;
        let described = match &config.features {
            FeatureChoice::Grid { points } => format!("rbf grid {points}"),
            FeatureChoice::Explicit(c) => format!("{features} ({} centres)", c.centres.len()),
        };
        let source = TransitionsSource {
            file: path.to_string(),
            features: described,
            actions: problem.features.actions(),
            state_dim: problem.features.state_dim(),
            dim: problem.features.dim(),
            gamma: problem.settings.gamma,
            class_labels: first_appearance(file.classes.as_deref()),
            tasks: file
                .names
                .iter()
                .zip(&file.tasks)
                .map(|(name, t)| FileTask {
                    name: name.clone(),
                    transitions: t.len(),
                })
                .collect(),
        };
        let mcmtl = &problem.settings.mcmtl;
        let job_config = JobConfig {
            scenario: Scenario::Transitions,
            tasks: file.tasks.len(),
            samples_per_task: source.largest_task(),
            tau: mcmtl.tau,
            policy_iterations: problem.settings.iterations,
            n_outer: mcmtl.n_outer,
            gibbs_per_task: mcmtl.gibbs_per_task,
            hyperprior: HyperpriorConfig::from(&problem.settings.prior),
            model: mcmtl.model,
            source: Some(Box::new(source)),
        };
        // A stays the whole file's whatever prefix a run takes.
        let config = LearnConfig {
            actions: Some(problem.features.actions()),
            ..config
        };
        Ok((
            TransitionsJob {
                file,
                config,
                origin,
            },
            job_config,
        ))
    }

    /// The problem of a run: the first `n` transitions of each task, `learn`'s settings
    /// with the run's seed, τ and model.
    pub fn problem(&self, n: usize, seed: u64, config: &JobConfig) -> Result<LearnProblem> {
        let prefix = TransitionsFile {
            names: self.file.names.clone(),
            tasks: self.file.tasks.iter().map(|t| t.truncated(n)).collect(),
            classes: self.file.classes.clone(),
            first_lines: self.file.first_lines.clone(),
            max_action: self.file.max_action,
        };
        let mut learn = self.config.clone();
        learn.seed = seed;
        learn.mcmtl.tau = config.tau;
        learn.mcmtl.model = config.model;
        learn.iterations = config.policy_iterations;
        learn.validate(&prefix, &self.origin)
    }
}

/// The distinct labels in order of first appearance (true class c is the c-th), as
/// [`LearnProblem::true_classes`] numbers them.
fn first_appearance(labels: Option<&[String]>) -> Option<Vec<String>> {
    labels.map(|labels| {
        let mut seen: Vec<String> = Vec::new();
        for l in labels {
            if !seen.contains(l) {
                seen.push(l.clone());
            }
        }
        seen
    })
}

impl Job for TransitionsJob {
    fn run(&mut self, session: &mut Session) -> std::result::Result<(), Stop> {
        let config = session.config().clone();
        let problem = self.problem(config.samples_per_task, session.seed(), &config)?;
        let truth = problem.true_classes();
        let records = (0..problem.tasks.len())
            .map(|m| TaskRecord {
                true_class: truth.as_ref().map_or(0, |t| t[m]),
                class: None,
                params: None,
                weights: Vec::new(),
            })
            .collect();
        session.emit(Update::Tasks(records));
        let mut runs = problem
            .methods
            .iter()
            .map(|&method| MethodRun::new(&problem, method))
            .collect::<Result<Vec<_>>>()?;
        for k in 1..=config.policy_iterations {
            session.emit(Update::PolicyIteration(k));
            session.boundary()?;
            let mut changes = [0.0; 3];
            let mut changed = false;
            for run in &mut runs {
                let mut settings = problem.settings.clone();
                settings.mcmtl.tau = session.config().tau;
                let record = if run.method() == Method::Mcmtl {
                    let mut observer = SessionObserver::new(session, k);
                    let result = run.step_with(&settings, &mut observer);
                    let record = observer.finish(result)?;
                    let fit = run
                        .mcmtl_fit()
                        .ok_or_else(|| Error::Internal("an MCMTL step returned no fit".into()))?;
                    session.emit(Update::Fit(fit_record(fit, run.weights())));
                    record
                } else {
                    run.step_with(&settings, &mut NoObserver)?
                };
                if let Some(change) = record.policy_change {
                    changes[record.method.index()] = change;
                    changed = true;
                }
                session.boundary()?;
            }
            if changed {
                let [stl, scmtl, mcmtl] = changes;
                session.emit(Update::PolicyChange(PolicyChange {
                    iteration: k,
                    stl,
                    scmtl,
                    mcmtl,
                }));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
