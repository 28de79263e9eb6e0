//! Resolving a [`ModelSettings`] into the hyper-prior every learner uses: the paper's ψ0
//! mapped to the chosen covariance family and, under `hyperprior_scale = empirical`, its
//! scale chosen by type-II maximum likelihood on the tasks' STL estimates
//! (docs/model.md §10.3) or their maximum-likelihood weights (§10.15).
//!
//! Every learner ([`crate::inference::Learner`], [`crate::inference::mcmtl`]) resolves its
//! prior ([`ResolvedPrior::resolve`]) on every call, so a policy-iteration loop recomputes the
//! scale at every step.
//!
//! Imports [`crate::inference::em`] (STL estimates for the empirical scale); the fits of a
//! resolved prior are in `learner.rs` and `mcmtl.rs`.

use nalgebra::DVector;

use crate::error::{Error, Result};
use crate::inference::em::{EmSettings, fit_class};
use crate::model::{
    EmpiricalFrom, Hyperprior, HyperpriorScale, ModelPrior, ModelSettings, TaskStats,
    WEAK_PRIOR_FACTOR,
};

/// The search interval of `ln s`: `[ln 1e-6, ln 1e6]`.
pub const LN_SCALE_RANGE: (f64, f64) = (-13.815_510_557_964_274, 13.815_510_557_964_274);

/// Golden-section stops when the bracket of `ln s` is narrower than this: s is then known
/// to a relative 1e-6, far below the ±10 % at which the evidence is tested to be lower.
pub const LN_SCALE_TOLERANCE: f64 = 1e-6;

/// A model's hyper-prior ready for inference, and the empirical scale s it was built with.
#[derive(Debug, Clone)]
pub struct ResolvedPrior {
    /// The prior.
    pub prior: ModelPrior,
    /// The chosen s (`Σ0 = s·I` or `b_v = s`); `None` under a fixed scale.
    pub scale: Option<f64>,
}

impl ResolvedPrior {
    /// The paper's model under the given ψ0 (docs/model.md §1–§6): nothing is estimated.
    pub fn paper(prior: &Hyperprior) -> Result<Self> {
        Ok(ResolvedPrior {
            prior: ModelPrior::new(prior, ModelSettings::paper())?,
            scale: None,
        })
    }

    /// Resolves `model` over the tasks `stats` (docs/model.md §10.3, §10.7).
    ///
    /// # Formula
    ///
    /// Fixed: `ModelPrior::new(ψ0, model)`. Empirical: `ŵ_m` = STL estimates (EM on each task
    /// alone under the fixed prior of the same family and noise scope), or under
    /// `empirical_from = ml` the maximum-likelihood weights `G_m⁺ g_m`, or under `weak` the
    /// STL estimates under ψ0 widened by [`WEAK_PRIOR_FACTOR`] (§10.15), then
    /// (with `empirical_mean`, μ0 = mean of the ŵ_m first),
    /// `s* = argmax_s ln p({ŵ_m} | one class, Σ0 = s·I or b_v = s)` (the weights' evidence
    /// only; the noise factor does not depend on s) by golden-section search on `ln s` over
    /// [`LN_SCALE_RANGE`] to [`LN_SCALE_TOLERANCE`]. The evidence is unimodal in `ln s`: its
    /// derivative, `Σ_j (a_v − a' s/(s + c_j))` (diag) or `ν0 d/2 − (ν'/2) Σ_i s/(s + λ_i)` (full,
    /// `λ_i` the eigenvalues of the scatter), decreases in s.
    pub fn resolve(
        stats: &[TaskStats],
        prior: &Hyperprior,
        model: &ModelSettings,
        em: &EmSettings,
    ) -> Result<ResolvedPrior> {
        let fixed = ModelPrior::new(prior, *model)?;
        if model.prior_is_fixed() {
            return Ok(ResolvedPrior {
                prior: fixed,
                scale: None,
            });
        }
        if stats.is_empty() {
            return Err(Error::invalid("tasks", "need at least one task"));
        }
        let widened;
        let stl_under = match model.empirical_from {
            EmpiricalFrom::Weak => {
                widened = fixed.scaled_by(WEAK_PRIOR_FACTOR)?;
                Some(&widened)
            }
            EmpiricalFrom::Stl => Some(&fixed),
            EmpiricalFrom::Ml => None,
        };
        let weights = stats
            .iter()
            .map(|s| match stl_under {
                Some(prior) => {
                    fit_class(&[s], prior, em).map(|mut fit| fit.tasks.swap_remove(0).mean)
                }
                None => s.ml_weights(),
            })
            .collect::<Result<Vec<DVector<f64>>>>()?;
        let base = if model.empirical_mean {
            let mean = weights.iter().sum::<DVector<f64>>() / weights.len() as f64;
            let h = fixed.niw();
            let shifted = Hyperprior::new(
                mean,
                h.strength(),
                h.dof(),
                prior.scale().clone(),
                h.shape(),
                h.rate(),
            )?;
            ModelPrior::new(&shifted, *model)?
        } else {
            fixed
        };
        if model.hyperprior_scale == HyperpriorScale::Fixed {
            return Ok(ResolvedPrior {
                prior: base,
                scale: None,
            });
        }
        let scale = empirical_scale(&base, &weights)?;
        Ok(ResolvedPrior {
            prior: base.with_scale(scale)?,
            scale: Some(scale),
        })
    }
}

