//! Settings of one dashboard / headless run: the raw [`RunConfig`] read from `--config FILE`
//! and the command line, and the validated [`JobConfig`] the worker runs (docs/model.md §8, §9);
//! a `transitions` run's [`JobConfig`] comes from its file instead
//! ([`crate::dashboard::jobs::TransitionsJob::new`]) and names it in [`TransitionsSource`].

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::paper;
use crate::model::{HyperpriorConfig, ModelSettings, Samples, Tau};

/// Which experiment the worker runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// Inverted-pendulum policy iteration with STL, SCMTL and MCMTL (docs/model.md §8).
    Pendulum,
    /// The regression benchmark (docs/model.md §7).
    Regression,
    /// `learn`'s policy iteration on the tasks of a transitions CSV (docs/learn.md).
    Transitions,
}

impl Scenario {
    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Pendulum => "pendulum",
            Scenario::Regression => "regression",
            Scenario::Transitions => "transitions",
        }
    }

    /// Whether the run is policy iteration (every scenario but the regression's one fit).
    pub fn iterates(self) -> bool {
        self != Scenario::Regression
    }
}

/// Where the tasks of a `transitions` run come from, and the settings `learn` resolved
/// from the file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransitionsSource {
    /// The transitions CSV as given to `--transitions`.
    pub file: String,
    /// The feature map as chosen: `rbf grid G` (G points per state dimension over the
    /// 5 %–95 % quantiles of the states used) or the features file.
    pub features: String,
    /// Actions A.
    pub actions: usize,
    /// State dimension k.
    pub state_dim: usize,
    /// Feature dimension d = A·B.
    pub dim: usize,
    /// The discount γ.
    pub gamma: f64,
    /// The `class` column's labels, true class c's at index c; `None` without the column.
    pub class_labels: Option<Vec<String>>,
    /// The file's tasks, in order of first appearance.
    pub tasks: Vec<FileTask>,
}

/// One task of a transitions file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileTask {
    /// Its name (the `task` column).
    pub name: String,
    /// Its transitions in the file; a run with N below it uses the first N.
    pub transitions: usize,
}

impl TransitionsSource {
    /// The transitions of the largest task: the largest N that changes anything.
    pub fn largest_task(&self) -> usize {
        self.tasks.iter().map(|t| t.transitions).max().unwrap_or(0)
    }
}

/// Allowed number of tasks M.
pub const TASKS_RANGE: std::ops::RangeInclusive<usize> = 2..=100;
/// Allowed number of samples per task N.
pub const SAMPLES_RANGE: std::ops::RangeInclusive<usize> = Samples::RANGE;
/// Allowed Dirichlet-process concentration τ.
pub const TAU_RANGE: std::ops::RangeInclusive<f64> = Tau::RANGE;

/// The raw settings of a run, every field optional (JSON of `--config FILE`, then flags).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Experiment (`--scenario`).
    pub scenario: Option<Scenario>,
    /// Number of tasks M (`--tasks`).
    pub tasks: Option<usize>,
    /// Samples (transitions) per task N (`--samples`).
    pub samples_per_task: Option<usize>,
    /// DP concentration τ (`--tau`).
    pub tau: Option<f64>,
    /// Seed of the whole run (`--seed`).
    pub seed: Option<u64>,
    /// Hyper-prior ψ; default: the paper's Table 2 for the pendulum.
    pub hyperprior: Option<HyperpriorConfig>,
    /// The model (`--model` and its option flags); default: `extended` for the pendulum, the
    /// paper's for the regression scenario.
    pub model: Option<ModelSettings>,
}

/// The validated settings of one run (without the seed, which the snapshot records apart).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobConfig {
    /// Experiment.
    pub scenario: Scenario,
    /// Number of tasks M.
    pub tasks: usize,
    /// Samples per task N.
    pub samples_per_task: usize,
    /// DP concentration τ.
    pub tau: f64,
    /// Number of policy-iteration steps (docs/model.md §8: 10).
    pub policy_iterations: usize,
    /// Outer MCMTL iterations n_outer (docs/model.md §8 Table 2: 10).
    pub n_outer: usize,
    /// Gibbs sweeps per task (docs/model.md §8 Table 2: 20).
    pub gibbs_per_task: usize,
    /// Hyper-prior ψ.
    pub hyperprior: HyperpriorConfig,
    /// The model of every learner (docs/model.md §10); omitted for the paper's model.
    #[serde(default, skip_serializing_if = "ModelSettings::is_paper")]
    pub model: ModelSettings,
    /// The file of a `transitions` run; absent for the built-in scenarios.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Box<TransitionsSource>>,
}

