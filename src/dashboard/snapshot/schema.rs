//! The serialisable records a [`Snapshot`] is made of (JSON layout `schema_version`
//! [`SCHEMA_VERSION`]): tasks, classes, the Gibbs trace, scores, the event log and the
//! history of finished runs. Only [`Snapshot::apply`] writes them during a run.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::dashboard::config::JobConfig;
use crate::dashboard::protocol::Command;
use crate::dashboard::snapshot::new_tasks::{ClassProbability, NewTaskRecord, probabilities_text};
use crate::inference::Method;
use crate::model::ModelSettings;

/// Most entries kept in [`Snapshot::log`] (the oldest go first).
pub const LOG_CAPACITY: usize = 1000;

/// Version of the JSON layout written; [`super::load`] also reads version 1 (the same
/// layout with the commands in a separate `events` list, which it ignores: the log holds
/// them too).
pub const SCHEMA_VERSION: u32 = 2;

/// The oldest layout [`super::load`] reads.
pub const OLDEST_SCHEMA_VERSION: u32 = 1;

/// The life-cycle state of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum RunState {
    /// Computing.
    Running,
    /// Stopped by the user at a sweep boundary; no computation.
    Paused,
    /// All policy iterations finished.
    Done,
    /// The job failed (numerical error or panic); see [`Snapshot::error`].
    Error,
}

impl RunState {
    /// The upper-case label shown in the header.
    pub fn label(self) -> &'static str {
        match self {
            RunState::Running => "RUNNING",
            RunState::Paused => "PAUSED",
            RunState::Done => "DONE",
            RunState::Error => "ERROR",
        }
    }
}

/// Where the run is.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// Current policy iteration k, 1-based (0 before the first).
    pub policy_iteration: usize,
    /// Current outer MCMTL iteration, 1-based (0 before the first).
    pub mcmtl_iteration: usize,
    /// Gibbs sweeps done in this run, over all policy iterations.
    pub gibbs_sweep: usize,
}

/// Physical parameters of a pendulum task (docs/model.md §8); same field names as `env::PendulumParams`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskParams {
    /// Pole mass m (kg).
    pub pole_mass: f64,
    /// Pole length l (m).
    pub pole_length: f64,
    /// Cart mass M_c (kg).
    pub cart_mass: f64,
    /// Action-noise half-width η (N).
    pub noise: f64,
}

impl From<&crate::env::PendulumParams> for TaskParams {
    fn from(p: &crate::env::PendulumParams) -> Self {
        TaskParams {
            pole_mass: p.pole_mass,
            pole_length: p.pole_length,
            cart_mass: p.cart_mass,
            noise: p.noise,
        }
    }
}

/// One task: its true class, its current MCMTL class and its current weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRecord {
    /// Index of the class the task was drawn from (0-based).
    pub true_class: usize,
    /// Current MCMTL class (0-based), `None` before the first sweep.
    pub class: Option<usize>,
    /// Physical parameters (pendulum); `null` for regression tasks.
    pub params: Option<TaskParams>,
    /// Posterior mean of the task's value-function weights (d = 30), empty before the first fit.
    pub weights: Vec<f64>,
}

/// One MCMTL class after the last EM step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassRecord {
    /// Member tasks (indices into [`Snapshot::tasks`]).
    pub members: Vec<usize>,
    /// Class mean μ.
    pub mu: Vec<f64>,
    /// Class noise variance σ².
    pub sigma2: f64,
}

/// One Gibbs sweep of the trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceEntry {
    /// Sweep number in this run, counted over all policy iterations (1-based).
    pub sweep: usize,
    /// Policy iteration the sweep belongs to (1-based).
    pub policy_iteration: usize,
    /// Outer MCMTL iteration (1-based).
    pub outer: usize,
    /// Number of classes K after the sweep.
    pub classes: usize,
    /// Log joint `ln p(w, c | ψ, τ)` after the sweep (docs/model.md §5).
    pub log_joint: f64,
}

