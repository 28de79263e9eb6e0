//! The self-contained, cumulative [`Snapshot`] of a run: what the worker sends to the
//! dashboard, what `e` and `--headless` export as `bmtl-snapshot-<seed>-<k>.json`, and what
//! `replay FILE` loads. Every snapshot carries its seed and configuration (docs/model.md §9).

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, InvalidSetting};
use crate::experiment::files;
use crate::inference::McmtlFit;
use crate::model::ModelSettings;

use crate::benchmark::{adjusted_rand_index, contingency, matched_labels};
use crate::experiment::dashboard::config::JobConfig;
use crate::experiment::dashboard::protocol::Command;

/// Most entries kept in [`Snapshot::log`] (the oldest go first).
pub const LOG_CAPACITY: usize = 1000;

/// Version of the JSON layout; [`load`] rejects any other.
pub const SCHEMA_VERSION: u32 = 1;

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

/// A command the worker applied, with the sweep at which it took effect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// [`Progress::gibbs_sweep`] when the command was applied.
    pub sweep: usize,
    /// The command.
    pub command: Command,
    /// What happened, e.g. `τ 2 → 3` or `exported to /tmp/x.json`.
    pub outcome: String,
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
    /// A command and its outcome.
    Command {
        /// The outcome, as in [`Event::outcome`].
        outcome: String,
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
                "k {policy_iteration} outer {outer}: EM ≤ {iterations} it. on {classes} class{} {}",
                if *classes == 1 { "" } else { "es" },
                if *converged { "✓" } else { "(cap)" }
            ),
            LogKind::BalancedSteps(b) => format!(
                "k {}: STL {:.0} · SC {:.0} · MC {:.0} steps",
                b.iteration, b.stl, b.scmtl, b.mcmtl
            ),
            LogKind::Command { outcome } => outcome.clone(),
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
    /// Per-class MSE (regression scenario only).
    #[serde(default)]
    pub class_mse: Vec<ClassMse>,
    /// Commands applied, in order.
    pub events: Vec<Event>,
    /// The event log, oldest first: class births, deaths and merges, EM results, balanced
    /// steps, commands; kept across runs, at most [`LOG_CAPACITY`] entries.
    #[serde(default)]
    pub log: Vec<LogEntry>,
    /// Finished runs so far (final balanced steps vs N).
    pub history: Vec<HistoryEntry>,
    /// Computing time of the run in seconds (pauses excluded).
    pub elapsed_seconds: f64,
}

/// [`Snapshot::run`] of the first run (and of files written before the field existed).
fn first_run() -> u64 {
    1
}

impl Snapshot {
    /// The empty snapshot of a session's first run (see [`Snapshot::run`]).
    pub fn new(seed: u64, config: JobConfig, history: Vec<HistoryEntry>) -> Self {
        Snapshot {
            schema_version: SCHEMA_VERSION,
            seed,
            run: first_run(),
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
            class_mse: Vec::new(),
            events: Vec::new(),
            log: Vec::new(),
            history,
            elapsed_seconds: 0.0,
        }
    }

    /// Sets every task's class from an assignment and recomputes [`Snapshot::ari`] and
    /// [`Snapshot::matched_labels`].
    pub fn set_assignment(&mut self, assignment: &[usize]) {
        for (task, &class) in self.tasks.iter_mut().zip(assignment) {
            task.class = Some(class);
        }
        let truth: Vec<usize> = self.tasks.iter().map(|t| t.true_class).collect();
        self.ari = adjusted_rand_index(&truth, assignment).ok();
        self.matched_labels = matched_labels(assignment, &truth);
    }

    /// The label shown for raw class `class`: its matched label, or the raw one when the
    /// snapshot has no matching (an older export).
    pub fn label_of(&self, class: usize) -> usize {
        self.matched_labels.get(class).copied().unwrap_or(class)
    }

