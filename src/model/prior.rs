//! The resolved hyper-prior of a model (docs/model.md §10): the paper's ψ0 mapped to the
//! chosen covariance family, possibly rescaled by the empirical-Bayes scale, with the prior
//! densities and modes EM needs and the component family the sampler uses.
//!
//! Used by EM (prior densities, modes), by MCMTL (which family, which observations) and by
//! the empirical-Bayes scale search (evidence of a set of weights).

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::ln_gamma;
use crate::model::family::{FullFamily, TaskObs, VarianceFamily, ln_noise_evidence, set_evidence};
use crate::model::settings::{ClassCov, ModelSettings, NoiseScope};
use crate::model::{ClassParams, Hyperprior, PreparedClass};

/// The hyper-prior of a model: ψ0 for the full family, `(μ0, k0, a_v, b_v)` for the
/// diagonal and isotropic ones, `(α0, β0)` for the noise in all.
///
/// # Formula
///
/// Mapping of the paper's ψ0 to the Normal-inverse-Gamma families (docs/model.md §10.2):
/// under `Σ ~ IW(ν0, Σ0)` each diagonal entry is marginally `Σ_jj ~ IG((ν0 − d + 1)/2, Σ0_jj/2)`,
/// so `a_v = (ν0 − d + 1)/2` and `b_vj = Σ0_jj / 2` (diag); the isotropic family takes the
/// same `a_v` and `b_v = tr(Σ0) / (2d)`. With the empirical scale `s` (docs/model.md §10.3),
/// `Σ0 = s·I` (full) or `b_v = s` (diag, iso).
#[derive(Debug, Clone)]
pub struct ModelPrior {
    settings: ModelSettings,
    niw: Hyperprior,
    variance: VariancePrior,
}

/// The Normal-inverse-Gamma hyper-prior of the diagonal / isotropic families:
/// `μ_cj | v ~ N(μ0j, v/k0)`, `v ~ IG(a_v, b_v)` (one `b_v` per dimension for diag, one
/// for iso).
#[derive(Debug, Clone, PartialEq)]
pub struct VariancePrior {
    /// a_v.
    pub shape: f64,
    /// b_v: length d (diag) or 1 (iso).
    pub rates: DVector<f64>,
}

impl ModelPrior {
    /// The model's prior from the paper's ψ0 (mapping in the type's doc).
    pub fn new(prior: &Hyperprior, settings: ModelSettings) -> Result<Self> {
        settings.validate()?;
        let d = prior.dim();
        let shape = (prior.dof() - d as f64 + 1.0) / 2.0;
        let diagonal = prior.scale().diagonal() / 2.0;
        let rates = match settings.class_cov {
            ClassCov::Iso => DVector::from_element(1, diagonal.mean()),
            ClassCov::Full | ClassCov::Diag => diagonal,
        };
        Ok(ModelPrior {
            settings,
            niw: prior.clone(),
            variance: VariancePrior { shape, rates },
        })
    }

    /// The same model with scale `s`: `Σ0 = s·I` (full) or every `b_v = s` (diag, iso).
    pub fn with_scale(&self, scale: f64) -> Result<Self> {
        self.rescaled(
            "hyperprior scale s",
            scale,
            |h| DMatrix::identity(h.dim(), h.dim()) * scale,
            |rates| rates.fill(scale),
        )
    }

    /// The same model with its covariance scale multiplied by `factor`: `Σ0 ← factor·Σ0`
    /// (full) or every `b_v ← factor·b_v` (diag, iso).
    pub fn scaled_by(&self, factor: f64) -> Result<Self> {
        self.rescaled(
            "hyperprior scale factor",
            factor,
            |h| h.scale() * factor,
            |rates| rates.scale_mut(factor),
        )
    }