impl JobConfig {
    /// The sample counts N a run may use: [`SAMPLES_RANGE`], or for a `transitions` run
    /// 10 (or its largest task's count, if lower) up to its largest task's count.
    pub fn samples_range(&self) -> std::ops::RangeInclusive<usize> {
        match &self.source {
            Some(source) => {
                let largest = source.largest_task();
                (*SAMPLES_RANGE.start()).min(largest)..=largest
            }
            None => SAMPLES_RANGE,
        }
    }

    /// Checks a sample count N against [`JobConfig::samples_range`].
    pub fn check_samples(&self, samples: usize) -> Result<()> {
        check_in(samples, self.samples_range())
    }

    /// Whether the tasks have true classes: always for the built-in scenarios, for a
    /// `transitions` run when its file has a `class` column.
    pub fn has_true_classes(&self) -> bool {
        self.source
            .as_ref()
            .is_none_or(|s| s.class_labels.is_some())
    }
}

impl RunConfig {
    /// Parses `--config FILE` text; a malformed file names the line and column.
    pub fn from_json(text: &str, origin: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| {
            Error::invalid(
                origin,
                format!("line {}, column {}: {e}", e.line(), e.column()),
            )
        })
    }

    /// Fields set in `other` replace those of `self` (flags over the config file).
    pub fn overridden_by(self, other: RunConfig) -> RunConfig {
        RunConfig {
            scenario: other.scenario.or(self.scenario),
            tasks: other.tasks.or(self.tasks),
            samples_per_task: other.samples_per_task.or(self.samples_per_task),
            tau: other.tau.or(self.tau),
            seed: other.seed.or(self.seed),
            hyperprior: other.hyperprior.or(self.hyperprior),
            model: other.model.or(self.model),
        }
    }

    /// Checks every field against its range, filling defaults (M = 10, N = 300, seed 0;
    /// pendulum: τ = 2, Table 2 prior, 10 policy iterations, 20 sweeps per task, model `extended`, docs/model.md §8, §10.9;
    /// regression: τ = 3, Table 1 prior, one fit, 100 sweeps per task, the paper's model, docs/model.md §7), and returns
    /// the job settings and the seed.
    pub fn validate(&self) -> Result<(JobConfig, u64)> {
        let scenario = self.scenario.unwrap_or(Scenario::Pendulum);
        if scenario == Scenario::Transitions {
            return Err(Error::invalid(
                "scenario",
                "transitions runs on a file: give --transitions FILE (allowed here: pendulum, regression)",
            ));
        }
        let tasks = self.tasks.unwrap_or(10);
        if !TASKS_RANGE.contains(&tasks) {
            return Err(Error::invalid(
                "tasks",
                format!(
                    "{tasks} is outside the allowed range {}..={}",
                    TASKS_RANGE.start(),
                    TASKS_RANGE.end()
                ),
            ));
        }
        let samples = self.samples_per_task.unwrap_or(300);
        check_samples(samples)?;
        let (mcmtl, policy_iterations, prior) = match scenario {
            Scenario::Pendulum | Scenario::Transitions => (
                paper::pendulum_mcmtl(),
                paper::POLICY_ITERATIONS,
                paper::PENDULUM_PRIOR,
            ),
            Scenario::Regression => (paper::regression_mcmtl(), 1, paper::REGRESSION_PRIOR),
        };
        let tau = self.tau.unwrap_or(mcmtl.tau);
        check_tau(tau)?;
        let hyperprior = self.hyperprior.clone().unwrap_or_else(|| prior.config());
        let prior = hyperprior.validate()?;
        let expected = match scenario {
            Scenario::Pendulum | Scenario::Transitions => paper::PENDULUM_PRIOR.dim,
            Scenario::Regression => paper::REGRESSION_PRIOR.dim,
        };
        if prior.dim() != expected {
            return Err(Error::invalid(
                "hyperprior.mu0",
                format!(
                    "has {} entries; the {} scenario has {expected} features",
                    prior.dim(),
                    scenario.name()
                ),
            ));
        }
        // The pendulum's default is the extension under which MCMTL finds its task classes
        // (docs/model.md §10.9); the regression benchmark's stays the paper's.
        let model = self.model.unwrap_or(match scenario {
            Scenario::Pendulum => ModelSettings::extended(),
            Scenario::Regression | Scenario::Transitions => ModelSettings::paper(),
        });
        model.validate()?;
        Ok((
            JobConfig {
                scenario,
                tasks,
                samples_per_task: samples,
                tau,
                policy_iterations,
                n_outer: mcmtl.n_outer,
                gibbs_per_task: mcmtl.gibbs_per_task,
                hyperprior,
                model,
                source: None,
            },
            self.seed.unwrap_or(0),
        ))
    }
}

/// Checks a sample count N against [`SAMPLES_RANGE`].
pub fn check_samples(samples: usize) -> Result<()> {
    check_in(samples, SAMPLES_RANGE)
}