/// The scale s maximising `ln p(weights | one class)` under `prior.with_scale(s)`.
pub fn empirical_scale(prior: &ModelPrior, weights: &[DVector<f64>]) -> Result<f64> {
    let evidence = |ln_s: f64| -> Result<f64> {
        let value = prior.with_scale(ln_s.exp())?.ln_weights_evidence(weights)?;
        if value.is_nan() {
            return Err(Error::non_finite(format!(
                "weights' evidence at hyper-prior scale {}",
                ln_s.exp()
            )));
        }
        Ok(value)
    };
    Ok(golden_section_max(evidence, LN_SCALE_RANGE, LN_SCALE_TOLERANCE)?.exp())
}

/// The maximiser of `f` on `[lo, hi]` by golden-section search, to a bracket narrower than
/// `tolerance` (the bracket's midpoint): exact for a unimodal `f`, a local maximum otherwise.
/// Shared by the empirical scale (docs/model.md §10.3) and the pooling strength (§10.13).
pub(crate) fn golden_section_max(
    mut f: impl FnMut(f64) -> Result<f64>,
    (lo, hi): (f64, f64),
    tolerance: f64,
) -> Result<f64> {
    let (mut lo, mut hi) = (lo, hi);
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = hi - ratio * (hi - lo);
    let mut x2 = lo + ratio * (hi - lo);
    let (mut f1, mut f2) = (f(x1)?, f(x2)?);
    while hi - lo > tolerance {
        if f1 >= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - ratio * (hi - lo);
            f1 = f(x1)?;
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + ratio * (hi - lo);
            f2 = f(x2)?;
        }
    }
    Ok((lo + hi) / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ClassCov, NoiseScope};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn weights(m: usize, d: usize, spread: f64, seed: u64) -> Vec<DVector<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..m)
            .map(|_| DVector::from_fn(d, |_, _| spread * rng.sample::<f64, _>(StandardNormal)))
            .collect()
    }

    fn settings(cov: ClassCov) -> ModelSettings {
        ModelSettings {
            noise_scope: NoiseScope::Task,
            class_cov: cov,
            hyperprior_scale: HyperpriorScale::Empirical,
            split_merge: 0,
            tied: false,
            empirical_mean: false,
            ..ModelSettings::paper()
        }
    }

    #[test]
    fn chosen_scale_is_a_maximum_of_the_evidence_for_every_family() {
        let d = 4;
        let p = Hyperprior::isotropic(d, 1.0, d as f64 + 2.0, 30.0, 1.1, 0.75).unwrap();
        let w = weights(8, d, 0.3, 5);
        for cov in [ClassCov::Full, ClassCov::Diag, ClassCov::Iso] {
            let prior = ModelPrior::new(&p, settings(cov)).unwrap();
            let s = empirical_scale(&prior, &w).unwrap();
            let at = |s: f64| {
                prior
                    .with_scale(s)
                    .unwrap()
                    .ln_weights_evidence(&w)
                    .unwrap()
            };
            let best = at(s);
            assert!(at(s * 1.1) < best && at(s / 1.1) < best, "{cov:?}: s = {s}");
            // Far from the 30 of the fixed prior: the weights' spread is 0.3.
            assert!(s < 3.0, "{cov:?}: s = {s}");
        }
    }

    fn regression_tasks(m: usize, d: usize, seed: u64) -> Vec<TaskStats> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..m)
            .map(|t| {
                let w = DVector::from_fn(d, |i, _| 2.0 + i as f64 + 0.3 * t as f64);
                let x = nalgebra::DMatrix::from_fn(12, d, |_, _| rng.random_range(-1.0..1.0));
                let y = &x * &w
                    + DVector::from_fn(12, |_, _| 0.2 * rng.sample::<f64, _>(StandardNormal));
                TaskStats::from_regression(&x, &y).unwrap()
            })
            .collect()
    }

    #[test]
    fn empirical_mean_is_the_mean_of_the_stl_estimates() {
        let d = 3;
        let p = Hyperprior::isotropic(d, 1.0, d as f64 + 2.0, 2.0, 1.1, 0.75).unwrap();
        let stats = regression_tasks(5, d, 9);
        let em = EmSettings::default();
        for scale in [HyperpriorScale::Fixed, HyperpriorScale::Empirical] {
            let model = ModelSettings {
                hyperprior_scale: scale,
                empirical_mean: true,
                paper_weights: false,
                gibbs_sweeps: None,
                tied: true,
                ..settings(ClassCov::Diag)
            };
            let fixed = ModelPrior::new(&p, model).unwrap();
            let stl: Vec<DVector<f64>> = stats
                .iter()
                .map(|s| fit_class(&[s], &fixed, &em).unwrap().tasks[0].mean.clone())
                .collect();
            let mean = stl.iter().sum::<DVector<f64>>() / 5.0;
            let r = ResolvedPrior::resolve(&stats, &p, &model, &em).unwrap();
            assert!((r.prior.niw().mean() - &mean).amax() < 1e-12, "{scale:?}");
            assert!(mean.amin() > 1.0); // far from the given μ0 = 0
            assert_eq!(r.scale.is_some(), scale == HyperpriorScale::Empirical);
            if scale == HyperpriorScale::Fixed {
                assert_eq!(r.prior.variance(), fixed.variance());
            }
        }
        // Off: the given μ0 is kept.
        let off = ResolvedPrior::resolve(&stats, &p, &settings(ClassCov::Diag), &em).unwrap();
        assert_eq!(off.prior.niw().mean(), p.mean());
    }

    /// `empirical_from`: the empirical mean is the mean of the tasks' maximum-likelihood
    /// weights (`ml`, here exact least squares: d = 3 < 12 samples), or of their STL
    /// estimates under ψ0 widened 1000× (`weak`), which lie between the STL estimates and
    /// least squares; the scale is then fitted to the same estimates.
    #[test]
    fn empirical_mean_and_scale_come_from_the_chosen_estimates() {
        let d = 3;
        let p = Hyperprior::isotropic(d, 1.0, d as f64 + 2.0, 0.05, 1.1, 0.75).unwrap();
        let stats = regression_tasks(5, d, 9);
        let em = EmSettings::default();
        let mean_of = |w: &[DVector<f64>]| w.iter().sum::<DVector<f64>>() / w.len() as f64;
        let model = |from| ModelSettings {
            empirical_mean: true,
            empirical_from: from,
            ..ModelSettings::paper()
        };
        let fixed = ModelPrior::new(&p, ModelSettings::paper()).unwrap();
        let stl_under = |prior: &ModelPrior| -> Vec<DVector<f64>> {
            stats
                .iter()
                .map(|s| fit_class(&[s], prior, &em).unwrap().tasks[0].mean.clone())
                .collect()
        };
        let ml: Vec<DVector<f64>> = stats.iter().map(|s| s.ml_weights().unwrap()).collect();
        for (s, w) in stats.iter().zip(&ml) {
            // Least squares: the normal equations hold.
            assert!((&s.gram * w - &s.cross).amax() < 1e-9 * s.cross.amax());
        }
        let weak = stl_under(&fixed.scaled_by(WEAK_PRIOR_FACTOR).unwrap());
        let stl = stl_under(&fixed);
        for (from, w) in [
            (EmpiricalFrom::Stl, &stl),
            (EmpiricalFrom::Ml, &ml),
            (EmpiricalFrom::Weak, &weak),
        ] {
            let r = ResolvedPrior::resolve(&stats, &p, &model(from), &em).unwrap();
            assert!(
                (r.prior.niw().mean() - mean_of(w)).amax() < 1e-12,
                "{from:?}"
            );
        }
        // The tight ψ0 (Σ0 = 0.05·I) shrinks STL far below least squares; the weak prior
        // moves the estimates most of the way back.
        let gap = |w: &[DVector<f64>]| (mean_of(w) - mean_of(&ml)).norm();
        assert!(
            gap(&weak) < 0.25 * gap(&stl),
            "{} vs {}",
            gap(&weak),
            gap(&stl)
        );
        // The scale is fitted to the same estimates as the mean.
        let scaled = ModelSettings {
            hyperprior_scale: HyperpriorScale::Empirical,
            ..model(EmpiricalFrom::Ml)
        };
        let r = ResolvedPrior::resolve(&stats, &p, &scaled, &em).unwrap();
        let shifted = ResolvedPrior::resolve(&stats, &p, &model(EmpiricalFrom::Ml), &em)
            .unwrap()
            .prior;
        let expected = empirical_scale(&shifted, &ml).unwrap();
        assert!((r.scale.unwrap() / expected - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_mean_of_the_weights_maximises_the_known_covariance_evidence_over_mu0() {
        // Type-II ML of μ0 under one class of the tied model: the evidence depends on μ0 only
        // through k0K/(k0+K)·‖x̄ − μ0‖²_Σ⁻¹, so μ0 = x̄ is its maximum.
        let d = 3;
        let w = weights(6, d, 0.7, 11);
        let mean = w.iter().sum::<DVector<f64>>() / 6.0;
        let cov = nalgebra::DMatrix::from_fn(d, d, |i, j| if i == j { 0.5 } else { 0.1 });
        let evidence = |mu0: DVector<f64>| {
            let p = Hyperprior::new(mu0, 1.0, d as f64 + 2.0, cov.clone(), 1.1, 0.75).unwrap();
            let family = crate::model::KnownCovFamily::new(&p, &cov).unwrap();
            let obs: Vec<crate::model::TaskObs> = w
                .iter()
                .map(|w| crate::model::TaskObs {
                    w: w.clone(),
                    n: 0.0,
                    q: 0.0,
                })
                .collect();
            crate::model::set_evidence(&family, &obs).unwrap()
        };
        let best = evidence(mean.clone());
        for j in 0..d {
            for eps in [1e-3, -1e-3] {
                let mut other = mean.clone();
                other[j] += eps;
                assert!(evidence(other) < best);
            }
        }
    }

    #[test]
    fn scale_grows_with_the_spread_of_the_weights() {
        let d = 3;
        let p = Hyperprior::isotropic(d, 1.0, d as f64 + 2.0, 1.0, 2.0, 1.0).unwrap();
        let prior = ModelPrior::new(&p, settings(ClassCov::Diag)).unwrap();
        let narrow = empirical_scale(&prior, &weights(10, d, 0.1, 6)).unwrap();
        let wide = empirical_scale(&prior, &weights(10, d, 1.0, 6)).unwrap();
        // Same draws scaled by 10: the optimal b_v scales by 100 exactly (the evidence
        // depends on the scatter through b_v + scatter/2); μ0 = 0 keeps it exact.
        assert!(
            (wide / narrow / 100.0 - 1.0).abs() < 1e-4,
            "{narrow} {wide}"
        );
    }
}
