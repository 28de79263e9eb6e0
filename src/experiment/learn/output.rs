//! What `bmtl-tui learn` writes (docs/learn.md): `policies.json` ([`Policies`], versioned; read
//! back to act with [`Policies::policy`]), `tasks.csv`, the figures, and the Markdown
//! summary; [`write_dir`] puts them in place atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::files::{self, write_atomic};
use crate::experiment::fit::PartitionOutput;
use crate::experiment::learn::{LearnProblem, LearnResult, NewTasksRecord, StepRecord};
use crate::figures::{Figure, LineChart, Panel, Point, Series, Strip};
use crate::inference::Method;
use crate::model::ModelSettings;
use crate::rl::{RbfConfig, RbfFeatures, greedy_action};

/// The version of the `policies.json` layout; readers refuse any other.
pub const POLICIES_VERSION: u32 = 1;

/// The resolved feature map as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeatureRecord {
    /// Always `rbf`.
    pub kind: String,
    /// A.
    pub actions: usize,
    /// k.
    pub state_dim: usize,
    /// B = [constant] + C, one action's block.
    pub block_len: usize,
    /// d = A·B.
    pub dim: usize,
    /// Whether each block starts with the constant 1.
    pub constant: bool,
    /// c_i, C × k.
    pub centres: Vec<Vec<f64>>,
    /// w_j, k.
    pub widths: Vec<f64>,
}

/// One task under one method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskPolicyRecord {
    /// The task's name in the file.
    pub name: String,
    /// Its class under the method.
    pub class: usize,
    /// ŵ, length d, block by block (action 0's block first).
    pub weights: Vec<f64>,
}

/// One method's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodRecord {
    /// `stl`, `scmtl` or `mcmtl`.
    pub method: Method,
    /// Number of classes at the last step (K for MCMTL).
    pub classes: usize,
    /// Per task, in file order.
    pub tasks: Vec<TaskPolicyRecord>,
    /// One entry per policy-iteration step.
    pub iterations: Vec<StepRecord>,
    /// MCMTL's partition among its kept draws (MCMTL only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<PartitionOutput>,
    /// MCMTL's co-clustering `P_ij` of the kept draws, row by row (MCMTL only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub co_clustering: Option<Vec<Vec<f64>>>,
}

/// `policies.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policies {
    /// [`POLICIES_VERSION`].
    pub version: u32,
    /// φ.
    pub features: FeatureRecord,
    /// γ.
    pub gamma: f64,
    /// The seed of the run.
    pub seed: u64,
    /// The model of every method.
    pub model: ModelSettings,
    /// Task names, in file order.
    pub tasks: Vec<String>,
    /// The `class` column's labels, if given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_classes: Option<Vec<String>>,
    /// One per method run.
    pub methods: Vec<MethodRecord>,
    /// New tasks learnt alone and under the transferred prior (`learn --new`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub new_tasks: Option<NewTasksRecord>,
}

/// One task's greedy policy, ready to act.
#[derive(Debug, Clone)]
pub struct TaskPolicy {
    features: RbfFeatures,
    weights: Vec<f64>,
}

impl TaskPolicy {
    /// `argmax_a φ(s, a)ᵀ w` (ties to the lowest action) in `state` (length k).
    pub fn act(&self, state: &[f64]) -> Result<usize> {
        if state.len() != self.features.state_dim() {
            return Err(Error::invalid(
                "state",
                format!(
                    "has {} entries, expected k = {}",
                    state.len(),
                    self.features.state_dim()
                ),
            ));
        }
        let mut block = vec![0.0; self.features.block_len()];
        self.features.block(state, &mut block);
        Ok(greedy_action(&self.weights, &block))
    }
}