    /// The found × true contingency table in shown labels: one `(label, counts per true
    /// class)` row per found class, by label.
    pub fn matched_contingency(&self) -> Vec<(usize, Vec<usize>)> {
        let found: Vec<usize> = self.tasks.iter().filter_map(|t| t.class).collect();
        if found.len() < self.tasks.len() {
            return Vec::new();
        }
        let truth: Vec<usize> = self.tasks.iter().map(|t| t.true_class).collect();
        let mut rows: Vec<(usize, Vec<usize>)> = contingency(&found, &truth)
            .into_iter()
            .enumerate()
            .filter(|(_, counts)| counts.iter().any(|&n| n > 0))
            .map(|(c, counts)| (self.label_of(c), counts))
            .collect();
        rows.sort_by_key(|r| r.0);
        rows
    }

    /// Appends to the event log, dropping the oldest entry beyond [`LOG_CAPACITY`].
    pub fn push_log(&mut self, kind: LogKind) {
        if self.log.len() == LOG_CAPACITY {
            self.log.remove(0);
        }
        self.log.push(LogEntry {
            sweep: self.progress.gibbs_sweep,
            kind,
        });
    }

    /// Records an MCMTL fit's co-clustering matrix and point partition.
    pub fn set_posterior(&mut self, fit: &McmtlFit) {
        let p = fit.kept.co_clustering();
        self.co_clustering = p.row_iter().map(|r| r.iter().copied().collect()).collect();
        self.partition = fit.assignment.clone();
    }

    /// Number of classes K found (distinct current classes).
    pub fn class_count(&self) -> usize {
        let mut seen: Vec<usize> = self.tasks.iter().filter_map(|t| t.class).collect();
        seen.sort_unstable();
        seen.dedup();
        seen.len()
    }

    /// The file name `bmtl-snapshot-<seed>-<k>.json`, k the current policy iteration.
    pub fn file_name(&self) -> String {
        format!(
            "bmtl-snapshot-{}-{}.json",
            self.seed, self.progress.policy_iteration
        )
    }
}

/// Failure to export or load a snapshot; always names the file.
#[derive(Debug)]
pub enum SnapshotError {
    /// Reading, writing or renaming failed.
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The file is not valid snapshot JSON.
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What serde found.
        message: String,
    },
    /// The file is valid JSON but holds what no run writes and the dashboard cannot draw
    /// (see [`Snapshot::check`]), or it is not a JSON document at all.
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `gibbs_trace[3].log_joint`.
        field: String,
        /// What is wrong and what is allowed.
        problem: String,
    },
    /// The file has another [`SCHEMA_VERSION`].
    WrongVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
    },
}

impl fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SnapshotError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SnapshotError::Malformed {
                path,
                line,
                column,
                message,
            } => write!(
                f,
                "{}: line {line}, column {column}: not a bmtl snapshot: {message}",
                path.display()
            ),
            SnapshotError::Invalid {
                path,
                field,
                problem,
            } => write!(f, "{}: {field}: {problem}", path.display()),
            SnapshotError::WrongVersion { path, found } => write!(
                f,
                "{}: schema_version {found} is not supported (this build reads {SCHEMA_VERSION})",
                path.display()
            ),
        }
    }
}

impl std::error::Error for SnapshotError {}

/// Writes `snapshot` atomically as `dir/bmtl-snapshot-<seed>-<k>.json` and returns the path.
///
/// Through [`files::write_atomic`]: a reader never sees a partial file, and a failure
/// leaves no file behind.
pub fn export(snapshot: &Snapshot, dir: &Path) -> Result<PathBuf, SnapshotError> {
    let path = dir.join(snapshot.file_name());
    serde_json::to_vec_pretty(snapshot)
        .map_err(io::Error::other)
        .and_then(|json| files::write_atomic(&path, &json))
        .map_err(|source| SnapshotError::Io {
            path: path.clone(),
            source,
        })?;
    Ok(path)
}

/// Reads a snapshot written by [`export`] (at most [`files::MAX_INPUT_BYTES`]); see
/// [`load_bounded`].
pub fn load(path: &Path) -> Result<Snapshot, SnapshotError> {
    load_bounded(path, files::MAX_INPUT_BYTES)
}