/// Balanced steps of each method's greedy policy after one policy iteration (docs/model.md §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodScores {
    /// Policy iteration k (1-based).
    pub iteration: usize,
    /// Single-task learning.
    pub stl: f64,
    /// Single-class MTL.
    pub scmtl: f64,
    /// Multi-class MTL.
    pub mcmtl: f64,
    /// Plain LSTD-Q policy iteration, one task at a time (`lspi`); absent in files written
    /// before the dashboard ran it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lspi: Option<f64>,
}

impl MethodScores {
    /// The balanced steps of the methods the run scored, as (name, value), in the
    /// palette's method order: STL, SCMTL, MCMTL and, when present, lspi.
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        let mut all = vec![
            ("STL", self.stl),
            ("SCMTL", self.scmtl),
            ("MCMTL", self.mcmtl),
        ];
        all.extend(self.lspi.map(|v| ("lspi", v)));
        all
    }
}

/// The fraction of all sample states (every task's s_n) whose greedy action changed in one
/// policy-iteration step, per method (`transitions` scenario, docs/learn.md); step 1, which
/// evaluates the random policy, has none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyChange {
    /// Policy iteration k (2-based: the first step with a previous greedy policy).
    pub iteration: usize,
    /// Single-task learning.
    pub stl: f64,
    /// Single-class MTL.
    pub scmtl: f64,
    /// Multi-class MTL.
    pub mcmtl: f64,
}

impl PolicyChange {
    /// The fractions as (name, value), in the palette's method order.
    pub fn named(&self) -> [(&'static str, f64); 3] {
        [
            ("STL", self.stl),
            ("SCMTL", self.scmtl),
            ("MCMTL", self.mcmtl),
        ]
    }

    /// `STL 58.8 % · SCMTL 58.3 % · MCMTL 58.3 %`.
    pub fn percents(&self) -> String {
        let parts: Vec<String> = self
            .named()
            .iter()
            .map(|(name, v)| format!("{name} {:.1} %", 100.0 * v))
            .collect();
        parts.join(" · ")
    }
}

/// Relative MSE improvement over STL after one policy iteration (docs/model.md §7, §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Improvement {
    /// Policy iteration k (1-based).
    pub iteration: usize,
    /// `(MSE_STL − MSE_SCMTL) / MSE_STL`.
    pub scmtl: f64,
    /// `(MSE_STL − MSE_MCMTL) / MSE_STL`.
    pub mcmtl: f64,
}

/// Mean MSE of the tasks of one true class (regression scenario, docs/model.md §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassMse {
    /// True class (0-based).
    pub class: usize,
    /// Number of tasks of the class.
    pub tasks: usize,
    /// Mean MSE of STL's weights against the true weights.
    pub stl: f64,
    /// Same for SCMTL.
    pub scmtl: f64,
    /// Same for MCMTL.
    pub mcmtl: f64,
}