impl Policies {
    /// The record of a finished run.
    pub fn of(problem: &LearnProblem, result: &LearnResult) -> Self {
        let config = problem.features.config();
        let methods = result
            .methods
            .iter()
            .map(|r| {
                let partition = r.mcmtl.as_ref().and_then(|fit| {
                    PartitionOutput::of(fit, problem.settings.mcmtl.averaging.point)
                });
                let co_clustering = r.mcmtl.as_ref().filter(|f| !f.kept.is_empty()).map(|fit| {
                    let p = fit.kept.co_clustering();
                    p.row_iter()
                        .map(|row| row.iter().copied().collect())
                        .collect()
                });
                MethodRecord {
                    method: r.method,
                    classes: r.records.last().map_or(0, |s| s.classes),
                    tasks: problem
                        .names
                        .iter()
                        .zip(&r.weights)
                        .zip(&r.classes)
                        .map(|((name, w), &class)| TaskPolicyRecord {
                            name: name.clone(),
                            class,
                            weights: w.iter().copied().collect(),
                        })
                        .collect(),
                    iterations: r.records.clone(),
                    partition,
                    co_clustering,
                }
            })
            .collect();
        Policies {
            version: POLICIES_VERSION,
            features: FeatureRecord {
                kind: "rbf".into(),
                actions: problem.features.actions(),
                state_dim: problem.features.state_dim(),
                block_len: problem.features.block_len(),
                dim: problem.features.dim(),
                constant: config.constant,
                centres: config.centres,
                widths: config.widths,
            },
            gamma: problem.settings.gamma,
            seed: problem.seed,
            model: problem.settings.mcmtl.model,
            tasks: problem.names.clone(),
            true_classes: problem.class_labels.clone(),
            methods,
            new_tasks: None,
        }
    }

    /// Parses `policies.json` text; a wrong version or shape names the field.
    pub fn parse(text: &str) -> Result<Self> {
        let policies: Policies = serde_json::from_str(text)
            .map_err(|e| Error::invalid("policies.json", e.to_string()))?;
        if policies.version != POLICIES_VERSION {
            return Err(Error::invalid(
                "policies.json: version",
                format!(
                    "{} is not the version {POLICIES_VERSION} this build reads",
                    policies.version
                ),
            ));
        }
        Ok(policies)
    }

    /// Reads `policies.json` from `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path.display(), &e))?;
        Self::parse(&text)
    }

    /// The greedy policy of `task` under `method`.
    pub fn policy(&self, method: Method, task: &str) -> Result<TaskPolicy> {
        let record = self
            .methods
            .iter()
            .find(|m| m.method == method)
            .ok_or_else(|| Error::invalid("method", format!("{method} was not run")))?;
        let task = record
            .tasks
            .iter()
            .find(|t| t.name == task)
            .ok_or_else(|| Error::invalid("task", format!("no task '{task}'")))?;
        let config = RbfConfig {
            centres: self.features.centres.clone(),
            widths: self.features.widths.clone(),
            constant: self.features.constant,
        };
        let features = RbfFeatures::new(&config, self.features.actions)?;
        if task.weights.len() != features.dim() {
            return Err(Error::invalid(
                "weights",
                format!(
                    "{} entries, expected d = {}",
                    task.weights.len(),
                    features.dim()
                ),
            ));
        }
        Ok(TaskPolicy {
            features,
            weights: task.weights.clone(),
        })
    }
}

/// `tasks.csv`: per task its name, MCMTL's class (if run), the true class (if given), its
/// transitions and, per method, the mean over its sample states of `max_a Q(s, a)`.
pub fn tasks_csv(problem: &LearnProblem, result: &LearnResult) -> String {
    let mcmtl = result.methods.iter().find(|m| m.method == Method::Mcmtl);
    let mut out = String::from("task,class_found,true_class,transitions");
    for m in &result.methods {
        let _ = write!(out, ",mean_max_q_{}", m.method.to_string().to_lowercase());
    }
    out.push('\n');
    for (t, name) in problem.names.iter().enumerate() {
        let found = mcmtl.map_or(String::new(), |m| m.classes[t].to_string());
        let truth = problem.class_labels.as_ref().map_or("", |c| c[t].as_str());
        let task = &problem.tasks[t];
        let _ = write!(
            out,
            "{},{found},{},{}",
            csv_field(name),
            csv_field(truth),
            task.len()
        );
        for m in &result.methods {
            let w = m.weights[t].as_slice();
            let b = task.block_len();
            let total: f64 = (0..task.len())
                .map(|i| {
                    let block = task.block(i);
                    (0..task.actions())
                        .map(|a| {
                            w[a * b..(a + 1) * b]
                                .iter()
                                .zip(block)
                                .map(|(w, f)| w * f)
                                .sum::<f64>()
                        })
                        .fold(f64::NEG_INFINITY, f64::max)
                })
                .sum();
            let _ = write!(out, ",{:?}", total / task.len() as f64);
        }
        out.push('\n');
    }
    out
}