/// Reads a snapshot of at most `limit` bytes, checking [`SCHEMA_VERSION`] first and then
/// [`Snapshot::check`]: what the dashboard cannot draw is refused, not drawn.
pub fn load_bounded(path: &Path, limit: u64) -> Result<Snapshot, SnapshotError> {
    let file = fs::File::open(path).map_err(|source| SnapshotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let invalid = |e: Error| match e {
        Error::Invalid(InvalidSetting { field, problem }) => SnapshotError::Invalid {
            path: path.to_path_buf(),
            field,
            problem,
        },
        other => SnapshotError::Io {
            path: path.to_path_buf(),
            source: io::Error::other(other.to_string()),
        },
    };
    let text = files::read_json_text(file, "file", limit).map_err(invalid)?;
    let malformed = |e: serde_json::Error| SnapshotError::Malformed {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    };
    #[derive(Deserialize)]
    struct VersionOnly {
        schema_version: u32,
    }
    let version: VersionOnly = serde_json::from_str(&text).map_err(malformed)?;
    if version.schema_version != SCHEMA_VERSION {
        return Err(SnapshotError::WrongVersion {
            path: path.to_path_buf(),
            found: version.schema_version,
        });
    }
    let snapshot: Snapshot = serde_json::from_str(&text).map_err(malformed)?;
    snapshot.check().map_err(invalid)?;
    Ok(snapshot)
}

/// The largest magnitude of a number a snapshot may hold for the dashboard to draw it: far
/// beyond any log joint, step count or MSE a run produces, far below where a chart's range
/// overflows.
pub const DRAWABLE_MAX: f64 = 1e12;

/// `Ok` if `value` is finite and within ±[`DRAWABLE_MAX`].
fn check_drawable(field: impl FnOnce() -> String, value: f64) -> Result<(), Error> {
    if value.is_finite() && value.abs() <= DRAWABLE_MAX {
        Ok(())
    } else {
        Err(Error::invalid(
            field(),
            format!("{value:e} is outside the drawable range ±{DRAWABLE_MAX:e}"),
        ))
    }
}

/// `Ok` if `index < len`.
fn check_index(
    field: impl FnOnce() -> String,
    index: usize,
    len: usize,
    of: &str,
) -> Result<(), Error> {
    if index < len {
        Ok(())
    } else {
        Err(Error::invalid(
            field(),
            format!("{index} is out of range: there are {len} {of}"),
        ))
    }
}

impl Snapshot {
    /// Checks what a file could hold but no run writes: every number drawn or shown finite
    /// and within ±[`DRAWABLE_MAX`], class and task indices in range, weight vectors of the
    /// prior's dimension (or empty, before the first fit).
    pub fn check(&self) -> Result<(), Error> {
        let m = self.tasks.len();
        let d = self.config.hyperprior.mu0.len();
        check_drawable(|| "config.tau".into(), self.config.tau)?;
        check_drawable(|| "elapsed_seconds".into(), self.elapsed_seconds)?;
        if let Some(ari) = self.ari {
            check_drawable(|| "ari".into(), ari)?;
        }
        let length = |field: String, len: usize| {
            if len == 0 || len == d {
                Ok(())
            } else {
                Err(Error::invalid(
                    field,
                    format!("has {len} entries; the prior's dimension is {d}"),
                ))
            }
        };
        for (i, task) in self.tasks.iter().enumerate() {
            if let Some(c) = task.class {
                check_index(|| format!("tasks[{i}].class"), c, m, "tasks")?;
            }
            length(format!("tasks[{i}].weights"), task.weights.len())?;
            for (j, &w) in task.weights.iter().enumerate() {
                check_drawable(|| format!("tasks[{i}].weights[{j}]"), w)?;
            }
        }
        for (i, class) in self.classes.iter().enumerate() {
            for (j, &t) in class.members.iter().enumerate() {
                check_index(|| format!("classes[{i}].members[{j}]"), t, m, "tasks")?;
            }
            length(format!("classes[{i}].mu"), class.mu.len())?;
            check_drawable(|| format!("classes[{i}].sigma2"), class.sigma2)?;
        }
        self.check_co_clustering()?;
        for (i, e) in self.gibbs_trace.iter().enumerate() {
            check_drawable(|| format!("gibbs_trace[{i}].sweep"), e.sweep as f64)?;
            check_drawable(|| format!("gibbs_trace[{i}].log_joint"), e.log_joint)?;
        }
        let scores = |field: &str, s: &MethodScores| -> Result<(), Error> {
            for (name, v) in [("stl", s.stl), ("scmtl", s.scmtl), ("mcmtl", s.mcmtl)] {
                check_drawable(|| format!("{field}.{name}"), v)?;
            }
            Ok(())
        };
        for (i, s) in self.balanced_steps.iter().enumerate() {
            scores(&format!("balanced_steps[{i}]"), s)?;
        }
        for (i, h) in self.history.iter().enumerate() {
            scores(&format!("history[{i}].balanced_steps"), &h.balanced_steps)?;
            check_drawable(|| format!("history[{i}].tau"), h.tau)?;
        }
        for (i, e) in self.mse_improvement.iter().enumerate() {
            check_drawable(|| format!("mse_improvement[{i}].scmtl"), e.scmtl)?;
            check_drawable(|| format!("mse_improvement[{i}].mcmtl"), e.mcmtl)?;
        }
        for (i, c) in self.class_mse.iter().enumerate() {
            for (name, v) in [("stl", c.stl), ("scmtl", c.scmtl), ("mcmtl", c.mcmtl)] {
                check_drawable(|| format!("class_mse[{i}].{name}"), v)?;
            }
        }
        Ok(())
    }

    /// The co-clustering map is drawn from both fields: an M × M matrix of probabilities
    /// and one class index per task (below M), or neither (before the first fit ends).
    fn check_co_clustering(&self) -> Result<(), Error> {
        let m = self.tasks.len();
        if self.co_clustering.is_empty() && self.partition.is_empty() {
            return Ok(());
        }
        let per_task = |field: String, len: usize| {
            if len == m {
                Ok(())
            } else {
                Err(Error::invalid(
                    field,
                    format!("has {len} entries; there are {m} tasks"),
                ))
            }
        };
        per_task("partition".into(), self.partition.len())?;
        per_task("co_clustering".into(), self.co_clustering.len())?;
        for (i, row) in self.co_clustering.iter().enumerate() {
            per_task(format!("co_clustering[{i}]"), row.len())?;
            if let Some((j, p)) = row
                .iter()
                .enumerate()
                .find(|(_, p)| !(0.0..=1.0).contains(*p))
            {
                return Err(Error::invalid(
                    format!("co_clustering[{i}][{j}]"),
                    format!("{p} is not a probability in [0, 1]"),
                ));
            }
        }
        for (i, &c) in self.partition.iter().enumerate() {
            check_index(|| format!("partition[{i}]"), c, m, "tasks")?;
        }
        Ok(())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::experiment::dashboard::config::RunConfig;

    /// A small snapshot with two tasks, one class, one of everything.
    pub(crate) fn sample() -> Snapshot {
        let (config, seed) = RunConfig::default().validate().unwrap();
        let mut snapshot = Snapshot::new(seed, config, Vec::new());
        let params = TaskParams {
            pole_mass: 1.0,
            pole_length: 0.5,
            cart_mass: 6.0,
            noise: 12.0,
        };
        for true_class in [0, 1] {
            snapshot.tasks.push(TaskRecord {
                true_class,
                class: None,
                params: Some(params),
                weights: vec![0.5; 30],
            });
        }
        snapshot.set_assignment(&[0, 0]);
        snapshot.classes.push(ClassRecord {
            members: vec![0, 1],
            mu: vec![0.1; 30],
            sigma2: 0.3,
        });
        snapshot.gibbs_trace.push(TraceEntry {
            sweep: 1,
            policy_iteration: 1,
            outer: 1,
            classes: 1,
            log_joint: -12.5,
        });
        snapshot.progress.policy_iteration = 1;
        snapshot.events.push(Event {
            sweep: 1,
            command: Command::SetTau(3.0),
            outcome: "τ 2 → 3".into(),
        });
        snapshot
    }

    #[test]
    fn export_round_trips() {
        let dir = crate::testing::temp_dir();
        let snapshot = sample();
        let path = export(&snapshot, dir.path()).unwrap();
        assert_eq!(path.file_name().unwrap(), "bmtl-snapshot-0-1.json");
        assert_eq!(load(&path).unwrap(), snapshot);
        let json: serde_json::Value = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
        for key in [
            "schema_version",
            "seed",
            "config",
            "progress",
            "tasks",
            "classes",
        ] {
            assert!(json.get(key).is_some(), "{key}");
        }
        assert_eq!(json["state"], "RUNNING");
        assert_eq!(json["events"][0]["command"]["set_tau"], 3.0);
        assert_eq!(json["tasks"][0]["params"]["pole_mass"], 1.0);
    }

    #[test]
    fn found_classes_are_shown_under_their_matched_labels() {
        let mut snapshot = sample();
        snapshot.tasks[0].true_class = 1;
        snapshot.tasks[1].true_class = 0;
        snapshot.set_assignment(&[0, 1]);
        assert_eq!(snapshot.matched_labels, [1, 0]);
        assert_eq!(snapshot.tasks[0].class, Some(0), "the raw label is kept");
        assert_eq!(snapshot.label_of(0), 1);
        assert_eq!(
            snapshot.matched_contingency(),
            [(0, vec![1, 0]), (1, vec![0, 1])]
        );
        snapshot.matched_labels.clear();
        assert_eq!(snapshot.label_of(0), 0, "without a matching the raw label");
    }

    #[test]
    fn the_log_keeps_the_newest_entries() {
        let mut snapshot = sample();
        for sweep in 0..LOG_CAPACITY + 5 {
            snapshot.progress.gibbs_sweep = sweep;
            snapshot.push_log(LogKind::Command {
                outcome: "x".into(),
            });
        }
        assert_eq!(snapshot.log.len(), LOG_CAPACITY);
        assert_eq!(snapshot.log[0].sweep, 5);
        let merged = LogKind::Merged {
            from: 2,
            size: 1,
            into: 0,
            total: 5,
        };
        assert_eq!(merged.describe(), "c3 (1 task) merged into c1 (now 5)");
        let em = LogKind::Em {
            policy_iteration: 2,
            outer: 4,
            classes: 2,
            iterations: 8,
            converged: true,
        };
        assert_eq!(em.describe(), "k 2 outer 4: EM ≤ 8 it. on 2 classes ✓");
        let steps = LogKind::BalancedSteps(MethodScores {
            iteration: 10,
            stl: 1176.0,
            scmtl: 2559.4,
            mcmtl: 2400.6,
        });
        assert_eq!(steps.describe(), "k 10: STL 1176 · SC 2559 · MC 2401 steps");
    }

    #[test]
    fn failed_export_names_the_path_and_leaves_nothing() {
        // Tests may run as root, which ignores permissions: make the parent a regular file.
        let base = crate::testing::temp_dir();
        let not_a_dir = base.path().join("file");
        fs::write(&not_a_dir, b"x").unwrap();
        let error = export(&sample(), &not_a_dir).unwrap_err();
        assert!(
            error.to_string().contains("bmtl-snapshot-0-1.json"),
            "{error}"
        );
        let left: Vec<_> = fs::read_dir(base.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "only the blocking file remains");
    }

    #[test]
    fn load_reports_line_and_version() {
        let temp = crate::testing::temp_dir();
        let dir = temp.path();
        let bad = dir.join("bad.json");
        fs::write(&bad, "{\n  \"schema_version\": 1,\n  \"seed\": x\n}").unwrap();
        let message = load(&bad).unwrap_err().to_string();
        assert!(
            message.contains("line 3") && message.contains("bad.json"),
            "{message}"
        );
        let old = dir.join("old.json");
        fs::write(&old, "{\"schema_version\": 99}").unwrap();
        let message = load(&old).unwrap_err().to_string();
        assert!(message.contains("schema_version 99"), "{message}");
    }

    /// `sample()` changed by `edit`, written as JSON and loaded: the refusal's text.
    fn refusal(edit: impl FnOnce(&mut Snapshot)) -> String {
        let temp = crate::testing::temp_dir();
        let mut snapshot = sample();
        edit(&mut snapshot);
        let path = temp.path().join("s.json");
        fs::write(&path, serde_json::to_vec(&snapshot).unwrap()).unwrap();
        match load(&path) {
            Err(e @ SnapshotError::Invalid { .. }) => e.to_string(),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn load_refuses_what_the_dashboard_cannot_draw() {
        let message = refusal(|s| s.gibbs_trace[0].log_joint = 1e307);
        assert!(
            message.contains("gibbs_trace[0].log_joint: 1e307 is outside"),
            "{message}"
        );
        let message = refusal(|s| {
            s.balanced_steps.push(MethodScores {
                iteration: 1,
                stl: 1.0,
                scmtl: -3e300,
                mcmtl: 1.0,
            })
        });
        assert!(message.contains("balanced_steps[0].scmtl"), "{message}");
        let message = refusal(|s| {
            s.mse_improvement.push(Improvement {
                iteration: 1,
                scmtl: 0.5,
                mcmtl: 2e13,
            })
        });
        assert!(message.contains("mse_improvement[0].mcmtl"), "{message}");
        let message = refusal(|s| s.elapsed_seconds = 1e300);
        assert!(message.contains("elapsed_seconds"), "{message}");
    }

    #[test]
    fn load_refuses_indices_and_lengths_out_of_range() {
        let message = refusal(|s| s.tasks[1].class = Some(2));
        assert!(
            message.contains("tasks[1].class: 2 is out of range: there are 2 tasks"),
            "{message}"
        );
        let message = refusal(|s| s.classes[0].members.push(5));
        assert!(message.contains("classes[0].members[2]: 5"), "{message}");
        let message = refusal(|s| s.tasks[1].weights.push(1.0));
        assert!(
            message.contains("tasks[1].weights: has 31 entries; the prior's dimension is 30"),
            "{message}"
        );
        let message = refusal(|s| s.classes[0].mu.truncate(3));
        assert!(
            message.contains("classes[0].mu: has 3 entries"),
            "{message}"
        );
    }

    #[test]
    fn load_refuses_a_co_clustering_map_that_does_not_fit_the_tasks() {
        // Drawn as p[partition order][partition order]: a short row or partition panicked.
        let fitted = |s: &mut Snapshot| {
            s.partition = vec![0, 1];
            s.co_clustering = vec![vec![1.0, 0.25], vec![0.25, 1.0]];
        };
        let mut good = sample();
        fitted(&mut good);
        good.check().unwrap();
        for (edit, expected) in [
            (
                (|s: &mut Snapshot| s.partition.push(0)) as fn(&mut Snapshot),
                "partition: has 3 entries; there are 2 tasks",
            ),
            (
                |s| s.co_clustering.truncate(1),
                "co_clustering: has 1 entries",
            ),
            (
                |s| s.co_clustering[1].truncate(1),
                "co_clustering[1]: has 1 entries",
            ),
            (
                |s| s.co_clustering[0][1] = 1.5,
                "co_clustering[0][1]: 1.5 is not a probability",
            ),
            (|s| s.partition[1] = 2, "partition[1]: 2 is out of range"),
            (|s| s.partition.clear(), "partition: has 0 entries"),
        ] {
            let message = refusal(|s| {
                fitted(s);
                edit(s);
            });
            assert!(message.contains(expected), "{message}");
        }
    }

    #[test]
    fn load_stops_at_a_file_that_is_not_json_text() {
        let temp = crate::testing::temp_dir();
        let path = temp.path().join("zeros.json");
        fs::write(&path, vec![0u8; 1000]).unwrap();
        let message = load(&path).unwrap_err().to_string();
        assert!(message.contains("byte 0 (0x00)"), "{message}");
        fs::write(&path, serde_json::to_vec(&sample()).unwrap()).unwrap();
        let message = load_bounded(&path, 100).unwrap_err().to_string();
        assert!(message.contains("input limit of 100 bytes"), "{message}");
    }
}