    /// The model with a new `Σ0` (full) or new rates `b_v` (diag, iso); `value`, which they
    /// are made from, must be positive and finite (errors name `field`).
    fn rescaled(
        &self,
        field: &str,
        value: f64,
        sigma0: impl FnOnce(&Hyperprior) -> DMatrix<f64>,
        rates: impl FnOnce(&mut DVector<f64>),
    ) -> Result<Self> {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::invalid(
                field,
                format!("{value} must be > 0 and finite"),
            ));
        }
        let mut out = self.clone();
        match self.settings.class_cov {
            ClassCov::Full => {
                let h = &self.niw;
                out.niw = Hyperprior::new(
                    h.mean().clone(),
                    h.strength(),
                    h.dof(),
                    sigma0(h),
                    h.shape(),
                    h.rate(),
                )?;
            }
            ClassCov::Diag | ClassCov::Iso => rates(&mut out.variance.rates),
        }
        Ok(out)
    }

    /// The same model with class means pooled towards `shared` with strength κ =
    /// `strength` (docs/model.md §10.13); κ = 0 returns the model unchanged.
    ///
    /// # Formula
    ///
    /// `μ_c | Σ_c ~ N(μ0, Σ_c/k0) · N(μ_c; m, Σ_c/κ) ∝ N(μ0_κ, Σ_c/(k0 + κ))` with
    /// `μ0_κ = (k0 μ0 + κ m)/(k0 + κ)`: ψ0 with μ0 ← μ0_κ and k0 ← k0 + κ, every other
    /// hyper-parameter (ν0, Σ0 or (a_v, b_v), α0, β0) unchanged.
    pub fn with_pooled_means(&self, shared: &DVector<f64>, strength: f64) -> Result<Self> {
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(Error::invalid(
                "pooling strength κ",
                format!("{strength} must be ≥ 0 and finite"),
            ));
        }
        if shared.len() != self.dim() {
            return Err(Error::invalid(
                "shared mean m",
                format!("length {} must be d = {}", shared.len(), self.dim()),
            ));
        }
        if strength == 0.0 {
            return Ok(self.clone());
        }
        let h = &self.niw;
        let k0 = h.strength();
        let mean = (h.mean() * k0 + shared * strength) / (k0 + strength);
        let mut out = self.clone();
        out.niw = Hyperprior::new(
            mean,
            k0 + strength,
            h.dof(),
            h.scale().clone(),
            h.shape(),
            h.rate(),
        )?;
        Ok(out)
    }

    /// The same model after observing `strength` = γ pseudo-tasks of SCMTL's class `class`,
    /// each of `samples` transitions (docs/model.md §10.16); γ = 0 returns the model unchanged.
    ///
    /// # Formula
    ///
    /// The conjugate update of ψ0 by γ tasks whose weights have mean μ_S and scatter γΣ_S,
    /// and whose γ·n̄ residuals have variance σ²_S:
    /// `k0' = k0 + γ`, `μ0' = (k0 μ0 + γ μ_S)/(k0 + γ)`, `ν0' = ν0 + γ`,
    /// `Σ0' = Σ0 + γ Σ_S + (k0 γ/(k0 + γ)) (μ_S − μ0)(μ_S − μ0)ᵀ`,
    /// `α0' = α0 + γ n̄/2`, `β0' = β0 + γ n̄ σ²_S/2`. Defined for the full family only
    /// ([`ModelSettings::validate`] refuses the others).
    pub fn with_pseudo_tasks(
        &self,
        class: &ClassParams,
        samples: f64,
        strength: f64,
    ) -> Result<Self> {
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(Error::invalid(
                "shrinkage strength γ",
                format!("{strength} must be ≥ 0 and finite"),
            ));
        }
        if self.settings.class_cov != ClassCov::Full {
            return Err(Error::invalid(
                "model.class_cov",
                "pseudo-tasks of SCMTL's class are defined for the full covariance only",
            ));
        }
        // μ0' and k0' are the pooled means' (§10.13) with m = μ_S.
        let mut out = self.with_pooled_means(&class.mean, strength)?;
        if strength == 0.0 {
            return Ok(out);
        }
        let h = &self.niw;
        let k0 = h.strength();
        let gap = &class.mean - h.mean();
        let scale = h.scale()
            + &class.cov * strength
            + &gap * gap.transpose() * (k0 * strength / (k0 + strength));
        out.niw = Hyperprior::new(
            out.niw.mean().clone(),
            out.niw.strength(),
            h.dof() + strength,
            scale,
            h.shape() + strength * samples / 2.0,
            h.rate() + strength * samples * class.noise_var / 2.0,
        )?;
        Ok(out)
    }

    /// The model settings.
    pub fn settings(&self) -> &ModelSettings {
        &self.settings
    }
    /// ψ0 (with the rescaled Σ0 under the full family and an empirical scale).
    pub fn niw(&self) -> &Hyperprior {
        &self.niw
    }
    /// `(a_v, b_v)` of the diagonal / isotropic families.
    pub fn variance(&self) -> &VariancePrior {
        &self.variance
    }
    /// The feature dimension d.
    pub fn dim(&self) -> usize {
        self.niw.dim()
    }

    /// The mode of `p(μ, Σ | ψ)` with the noise mode `β0/(α0+1)`; EM's starting point.
    ///
    /// # Formula
    ///
    /// Full: `Σ = Σ0/(ν0+d+2)`; diag: `v_j = b_vj/(a_v + 3/2)`; iso: `v = b_v/(a_v + 1 + d/2)`
    /// (the M-steps of docs/model.md §10.2 with no tasks).
    pub fn mode(&self) -> ClassParams {
        let mut mode = self.niw.mode();
        let d = self.dim() as f64;
        let a = self.variance.shape;
        match self.settings.class_cov {
            ClassCov::Full => {}
            ClassCov::Diag => {
                mode.cov = DMatrix::from_diagonal(&(&self.variance.rates / (a + 1.5)));
            }
            ClassCov::Iso => {
                let v = self.variance.rates[0] / (a + 1.0 + d / 2.0);
                mode.cov = DMatrix::identity(self.dim(), self.dim()) * v;
            }
        }
        mode
    }

    /// `ln p(μ, Σ | ψ)` with all normalising constants (the noise factor excluded).
    ///
    /// # Formula
    ///
    /// Full: `ln N(μ; μ0, Σ/k0) + ln IW(Σ; ν0, Σ0)`; diag: `Σ_j ln N(μ_j; μ0j, v_j/k0) +
    /// ln IG(v_j; a_v, b_vj)`; iso: `Σ_j ln N(μ_j; μ0j, v/k0) + ln IG(v; a_v, b_v)`
    /// (docs/model.md §10.2).
    pub fn ln_density_mean_cov(&self, class: &PreparedClass) -> f64 {
        let p = class.params();
        let k0 = self.niw.strength();
        let mu0 = self.niw.mean();
        let a = self.variance.shape;
        let normal = |j: usize, v: f64| {
            -0.5 * (2.0 * PI * v / k0).ln() - k0 * (p.mean[j] - mu0[j]).powi(2) / (2.0 * v)
        };
        match self.settings.class_cov {
            ClassCov::Full => self.niw.ln_density_niw(class),
            ClassCov::Diag => (0..self.dim())
                .map(|j| {
                    let v = p.cov[(j, j)];
                    normal(j, v) + ln_inv_gamma(v, a, self.variance.rates[j])
                })
                .sum(),
            ClassCov::Iso => {
                let v = p.cov[(0, 0)];
                (0..self.dim()).map(|j| normal(j, v)).sum::<f64>()
                    + ln_inv_gamma(v, a, self.variance.rates[0])
            }
        }
    }

    /// `ln IG(σ²; α0, β0)`, the prior density of one noise variance.
    pub fn ln_density_noise(&self, noise_var: f64) -> f64 {
        ln_inv_gamma(noise_var, self.niw.shape(), self.niw.rate())
    }

    /// The observations a class sees of a task with weights `w`, `n` samples and residual
    /// `q`: `(w, n, q)` under class noise, `(w, 0, 0)` under task noise (the σ²_m factor does
    /// not depend on the class; docs/model.md §10.1).
    pub fn class_obs(&self, w: DVector<f64>, n: f64, q: f64) -> TaskObs {
        match self.settings.noise_scope {
            NoiseScope::Class => TaskObs { w, n, q },
            NoiseScope::Task => TaskObs { w, n: 0.0, q: 0.0 },
        }
    }

    /// The factor of one task's own σ²_m in the log joint: `ln p(R | ψ0)`'s IG part under
    /// task noise, 0 under class noise (where it lives in the class evidence).
    ///
    /// # Formula
    ///
    /// `ln Γ(α0 + n/2) − ln Γ(α0) + α0 ln β0 − (α0 + n/2) ln(β0 + q/2)` (docs/model.md §10.1).
    pub fn ln_task_noise_evidence(&self, n: f64, q: f64) -> f64 {
        match self.settings.noise_scope {
            NoiseScope::Class => 0.0,
            NoiseScope::Task => ln_noise_evidence(self.niw.shape(), self.niw.rate(), n, q),
        }
    }

    /// The one-class evidence of a set of weight vectors alone (no noise factor): the
    /// objective of the empirical-Bayes scale (docs/model.md §10.3).
    pub fn ln_weights_evidence(&self, weights: &[DVector<f64>]) -> Result<f64> {
        let obs: Vec<TaskObs> = weights
            .iter()
            .map(|w| TaskObs {
                w: w.clone(),
                n: 0.0,
                q: 0.0,
            })
            .collect();
        match self.settings.class_cov {
            ClassCov::Full => set_evidence(&FullFamily::new(&self.niw), &obs),
            ClassCov::Diag | ClassCov::Iso => set_evidence(&self.variance_family(), &obs),
        }
    }

    /// The diagonal or isotropic family of this prior (by `settings.class_cov`; the full
    /// family is [`FullFamily`] over [`ModelPrior::niw`]).
    pub fn variance_family(&self) -> VarianceFamily {
        VarianceFamily {
            mean: self.niw.mean().clone(),
            strength: self.niw.strength(),
            shape: self.variance.shape,
            rates: self.variance.rates.clone(),
            isotropic: self.settings.class_cov == ClassCov::Iso,
            noise_shape: self.niw.shape(),
            noise_rate: self.niw.rate(),
        }
    }
}

