//! The self-contained, cumulative [`Snapshot`] of a run: what the worker sends to the
//! dashboard, what `e` and `--headless` export as `bmtl-snapshot-<key>.json` ([`Snapshot::file_key`]), and what
//! `replay FILE` loads. Every snapshot carries its seed and configuration (docs/model.md §9).
//!
//! Jobs and the worker describe what happened as [`Update`]s; [`Snapshot::apply`] is the
//! only place a snapshot changes. The records are in [`schema`], the files in [`file`] and
//! the class births, deaths and merges between two sweeps in [`changes`].

pub mod changes;
pub mod file;
pub mod new_tasks;
pub mod schema;

pub use file::{DRAWABLE_MAX, SnapshotError, export, load, load_bounded};
pub use new_tasks::{ClassProbability, NEW_TASKS_KEPT, NewTaskRecord, NewTaskTransfer};
pub use schema::*;

use crate::benchmark::{adjusted_rand_index, contingency, matched_labels};
use crate::dashboard::config::JobConfig;
use crate::dashboard::protocol::{Command, NewTaskRequest};

/// The EM step that opened an outer MCMTL iteration, summed up over its classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmRecord {
    /// Classes EM was run on.
    pub classes: usize,
    /// The most EM iterations a class took.
    pub iterations: usize,
    /// Whether every class met the stop rule.
    pub converged: bool,
}

/// One Gibbs sweep as a job reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRecord {
    /// Policy iteration of the sweep (1-based).
    pub policy_iteration: usize,
    /// Outer MCMTL iteration (1-based).
    pub outer: usize,
    /// Number of classes K after the sweep.
    pub classes: usize,
    /// Log joint after the sweep.
    pub log_joint: f64,
    /// Each task's class after the sweep (canonical labels).
    pub assignment: Vec<usize>,
    /// The EM step that ran before this sweep, when the sweep opens an outer iteration.
    pub em: Option<EmRecord>,
}

/// The result of one MCMTL fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitRecord {
    /// Each task's class (the point partition).
    pub assignment: Vec<usize>,
    /// The co-clustering matrix of the kept draws, row by row (M × M).
    pub co_clustering: Vec<Vec<f64>>,
    /// Posterior mean of each task's weights.
    pub weights: Vec<Vec<f64>>,
    /// The classes after the last EM step.
    pub classes: Vec<ClassRecord>,
    /// Their pooling strength under `class_means = pooled | scmtl`, `None` otherwise.
    pub pooling_strength: Option<f64>,
}

/// What happened in a run: a job's progress, or the worker's handling of a command.
#[derive(Debug, Clone, PartialEq)]
pub enum Update {
    /// The run's tasks (before the first sweep).
    Tasks(Vec<TaskRecord>),
    /// Policy iteration k (1-based) begins.
    PolicyIteration(usize),
    /// A Gibbs sweep ended.
    Sweep(SweepRecord),
    /// An MCMTL fit ended.
    Fit(FitRecord),
    /// A policy-iteration step's balanced steps and MSE improvement.
    Scores {
        /// Balanced steps of each method.
        scores: MethodScores,
        /// MSE improvement over STL.
        improvement: Improvement,
    },
    /// A policy-iteration step's policy change (`transitions` scenario).
    PolicyChange(PolicyChange),
    /// The regression benchmark's MSE per true class and its improvement over STL.
    ClassMse {
        /// One row per true class.
        class_mse: Vec<ClassMse>,
        /// Improvement over all tasks.
        improvement: Improvement,
    },
    /// The worker took a command from its channel.
    Received,
    /// A command was handled, with this outcome.
    Command {
        /// The command.
        command: Command,
        /// What happened, e.g. `τ 2 → 3`.
        outcome: String,
    },
    /// τ is this from the next sweep on.
    Tau(f64),
    /// Paused or running again.
    State(RunState),
    /// The run finished: it goes into the history.
    Finished,
    /// The run failed with this message.
    Failed(String),
    /// The computing time so far (pauses excluded), in seconds.
    Elapsed(f64),
    /// A new task was drawn at this request.
    NewTask {
        /// The request.
        request: NewTaskRequest,
        /// The task.
        record: NewTaskRecord,
    },
    /// A new task's transfer from the training tasks' latest classes.
    NewTaskTransfer {
        /// The new task's number.
        number: usize,
        /// Its transfer.
        transfer: NewTaskTransfer,
    },
    /// A new task's balanced steps.
    NewTaskSteps {
        /// The new task's number.
        number: usize,
        /// Its final STL policy's.
        stl: f64,
        /// Its final transferred policy's, `None` without a transfer.
        transferred: Option<f64>,
    },
    /// A new run of the same session begins (history, log and counters carry over).
    NewRun {
        /// Its seed.
        seed: u64,
        /// Its settings.
        config: JobConfig,
    },
}

