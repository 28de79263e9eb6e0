//! The model flags shared by `fit`, `reproduce` and the dashboard: a preset
//! (`--model paper|extended`) and one flag per option of docs/model.md §10, each overriding
//! the preset, so a user can mix them.

use bmtl::model::{
    ClassCov, ClassMeans, EmpiricalFrom, HyperpriorScale, ModelSettings, NoiseScope,
};
use clap::{Args, ValueEnum};

/// Model flags; every one is optional and overrides the preset.
#[derive(Debug, Clone, Default, Args)]
pub struct ModelArgs {
    /// The model preset: paper (docs/model.md §1–§6 exactly) or extended (§10: per-task
    /// noise, an isotropic covariance tied across classes, empirical μ0 and scale,
    /// split–merge 1, the paper's model for the returned weights) [default: paper; the
    /// dashboard's pendulum scenario: extended].
    #[arg(long, value_enum)]
    model: Option<Preset>,
    /// Who owns the noise variance σ²: one per class (paper) or one per task (§10.1).
    #[arg(long, value_enum)]
    noise_scope: Option<NoiseScopeArg>,
    /// Class covariance family: full (paper), diag or iso (§10.2).
    #[arg(long, value_enum)]
    class_cov: Option<ClassCovArg>,
    /// Hyper-prior scale: fixed (paper) or empirical (type-II ML, §10.3).
    #[arg(long, value_enum)]
    hyperprior_scale: Option<ScaleArg>,
    /// Split–merge attempts after every Gibbs sweep, 0..=1000; 0 = off (§10.4).
    #[arg(long, value_name = "N")]
    split_merge: Option<usize>,
    /// One class covariance shared by MCMTL's classes (§10.6).
    #[arg(long, value_name = "BOOL")]
    tied: Option<bool>,
    /// μ0 = the mean of the STL estimates, recomputed on every call (§10.7).
    #[arg(long, value_name = "BOOL")]
    empirical_mean: Option<bool>,
    /// Returned weights from the paper's model; the options choose the partition (§10.8).
    #[arg(long, value_name = "BOOL")]
    paper_weights: Option<bool>,
    /// MCMTL's Gibbs sweeps per outer iteration, whatever the number of tasks M
    /// (1..=1000000; docs/model.md §10.10) [default: the paper's --gibbs-per-task × M].
    #[arg(long, value_name = "S")]
    gibbs_sweeps: Option<usize>,
    /// MCMTL's returned classes: independent (paper), pooled (means pooled towards a shared
    /// mean, §10.13) or scmtl (each class's prior updated by γ pseudo-tasks of SCMTL's class,
    /// §10.16); the strength is chosen by type-II ML.
    #[arg(long, value_enum)]
    class_means: Option<ClassMeansArg>,
    /// The per-task estimates behind the empirical mean and scale: stl (each task's STL
    /// estimate), ml (its maximum-likelihood weights, the LSTD-Q solution on the pendulum) or
    /// weak (its STL estimate under the hyper-prior widened 1000×) (§10.15); ml and weak need
    /// --empirical-mean true or --hyperprior-scale empirical.
    #[arg(long, value_enum)]
    empirical_from: Option<EmpiricalFromArg>,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum EmpiricalFromArg {
    Stl,
    Ml,
    Weak,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Preset {
    Paper,
    Extended,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum NoiseScopeArg {
    Class,
    Task,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ClassCovArg {
    Full,
    Diag,
    Iso,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ClassMeansArg {
    Independent,
    Pooled,
    Scmtl,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ScaleArg {
    Fixed,
    Empirical,
}

impl ModelArgs {
    /// The preset with every given flag applied.
    pub fn settings(&self) -> ModelSettings {
        let mut model = match self.model {
            Some(Preset::Extended) => ModelSettings::extended(),
            Some(Preset::Paper) | None => ModelSettings::paper(),
        };
        if let Some(scope) = self.noise_scope {
            model.noise_scope = match scope {
                NoiseScopeArg::Class => NoiseScope::Class,
                NoiseScopeArg::Task => NoiseScope::Task,
            };
        }
        if let Some(cov) = self.class_cov {
            model.class_cov = match cov {
                ClassCovArg::Full => ClassCov::Full,
                ClassCovArg::Diag => ClassCov::Diag,
                ClassCovArg::Iso => ClassCov::Iso,
            };
        }
        if let Some(scale) = self.hyperprior_scale {
            model.hyperprior_scale = match scale {
                ScaleArg::Fixed => HyperpriorScale::Fixed,
                ScaleArg::Empirical => HyperpriorScale::Empirical,
            };
        }
        if let Some(n) = self.split_merge {
            model.split_merge = n;
        }
        if let Some(on) = self.tied {
            model.tied = on;
        }
        if let Some(on) = self.empirical_mean {
            model.empirical_mean = on;
        }
        if let Some(on) = self.paper_weights {
            model.paper_weights = on;
        }
        model.gibbs_sweeps = self.gibbs_sweeps.or(model.gibbs_sweeps);
        if let Some(means) = self.class_means {
            model.class_means = match means {
                ClassMeansArg::Independent => ClassMeans::Independent,
                ClassMeansArg::Pooled => ClassMeans::Pooled,
                ClassMeansArg::Scmtl => ClassMeans::Scmtl,
            };
        }
        if let Some(from) = self.empirical_from {
            model.empirical_from = match from {
                EmpiricalFromArg::Stl => EmpiricalFrom::Stl,
                EmpiricalFromArg::Ml => EmpiricalFrom::Ml,
                EmpiricalFromArg::Weak => EmpiricalFrom::Weak,
            };
        }
        model
    }

    /// Whether any model flag was given (a config file's model is kept otherwise).
    pub fn given(&self) -> bool {
        self.model.is_some()
            || self.noise_scope.is_some()
            || self.class_cov.is_some()
            || self.hyperprior_scale.is_some()
            || self.split_merge.is_some()
            || self.tied.is_some()
            || self.empirical_mean.is_some()
            || self.paper_weights.is_some()
            || self.gibbs_sweeps.is_some()
            || self.class_means.is_some()
            || self.empirical_from.is_some()
    }
}

/// The flag of a [`ModelSettings`] field in error messages.
pub fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "model.split_merge" => "--split-merge",
        "model.gibbs_sweeps" => "--gibbs-sweeps",
        "model.empirical_from" => "--empirical-from",
        "model" => "--model",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        model: ModelArgs,
    }

    fn parse(args: &[&str]) -> ModelSettings {
        Cli::try_parse_from(std::iter::once("x").chain(args.iter().copied()))
            .unwrap()
            .model
            .settings()
    }

    #[test]
    fn presets_and_flags_mix() {
        assert!(parse(&[]).is_paper());
        assert_eq!(parse(&["--model", "extended"]), ModelSettings::extended());
        let mixed = parse(&[
            "--model",
            "extended",
            "--class-cov",
            "diag",
            "--split-merge",
            "0",
        ]);
        assert_eq!(mixed.class_cov, ClassCov::Diag);
        assert!(mixed.tied && mixed.empirical_mean && mixed.paper_weights);
        assert_eq!(mixed.split_merge, 0);
        assert_eq!(mixed.noise_scope, NoiseScope::Task);
        let task = parse(&["--noise-scope", "task"]);
        assert_eq!(task.noise_scope, NoiseScope::Task);
        assert_eq!(task.class_cov, ClassCov::Full);
        let untied = parse(&["--model", "extended", "--tied", "false"]);
        assert!(!untied.tied && untied.paper_weights);
        assert!(Cli::try_parse_from(["x", "--model", "magic"]).is_err());
        assert_eq!(parse(&["--gibbs-sweeps", "3"]).gibbs_sweeps, Some(3));
        let pooled = parse(&["--model", "extended", "--class-means", "pooled"]);
        assert_eq!(pooled.class_means, ClassMeans::Pooled);
        assert!(pooled.tied && pooled.paper_weights);
        let shrunk = parse(&["--model", "extended", "--class-means", "scmtl"]);
        assert_eq!(shrunk.class_means, ClassMeans::Scmtl);
    }
}