/// A CSV field, quoted when it holds a comma, quote or line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The figures: the per-step policy change of every method, and MCMTL's classes beside the
/// true ones.
pub fn figures(problem: &LearnProblem, result: &LearnResult) -> Vec<(&'static str, Figure)> {
    let subtitle = format!(
        "{} tasks, d = {}, γ = {}, seed {}",
        problem.names.len(),
        problem.features.dim(),
        problem.settings.gamma,
        problem.seed
    );
    let mut chart = LineChart::new(
        "Greedy actions changed by each step",
        "policy-iteration step",
        "fraction of sample states",
    );
    for m in &result.methods {
        let points = m
            .records
            .iter()
            .filter_map(|r| r.policy_change.map(|c| Point::exact(r.iteration as f64, c)))
            .collect();
        chart
            .series
            .push(Series::line(m.method.to_string(), points).styled(m.method.index()));
    }
    let mut out = vec![(
        "policy-change",
        Figure::single("Policy change", subtitle.clone(), chart),
    )];
    if let Some(m) = result.methods.iter().find(|m| m.method == Method::Mcmtl) {
        let mut rows = vec![(
            "MCMTL".to_string(),
            m.classes.iter().map(|&c| Some(c)).collect(),
        )];
        if let Some(truth) = problem.true_classes() {
            rows.push((
                "true class".to_string(),
                truth.into_iter().map(Some).collect(),
            ));
        }
        let strip = Strip {
            caption: "Classes of the tasks".into(),
            rows,
        };
        out.push((
            "classes",
            Figure {
                title: "MCMTL classes".into(),
                subtitle,
                panels: vec![Panel::Strip(strip)],
                columns: 1,
            },
        ));
    }
    out
}

/// The Markdown summary printed on stdout, with the new tasks' section when given.
pub fn markdown(
    problem: &LearnProblem,
    result: &LearnResult,
    new: Option<&NewTasksRecord>,
) -> String {
    let f = &problem.features;
    let mut out = String::from("# bmtl learn\n\n");
    let transitions: usize = problem.tasks.iter().map(|t| t.len()).sum();
    let _ = writeln!(
        out,
        "{} tasks, {transitions} transitions; k = {}, A = {}, φ: {} RBFs{} per action (d = {}); γ = {}, {} steps, seed {}.\n",
        problem.names.len(),
        f.state_dim(),
        f.actions(),
        f.block_len() - usize::from(f.config().constant),
        if f.config().constant {
            " + constant"
        } else {
            ""
        },
        f.dim(),
        problem.settings.gamma,
        problem.settings.iterations,
        problem.seed
    );
    out.push_str("| method | classes | policy change, last step | ARI |\n|---|---|---|---|\n");
    for m in &result.methods {
        let last = m.records.last();
        let change = last
            .and_then(|r| r.policy_change)
            .map_or("–".into(), |c| format!("{:.2} %", 100.0 * c));
        let ari = last
            .and_then(|r| r.ari)
            .map_or("–".into(), |a| format!("{a:.3}"));
        let _ = writeln!(
            out,
            "| {} | {} | {change} | {ari} |",
            m.method,
            last.map_or(0, |r| r.classes)
        );
    }
    if let Some(m) = result.methods.iter().find(|m| m.method == Method::Mcmtl) {
        out.push_str("\nMCMTL classes:\n\n");
        let k = m.classes.iter().max().map_or(0, |c| c + 1);
        for c in 0..k {
            let members: Vec<&str> = m
                .classes
                .iter()
                .enumerate()
                .filter(|&(_, &x)| x == c)
                .map(|(t, _)| problem.names[t].as_str())
                .collect();
            let _ = writeln!(out, "- class {c}: {}", members.join(", "));
        }
    }
    if let Some(new) = new {
        new_tasks_markdown(&mut out, new);
    }
    out
}