/// What happened, for the dashboard's event log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogKind {
    /// A class appeared (labels are matched labels, [`Snapshot::matched_labels`]).
    ClassBorn {
        /// Its label.
        class: usize,
        /// Its number of tasks.
        size: usize,
    },
    /// A class lost all its tasks to more than one other class.
    ClassDied {
        /// Its label before it died.
        class: usize,
        /// Its number of tasks before it died.
        size: usize,
    },
    /// A class lost all its tasks to one other class.
    Merged {
        /// The label of the class that disappeared.
        from: usize,
        /// Its number of tasks.
        size: usize,
        /// The label of the class it went into.
        into: usize,
        /// That class's number of tasks afterwards.
        total: usize,
    },
    /// The EM step that opened an outer MCMTL iteration.
    Em {
        /// Policy iteration (1-based).
        policy_iteration: usize,
        /// Outer iteration (1-based).
        outer: usize,
        /// Classes EM was run on.
        classes: usize,
        /// The most EM iterations a class took.
        iterations: usize,
        /// Whether every class met the stop rule.
        converged: bool,
    },
    /// Balanced steps of each method after a policy-iteration step.
    BalancedSteps(MethodScores),
    /// The policy change of each method in a policy-iteration step.
    PolicyChange(PolicyChange),
    /// A command the worker took from its channel, and its outcome.
    Command {
        /// The command; absent in files of schema 1, which kept commands in a list of
        /// their own.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        command: Option<Command>,
        /// What happened, e.g. `τ 2 → 3` or `exported to /tmp/x.json`.
        outcome: String,
    },
    /// A new task's class probabilities under the transfer from one training step.
    NewTaskClasses {
        /// The new task's number.
        number: usize,
        /// The training step whose classes were transferred.
        step: usize,
        /// The probability of each training class, by label.
        classes: Vec<ClassProbability>,
        /// The probability of a new class.
        new_class: f64,
    },
    /// A new task's balanced steps, alone and transferred.
    NewTaskSteps {
        /// The new task's number.
        number: usize,
        /// The method whose classes were transferred.
        method: Method,
        /// Its final STL policy's.
        stl: f64,
        /// Its final transferred policy's; `None` without a transfer.
        transferred: Option<f64>,
    },
    /// The run finished.
    Finished {
        /// Classes found.
        classes: usize,
        /// Adjusted Rand index vs the true classes.
        ari: Option<f64>,
    },
}

/// One line of the event log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogEntry {
    /// [`Progress::gibbs_sweep`] when it happened.
    pub sweep: usize,
    /// What happened.
    pub kind: LogKind,
}

impl LogKind {
    /// The text of the log line, e.g. `c3 born (1 task)`; classes are written c1, c2, ….
    pub fn describe(&self) -> String {
        let tasks = |n: usize| {
            if n == 1 {
                "1 task".to_string()
            } else {
                format!("{n} tasks")
            }
        };
        match self {
            LogKind::ClassBorn { class, size } => format!("c{} born ({})", class + 1, tasks(*size)),
            LogKind::ClassDied { class, size } => {
                format!("c{} dissolved ({} spread out)", class + 1, tasks(*size))
            }
            LogKind::Merged {
                from,
                size,
                into,
                total,
            } => format!(
                "c{} ({}) merged into c{} (now {})",
                from + 1,
                tasks(*size),
                into + 1,
                total
            ),
            LogKind::Em {
                policy_iteration,
                outer,
                classes,
                iterations,
                converged,
            } => format!(
                "iteration {policy_iteration} outer {outer}: EM ≤ {iterations} it. on {classes} class{} {}",
                if *classes == 1 { "" } else { "es" },
                if *converged { "✓" } else { "(cap)" }
            ),
            LogKind::BalancedSteps(b) => format!(
                "iteration {}: STL {:.0} · SC {:.0} · MC {:.0}{} steps",
                b.iteration,
                b.stl,
                b.scmtl,
                b.mcmtl,
                b.lspi.map_or(String::new(), |v| format!(" · lspi {v:.0}"))
            ),
            LogKind::PolicyChange(p) => format!(
                "iteration {}: policy change STL {:.1} · SC {:.1} · MC {:.1} %",
                p.iteration,
                100.0 * p.stl,
                100.0 * p.scmtl,
                100.0 * p.mcmtl
            ),
            LogKind::Command { outcome, .. } => outcome.clone(),
            LogKind::NewTaskClasses {
                number,
                step,
                classes,
                new_class,
            } => format!(
                "new task {number}: P {} (step {step}'s classes)",
                probabilities_text(classes, *new_class)
            ),
            LogKind::NewTaskSteps {
                number,
                method,
                stl,
                transferred,
            } => match transferred {
                Some(t) => {
                    format!("new task {number}: STL {stl:.0} · {method}-transfer {t:.0} steps")
                }
                None => format!("new task {number}: STL {stl:.0} steps"),
            },
            LogKind::Finished { classes, ari } => format!(
                "done: K {classes} · ARI {}",
                ari.map_or("–".to_string(), |a| format!("{a:.2}"))
            ),
        }
    }
}