/// Checks a sample count N against `range`; the error names `samples_per_task`.
fn check_in(samples: usize, range: std::ops::RangeInclusive<usize>) -> Result<()> {
    if range.contains(&samples) {
        Ok(())
    } else {
        Err(Error::invalid(
            "samples_per_task",
            format!(
                "{samples} is outside the allowed range {}..={}",
                range.start(),
                range.end()
            ),
        ))
    }
}

/// Checks a concentration τ against [`TAU_RANGE`] (finite, positive).
pub fn check_tau(tau: f64) -> Result<()> {
    Tau::new(tau).map(|_| ())
}

/// τ for people (the dashboard, the event log, summaries and figure titles): at most three decimals without trailing zeros (`2`, `4.5`, `1.333`),
/// or three significant digits in exponent form below 5e-4, where three decimals would
/// read `0` (`3.33e-4`, `1.00e-6`).
pub fn tau_text(v: f64) -> String {
    if v != 0.0 && v.abs() < 5e-4 {
        return format!("{v:.2e}");
    }
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_settings() {
        let (config, seed) = RunConfig::default().validate().unwrap();
        assert_eq!(seed, 0);
        assert_eq!((config.tasks, config.samples_per_task), (10, 300));
        assert_eq!(config.tau, 2.0);
        assert_eq!(config.hyperprior.sigma0[3][3], 30.0);
        assert_eq!(config.hyperprior.sigma0[3][4], 0.0);
        assert_eq!(config.model, ModelSettings::extended());
        let regression = RunConfig {
            scenario: Some(Scenario::Regression),
            ..RunConfig::default()
        };
        assert!(regression.validate().unwrap().0.model.is_paper());
    }

    #[test]
    fn a_tau_out_of_range_is_written_short() {
        for (tau, text) in [
            (1e-320, "1e-320 is outside"),
            (1e-7, "1e-7 is outside"),
            (-1.0, "-1 is outside"),
            (0.0, "0 is outside"),
            (2e6, "2000000 is outside"),
            (1e300, "1e300 is outside"),
        ] {
            let message = check_tau(tau).unwrap_err().to_string();
            assert!(message.starts_with(&format!("tau: {text}")), "{message}");
        }
    }

    #[test]
    fn invalid_values_name_the_flag_and_range() {
        let bad = RunConfig {
            tasks: Some(1),
            ..RunConfig::default()
        };
        let message = bad.validate().unwrap_err().to_string();
        assert!(
            message.starts_with("tasks: ") && message.contains("2..=100"),
            "{message}"
        );
        let bad = RunConfig {
            tau: Some(f64::NAN),
            ..RunConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().starts_with("tau: "));
        assert!(
            check_samples(9)
                .unwrap_err()
                .to_string()
                .contains("10..=100000")
        );
    }

    #[test]
    fn malformed_config_names_the_line() {
        let text = "{\n  \"tasks\": 4,\n  \"tau\": oops\n}";
        let message = RunConfig::from_json(text, "run.json")
            .unwrap_err()
            .to_string();
        assert!(message.contains("line 3"), "{message}");
        let unknown = RunConfig::from_json("{\"taus\": 1}", "x")
            .unwrap_err()
            .to_string();
        assert!(unknown.contains("unknown field"), "{unknown}");
    }

    #[test]
    fn a_prior_of_the_wrong_dimension_names_mu0_and_the_size() {
        for (scenario, wrong, expected) in [("pendulum", 6, 30), ("regression", 30, 6)] {
            let prior = format!(
                "{{\"mu0\": {:?}, \"k0\": 1, \"nu0\": {wrong}, \"sigma0\": {:?}, \"alpha0\": 2, \"beta0\": 1}}",
                vec![0.0; wrong],
                (0..wrong)
                    .map(|i| (0..wrong).map(|j| f64::from(u8::from(i == j))).collect())
                    .collect::<Vec<Vec<f64>>>()
            );
            let text = format!("{{\"scenario\": \"{scenario}\", \"hyperprior\": {prior}}}");
            let error = RunConfig::from_json(&text, "f")
                .unwrap()
                .validate()
                .unwrap_err();
            let message = error.to_string();
            assert!(
                message.starts_with("hyperprior.mu0: ")
                    && message.contains(&format!("has {wrong} entries"))
                    && message.contains(&format!("{expected} features")),
                "{message}"
            );
            assert_eq!(error.exit_code(), 2);
        }
    }

    #[test]
    fn flags_override_the_file() {
        let file = RunConfig::from_json("{\"tasks\": 4, \"tau\": 3.0}", "f").unwrap();
        let flags = RunConfig {
            tau: Some(5.0),
            ..RunConfig::default()
        };
        let merged = file.overridden_by(flags);
        assert_eq!((merged.tasks, merged.tau), (Some(4), Some(5.0)));
    }
}
