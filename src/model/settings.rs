//! Which model every learner (STL, SCMTL, MCMTL) uses: the paper's (docs/model.md §1–§6) or one of
//! the extensions of docs/model.md §10 — the scope of the noise variance, the family of the
//! class covariance, how the hyper-prior's scale is set, and split–merge moves in the
//! Gibbs sampler.
//!
//! One [`ModelSettings`] is shared by all methods of a comparison, so that they differ in
//! the sharing of classes only.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Who owns the noise variance σ² (docs/model.md §10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseScope {
    /// One σ² per class (the paper).
    #[default]
    Class,
    /// One σ²_m per task, `σ²_m ~ IG(α0, β0)`.
    Task,
}

/// The family of the class covariance Σ_c and its hyper-prior (docs/model.md §10.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClassCov {
    /// Full Σ_c under the Normal-inverse-Wishart prior (the paper).
    #[default]
    Full,
    /// `Σ_c = diag(v_c1, …, v_cd)`, a Normal-inverse-Gamma prior per dimension.
    Diag,
    /// `Σ_c = v_c·I`, one Normal-inverse-Gamma prior for the class.
    Iso,
}

/// How the hyper-prior's scale is set (docs/model.md §10.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HyperpriorScale {
    /// As given (the paper).
    #[default]
    Fixed,
    /// `Σ0 = s·I` (full) or `b_v = s` (diag, iso), `s` maximising the one-class evidence of
    /// the STL estimates, recomputed on every call of a learner.
    Empirical,
}

/// The per-task estimates that the empirical mean and scale are computed from
/// (docs/model.md §10.15).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EmpiricalFrom {
    /// Each task's STL estimate under the configured ψ0 (docs/model.md §10.3, §10.7).
    #[default]
    Stl,
    /// Each task's maximum-likelihood weights `G⁺ g`: no prior, so the estimates are not
    /// shrunk by the prior they set (under `lstd` noise, the LSTD-Q solutions).
    Ml,
    /// Each task's STL estimate under ψ0 with its covariance scale multiplied by
    /// [`WEAK_PRIOR_FACTOR`]: a weak prior, a ridge where the data say little.
    Weak,
}

/// The factor by which `empirical_from = weak` widens ψ0's covariance scale
/// (docs/model.md §10.15): `Σ0 = 30·I` of the pendulum's Table 2 becomes `3·10⁴·I`.
pub const WEAK_PRIOR_FACTOR: f64 = 1000.0;

impl EmpiricalFrom {
    /// True for the STL estimates (not serialised then).
    pub fn is_stl(&self) -> bool {
        *self == EmpiricalFrom::Stl
    }
}

/// How MCMTL's class means relate to each other (docs/model.md §10.13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClassMeans {
    /// Each class mean drawn around the hyper-prior's μ0 alone (the paper).
    #[default]
    Independent,
    /// Each class mean drawn around a shared mean, with a pooling strength κ chosen by
    /// type-II maximum likelihood on the partition: `μ_c | Σ_c ~ N((k0 μ0 + κ m)/(k0 + κ),
    /// Σ_c/(k0 + κ))`, m the mean of the tasks' estimates.
    Pooled,
    /// Every class's prior updated by γ pseudo-tasks of SCMTL's class (μ_S, Σ_S, σ²_S), γ
    /// chosen by type-II maximum likelihood on the partition: γ = 0 is independent classes,
    /// γ → ∞ is SCMTL's class for every class (docs/model.md §10.16).
    Scmtl,
}

impl ClassMeans {
    /// True for the paper's independent class means (not serialised then).
    pub fn is_independent(&self) -> bool {
        *self == ClassMeans::Independent
    }
}