/// The final result of one finished run, kept across runs (the paper's Fig. 5b).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryEntry {
    /// Seed of the run.
    pub seed: u64,
    /// Samples per task N of the run.
    pub samples_per_task: usize,
    /// DP concentration τ at the end of the run.
    pub tau: f64,
    /// The model of the run; omitted for the paper's model.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// Final balanced steps of each method.
    pub balanced_steps: MethodScores,
    /// Adjusted Rand index of the final MCMTL classes vs the true classes.
    pub ari: Option<f64>,
}

/// Everything the dashboard shows about a run; cumulative, so the latest one suffices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Seed of this run.
    pub seed: u64,
    /// Which run of the dashboard session this is: 1 for the first, one more at every
    /// restart, new N or model switch (the seed alone does not tell two runs apart). Files
    /// without it read as 1.
    #[serde(default = "first_run")]
    pub run: u64,
    /// Settings of this run (τ and N as currently applied).
    pub config: JobConfig,
    /// Where the run is.
    pub progress: Progress,
    /// Life-cycle state.
    pub state: RunState,
    /// The failure, when `state` is `ERROR`.
    pub error: Option<String>,
    /// The tasks, in order.
    pub tasks: Vec<TaskRecord>,
    /// The current MCMTL classes.
    pub classes: Vec<ClassRecord>,
    /// Adjusted Rand index of the current classes vs the true classes.
    pub ari: Option<f64>,
    /// The label shown for each found class (`matched_labels[c]` for raw class `c` of
    /// [`TaskRecord::class`]): the true class it is matched to by the Hungarian algorithm
    /// on the found × true contingency table, or a new label after the true ones.
    #[serde(default)]
    pub matched_labels: Vec<usize>,
    /// The co-clustering matrix `P_ij` of the last MCMTL fit's kept draws, row by row
    /// (docs/model.md §10.5); empty before the first fit ends.
    #[serde(default)]
    pub co_clustering: Vec<Vec<f64>>,
    /// The last MCMTL fit's point partition (each task's class), empty before it ends.
    #[serde(default)]
    pub partition: Vec<usize>,
    /// Every Gibbs sweep of the run.
    pub gibbs_trace: Vec<TraceEntry>,
    /// Balanced steps per policy iteration.
    pub balanced_steps: Vec<MethodScores>,
    /// MSE improvement per policy iteration.
    pub mse_improvement: Vec<Improvement>,
    /// The policy change per policy iteration (`transitions` scenario).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub policy_change: Vec<PolicyChange>,
    /// Per-class MSE (regression scenario only).
    #[serde(default)]
    pub class_mse: Vec<ClassMse>,
    /// The event log, oldest first: class births, deaths and merges, EM results, balanced
    /// steps, commands; kept across runs, at most [`LOG_CAPACITY`] entries (the oldest go
    /// first).
    #[serde(default)]
    pub log: VecDeque<LogEntry>,
    /// Entries ever appended to [`Snapshot::log`] in this session, trimmed ones included
    /// (so a reader can tell new lines from old ones once the log is full).
    #[serde(default)]
    pub logged: u64,
    /// Commands the worker has taken from its channel in this session, whether they were
    /// applied, ignored or merged into a later one (so the UI knows when the worker has
    /// caught up with what it sent).
    #[serde(default)]
    pub commands_received: u64,
    /// Finished runs so far (final balanced steps vs N).
    pub history: Vec<HistoryEntry>,
    /// The run's latest new tasks (at most [`super::NEW_TASKS_KEPT`]), oldest first; absent
    /// in files without any.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub new_tasks: Vec<NewTaskRecord>,
    /// The pooling strength (κ, or γ) of the last MCMTL fit's returned classes under
    /// `class_means = pooled | scmtl` (docs/model.md §10.13, §10.16); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pooling_strength: Option<f64>,
    /// Computing time of the run in seconds (pauses excluded).
    pub elapsed_seconds: f64,
}

/// [`Snapshot::run`] of the first run (and of files written before the field existed).
pub(super) fn first_run() -> u64 {
    1
}
