//! `bmtl-tui fit`: tasks read from JSON, fitted by STL, SCMTL or MCMTL, written as JSON.
//!
//! The input format (docs/formats.md):
//! `{"noise": "white"|"lstd", "gamma": 0.0, "hyperprior": {...}, "tasks": [{"name", "features",
//! "targets", "next_features", "absorbing"}]}`; `hyperprior`, `gamma`, `name`,
//! `next_features` and `absorbing` are optional.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::fit_transfer::{NewTaskOutput, NewTasks, transfer_new};
use crate::inference::{
    ClassFit, GibbsTraceEntry, Learner, McmtlFit, McmtlSettings, Method, NoObserver, PointPartition,
};
use crate::model::{
    Hyperprior, HyperpriorConfig, ModelSettings, NoiseModel, TaskStats, Transitions,
};

/// The raw JSON input of `fit`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitInput {
    /// The noise model.
    pub noise: NoiseModel,
    /// γ ∈ [0, 1); 0 for supervised regression.
    #[serde(default)]
    pub gamma: f64,
    /// The hyper-prior; default μ0 = 0, k0 = 1, ν0 = d, Σ0 = 10·I, α0 = 2, β0 = 1.
    #[serde(default)]
    pub hyperprior: Option<HyperpriorConfig>,
    /// The tasks.
    pub tasks: Vec<TaskInput>,
}

/// One task of the input.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskInput {
    /// A name for the output; default `task<i>`.
    #[serde(default)]
    pub name: Option<String>,
    /// φ(x_n), one row per sample.
    pub features: Vec<Vec<f64>>,
    /// r_n (or y_n), one per sample.
    pub targets: Vec<f64>,
    /// φ(x'_n), one row per sample; absent: supervised rows, Ψ = features.
    #[serde(default)]
    pub next_features: Option<Vec<Vec<f64>>>,
    /// Whether x'_n is absorbing; absent: none is.
    #[serde(default)]
    pub absorbing: Option<Vec<bool>>,
}

/// Validated tasks, ready for inference.
#[derive(Debug, Clone)]
pub struct FitData {
    /// Task names, in input order.
    pub names: Vec<String>,
    /// Their statistics.
    pub stats: Vec<TaskStats>,
    /// The hyper-prior.
    pub prior: Hyperprior,
}

impl FitInput {
    /// Checks every field and builds the statistics; errors name the field
    /// (`tasks[2].features[4]`, `gamma`, `hyperprior.nu0`, …).
    pub fn validate(&self) -> Result<FitData> {
        let d = self
            .tasks
            .first()
            .and_then(|t| t.features.first())
            .map_or(0, Vec::len);
        let (names, stats) = self.task_stats(d, "the length of tasks[0].features[0]")?;
        let prior = match &self.hyperprior {
            Some(cfg) => {
                let prior = cfg.validate()?;
                if prior.dim() != d {
                    return Err(Error::invalid(
                        "hyperprior.mu0",
                        format!(
                            "has {} entries, expected d = {d} (the feature count)",
                            prior.dim()
                        ),
                    ));
                }
                prior
            }
            None => Hyperprior::default_for_dim(d)?,
        };
        Ok(FitData {
            names,
            stats,
            prior,
        })
    }

    /// New tasks to transfer to (`fit --new`): the checks of [`FitInput::validate`], with
    /// `d` the training tasks' feature count; a hyper-prior here is refused (it is the
    /// training file's).
    pub fn validate_new(&self, d: usize) -> Result<(Vec<String>, Vec<TaskStats>)> {
        if self.hyperprior.is_some() {
            return Err(Error::invalid(
                "hyperprior",
                "belongs to the training tasks' file, not to the new tasks'",
            ));
        }
        self.task_stats(d, "d of the training tasks")
    }

