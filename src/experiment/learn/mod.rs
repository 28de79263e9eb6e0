//! `bmtl-tui learn` (docs/learn.md): multi-task policy iteration — STL, SCMTL, MCMTL — on a
//! user's own discrete-action tasks, from a CSV of logged transitions.
//!
//! [`LearnConfig::validate`] turns the file and the raw settings into a [`LearnProblem`]
//! (tasks with their feature blocks, the resolved feature map, policy-iteration settings);
//! [`MethodRun`] steps one method through the one policy-iteration loop of
//! [`crate::rl::PolicyIteration`], reporting each step, so a front end can drive it step by
//! step; [`run_learn`] runs every method and [`output`] writes the results.

pub mod csv;
pub mod output;
mod run;
mod transfer;

pub use run::{
    LearnObserver, LearnResult, MethodResult, MethodRun, NoLearnObserver, StepRecord, run_learn,
};
pub use transfer::{
    NewLearner, NewLearnerRecord, NewTaskRecord, NewTasks, NewTasksRecord, learn_new_tasks,
};

use crate::error::{Error, Result};
use crate::experiment::learn::csv::TransitionsFile;
use crate::inference::{EmSettings, McmtlSettings, Method};
use crate::model::Hyperprior;
use crate::rl::{FeaturedSamples, PolicyIterationSettings, RbfConfig, RbfFeatures};

/// The fewest transitions a task may have.
pub const MIN_TASK_TRANSITIONS: usize = 2;

/// The hyper-prior of every method (docs/learn.md): the paper's pendulum values (Table 2)
/// for any d — `μ0 = 0, k0 = 1, ν0 = d, Σ0 = 30·I, α0 = 1.1, β0 = 0.75`.
pub fn default_prior(dim: usize) -> Result<Hyperprior> {
    Hyperprior::isotropic(dim, 1.0, dim as f64, 30.0, 1.1, 0.75)
}

/// How φ is chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum FeatureChoice {
    /// A grid of this many points per state dimension over the 5 %–95 % quantiles.
    Grid {
        /// G ≥ 1.
        points: usize,
    },
    /// Explicit centres and widths (a features file).
    Explicit(RbfConfig),
}

/// The raw settings of a `learn` run.
#[derive(Debug, Clone)]
pub struct LearnConfig {
    /// The feature map.
    pub features: FeatureChoice,
    /// A, or `None` for the largest action seen + 1.
    pub actions: Option<usize>,
    /// The methods run, each on the same samples.
    pub methods: Vec<Method>,
    /// Policy-iteration steps, ≥ 1.
    pub iterations: usize,
    /// γ ∈ [0, 1).
    pub gamma: f64,
    /// MCMTL's settings; `model` is every method's model.
    pub mcmtl: McmtlSettings,
    /// The seed of every random stream (step 1's next actions, MCMTL's sampler).
    pub seed: u64,
}

/// Validated tasks and settings: everything a run needs.
#[derive(Debug, Clone)]
pub struct LearnProblem {
    /// Task names, in order of first appearance in the file.
    pub names: Vec<String>,
    /// The `class` labels, if the file has them.
    pub class_labels: Option<Vec<String>>,
    /// The tasks' samples with their feature blocks.
    pub tasks: Vec<FeaturedSamples>,
    /// The resolved feature map.
    pub features: RbfFeatures,
    /// The policy-iteration settings of every method.
    pub settings: PolicyIterationSettings,
    /// The methods.
    pub methods: Vec<Method>,
    /// The seed.
    pub seed: u64,
}

impl LearnProblem {
    /// The true classes as indices (labels numbered by first appearance), if known.
    pub fn true_classes(&self) -> Option<Vec<usize>> {
        self.class_labels.as_ref().map(|labels| {
            let mut seen: Vec<&String> = Vec::new();
            labels
                .iter()
                .map(|l| match seen.iter().position(|s| *s == l) {
                    Some(i) => i,
                    None => {
                        seen.push(l);
                        seen.len() - 1
                    }
                })
                .collect()
        })
    }
}

