//! [`NewTasks`]: the pendulum job's new tasks (docs/model.md §10.14). Each is drawn when
//! asked for ([`Command::NewTask`]), from the run's own new-task seed, and learns its policy
//! by policy iteration twice with the run's settings: alone (STL) and under the prior
//! transferred from the training tasks' latest classes ([`PolicyIteration::transferred`]);
//! both final policies are scored in balanced steps. The transfer is done again after every
//! training step, whose classes are refitted. The work runs in the worker between the
//! training's steps and sweeps, while paused and after the run ended (an [`Interlude`]).

use rand::Rng;

use crate::benchmark::matched_labels;
use crate::dashboard::protocol::{Command, NewTaskRequest};
use crate::dashboard::snapshot::{
    ClassProbability, NEW_TASKS_KEPT, NewTaskRecord, NewTaskTransfer, TaskParams, Update,
};
use crate::dashboard::worker::{Interlude, Session};
use crate::env::PendulumClasses;
use crate::error::Result;
use crate::inference::{Method, NoObserver, Transfer, TransferFit};
use crate::rl::{
    EvaluationSettings, PendulumTask, PolicyIteration, PolicyIterationSettings, Purpose, Step,
    stream_rng,
};

/// The new tasks of one pendulum run and what they are learnt with.
#[derive(Debug, Clone)]
pub struct NewTasks {
    /// The method whose classes are transferred (STL: none, the tasks learn alone only).
    method: Method,
    classes: PendulumClasses,
    run: Option<RunContext>,
    tasks: Vec<NewTask>,
    drawn: usize,
}

/// What the current run gives its new tasks.
#[derive(Debug, Clone)]
struct RunContext {
    /// The seed new tasks are drawn from (as `reproduce pendulum`'s, docs/model.md §10.14).
    seed: u64,
    settings: PolicyIterationSettings,
    evaluation: EvaluationSettings,
    /// Each training task's true class.
    truth: Vec<usize>,
    source: Option<Source>,
}

/// The training step whose classes are transferred.
#[derive(Debug, Clone)]
struct Source {
    /// Its number (1-based).
    iteration: usize,
    /// Each training task's shown label: the matched label of its class in the step's
    /// point partition (one class under SCMTL).
    labels: Vec<usize>,
    /// The step: its statistics and fit.
    step: Step,
    /// Its transfer, prepared when a new task first needs it.
    transfer: Option<Transfer>,
}

impl RunContext {
    /// Prepares the transfer of the current source, if there is one and it is not ready.
    fn prepare(&mut self) -> Result<()> {
        if let Some(source) = self.source.as_mut()
            && source.transfer.is_none()
        {
            source.transfer = Some(source.step.transfer(&self.settings)?);
        }
        Ok(())
    }
}

/// One new task.
#[derive(Debug, Clone)]
struct NewTask {
    number: usize,
    request: NewTaskRequest,
    task: PendulumTask,
    /// The seed of its policy iterations' streams.
    seed: u64,
    /// Balanced steps of its final STL policy.
    stl: Option<f64>,
}

impl NewTasks {
    /// New tasks transferred to from `method`'s classes.
    pub fn new(method: Method) -> Self {
        NewTasks {
            method,
            classes: crate::env::default_classes(),
            run: None,
            tasks: Vec::new(),
            drawn: 0,
        }
    }

    /// Starts a run: no new tasks yet, no classes to transfer; they are drawn from the
    /// run's `seed` with `classes` and learnt with `settings` and `evaluation`.
    pub fn start(
        &mut self,
        seed: u64,
        classes: PendulumClasses,
        settings: PolicyIterationSettings,
        evaluation: EvaluationSettings,
        truth: Vec<usize>,
    ) {
        self.classes = classes;
        self.run = Some(RunContext {
            seed: stream_rng(seed, 0, Purpose::NewTasks).random(),
            settings,
            evaluation,
            truth,
            source: None,
        });
        self.tasks.clear();
        self.drawn = 0;
    }

    /// Takes training step `iteration` of [`NewTasks::method`] (of `[SCMTL's, MCMTL's]`)
    /// as the classes to transfer from and transfers every new task again.
    pub fn train_step(&mut self, session: &mut Session, iteration: usize, steps: [Step; 2]) {
        let [scmtl, mcmtl] = steps;
        let step = match self.method {
            Method::Scmtl => scmtl,
            Method::Mcmtl => mcmtl,
            Method::Stl => return,
        };
        let Some(run) = self.run.as_mut() else {
            return;
        };
        run.source = Some(Source {
            iteration,
            labels: shown_labels(&step, &run.truth),
            step,
            transfer: None,
        });
        for i in 0..self.tasks.len() {
            self.learn(session, i);
        }
    }