    /// The names and statistics of the tasks, every row of length `d` (`source` says where
    /// d comes from, for the messages).
    fn task_stats(&self, d: usize, source: &str) -> Result<(Vec<String>, Vec<TaskStats>)> {
        if !(self.gamma.is_finite() && (0.0..1.0).contains(&self.gamma)) {
            return Err(Error::invalid(
                "gamma",
                format!("{} must be in [0, 1)", self.gamma),
            ));
        }
        if self.tasks.is_empty() {
            return Err(Error::invalid("tasks", "must hold at least one task"));
        }
        let mut names = Vec::new();
        let mut stats = Vec::new();
        for (i, task) in self.tasks.iter().enumerate() {
            let field = format!("tasks[{i}]");
            let n = task.features.len();
            let features = matrix(&task.features, d, source, &format!("{field}.features"))?;
            if task.targets.len() != n {
                return Err(Error::invalid(
                    format!("{field}.targets"),
                    format!(
                        "has {} entries, expected {n} (one per feature row)",
                        task.targets.len()
                    ),
                ));
            }
            let next_features = match &task.next_features {
                Some(rows) => {
                    if rows.len() != n {
                        return Err(Error::invalid(
                            format!("{field}.next_features"),
                            format!("has {} rows, expected {n}", rows.len()),
                        ));
                    }
                    matrix(rows, d, source, &format!("{field}.next_features"))?
                }
                None => DMatrix::zeros(n, d),
            };
            let absorbing = match &task.absorbing {
                Some(flags) if flags.len() != n => {
                    return Err(Error::invalid(
                        format!("{field}.absorbing"),
                        format!("has {} entries, expected {n}", flags.len()),
                    ));
                }
                Some(flags) => flags.clone(),
                None => vec![task.next_features.is_none(); n],
            };
            let transitions = Transitions {
                features,
                next_features,
                absorbing,
                rewards: DVector::from_vec(task.targets.clone()),
            };
            let s = TaskStats::from_transitions(&transitions, self.gamma, self.noise)
                .map_err(|e| Error::invalid(field.clone(), e.to_string()))?;
            stats.push(s);
            names.push(task.name.clone().unwrap_or_else(|| format!("task{i}")));
        }
        Ok((names, stats))
    }
}

/// Rows → an N×d matrix, rejecting empty, ragged or non-finite rows (`source`: where d
/// comes from, for the message).
fn matrix(rows: &[Vec<f64>], d: usize, source: &str, field: &str) -> Result<DMatrix<f64>> {
    if rows.is_empty() {
        return Err(Error::invalid(field, "must hold at least one row"));
    }
    if d == 0 {
        return Err(Error::invalid(
            format!("{field}[0]"),
            "rows must not be empty",
        ));
    }
    for (r, row) in rows.iter().enumerate() {
        if row.len() != d {
            return Err(Error::invalid(
                format!("{field}[{r}]"),
                format!("has {} entries, expected {d} ({source})", row.len()),
            ));
        }
        if let Some(c) = row.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(
                format!("{field}[{r}][{c}]"),
                "must be finite",
            ));
        }
    }
    Ok(DMatrix::from_fn(rows.len(), d, |r, c| rows[r][c]))
}

/// The JSON output of `fit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitOutput {
    /// The method run.
    pub method: Method,
    /// The seed (used by MCMTL's Gibbs sampler).
    pub seed: u64,
    /// τ, for MCMTL.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
    /// The model (docs/model.md §10); omitted for the paper's model.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// The empirical-Bayes hyper-prior scale s (docs/model.md §10.3); omitted when fixed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub prior_scale: Option<f64>,
    /// Per task: posterior mean and covariance of the weights, and its class.
    pub tasks: Vec<TaskOutput>,
    /// Per class: members and parameters θ = (μ, Σ, σ²), with its EM report.
    pub classes: Vec<ClassOutput>,
    /// Σ over classes of the final EM objective L(θ).
    pub objective: f64,
    /// The largest number of EM iterations any class used.
    pub em_iterations: usize,
    /// Whether every class's EM met the tolerance (rather than the cap).
    pub converged: bool,
    /// K and the log joint after every Gibbs sweep (MCMTL only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub gibbs_trace: Vec<GibbsTraceEntry>,
    /// The co-clustering matrix `P_ij` of the kept draws, row by row (MCMTL only;
    /// docs/model.md §10.5), written only up to [`CO_CLUSTERING_MAX_TASKS`] tasks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub co_clustering: Option<Vec<Vec<f64>>>,
    /// The returned partition and how it was chosen (MCMTL only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<PartitionOutput>,
    /// Transfer to the tasks of `--new` (SCMTL, MCMTL; docs/model.md §10.12), in their order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub new_tasks: Vec<NewTaskOutput>,
}

