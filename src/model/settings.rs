//! Which model every learner (STL, SCMTL, MCMTL) uses: the paper's (SPEC §1–§6) or one of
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
    /// MCMTL only: one covariance shared by all classes (docs/model.md §10.5). The classes
    /// differ in their means; the shared Σ (of family `class_cov`) is fitted by EM over all
    /// tasks (pooled within-class scatter), and the Gibbs phase treats it as known, so a new
    /// class costs only its mean. STL and SCMTL (one class) are unaffected. Not serialised
    /// when false, so the paper's and earlier settings keep their JSON.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub tied: bool,
}

/// The largest accepted `split_merge`: each attempt costs about one sweep.
pub const MAX_SPLIT_MERGE: usize = 1000;

impl ModelSettings {
    /// The paper's model: class noise, full covariance, fixed hyper-prior, no split–merge.
    pub const fn paper() -> Self {
        ModelSettings {
            noise_scope: NoiseScope::Class,
            class_cov: ClassCov::Full,
            hyperprior_scale: HyperpriorScale::Fixed,
            split_merge: 0,
            tied: false,
        }
    }

    /// The extension closest to separating the pendulum's classes: per-task noise,
    /// diagonal class covariance, empirical-Bayes scale, one split–merge attempt per sweep.
    ///
    /// Evidence (pendulum, M = 10, N ∈ {100, 300, 500}, seeds 0..10; the ignored tests of
    /// `tests/model_variants.rs`): no variant makes MCMTL find the two classes — K = 1 in
    /// every run and step. Per-task noise removes the σ² merging bonus (the true − one gap at
    /// step 1 goes from −300…−1060 nats to −45…−100); the diagonal family with its scale fitted
    /// to the STL estimates is the only one under which the true partition wins at later
    /// policy-iteration steps (N = 500: in 33 of 100 steps), but the Gibbs chain, whose ŵ come
    /// from EM on the merged class, still stays merged. It also shrinks much harder than the
    /// paper's prior: balanced steps fall (N = 100: 35 vs 513; N = 300: 736 vs 2233; N = 500: 662 vs 2418). Use it
    /// to study the class structure, not as the default.
    pub const fn extended() -> Self {
        ModelSettings {
            noise_scope: NoiseScope::Task,
            class_cov: ClassCov::Diag,
            hyperprior_scale: HyperpriorScale::Empirical,
            split_merge: 1,
            tied: false,
        }
    }

    /// True for the paper's model (the default).
    pub fn is_paper(&self) -> bool {
        *self == Self::paper()
    }

    /// Checks `split_merge ≤ MAX_SPLIT_MERGE`; errors name `model.split_merge`.
    pub fn validate(&self) -> Result<()> {
        if self.split_merge > MAX_SPLIT_MERGE {
            return Err(Error::invalid(
                "model.split_merge",
                format!("{} must be ≤ {MAX_SPLIT_MERGE}", self.split_merge),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_uses_lowercase_names_and_defaults_to_the_paper() {
        let json = serde_json::to_string(&ModelSettings::extended()).unwrap();
        assert_eq!(
            json,
            r#"{"noise_scope":"task","class_cov":"diag","hyperprior_scale":"empirical","split_merge":1}"#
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
}
