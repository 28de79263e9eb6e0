//! `bmtl-tui learn --new` (docs/learn.md, docs/model.md §10.14): new tasks from a second
//! transitions CSV learn their policies alone (STL, `lspi`) or under the prior transferred
//! from the training tasks' final classes (SCMTL-transfer, MCMTL-transfer), each through the
//! one policy-iteration loop, with the class probabilities of every new task and the policy
//! change of every step.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::fit_transfer::NewClassOutput;
use crate::experiment::learn::csv::TransitionsFile;
use crate::experiment::learn::run::{all_greedy_actions, changed_fraction};
use crate::experiment::learn::{LearnProblem, LearnResult, MIN_TASK_TRANSITIONS};
use crate::inference::{McmtlClass, Method, NoObserver, TransferFit};
use crate::rl::{
    Estimator, FeaturedSamples, PolicyIteration, PolicyIterationSettings, Purpose, stream_rng,
    transfer_of,
};

/// The new tasks of `learn --new`, featured by the training tasks' feature map.
#[derive(Debug, Clone)]
pub struct NewTasks {
    /// Task names, in order of first appearance in the file.
    pub names: Vec<String>,
    /// The `class` labels, if the file has them.
    pub class_labels: Option<Vec<String>>,
    /// The tasks' samples with their feature blocks.
    pub tasks: Vec<FeaturedSamples>,
    /// The seed of the new tasks' streams (docs/model.md §10.14).
    pub seed: u64,
}

/// How a new task learns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NewLearner {
    /// The paper's single-task learner, the new task alone.
    Stl,
    /// Plain LSTD-Q, the new task alone (docs/model.md §11).
    Lspi,
    /// Under SCMTL's transferred class.
    ScmtlTransfer,
    /// Under MCMTL's transferred mixture.
    McmtlTransfer,
}

impl std::fmt::Display for NewLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            NewLearner::Stl => "stl",
            NewLearner::Lspi => "lspi",
            NewLearner::ScmtlTransfer => "scmtl-transfer",
            NewLearner::McmtlTransfer => "mcmtl-transfer",
        })
    }
}

/// One new task under one learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewTaskRecord {
    /// The task's name in the new tasks' file.
    pub name: String,
    /// ŵ of its final policy, length d.
    pub weights: Vec<f64>,
    /// The training classes it may join with their probabilities at the last step, a new
    /// class (empty members) last; transferred learners only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub classes: Option<Vec<NewClassOutput>>,
}

/// One learner on every new task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewLearnerRecord {
    /// The learner.
    pub learner: NewLearner,
    /// Per new task, in file order.
    pub tasks: Vec<NewTaskRecord>,
    /// Per policy-iteration step, the fraction of the new tasks' sample states whose greedy
    /// action changed; `null` at step 1 (it evaluated the random policy).
    pub policy_change: Vec<Option<f64>>,
}

/// The new tasks' part of `policies.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NewTasksRecord {
    /// The new tasks' names, in file order.
    pub tasks: Vec<String>,
    /// Their `class` column's labels, if given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_classes: Option<Vec<String>>,
    /// The seed of their streams.
    pub seed: u64,
    /// One per learner: stl, lspi, then the transfers of the methods run.
    pub learners: Vec<NewLearnerRecord>,
}

impl LearnProblem {
    /// The new tasks of `file` (read from `origin`) under this problem's feature map: the
    /// same state width k and actions below A; errors name `origin` and the field.
    pub fn new_tasks(&self, file: &TransitionsFile, origin: &str) -> Result<NewTasks> {
        let k = self.features.state_dim();
        let actions = self.features.actions();
        for (m, task) in file.tasks.iter().enumerate() {
            let (name, line) = (&file.names[m], file.first_lines[m]);
            if task.state_dim() != k {
                return Err(Error::invalid(
                    origin,
                    format!(
                        "state width: task '{name}' (line {line}) has k = {} state columns, the training transitions k = {k}",
                        task.state_dim()
                    ),
                ));
            }
            if task.len() < MIN_TASK_TRANSITIONS {
                return Err(Error::invalid(
                    origin,
                    format!(
                        "task '{name}' (line {line}) has {} transition; every task needs ≥ {MIN_TASK_TRANSITIONS}",
                        task.len()
                    ),
                ));
            }
        }
        if file.max_action >= actions {
            return Err(Error::invalid(
                origin,
                format!(
                    "action: {} is not below the training tasks' A = {actions} (actions are 0 … A − 1)",
                    file.max_action
                ),
            ));
        }
        let tasks = file
            .tasks
            .iter()
            .map(|t| FeaturedSamples::new(t, &self.features))
            .collect::<Result<Vec<_>>>()?;
        Ok(NewTasks {
            names: file.names.clone(),
            class_labels: file.classes.clone(),
            tasks,
            seed: stream_rng(self.seed, 0, Purpose::NewTasks).random(),
        })
    }
}