impl Update {
    /// Whether the UI should see this update at once rather than with the next throttled
    /// snapshot: the end of a phase, not one sweep among thousands.
    pub fn is_milestone(&self) -> bool {
        !matches!(
            self,
            Update::Sweep(_) | Update::Fit(_) | Update::PolicyIteration(_) | Update::Received
        )
    }
}

impl Snapshot {
    /// The empty snapshot of a session's first run (see [`Snapshot::run`]).
    pub fn new(seed: u64, config: JobConfig, history: Vec<HistoryEntry>) -> Self {
        Snapshot {
            schema_version: SCHEMA_VERSION,
            seed,
            run: schema::first_run(),
            config,
            progress: Progress::default(),
            state: RunState::Running,
            error: None,
            tasks: Vec::new(),
            classes: Vec::new(),
            ari: None,
            matched_labels: Vec::new(),
            co_clustering: Vec::new(),
            partition: Vec::new(),
            gibbs_trace: Vec::new(),
            balanced_steps: Vec::new(),
            mse_improvement: Vec::new(),
            policy_change: Vec::new(),
            class_mse: Vec::new(),
            log: Default::default(),
            logged: 0,
            commands_received: 0,
            history,
            new_tasks: Vec::new(),
            pooling_strength: None,
            elapsed_seconds: 0.0,
        }
    }

    /// Applies one update; the only place a snapshot changes during a run.
    pub fn apply(&mut self, update: Update) {
        match update {
            Update::Tasks(tasks) => self.tasks = tasks,
            Update::PolicyIteration(k) => {
                self.progress.policy_iteration = k;
                self.progress.mcmtl_iteration = 0;
            }
            Update::Sweep(record) => self.apply_sweep(record),
            Update::Fit(fit) => {
                self.set_assignment(&fit.assignment);
                self.co_clustering = fit.co_clustering;
                self.partition = fit.assignment;
                for (task, w) in self.tasks.iter_mut().zip(fit.weights) {
                    task.weights = w;
                }
                self.classes = fit.classes;
                self.pooling_strength = fit.pooling_strength;
            }
            Update::Scores {
                scores,
                improvement,
            } => {
                self.push_log(LogKind::BalancedSteps(scores.clone()));
                self.balanced_steps.push(scores);
                self.mse_improvement.push(improvement);
            }
            Update::PolicyChange(change) => {
                self.push_log(LogKind::PolicyChange(change.clone()));
                self.policy_change.push(change);
            }
            Update::ClassMse {
                class_mse,
                improvement,
            } => {
                self.class_mse = class_mse;
                self.mse_improvement.push(improvement);
            }
            Update::Received => self.commands_received += 1,
            Update::Command { command, outcome } => self.push_log(LogKind::Command {
                command: Some(command),
                outcome,
            }),
            Update::Tau(tau) => self.config.tau = tau,
            Update::State(state) => self.state = state,
            Update::Finished => self.finish(),
            Update::Failed(message) => {
                self.state = RunState::Error;
                self.error = Some(message);
            }
            Update::Elapsed(seconds) => self.elapsed_seconds = seconds,
            Update::NewTask { request, record } => self.add_new_task(request, record),
            Update::NewTaskTransfer { number, transfer } => {
                self.set_new_task_transfer(number, transfer);
            }
            Update::NewTaskSteps {
                number,
                stl,
                transferred,
            } => self.set_new_task_steps(number, stl, transferred),
            Update::NewRun { seed, config } => {
                let mut next = Snapshot::new(seed, config, std::mem::take(&mut self.history));
                next.run = self.run + 1;
                next.log = std::mem::take(&mut self.log);
                next.logged = self.logged;
                next.commands_received = self.commands_received;
                *self = next;
            }
        }
    }