/// The new tasks' section: each learner's policy change at its last step, then per new task
/// the transferred learners' most probable class.
fn new_tasks_markdown(out: &mut String, new: &NewTasksRecord) {
    let _ = writeln!(
        out,
        "\n## New tasks ({}), docs/model.md §10.14\n\n| learner | policy change, last step |\n|---|---|",
        new.tasks.len()
    );
    for l in &new.learners {
        let change = l
            .policy_change
            .last()
            .copied()
            .flatten()
            .map_or("–".into(), |c| format!("{:.2} %", 100.0 * c));
        let _ = writeln!(out, "| {} | {change} |", l.learner);
    }
    for l in new
        .learners
        .iter()
        .filter(|l| l.tasks.iter().any(|t| t.classes.is_some()))
    {
        let _ = writeln!(out, "\n{} — most probable class per new task:\n", l.learner);
        for t in &l.tasks {
            let best = t
                .classes
                .iter()
                .flatten()
                .max_by(|a, b| a.probability.total_cmp(&b.probability));
            if let Some(best) = best {
                let class = best
                    .class
                    .map_or("a new class".to_string(), |c| format!("class {c}"));
                let _ = writeln!(out, "- {}: {class} (p = {:.3})", t.name, best.probability);
            }
        }
    }
}

/// Writes `policies.json`, `tasks.csv`, the figures and `summary.md` into a temporary
/// directory beside `dir`, then renames it to `dir`: a reader sees the old outputs or the
/// new ones, never a mix. An existing `dir` is replaced only if it is empty or a previous
/// output (holds `policies.json`), so no unrelated directory is ever removed.
pub fn write_dir(
    dir: &Path,
    problem: &LearnProblem,
    result: &LearnResult,
    new: Option<&NewTasksRecord>,
) -> Result<()> {
    let name = dir
        .file_name()
        .ok_or_else(|| Error::invalid("out", format!("{} names no directory", dir.display())))?;
    let sibling = |tag: &str| -> PathBuf {
        dir.with_file_name(format!(
            ".{}.{tag}-{}",
            name.to_string_lossy(),
            std::process::id()
        ))
    };
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .map_err(|e| Error::io(dir.display(), &e))?
            .next()
            .is_none();
        if !empty && !dir.join("policies.json").is_file() {
            return Err(Error::invalid(
                "out",
                format!(
                    "{} exists and holds no policies.json: not replaced (choose a new or empty directory)",
                    dir.display()
                ),
            ));
        }
    }
    let temp = sibling("tmp");
    let write = || -> Result<()> {
        std::fs::create_dir_all(&temp).map_err(|e| Error::io(temp.display(), &e))?;
        let policies = Policies {
            new_tasks: new.cloned(),
            ..Policies::of(problem, result)
        };
        let policies = serde_json::to_string_pretty(&policies)
            .map_err(|e| Error::Internal(format!("cannot serialise policies.json: {e}")))?;
        let file = |name: &str, bytes: &[u8]| {
            let path = temp.join(name);
            write_atomic(&path, bytes).map_err(|e| Error::io(path.display(), &e))
        };
        file("policies.json", policies.as_bytes())?;
        file("tasks.csv", tasks_csv(problem, result).as_bytes())?;
        file("summary.md", markdown(problem, result, new).as_bytes())?;
        for (stem, figure) in figures(problem, result) {
            files::write_figure(&temp, stem, &figure)?;
        }
        if dir.exists() {
            let old = sibling("old");
            std::fs::rename(dir, &old).map_err(|e| Error::io(dir.display(), &e))?;
            std::fs::rename(&temp, dir).map_err(|e| Error::io(dir.display(), &e))?;
            std::fs::remove_dir_all(&old).map_err(|e| Error::io(old.display(), &e))
        } else {
            std::fs::rename(&temp, dir).map_err(|e| Error::io(dir.display(), &e))
        }
    };
    write().inspect_err(|_| {
        // Nothing may be left half-written; the temporary directory may not exist.
        let _ = std::fs::remove_dir_all(&temp);
    })
}