/// `ln IG(x; a, b) = a ln b − ln Γ(a) − (a+1) ln x − b/x`.
fn ln_inv_gamma(x: f64, a: f64, b: f64) -> f64 {
    a * b.ln() - ln_gamma(a) - (a + 1.0) * x.ln() - b / x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::family::ComponentFamily;
    use crate::model::family::testing::{model, prior, random_obs};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn task_noise_hides_n_and_q_from_the_class() {
        let p = prior(2);
        let class = ModelPrior::new(&p, model(ClassCov::Diag, NoiseScope::Class)).unwrap();
        let task = ModelPrior::new(&p, model(ClassCov::Diag, NoiseScope::Task)).unwrap();
        let w = DVector::from_vec(vec![0.5, 1.0]);
        assert_eq!(class.class_obs(w.clone(), 7.0, 2.0).n, 7.0);
        let hidden = task.class_obs(w, 7.0, 2.0);
        assert_eq!((hidden.n, hidden.q), (0.0, 0.0));
        assert_eq!(class.ln_task_noise_evidence(7.0, 2.0), 0.0);
        // The task factor is the IG part of the paper's predictive under ψ0.
        let expected = ln_gamma(2.0 + 3.5) - ln_gamma(2.0) + 2.0 * 1.5f64.ln()
            - (2.0 + 3.5) * (1.5f64 + 1.0).ln();
        assert!((task.ln_task_noise_evidence(7.0, 2.0) - expected).abs() < 1e-12);
    }

    #[test]
    fn pooling_moves_mu0_towards_the_shared_mean_and_adds_to_k0() {
        let p = prior(3);
        let full = ModelPrior::new(&p, model(ClassCov::Iso, NoiseScope::Task)).unwrap();
        let shared = DVector::from_vec(vec![1.0, -2.0, 4.0]);
        let same = full.with_pooled_means(&shared, 0.0).unwrap();
        assert_eq!(same.niw().mean(), full.niw().mean());
        assert_eq!(same.niw().strength(), full.niw().strength());
        let pooled = full.with_pooled_means(&shared, 3.0).unwrap();
        // k0 = 1.5, μ0 = (0, 0.3, 0.6): μ0_κ = (1.5 μ0 + 3 m)/4.5.
        assert_eq!(pooled.niw().strength(), 4.5);
        let expected = (full.niw().mean() * 1.5 + &shared * 3.0) / 4.5;
        assert!((pooled.niw().mean() - expected).norm() < 1e-15);
        assert_eq!(pooled.variance(), full.variance());
        assert_eq!(pooled.niw().scale(), full.niw().scale());
        let far = full.with_pooled_means(&shared, 1e12).unwrap();
        assert!((far.niw().mean() - &shared).norm() < 1e-9);
        assert!(
            full.with_pooled_means(&shared, -1.0)
                .unwrap_err()
                .to_string()
                .starts_with("pooling strength")
        );
    }

    /// The set evidence of `obs` under the full family of ψ `h`.
    fn full_evidence(h: &Hyperprior, obs: &[TaskObs]) -> f64 {
        let family = FullFamily::new(h);
        let refs: Vec<&TaskObs> = obs.iter().collect();
        let mut class = family.empty();
        family.extend(&mut class, &refs).unwrap();
        family.ln_evidence(&class)
    }

    #[test]
    fn pseudo_tasks_are_the_conjugate_update_by_tasks_of_that_class() {
        // γ = 4 tasks whose weights have mean μ_S and scatter 4 Σ_S, each of n̄ samples with
        // residual n̄ σ²_S: the evidence of other tasks under ψ0 updated by them is the
        // ratio of evidences under ψ0 (every one of the six updates enters it).
        let p = prior(3);
        let full = ModelPrior::new(&p, model(ClassCov::Full, NoiseScope::Class)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (samples, noise_var) = (12.0, 0.7);
        let pseudo: Vec<TaskObs> = (0..4)
            .map(|_| TaskObs {
                w: random_obs(3, &mut rng).w,
                n: samples,
                q: samples * noise_var,
            })
            .collect();
        let mean = pseudo.iter().map(|o| &o.w).sum::<DVector<f64>>() / 4.0;
        let cov = pseudo
            .iter()
            .map(|o| (&o.w - &mean) * (&o.w - &mean).transpose())
            .sum::<DMatrix<f64>>()
            / 4.0;
        let class = ClassParams {
            mean,
            cov,
            noise_var,
        };
        let updated = full.with_pseudo_tasks(&class, samples, 4.0).unwrap();
        let others: Vec<TaskObs> = (0..3).map(|_| random_obs(3, &mut rng)).collect();
        let both: Vec<TaskObs> = pseudo.iter().chain(&others).cloned().collect();
        let ratio = full_evidence(&p, &both) - full_evidence(&p, &pseudo);
        let direct = full_evidence(updated.niw(), &others);
        assert!((direct - ratio).abs() < 1e-9, "{direct} vs {ratio}");
        // γ = 0 is ψ0; a huge γ puts the prior's mode at SCMTL's class.
        let same = full.with_pseudo_tasks(&class, samples, 0.0).unwrap();
        assert_eq!(same.niw().scale(), full.niw().scale());
        let far = full
            .with_pseudo_tasks(&class, samples, 1e12)
            .unwrap()
            .niw()
            .clone();
        let d = 3.0;
        assert!((far.mean() - &class.mean).norm() < 1e-9);
        assert!((far.scale() / (far.dof() + d + 2.0) - &class.cov).norm() < 1e-9);
        assert!((far.rate() / (far.shape() + 1.0) - noise_var).abs() < 1e-9);
        let iso = ModelPrior::new(&p, model(ClassCov::Iso, NoiseScope::Class)).unwrap();
        let err = iso.with_pseudo_tasks(&class, samples, 1.0).unwrap_err();
        assert!(err.to_string().contains("model.class_cov"), "{err}");
        let err = full.with_pseudo_tasks(&class, samples, -1.0).unwrap_err();
        assert!(err.to_string().starts_with("shrinkage strength"), "{err}");
    }

    #[test]
    fn scale_replaces_sigma0_or_b_v_and_is_validated() {
        let p = prior(3);
        let full = ModelPrior::new(&p, model(ClassCov::Full, NoiseScope::Class)).unwrap();
        let scaled = full.with_scale(0.25).unwrap();
        assert_eq!(scaled.niw().scale(), &(DMatrix::identity(3, 3) * 0.25));
        let iso = ModelPrior::new(&p, model(ClassCov::Iso, NoiseScope::Class)).unwrap();
        assert_eq!(iso.variance().rates.len(), 1);
        assert!((iso.variance().rates[0] - 1.0).abs() < 1e-15); // tr(Σ0)/(2d) = 6/6
        assert_eq!(iso.with_scale(4.0).unwrap().variance().rates[0], 4.0);
        assert!(
            full.with_scale(-1.0)
                .unwrap_err()
                .to_string()
                .starts_with("hyperprior scale")
        );
    }
}
