//! The conjugate class models behind one interface, [`ComponentFamily`]: adding and removing
//! a task's observations to a class, the Gibbs weight of a task for a class, the predictive
//! of one more task and the evidence of the class (docs/model.md §5, §10).
//!
//! One file per family: [`full`] (the paper's Normal-inverse-Wishart × inverse-Gamma),
//! [`variance`] (diagonal and isotropic Normal-inverse-Gamma), [`known_cov`] (a known
//! covariance shared by all classes, the tied model). The one Gibbs sampler
//! ([`crate::inference::Gibbs`]) and the split–merge moves are written against the trait
//! only; docs/architecture.md walks through adding a family.

use nalgebra::{DMatrix, DVector};

use crate::error::Result;
use crate::math::ln_gamma;

pub mod full;
pub mod known_cov;
pub mod variance;

pub use full::{FullComponent, FullFamily};
pub use known_cov::{KnownCovFamily, KnownCovSums, WhitenedObs};
pub use variance::{VarianceFamily, VarianceSums};

/// The noise part of an evidence: `ln Γ(α + n/2) − ln Γ(α) + α ln β − (α + n/2) ln(β + q/2)`,
/// exactly 0 for `n = q = 0`.
pub(crate) fn ln_noise_evidence(shape: f64, rate: f64, n: f64, q: f64) -> f64 {
    if n == 0.0 && q == 0.0 {
        // Under task noise the class sees no noise data: the factor is exactly 0.
        return 0.0;
    }
    let shape_post = shape + n / 2.0;
    ln_gamma(shape_post) - ln_gamma(shape) + shape * rate.ln() - shape_post * (rate + q / 2.0).ln()
}

/// What a class sees of one task: weights ŵ, sample count n and residual q(ŵ)
/// (`n = q = 0` under task noise, see [`ModelPrior::class_obs`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskObs {
    /// ŵ, length d.
    pub w: DVector<f64>,
    /// n.
    pub n: f64,
    /// q(ŵ).
    pub q: f64,
}

/// A conjugate class model as the Gibbs sampler and split–merge moves see it: running sums
/// of a class's tasks, the predictive of one more task and the evidence of the class.
///
/// Invariant tested for every family: `ln_predictive(c, x) = ln_evidence(c + x) − ln_evidence(c)`.
pub trait ComponentFamily {
    /// The sums (and any cached posterior) of one class.
    type Component: Clone + std::fmt::Debug;
    /// A task's observations in the form the family computes with, prepared once per
    /// sampler (the tied family keeps them whitened).
    type Obs: Clone + std::fmt::Debug;
    /// Prepares a task's observations.
    fn observe(&self, obs: &TaskObs) -> Self::Obs;
    /// A class with no tasks.
    fn empty(&self) -> Self::Component;
    /// Adds a task's observations.
    fn add(&self, class: &mut Self::Component, obs: &Self::Obs) -> Result<()>;
    /// Removes a task added with the same observations.
    fn remove(&self, class: &mut Self::Component, obs: &Self::Obs) -> Result<()>;
    /// The number of tasks in the class.
    fn count(&self, class: &Self::Component) -> usize;
    /// `ln p(obs | tasks of the class)`, the predictive of one more task.
    fn ln_predictive(&self, class: &Self::Component, obs: &Self::Obs) -> f64;
    /// `ln p(tasks of the class | prior)`, the evidence of the class (0 when empty).
    fn ln_evidence(&self, class: &Self::Component) -> f64;

    /// Adds the given tasks, in order: the same class, bit for bit, as [`Self::add`] of
    /// each (the tied family refreshes its posterior mean once, at the end).
    fn extend(&self, class: &mut Self::Component, members: &[&Self::Obs]) -> Result<()> {
        for obs in members {
            self.add(class, obs)?;
        }
        Ok(())
    }

    /// A class holding the given tasks, in order. Default: [`Self::empty`], then
    /// [`Self::extend`] (the full family builds its posterior from the batch sums).
    fn collect(&self, members: &[&Self::Obs]) -> Result<Self::Component> {
        let mut class = self.empty();
        self.extend(&mut class, members)?;
        Ok(class)
    }