impl LearnConfig {
    /// Checks the settings against `file` (read from `origin`) and builds the problem.
    /// Errors name the field (`method`, `actions`, `rbf_grid`, `features`, `gamma`, …) or,
    /// for the data, `origin` with the task and its first line.
    pub fn validate(&self, file: &TransitionsFile, origin: &str) -> Result<LearnProblem> {
        if self.methods.is_empty() {
            return Err(Error::invalid("method", "no method given"));
        }
        for (m, task) in file.tasks.iter().enumerate() {
            if task.len() < MIN_TASK_TRANSITIONS {
                return Err(Error::invalid(
                    origin,
                    format!(
                        "task '{}' (line {}) has {} transition; every task needs ≥ {MIN_TASK_TRANSITIONS}",
                        file.names[m],
                        file.first_lines[m],
                        task.len()
                    ),
                ));
            }
        }
        let shared: Vec<Method> = self
            .methods
            .iter()
            .copied()
            .filter(|&m| m != Method::Stl)
            .collect();
        if file.tasks.len() < 2 && !shared.is_empty() {
            return Err(Error::invalid(
                "method",
                format!(
                    "{} shares what tasks have in common and needs ≥ 2 tasks; {origin} has 1 (use stl)",
                    shared[0]
                ),
            ));
        }
        let actions = match self.actions {
            None => file.max_action + 1,
            Some(0) => return Err(Error::invalid("actions", "must be ≥ 1")),
            Some(a) if file.max_action >= a => {
                return Err(Error::invalid(
                    "actions",
                    format!(
                        "{a}, but {origin} has action {} (actions are 0 … A − 1)",
                        file.max_action
                    ),
                ));
            }
            Some(a) => a,
        };
        let features = self.feature_map(file, actions)?;
        let tasks = file
            .tasks
            .iter()
            .map(|t| FeaturedSamples::new(t, &features))
            .collect::<Result<Vec<_>>>()?;
        let settings = PolicyIterationSettings {
            iterations: self.iterations,
            gamma: self.gamma,
            prior: default_prior(features.dim())?,
            em: EmSettings::default(),
            mcmtl: self.mcmtl,
        };
        settings.validate()?;
        Ok(LearnProblem {
            names: file.names.clone(),
            class_labels: file.classes.clone(),
            tasks,
            features,
            settings,
            methods: self.methods.clone(),
            seed: self.seed,
        })
    }

    /// The feature map: the given centres, or the quantile grid of every task's states.
    fn feature_map(&self, file: &TransitionsFile, actions: usize) -> Result<RbfFeatures> {
        let k = file.tasks[0].state_dim();
        match &self.features {
            FeatureChoice::Explicit(config) => {
                if config.widths.len() != k {
                    return Err(Error::invalid(
                        "features",
                        format!(
                            "{} widths (state dimensions) but the transitions have k = {k} (s_0 … s_{})",
                            config.widths.len(),
                            k - 1
                        ),
                    ));
                }
                RbfFeatures::new(config, actions).map_err(|e| match e {
                    Error::Invalid(inner) => {
                        Error::invalid("features", format!("{}: {}", inner.field, inner.problem))
                    }
                    other => other,
                })
            }
            FeatureChoice::Grid { points } => {
                let (low, high): (Vec<f64>, Vec<f64>) = (0..k)
                    .map(|j| {
                        let mut values: Vec<f64> = file
                            .tasks
                            .iter()
                            .flat_map(|t| t.states().iter().skip(j).step_by(k).copied())
                            .collect();
                        values.sort_by(f64::total_cmp);
                        (quantile(&values, 0.05), quantile(&values, 0.95))
                    })
                    .unzip();
                RbfFeatures::grid(actions, &low, &high, *points)
            }
        }
    }
}

/// The `p`-quantile of sorted values, interpolating linearly between order statistics at
/// position `p·(n − 1)` (numpy's default).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let position = p * (sorted.len() - 1) as f64;
    let (below, fraction) = (position.floor() as usize, position.fract());
    match sorted.get(below + 1) {
        Some(&above) => sorted[below] + fraction * (above - sorted[below]),
        None => sorted[below],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert_eq!(quantile(&v, 0.05), 5.0);
        assert_eq!(quantile(&v, 0.95), 95.0);
        assert_eq!(quantile(&[1.0, 2.0], 0.5), 1.5);
        assert_eq!(quantile(&[3.0], 0.95), 3.0);
    }

    #[test]
    fn the_default_prior_is_table_2_at_d_30() {
        let pendulum = crate::experiment::paper::PENDULUM_PRIOR
            .hyperprior()
            .unwrap();
        assert_eq!(
            format!("{:?}", default_prior(30).unwrap()),
            format!("{pendulum:?}")
        );
    }
}