/// Policy iteration on the new tasks with STL, `lspi`, and the transfer of each of SCMTL and
/// MCMTL that `result` holds, for the problem's steps.
pub fn learn_new_tasks(
    problem: &LearnProblem,
    new: &NewTasks,
    result: &LearnResult,
) -> Result<NewTasksRecord> {
    let settings = &problem.settings;
    let mut records = Vec::new();
    let alone = [
        (NewLearner::Stl, Estimator::Bayesian(Method::Stl)),
        (NewLearner::Lspi, Estimator::Lspi),
    ];
    for (learner, estimator) in alone {
        let mut run = PolicyIteration::new(&new.tasks, estimator, new.seed)?;
        records.push(steps(learner, &mut run, new, settings)?.0);
    }
    for trained in &result.methods {
        let learner = match trained.method {
            Method::Stl => continue,
            Method::Scmtl => NewLearner::ScmtlTransfer,
            Method::Mcmtl => NewLearner::McmtlTransfer,
        };
        let transfer = transfer_of(
            trained.method,
            &trained.stats,
            trained.mcmtl.as_ref(),
            settings,
        )?;
        let mut run = PolicyIteration::transferred(&new.tasks, &transfer, new.seed)?;
        let (mut record, fits) = steps(learner, &mut run, new, settings)?;
        let fit_classes = trained.mcmtl.as_ref().map(|f| f.classes.as_slice());
        for (task, fit) in record.tasks.iter_mut().zip(fits) {
            task.classes = Some(class_outputs(fit, fit_classes));
        }
        records.push(record);
    }
    Ok(NewTasksRecord {
        tasks: new.names.clone(),
        true_classes: new.class_labels.clone(),
        seed: new.seed,
        learners: records,
    })
}

/// Steps `run` for the settings' steps; the record of the final weights and each step's
/// policy change, and the last step's transferred fits (empty unless transferred).
fn steps(
    learner: NewLearner,
    run: &mut PolicyIteration<'_, FeaturedSamples>,
    new: &NewTasks,
    settings: &PolicyIterationSettings,
) -> Result<(NewLearnerRecord, Vec<TransferFit>)> {
    let mut greedy: Option<Vec<Vec<usize>>> = None;
    let mut policy_change = Vec::with_capacity(settings.iterations);
    let mut last = None;
    for _ in 0..settings.iterations {
        let step = run.step(settings, &mut NoObserver)?;
        let now = all_greedy_actions(&new.tasks, &step.weights);
        policy_change.push(greedy.as_ref().map(|before| changed_fraction(before, &now)));
        greedy = Some(now);
        last = Some(step);
    }
    let last = last.ok_or_else(|| Error::invalid("iterations", "must be ≥ 1"))?;
    let tasks = new
        .names
        .iter()
        .zip(&last.weights)
        .map(|(name, w)| NewTaskRecord {
            name: name.clone(),
            weights: w.iter().copied().collect(),
            classes: None,
        })
        .collect();
    let record = NewLearnerRecord {
        learner,
        tasks,
        policy_change,
    };
    Ok((record, last.transfer.unwrap_or_default()))
}

/// A transfer's classes as written: members, the index of the MCMTL class with the same
/// members (if any; SCMTL's one class is 0) and the probability.
fn class_outputs(fit: TransferFit, classes: Option<&[McmtlClass]>) -> Vec<NewClassOutput> {
    fit.classes
        .into_iter()
        .map(|c| NewClassOutput {
            class: match classes {
                Some(k) => k.iter().position(|x| x.members == c.members),
                None => (!c.members.is_empty()).then_some(0),
            },
            members: c.members,
            probability: c.probability,
        })
        .collect()
}