/// The model shared by every learner of a run; [`ModelSettings::paper`] is the default.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelSettings {
    /// Who owns σ².
    pub noise_scope: NoiseScope,
    /// The class-covariance family.
    pub class_cov: ClassCov,
    /// Fixed or empirical-Bayes hyper-prior scale.
    pub hyperprior_scale: HyperpriorScale,
    /// Split–merge attempts after every Gibbs sweep (docs/model.md §10.4); 0 = off.
    pub split_merge: usize,
    /// MCMTL only: one covariance shared by all classes (docs/model.md §10.6). The classes
    /// differ in their means; the shared Σ (of family `class_cov`) is fitted by EM over all
    /// tasks (pooled within-class scatter), and the Gibbs phase treats it as known, so a new
    /// class costs only its mean. STL and SCMTL (one class) are unaffected. Not serialised
    /// when false, so the paper's and earlier settings keep their JSON.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub tied: bool,
    /// μ0 = the mean of the tasks' STL estimates (docs/model.md §10.7), recomputed on every
    /// call of a learner, instead of the given μ0. The type-II maximum-likelihood μ0 of the
    /// one-class model for a known covariance (its evidence depends on μ0 only through
    /// `k0K/(k0+K)·‖x̄ − μ0‖²_Σ⁻¹`). Not serialised when false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub empirical_mean: bool,
    /// The model chooses MCMTL's partition only (docs/model.md §10.8): every returned weight
    /// vector — STL, SCMTL, and MCMTL's final EM per class of its last assignment — comes
    /// from the paper's model under the given ψ0 (docs/model.md §4). STL and SCMTL are then exactly
    /// the paper's. Not serialised when false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub paper_weights: bool,
    /// MCMTL only: Gibbs sweeps per outer iteration, whatever M (docs/model.md §10.10);
    /// `None` is the paper's schedule, `gibbs_per_task × M`. Not serialised when `None`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gibbs_sweeps: Option<usize>,
    /// MCMTL only: independent class means (the paper) or, in the returned weights, class
    /// means pooled towards a shared mean (docs/model.md §10.13); the sampler keeps
    /// independent means. STL and SCMTL (one class) are unaffected. Not serialised when
    /// independent.
    #[serde(skip_serializing_if = "ClassMeans::is_independent")]
    pub class_means: ClassMeans,
    /// The per-task estimates behind the empirical mean and scale (docs/model.md §10.15);
    /// only meaningful with one of them. Not serialised when STL's.
    #[serde(skip_serializing_if = "EmpiricalFrom::is_stl")]
    pub empirical_from: EmpiricalFrom,
}

/// The largest accepted `split_merge`: each attempt costs about one sweep.
pub const MAX_SPLIT_MERGE: usize = 1000;

/// The accepted range of `gibbs_sweeps`.
pub const GIBBS_SWEEPS_RANGE: std::ops::RangeInclusive<usize> = 1..=1_000_000;

impl ModelSettings {
    /// The paper's model: class noise, full covariance, fixed hyper-prior, no split–merge.
    pub const fn paper() -> Self {
        ModelSettings {
            noise_scope: NoiseScope::Class,
            class_cov: ClassCov::Full,
            hyperprior_scale: HyperpriorScale::Fixed,
            split_merge: 0,
            tied: false,
            empirical_mean: false,
            paper_weights: false,
            gibbs_sweeps: None,
            class_means: ClassMeans::Independent,
            empirical_from: EmpiricalFrom::Stl,
        }
    }

    /// The extension under which MCMTL recovers the pendulum's two classes and its weights
    /// are those of the paper's model on them: the partition is sampled under per-task noise,
    /// an isotropic covariance tied across classes, empirical-Bayes μ0 and scale and one
    /// split–merge attempt per sweep; the returned weights (STL, SCMTL, MCMTL's final EM per
    /// class) come from the paper's model (`paper_weights`).
    ///
    /// Why these options, and what they give on the pendulum and the regression benchmark:
    /// docs/model.md §10.9 and docs/results.md ("Beyond the paper").
    pub const fn extended() -> Self {
        ModelSettings {
            noise_scope: NoiseScope::Task,
            class_cov: ClassCov::Iso,
            hyperprior_scale: HyperpriorScale::Empirical,
            split_merge: 1,
            tied: true,
            empirical_mean: true,
            paper_weights: true,
            gibbs_sweeps: None,
            class_means: ClassMeans::Independent,
            empirical_from: EmpiricalFrom::Stl,
        }
    }

    /// The model that produces the returned weights: the paper's under `paper_weights`, this
    /// one otherwise.
    pub fn estimation(&self) -> Self {
        if self.paper_weights {
            Self::paper()
        } else {
            *self
        }
    }