    /// Draws the task of `request` and keeps it (the oldest beyond [`NEW_TASKS_KEPT`] go).
    fn draw(&mut self, request: NewTaskRequest) -> Result<usize> {
        let run = self.run.as_ref().ok_or_else(|| {
            crate::Error::invalid("new task", "the run has not started its tasks yet")
        })?;
        let index = self.drawn as u64;
        let task = match request.class {
            Some(class) => {
                PendulumTask::draw_in_class(&self.classes, class, run.seed, index, request.samples)?
            }
            None => PendulumTask::draw(&self.classes, run.seed, index, request.samples),
        };
        self.drawn += 1;
        if self.tasks.len() == NEW_TASKS_KEPT {
            self.tasks.remove(0);
        }
        self.tasks.push(NewTask {
            number: self.drawn,
            request,
            task,
            seed: stream_rng(run.seed, index, Purpose::NewTasks).random(),
            stl: None,
        });
        Ok(self.tasks.len() - 1)
    }

    /// Learns new task `i` (STL once, the transfer from the current source) and reports
    /// its class probabilities as soon as they are known, then its balanced steps.
    fn learn(&mut self, session: &mut Session, i: usize) {
        let Some(run) = self.run.as_mut() else {
            return;
        };
        let new = &mut self.tasks[i];
        let outcome = run.prepare().and_then(|()| learn_task(session, run, new));
        if let Err(e) = outcome {
            let outcome = format!("new task {}: {e}", new.number);
            log_outcome(session, new.request, outcome);
        }
    }
}

/// [`NewTasks::learn`] on one task; errors are the computation's.
fn learn_task(session: &mut Session, run: &RunContext, new: &mut NewTask) -> Result<()> {
    let tasks = std::slice::from_ref(&new.task);
    let ready = run
        .source
        .as_ref()
        .and_then(|s| s.transfer.as_ref().map(|t| (s, t)));
    let transferred = match ready {
        Some((source, transfer)) => {
            let mut pi = PolicyIteration::transferred(tasks, transfer, new.seed)?;
            let fits = pi
                .run(&run.settings, &mut NoObserver)?
                .transfer
                .unwrap_or_default();
            let fit = fits.first().ok_or_else(|| {
                crate::Error::Internal("a transferred step returned no fit".into())
            })?;
            session.emit(Update::NewTaskTransfer {
                number: new.number,
                transfer: NewTaskTransfer {
                    step: source.iteration,
                    classes: class_probabilities(fit, &source.labels),
                    new_class: fit.new_class_probability(),
                    balanced_steps: None,
                },
            });
            Some(pi.mean_balanced_steps(&run.evaluation))
        }
        None => None,
    };
    let stl = match new.stl {
        Some(stl) => stl,
        None => {
            let mut pi = PolicyIteration::new(tasks, Method::Stl, new.seed)?;
            pi.run(&run.settings, &mut NoObserver)?;
            pi.mean_balanced_steps(&run.evaluation)
        }
    };
    new.stl = Some(stl);
    session.emit(Update::NewTaskSteps {
        number: new.number,
        stl,
        transferred,
    });
    Ok(())
}

/// Each training task's shown label in `step`: the matched label (against the true
/// classes `truth`) of its class in MCMTL's point partition, or of SCMTL's one class.
fn shown_labels(step: &Step, truth: &[usize]) -> Vec<usize> {
    let assignment = step
        .mcmtl
        .as_ref()
        .map_or_else(|| vec![0; truth.len()], |fit| fit.assignment.clone());
    let shown = matched_labels(&assignment, truth);
    assignment.iter().map(|&c| shown[c]).collect()
}

/// The probability of each label of `labels` under `fit`, by label.
fn class_probabilities(fit: &TransferFit, labels: &[usize]) -> Vec<ClassProbability> {
    let mut distinct = labels.to_vec();
    distinct.sort_unstable();
    distinct.dedup();
    distinct
        .into_iter()
        .map(|label| ClassProbability {
            label,
            probability: fit.label_probability(labels, label),
        })
        .collect()
}

/// Logs what became of a request.
fn log_outcome(session: &mut Session, request: NewTaskRequest, outcome: String) {
    session.emit(Update::Command {
        command: Command::NewTask(request),
        outcome,
    });
}

impl Interlude for NewTasks {
    fn serve(&mut self, session: &mut Session) {
        for request in session.take_requests() {
            match self.draw(request) {
                Ok(i) => {
                    let new = &self.tasks[i];
                    let record = NewTaskRecord {
                        number: new.number,
                        true_class: new.task.class,
                        samples: request.samples,
                        params: TaskParams::from(&new.task.params),
                        method: self.method,
                        stl: None,
                        transfer: None,
                    };
                    session.emit(Update::NewTask { request, record });
                    self.learn(session, i);
                }
                Err(e) => log_outcome(session, request, format!("rejected: {e}")),
            }
        }
    }
}

#[cfg(test)]
mod tests;