    fn apply_sweep(&mut self, record: SweepRecord) {
        if let Some(em) = record.em {
            // The EM step ran before this outer iteration's first sweep.
            self.push_log(LogKind::Em {
                policy_iteration: record.policy_iteration,
                outer: record.outer,
                classes: em.classes,
                iterations: em.iterations,
                converged: em.converged,
            });
        }
        self.progress.mcmtl_iteration = record.outer;
        self.progress.gibbs_sweep += 1;
        self.gibbs_trace.push(TraceEntry {
            sweep: self.progress.gibbs_sweep,
            policy_iteration: record.policy_iteration,
            outer: record.outer,
            classes: record.classes,
            log_joint: record.log_joint,
        });
        let before: Vec<usize> = self
            .tasks
            .iter()
            .map(|t| t.class)
            .collect::<Option<Vec<usize>>>()
            .unwrap_or_default();
        let before_labels = std::mem::take(&mut self.matched_labels);
        self.set_assignment(&record.assignment);
        for change in changes::class_changes(
            &before,
            &before_labels,
            &record.assignment,
            &self.matched_labels,
        ) {
            self.push_log(change);
        }
    }

    /// Marks the run done, logs it and adds it to the history (when it scored a step).
    fn finish(&mut self) {
        self.state = RunState::Done;
        self.push_log(LogKind::Finished {
            classes: self.class_count(),
            ari: self.ari,
        });
        if let Some(last) = self.balanced_steps.last() {
            self.history.push(HistoryEntry {
                seed: self.seed,
                samples_per_task: self.config.samples_per_task,
                tau: self.config.tau,
                model: self.config.model,
                balanced_steps: last.clone(),
                ari: self.ari,
            });
        }
    }

    /// Sets every task's class from an assignment and recomputes [`Snapshot::ari`] and
    /// [`Snapshot::matched_labels`].
    fn set_assignment(&mut self, assignment: &[usize]) {
        for (task, &class) in self.tasks.iter_mut().zip(assignment) {
            task.class = Some(class);
        }
        if !self.config.has_true_classes() {
            // Without true classes a found class keeps its own label.
            self.ari = None;
            self.matched_labels = matched_labels(assignment, assignment);
            return;
        }
        let truth = self.truth();
        self.ari = adjusted_rand_index(&truth, assignment).ok();
        self.matched_labels = matched_labels(assignment, &truth);
    }

    /// Each task's true class; all 0 (one group of every task) when the run has none
    /// ([`JobConfig::has_true_classes`]).
    pub fn truth(&self) -> Vec<usize> {
        let known = self.config.has_true_classes();
        self.tasks
            .iter()
            .map(|t| if known { t.true_class } else { 0 })
            .collect()
    }

    /// Appends to the event log, dropping the oldest entry beyond [`LOG_CAPACITY`].
    pub(super) fn push_log(&mut self, kind: LogKind) {
        if self.log.len() == LOG_CAPACITY {
            self.log.pop_front();
        }
        self.log.push_back(LogEntry {
            sweep: self.progress.gibbs_sweep,
            kind,
        });
        self.logged += 1;
    }