    /// A short name for headers and logs: `paper`, `extended`, or the options that
    /// differ from the paper's (`task·diag·empirical·sm1`).
    pub fn label(&self) -> String {
        if self.is_paper() {
            return "paper".into();
        }
        if *self == Self::extended() {
            return "extended".into();
        }
        let mut parts = Vec::new();
        if self.noise_scope == NoiseScope::Task {
            parts.push("task-noise".to_string());
        }
        match self.class_cov {
            ClassCov::Full => {}
            ClassCov::Diag => parts.push("diag".into()),
            ClassCov::Iso => parts.push("iso".into()),
        }
        if self.hyperprior_scale == HyperpriorScale::Empirical {
            parts.push("empirical".into());
        }
        if self.split_merge > 0 {
            parts.push(format!("sm{}", self.split_merge));
        }
        for (on, name) in [
            (self.tied, "tied"),
            (self.empirical_mean, "mean"),
            (self.paper_weights, "paper-weights"),
        ] {
            if on {
                parts.push(name.into());
            }
        }
        if let Some(sweeps) = self.gibbs_sweeps {
            parts.push(format!("sweeps{sweeps}"));
        }
        match self.class_means {
            ClassMeans::Independent => {}
            ClassMeans::Pooled => parts.push("pooled".into()),
            ClassMeans::Scmtl => parts.push("to-scmtl".into()),
        }
        match self.empirical_from {
            EmpiricalFrom::Stl => {}
            EmpiricalFrom::Ml => parts.push("from-ml".into()),
            EmpiricalFrom::Weak => parts.push("from-weak".into()),
        }
        parts.join("·")
    }

    /// True when the hyper-prior is ψ0 itself, whatever the tasks: neither its scale nor its
    /// mean is estimated from them (docs/model.md §10.3, §10.7). Then STL on a task depends on
    /// that task alone.
    pub fn prior_is_fixed(&self) -> bool {
        self.hyperprior_scale == HyperpriorScale::Fixed && !self.empirical_mean
    }

    /// True for the paper's model (the default).
    pub fn is_paper(&self) -> bool {
        *self == Self::paper()
    }