    /// The Gibbs weight of a task outside the class: `ln M_c + ln p(obs | class)`
    /// (docs/model.md §5). `scratch` is a work buffer the sampler lends to every call.
    fn ln_weight_join(
        &self,
        class: &Self::Component,
        obs: &Self::Obs,
        scratch: &mut Vec<f64>,
    ) -> f64 {
        let _ = scratch;
        (self.count(class) as f64).ln() + self.ln_predictive(class, obs)
    }

    /// The predictive of one more task's weights `N(mean, cov)` when it is Gaussian (the
    /// tied family's), `None` otherwise: transfer then takes Laplace's method about the
    /// posterior under this Gaussian (docs/model.md §10.12).
    fn gaussian_predictive(&self, class: &Self::Component) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let _ = class;
        None
    }

    /// The Gibbs weight of a task inside the class (`M_c ≥ 2`) as if it were removed:
    /// `ln(M_c − 1) + ln p(obs | class without obs)`, without changing the class; `None`
    /// when it cannot be evaluated in place (round-off), and the sampler then removes the
    /// task explicitly. Default: remove from a copy, evaluate (the full family evaluates it
    /// from the class's own factor by the matrix-determinant lemma).
    fn ln_weight_own(
        &self,
        class: &Self::Component,
        obs: &Self::Obs,
        scratch: &mut Vec<f64>,
    ) -> Option<f64> {
        let mut without = class.clone();
        self.remove(&mut without, obs).ok()?;
        Some(self.ln_weight_join(&without, obs, scratch))
    }
}

/// The evidence of a set of tasks under one family: the sum of their class's evidence.
pub fn set_evidence<F: ComponentFamily>(family: &F, obs: &[TaskObs]) -> Result<f64> {
    let mut class = family.empty();
    for o in obs {
        family.add(&mut class, &family.observe(o))?;
    }
    Ok(family.ln_evidence(&class))
}

/// Fixtures and the identity every family's tests check.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use crate::model::Hyperprior;
    use crate::model::settings::{ClassCov, HyperpriorScale, ModelSettings, NoiseScope};
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    pub(crate) fn model(cov: ClassCov, noise: NoiseScope) -> ModelSettings {
        ModelSettings {
            noise_scope: noise,
            class_cov: cov,
            hyperprior_scale: HyperpriorScale::Fixed,
            split_merge: 0,
            tied: false,
            empirical_mean: false,
            ..ModelSettings::paper()
        }
    }

    pub(crate) fn prior(d: usize) -> Hyperprior {
        Hyperprior::new(
            DVector::from_fn(d, |i, _| 0.3 * i as f64),
            1.5,
            d as f64 + 2.0,
            DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 }),
            2.0,
            1.5,
        )
        .unwrap()
    }

    pub(crate) fn random_obs(d: usize, rng: &mut ChaCha8Rng) -> TaskObs {
        TaskObs {
            w: DVector::from_fn(d, |_, _| rng.random_range(-2.0..2.0)),
            n: rng.random_range(5..30) as f64,
            q: rng.random_range(0.5..20.0),
        }
    }

    /// `ln_predictive(c, x) = ln_evidence(c + x) − ln_evidence(c)`, for every family.
    pub(crate) fn check_predictive_is_ratio<F: ComponentFamily>(family: &F, d: usize, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut class = family.empty();
        assert_eq!(family.ln_evidence(&class), 0.0);
        for _ in 0..5 {
            let x = random_obs(d, &mut rng);
            let before = family.ln_evidence(&class);
            let x = family.observe(&x);
            let pred = family.ln_predictive(&class, &x);
            family.add(&mut class, &x).unwrap();
            let after = family.ln_evidence(&class);
            assert!(
                (after - before - pred).abs() < 1e-9,
                "{after} − {before} ≠ {pred}"
            );
        }
    }
}