/// MCMTL's returned partition among its kept draws (docs/model.md §10.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartitionOutput {
    /// `binder` (least Binder loss) or `last-draw`.
    pub rule: PointPartition,
    /// Each task's class, labelled by first appearance (as `tasks[].class`).
    pub labels: Vec<usize>,
    /// Its Binder loss `Σ_{i<j} |1[c_i = c_j] − P_ij|`: the expected number of task pairs
    /// on which it disagrees with a posterior draw.
    pub binder_loss: f64,
    /// L, the number of kept draws.
    pub kept_draws: usize,
    /// How many of them are distinct partitions.
    pub distinct_draws: usize,
    /// The thinning Δ of the kept draws: `--thin`, doubled as often as the label budget
    /// needed ([`crate::inference::averaging::KEPT_LABEL_BUDGET`]).
    pub thin_used: usize,
}

/// The most covariance entries `fit` writes (`tasks[].cov` and `classes[].sigma`, d² each):
/// about 100 MB of JSON. Above, `fit` refuses before fitting unless told to write the means
/// only.
pub const COVARIANCE_MAX_ENTRIES: u128 = 4_000_000;

/// Features or targets of this magnitude and beyond lose precision in the factorisations
/// (their squares enter the Gram matrices): `fit` warns, and names them in the hint of a
/// failed factorisation.
pub const ROUND_OFF_MAGNITUDE: f64 = 1e8;

/// Hyper-prior values `k0`, `alpha0`, `beta0` and the diagonal of `Σ0` below this are near
/// the smallest normal f64 (≈ 2.2e-308): the prior's matrices and ratios lose precision.
pub const TINY_PRIOR_VALUE: f64 = 1e-100;

/// The most tasks for which `fit` writes the M×M `co_clustering` matrix (10⁶ entries, about
/// 20 MB of JSON); above, it is omitted.
pub const CO_CLUSTERING_MAX_TASKS: usize = 1000;

impl FitData {
    /// The number of covariance entries a fit by `method` writes at most: d² for each task
    /// and each class (one class for SCMTL, at most one per task otherwise).
    pub fn covariance_entries(&self, method: Method) -> u128 {
        let d = self.prior.dim() as u128;
        let tasks = self.stats.len() as u128;
        let classes = if method == Method::Scmtl { 1 } else { tasks };
        d * d * (tasks + classes)
    }
}

impl FitInput {
    /// The largest |value| among the features, next features and targets.
    pub fn largest_magnitude(&self) -> f64 {
        let rows = |rows: &[Vec<f64>]| rows.iter().flatten().fold(0.0, |a: f64, v| a.max(v.abs()));
        self.tasks
            .iter()
            .map(|t| {
                let next = t.next_features.as_deref().map_or(0.0, rows);
                let targets = t.targets.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
                rows(&t.features).max(next).max(targets)
            })
            .fold(0.0, f64::max)
    }

    /// The hyper-prior's fields with a value below [`TINY_PRIOR_VALUE`] (`k0`, `alpha0`,
    /// `beta0`, `sigma0[i][i]`), each with its value.
    pub fn tiny_prior_values(&self) -> Vec<(String, f64)> {
        let Some(p) = &self.hyperprior else {
            return Vec::new();
        };
        let diagonal = p
            .sigma0
            .iter()
            .enumerate()
            .filter_map(|(i, row)| row.get(i).map(|&v| (format!("sigma0[{i}][{i}]"), v)));
        [("k0", p.k0), ("alpha0", p.alpha0), ("beta0", p.beta0)]
            .into_iter()
            .map(|(name, v)| (name.to_string(), v))
            .chain(diagonal)
            .filter(|(_, v)| v.abs() < TINY_PRIOR_VALUE)
            .collect()
    }

    /// What a failed factorisation most likely comes from, for the error message: a tiny
    /// hyper-prior, or features and targets of [`ROUND_OFF_MAGNITUDE`] and beyond.
    pub fn numerical_hint(&self) -> Option<String> {
        let tiny = self.tiny_prior_values();
        if !tiny.is_empty() {
            let named: Vec<String> = tiny
                .iter()
                .map(|(name, v)| format!("hyperprior.{name} = {v:e}"))
                .collect();
            return Some(format!(
                "{} {} below {TINY_PRIOR_VALUE:e}, near the smallest f64: the prior's \
                 matrices lose their precision; larger values avoid this",
                named.join(", "),
                if tiny.len() == 1 { "is" } else { "are" }
            ));
        }
        let largest = self.largest_magnitude();
        (largest >= ROUND_OFF_MAGNITUDE).then(|| {
            format!(
                "features or targets reach {largest:e}; from about {ROUND_OFF_MAGNITUDE:e} on \
                 this is round-off: rescaling the targets (and the prior with them) helps"
            )
        })
    }
}