    /// Checks `split_merge ≤ MAX_SPLIT_MERGE`, `gibbs_sweeps` in [`GIBBS_SWEEPS_RANGE`], that
    /// `empirical_from = ml | weak` has an empirical mean or scale to set and that
    /// `class_means = scmtl` has full-family weights to shrink; errors name the field.
    pub fn validate(&self) -> Result<()> {
        if self.split_merge > MAX_SPLIT_MERGE {
            return Err(Error::invalid(
                "model.split_merge",
                format!("{} must be ≤ {MAX_SPLIT_MERGE}", self.split_merge),
            ));
        }
        if let Some(sweeps) = self
            .gibbs_sweeps
            .filter(|s| !GIBBS_SWEEPS_RANGE.contains(s))
        {
            let (low, high) = (GIBBS_SWEEPS_RANGE.start(), GIBBS_SWEEPS_RANGE.end());
            return Err(Error::invalid(
                "model.gibbs_sweeps",
                format!("{sweeps} must be in {low}..={high}"),
            ));
        }
        let full_weights = self.paper_weights
            || (self.class_cov == ClassCov::Full
                && self.noise_scope == NoiseScope::Class
                && !self.tied);
        if self.class_means == ClassMeans::Scmtl && !full_weights {
            return Err(Error::invalid(
                "model.class_means",
                "scmtl shrinks towards SCMTL's full class (μ, Σ, σ²): it needs paper_weights = \
                 true, or class_cov = full, noise_scope = class and tied = false",
            ));
        }
        if !self.empirical_from.is_stl() && self.prior_is_fixed() {
            return Err(Error::invalid(
                "model.empirical_from",
                "ml and weak set the empirical mean or scale: they need empirical_mean = true \
                 or hyperprior_scale = empirical",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shrinking_towards_scmtl_needs_full_family_weights() {
        let extended = ModelSettings {
            class_means: ClassMeans::Scmtl,
            ..ModelSettings::extended()
        };
        assert!(extended.validate().is_ok());
        assert!(
            extended.label().ends_with("to-scmtl"),
            "{}",
            extended.label()
        );
        let own = ModelSettings {
            paper_weights: false,
            ..extended
        };
        let err = own.validate().unwrap_err().to_string();
        assert!(err.contains("model.class_means"), "{err}");
        let paper = ModelSettings {
            class_means: ClassMeans::Scmtl,
            ..ModelSettings::paper()
        };
        assert!(paper.validate().is_ok());
    }

    #[test]
    fn estimates_other_than_stl_need_an_empirical_mean_or_scale() {
        for from in [EmpiricalFrom::Ml, EmpiricalFrom::Weak] {
            let bare = ModelSettings {
                empirical_from: from,
                ..ModelSettings::paper()
            };
            let err = bare.validate().unwrap_err().to_string();
            assert!(err.contains("model.empirical_from"), "{err}");
            let with_mean = ModelSettings {
                empirical_mean: true,
                ..bare
            };
            assert!(with_mean.validate().is_ok());
            let json = serde_json::to_string(&with_mean).unwrap();
            assert!(json.contains(&format!(
                r#""empirical_from":"{}""#,
                match from {
                    EmpiricalFrom::Ml => "ml",
                    _ => "weak",
                }
            )));
            assert_eq!(
                serde_json::from_str::<ModelSettings>(&json).unwrap(),
                with_mean
            );
        }
        assert!(
            !serde_json::to_string(&ModelSettings::extended())
                .unwrap()
                .contains("empirical_from")
        );
    }

    #[test]
    fn serde_uses_lowercase_names_and_defaults_to_the_paper() {
        let json = serde_json::to_string(&ModelSettings::extended()).unwrap();
        assert_eq!(
            json,
            r#"{"noise_scope":"task","class_cov":"iso","hyperprior_scale":"empirical","split_merge":1,"tied":true,"empirical_mean":true,"paper_weights":true}"#
        );
        let back: ModelSettings = serde_json::from_str(&json).unwrap();
        assert_eq!(back, ModelSettings::extended());
        let default: ModelSettings = serde_json::from_str("{}").unwrap();
        assert!(default.is_paper() && ModelSettings::default().is_paper());
        let iso: ModelSettings = serde_json::from_str(r#"{"class_cov":"iso"}"#).unwrap();
        assert_eq!(iso.class_cov, ClassCov::Iso);
        assert!(serde_json::from_str::<ModelSettings>(r#"{"class_cov":"Full"}"#).is_err());
        let tied: ModelSettings = serde_json::from_str(r#"{"tied":true}"#).unwrap();
        assert!(tied.tied && !tied.is_paper());
        assert_eq!(
            serde_json::to_string(&tied)
                .unwrap()
                .matches("\"tied\":true")
                .count(),
            1
        );
    }

    #[test]
    fn validate_names_the_field() {
        let bad = ModelSettings {
            split_merge: MAX_SPLIT_MERGE + 1,
            ..ModelSettings::paper()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .starts_with("model.split_merge")
        );
        assert!(ModelSettings::extended().validate().is_ok());
    }

    #[test]
    fn labels_name_the_preset_or_the_options() {
        assert_eq!(ModelSettings::paper().label(), "paper");
        assert_eq!(ModelSettings::extended().label(), "extended");
        let mixed = ModelSettings {
            class_cov: ClassCov::Iso,
            split_merge: 3,
            ..ModelSettings::paper()
        };
        assert_eq!(mixed.label(), "iso·sm3");
        let budget = ModelSettings {
            gibbs_sweeps: Some(5),
            ..ModelSettings::paper()
        };
        assert_eq!(budget.label(), "sweeps5");
        let pooled = ModelSettings {
            class_means: ClassMeans::Pooled,
            ..ModelSettings::extended()
        };
        assert_eq!(
            pooled.label(),
            "task-noise·iso·empirical·sm1·tied·mean·paper-weights·pooled"
        );
        let json = serde_json::to_string(&pooled).unwrap();
        assert!(json.ends_with(r#""class_means":"pooled"}"#), "{json}");
        assert_eq!(
            serde_json::from_str::<ModelSettings>(&json).unwrap(),
            pooled
        );
        assert!(
            ModelSettings {
                gibbs_sweeps: Some(0),
                ..budget
            }
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("model.gibbs_sweeps")
        );
    }
}
