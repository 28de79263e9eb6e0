//! The new tasks of a pendulum run (docs/model.md §10.14): each drawn on request, learnt
//! alone (STL) and under the prior transferred from the training tasks' classes, its class
//! probabilities and balanced steps; how [`Snapshot::apply`] records them, how the event
//! log words them and what a loaded file must hold.

use serde::{Deserialize, Serialize};

use crate::dashboard::protocol::{Command, NewTaskRequest};
use crate::dashboard::snapshot::file::{check_drawable, check_probability};
use crate::dashboard::snapshot::schema::{LogKind, Snapshot, TaskParams};
use crate::error::Error;
use crate::inference::Method;

/// New tasks kept in [`Snapshot::new_tasks`] (the oldest go first); the job learns only
/// these.
pub const NEW_TASKS_KEPT: usize = 4;

/// The probability a new task's transfer puts on one training class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClassProbability {
    /// The class's shown label (the matched label of the transferred fit's point
    /// partition, as the clusters show them).
    pub label: usize,
    /// Its probability.
    pub probability: f64,
}

/// A new task's transfer from one training step's classes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewTaskTransfer {
    /// The training tasks' policy-iteration step whose classes were transferred.
    pub step: usize,
    /// The probability of each training class at the last step of the new task's policy
    /// iteration, by label.
    pub classes: Vec<ClassProbability>,
    /// The probability of a new class of the task's own.
    pub new_class: f64,
    /// Balanced steps of its final policy under the transferred prior; `None` until its
    /// evaluation ends.
    pub balanced_steps: Option<f64>,
}

/// One new task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewTaskRecord {
    /// Its number in the run, from 1.
    pub number: usize,
    /// The scenario's class it was drawn from (0-based).
    pub true_class: usize,
    /// Its samples N_new.
    pub samples: usize,
    /// Its physical parameters.
    pub params: TaskParams,
    /// The method whose classes are transferred to it (STL has none to transfer).
    pub method: Method,
    /// Balanced steps of its final STL policy; `None` until learnt.
    pub stl: Option<f64>,
    /// Its transfer; `None` before the training tasks' first step ends, and under STL.
    pub transfer: Option<NewTaskTransfer>,
}

/// `c2 0.95 · c1 0.03 · new 0.02`: the classes by label, then the new class.
pub fn probabilities_text(classes: &[ClassProbability], new_class: f64) -> String {
    let mut parts: Vec<String> = classes
        .iter()
        .map(|c| format!("c{} {:.2}", c.label + 1, c.probability))
        .collect();
    parts.push(format!("new {new_class:.2}"));
    parts.join(" · ")
}

impl Snapshot {
    /// Records a drawn new task (the oldest beyond [`NEW_TASKS_KEPT`] go) and logs the
    /// request's outcome.
    pub(super) fn add_new_task(&mut self, request: NewTaskRequest, record: NewTaskRecord) {
        let outcome = format!(
            "new task {} drawn from class {}, N_new = {}",
            record.number,
            record.true_class + 1,
            record.samples
        );
        if self.new_tasks.len() == NEW_TASKS_KEPT {
            self.new_tasks.remove(0);
        }
        self.new_tasks.push(record);
        self.push_log(LogKind::Command {
            command: Some(Command::NewTask(request)),
            outcome,
        });
    }

    /// Sets new task `number`'s transfer (its balanced steps to come) and logs its class
    /// probabilities.
    pub(super) fn set_new_task_transfer(&mut self, number: usize, transfer: NewTaskTransfer) {
        let kind = LogKind::NewTaskClasses {
            number,
            step: transfer.step,
            classes: transfer.classes.clone(),
            new_class: transfer.new_class,
        };
        let Some(task) = self.new_tasks.iter_mut().find(|t| t.number == number) else {
            return;
        };
        task.transfer = Some(transfer);
        self.push_log(kind);
    }

    /// Sets new task `number`'s balanced steps, alone and (when it has a transfer)
    /// transferred, and logs them.
    pub(super) fn set_new_task_steps(&mut self, number: usize, stl: f64, transferred: Option<f64>) {
        let Some(task) = self.new_tasks.iter_mut().find(|t| t.number == number) else {
            return;
        };
        task.stl = Some(stl);
        if let Some(transfer) = task.transfer.as_mut() {
            transfer.balanced_steps = transferred;
        }
        let method = task.method;
        self.push_log(LogKind::NewTaskSteps {
            number,
            method,
            stl,
            transferred,
        });
    }

    /// Every number of the new tasks drawable, every probability in [0, 1].
    pub(super) fn check_new_tasks(&self) -> Result<(), Error> {
        for (i, task) in self.new_tasks.iter().enumerate() {
            if let Some(stl) = task.stl {
                check_drawable(|| format!("new_tasks[{i}].stl"), stl)?;
            }
            let Some(transfer) = &task.transfer else {
                continue;
            };
            for (j, c) in transfer.classes.iter().enumerate() {
                check_probability(
                    || format!("new_tasks[{i}].transfer.classes[{j}].probability"),
                    c.probability,
                )?;
            }
            check_probability(
                || format!("new_tasks[{i}].transfer.new_class"),
                transfer.new_class,
            )?;
            if let Some(steps) = transfer.balanced_steps {
                check_drawable(|| format!("new_tasks[{i}].transfer.balanced_steps"), steps)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests;