    /// The label shown for raw class `class`: its matched label, or the raw one when the
    /// snapshot has no matching (an older export).
    pub fn label_of(&self, class: usize) -> usize {
        self.matched_labels.get(class).copied().unwrap_or(class)
    }

    /// The shown label of each class of the last fit's point partition
    /// ([`Snapshot::partition`], which the sweeps after the fit do not change): the true
    /// class it is matched to, as [`Snapshot::matched_labels`] does for the current classes.
    pub fn partition_labels(&self) -> Vec<usize> {
        let truth = self.truth();
        if truth.len() != self.partition.len() {
            return Vec::new();
        }
        matched_labels(&self.partition, &truth)
    }

    /// The found × true contingency table in shown labels: one `(label, counts per true
    /// class)` row per found class, by label.
    pub fn matched_contingency(&self) -> Vec<(usize, Vec<usize>)> {
        let found: Vec<usize> = self.tasks.iter().filter_map(|t| t.class).collect();
        if found.len() < self.tasks.len() {
            return Vec::new();
        }
        let truth = self.truth();
        let mut rows: Vec<(usize, Vec<usize>)> = contingency(&found, &truth)
            .into_iter()
            .enumerate()
            .filter(|(_, counts)| counts.iter().any(|&n| n > 0))
            .map(|(c, counts)| (self.label_of(c), counts))
            .collect();
        rows.sort_by_key(|r| r.0);
        rows
    }

    /// The true classes that have tasks, in order (a class without tasks has no row in
    /// any table).
    pub fn true_classes(&self) -> Vec<usize> {
        let mut classes = self.truth();
        classes.sort_unstable();
        classes.dedup();
        classes
    }

    /// Number of classes K found (distinct current classes).
    pub fn class_count(&self) -> usize {
        let mut seen: Vec<usize> = self.tasks.iter().filter_map(|t| t.class).collect();
        seen.sort_unstable();
        seen.dedup();
        seen.len()
    }

    /// The commands of the event log with their outcomes, oldest first (those of files of
    /// schema 1 have no command).
    pub fn commands(&self) -> impl Iterator<Item = (Option<&Command>, &str)> {
        self.log.iter().filter_map(|e| match &e.kind {
            LogKind::Command { command, outcome } => Some((command.as_ref(), outcome.as_str())),
            _ => None,
        })
    }

    /// What tells this export apart from every other of the session:
    /// `run<r>-seed<seed>-N<N>-<model>-k<k>`, r the run number, k the current policy
    /// iteration, the model's label with anything but letters and digits as `-`.
    pub fn file_key(&self) -> String {
        let model: String = self
            .config
            .model
            .label()
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '-' })
            .collect();
        format!(
            "run{}-seed{}-N{}-{model}-k{}",
            self.run, self.seed, self.config.samples_per_task, self.progress.policy_iteration
        )
    }

    /// The file name `bmtl-snapshot-<key>.json` ([`Snapshot::file_key`]).
    pub fn file_name(&self) -> String {
        format!("bmtl-snapshot-{}.json", self.file_key())
    }
}

/// A computing time ([`Snapshot::elapsed_seconds`]) for people, in the one form the
/// header, the summaries and the figures share: `12.3 s`, `2 min 05.3 s`, `1 h 02 min`.
pub fn computing_time(seconds: f64) -> String {
    let tenths = (seconds.max(0.0) * 10.0).round() as u64;
    let (minutes, tenths) = (tenths / 600, tenths % 600);
    let secs = format!("{}.{}", tenths / 10, tenths % 10);
    match minutes {
        0 => format!("{secs} s"),
        1..60 => format!("{minutes} min {secs:0>4} s"),
        _ => format!("{} h {:02} min", minutes / 60, minutes % 60),
    }
}

#[cfg(test)]
pub(crate) mod tests;