impl PartitionOutput {
    /// The partition of an MCMTL fit, `None` if it kept no draws.
    pub fn of(fit: &McmtlFit, rule: PointPartition) -> Option<Self> {
        (!fit.kept.is_empty()).then(|| PartitionOutput {
            rule,
            labels: fit.assignment.clone(),
            binder_loss: fit.kept.binder_loss(&fit.assignment),
            kept_draws: fit.kept.len(),
            distinct_draws: fit.kept.distinct().count(),
            thin_used: fit.kept.thin_used(),
        })
    }
}

/// One task of the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskOutput {
    /// The input name.
    pub name: String,
    /// μ_w.
    pub mean: Vec<f64>,
    /// Σ_w, row by row; omitted when the covariances are not written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cov: Option<Vec<Vec<f64>>>,
    /// Index into `classes`.
    pub class: usize,
    /// The task's own σ²_m under noise scope `task` (docs/model.md §10.1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma2: Option<f64>,
}

/// One class of the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassOutput {
    /// Task indices.
    pub members: Vec<usize>,
    /// μ.
    pub mu: Vec<f64>,
    /// Σ, row by row; omitted when the covariances are not written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma: Option<Vec<Vec<f64>>>,
    /// σ².
    pub sigma2: f64,
    /// This class's final EM objective.
    pub objective: f64,
    /// This class's EM iterations.
    pub em_iterations: usize,
    /// Whether this class's EM converged.
    pub converged: bool,
}

/// Runs `method` on validated data, then transfers to the `new` tasks if any. `settings` is
/// used by MCMTL (and its `em` by all); the tasks' and classes' d × d covariances are written
/// when `covariances` holds.
pub fn run_fit(
    data: &FitData,
    new: Option<&NewTasks>,
    method: Method,
    settings: &McmtlSettings,
    seed: u64,
    covariances: bool,
) -> Result<FitOutput> {
    settings.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let fit =
        Learner::new(&data.prior, settings).fit(method, &data.stats, &mut rng, &mut NoObserver)?;
    let new_tasks = match new {
        Some(new) => transfer_new(
            &fit,
            &data.stats,
            &data.prior,
            method,
            settings,
            new,
            covariances,
        )?,
        None => Vec::new(),
    };
    let (mut co_clustering, mut partition) = (None, None);
    if method == Method::Mcmtl {
        partition = PartitionOutput::of(&fit, settings.averaging.point);
        co_clustering = (partition.is_some() && data.stats.len() <= CO_CLUSTERING_MAX_TASKS)
            .then(|| rows(&fit.kept.co_clustering()));
    }
    let (tau, trace) = (fit.tau, fit.trace);
    let fits: Vec<(Vec<usize>, ClassFit)> = fit
        .classes
        .into_iter()
        .map(|c| (c.members, c.fit))
        .collect();
    let prior_scale = fits.first().and_then(|(_, fit)| fit.prior_scale);
    let mut tasks: Vec<Option<TaskOutput>> = vec![None; data.stats.len()];
    let mut classes = Vec::new();
    for (c, (members, fit)) in fits.iter().enumerate() {
        for (i, (&m, post)) in members.iter().zip(&fit.tasks).enumerate() {
            tasks[m] = Some(TaskOutput {
                sigma2: fit.task_noise.as_ref().map(|noise| noise[i]),
                name: data.names[m].clone(),
                mean: post.mean.iter().copied().collect(),
                cov: covariances.then(|| rows(&post.cov)),
                class: c,
            });
        }
        classes.push(ClassOutput {
            members: members.clone(),
            mu: fit.params.mean.iter().copied().collect(),
            sigma: covariances.then(|| rows(&fit.params.cov)),
            sigma2: fit.params.noise_var,
            objective: fit.report.objective(),
            em_iterations: fit.report.iterations,
            converged: fit.report.converged,
        });
    }
    Ok(FitOutput {
        method,
        seed,
        tau,
        model: settings.model,
        prior_scale,
        tasks: tasks.into_iter().flatten().collect(),
        objective: classes.iter().map(|c| c.objective).sum(),
        em_iterations: classes.iter().map(|c| c.em_iterations).max().unwrap_or(0),
        converged: classes.iter().all(|c| c.converged),
        classes,
        gibbs_trace: trace,
        co_clustering,
        partition,
        new_tasks,
    })
}

/// A matrix row by row, for JSON.
pub(crate) fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

#[cfg(test)]
mod tests;
