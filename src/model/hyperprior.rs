//! The Normal-inverse-Wishart × inverse-Gamma hyper-prior ψ = (μ0, k0, ν0, Σ0, α0, β0),
//! its conjugate update given a set of tasks, the evidence of a set and the predictive of
//! one more task (docs/model.md §2, §5).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::{SpdFactor, ln_gamma, ln_multigamma, symmetrize};
use crate::model::params::PreparedClass;

/// A validated hyper-prior `ψ = (μ0, k0, ν0, Σ0, α0, β0)`, or a conjugate posterior of one.
///
/// # Formula
///
/// `p(θ | ψ) = N(μ; μ0, Σ/k0) · IW(Σ; ν0, Σ0) · IG(σ²; α0, β0)` (docs/model.md §2).
///
/// Invariants (checked by [`Hyperprior::new`]): `k0 > 0`, `ν0 > d − 1`, `Σ0` SPD,
/// `α0 > 0`, `β0 > 0`, everything finite.
#[derive(Debug, Clone)]
pub struct Hyperprior {
    mean: DVector<f64>,
    strength: f64,
    dof: f64,
    scale: DMatrix<f64>,
    shape: f64,
    rate: f64,
    scale_factor: SpdFactor,
}

/// The raw, serialisable form of a hyper-prior, as read from JSON; see [`HyperpriorConfig::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HyperpriorConfig {
    /// μ0.
    pub mu0: Vec<f64>,
    /// k0.
    pub k0: f64,
    /// ν0.
    pub nu0: f64,
    /// Σ0, row by row.
    pub sigma0: Vec<Vec<f64>>,
    /// α0.
    pub alpha0: f64,
    /// β0.
    pub beta0: f64,
}

impl HyperpriorConfig {
    /// Checks every field (named `hyperprior.<field>` in errors) and builds the hyper-prior.
    pub fn validate(&self) -> Result<Hyperprior> {
        let d = self.mu0.len();
        if self.sigma0.len() != d || self.sigma0.iter().any(|row| row.len() != d) {
            return Err(Error::invalid(
                "hyperprior.sigma0",
                format!("must be a {d}×{d} matrix (d = length of mu0)"),
            ));
        }
        let scale = DMatrix::from_fn(d, d, |i, j| self.sigma0[i][j]);
        Hyperprior::new(
            DVector::from_vec(self.mu0.clone()),
            self.k0,
            self.nu0,
            scale,
            self.alpha0,
            self.beta0,
        )
    }
}

impl From<&Hyperprior> for HyperpriorConfig {
    fn from(h: &Hyperprior) -> Self {
        HyperpriorConfig {
            mu0: h.mean.iter().copied().collect(),
            k0: h.strength,
            nu0: h.dof,
            sigma0: h
                .scale
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
            alpha0: h.shape,
            beta0: h.rate,
        }
    }
}

impl Hyperprior {
    /// Validates and builds `ψ`; errors name the field (`hyperprior.k0`, …) and the range.
    pub fn new(
        mean: DVector<f64>,
        strength: f64,
        dof: f64,
        scale: DMatrix<f64>,
        shape: f64,
        rate: f64,
    ) -> Result<Self> {
        let d = mean.len();
        if d == 0 {
            return Err(Error::invalid(
                "hyperprior.mu0",
                "must have at least one entry",
            ));
        }
        if mean.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("hyperprior.mu0", "must be finite"));
        }
        positive("hyperprior.k0", strength)?;
        if !(dof.is_finite() && dof > d as f64 - 1.0) {
            return Err(Error::invalid(
                "hyperprior.nu0",
                format!("{dof} must be > d − 1 = {}", d - 1),
            ));
        }
        positive("hyperprior.alpha0", shape)?;
        positive("hyperprior.beta0", rate)?;
        if scale.shape() != (d, d) {
            return Err(Error::invalid(
                "hyperprior.sigma0",
                format!("must be {d}×{d}"),
            ));
        }
        let asym = (&scale - scale.transpose()).amax();
        if asym > 1e-9 * scale.amax().max(1.0) {
            return Err(Error::invalid("hyperprior.sigma0", "must be symmetric"));
        }
        let scale_factor = SpdFactor::new(scale.clone(), "hyperprior.sigma0").map_err(|_| {
            Error::invalid(
                "hyperprior.sigma0",
                "must be symmetric positive definite and finite",
            )
        })?;
        Ok(Hyperprior {
            mean,
            strength,
            dof,
            scale,
            shape,
            rate,
            scale_factor,
        })
    }

    /// The default of `bmtl-tui fit`: `μ0 = 0, k0 = 1, ν0 = d, Σ0 = 10·I, α0 = 2, β0 = 1`.
    pub fn default_for_dim(d: usize) -> Result<Self> {
        Self::isotropic(d, 1.0, d as f64, 10.0, 2.0, 1.0)
    }

    /// `μ0 = 0`, `Σ0 = scale·I`; the form of both of the paper's Tables 1 and 2.
    pub fn isotropic(
        d: usize,
        strength: f64,
        dof: f64,
        scale: f64,
        shape: f64,
        rate: f64,
    ) -> Result<Self> {
        Self::new(
            DVector::zeros(d),
            strength,
            dof,
            DMatrix::identity(d, d) * scale,
            shape,
            rate,
        )
    }

    /// The feature dimension d.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }
    /// μ0.
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }
    /// k0.
    pub fn strength(&self) -> f64 {
        self.strength
    }
    /// ν0.
    pub fn dof(&self) -> f64 {
        self.dof
    }
    /// Σ0.
    pub fn scale(&self) -> &DMatrix<f64> {
        &self.scale
    }
    /// α0.
    pub fn shape(&self) -> f64 {
        self.shape
    }
    /// β0.
    pub fn rate(&self) -> f64 {
        self.rate
    }
    /// The Cholesky factor of Σ0.
    pub fn scale_factor(&self) -> &SpdFactor {
        &self.scale_factor
    }

    /// The mode of `p(θ | ψ)`, EM's starting point (docs/model.md §4):
    /// `μ = μ0, Σ = Σ0/(ν0+d+2), σ² = β0/(α0+1)`.
    pub fn mode(&self) -> crate::model::ClassParams {
        let d = self.dim() as f64;
        crate::model::ClassParams {
            mean: self.mean.clone(),
            cov: &self.scale / (self.dof + d + 2.0),
            noise_var: self.rate / (self.shape + 1.0),
        }
    }

    /// The conjugate posterior `ψ'` given the tasks summarised in `sums` (docs/model.md §5).
    ///
    /// # Formula
    ///
    /// `k' = k0 + K, ν' = ν0 + K, μ' = (k0 μ0 + Σŵ)/k'`,
    /// `Σ' = Σ0 + Σ ŵŵᵀ + k0 μ0μ0ᵀ − k' μ'μ'ᵀ`, `α' = α0 + ½ Σ n`, `β' = β0 + ½ Σ q(ŵ)`.
    pub fn posterior(&self, sums: &ClassSums) -> Result<Hyperprior> {
        let k = self.strength + sums.count as f64;
        let mean = (&self.mean * self.strength + &sums.sum_w) / k;
        let scale = symmetrize(
            &self.scale + &sums.sum_wwt + &self.mean * self.mean.transpose() * self.strength
                - &mean * mean.transpose() * k,
        );
        let scale_factor = SpdFactor::new(scale.clone(), "posterior scale Σ'")?;
        Ok(Hyperprior {
            mean,
            strength: k,
            dof: self.dof + sums.count as f64,
            scale,
            shape: self.shape + 0.5 * sums.sum_n,
            rate: self.rate + 0.5 * sums.sum_q,
            scale_factor,
        })
    }

    /// `ln p(ŵ, R | ψ)`, the predictive of one more task with weights `w`, `n` samples and
    /// residual `q = q(ŵ)` (docs/model.md §5). The terms `−(n/2) ln 2π − ½ ln|P|` are dropped.
    pub fn ln_predictive(&self, w: &DVector<f64>, n: f64, q: f64) -> f64 {
        let mut scratch = vec![0.0; self.dim()];
        self.ln_predictive_with(w.as_slice(), n, q, &mut scratch)
    }

    /// `ln p(ŵ, R | ψ)` as [`Hyperprior::ln_predictive`], with a caller-provided `scratch`
    /// of length d.
    pub fn ln_predictive_with(&self, w: &[f64], n: f64, q: f64, scratch: &mut [f64]) -> f64 {
        let mahalanobis_sq = self
            .scale_factor
            .mahalanobis_sq(w, self.mean.as_slice(), scratch);
        let terms = PredictiveTerms::new(self);
        terms.ln_predictive(mahalanobis_sq, n, q, terms.ln_gamma_shape_plus(n))
    }

    /// The conjugate update `ψ → ψ⁺` by one task, in O(d²) (rank-one Cholesky update).
    ///
    /// # Formula
    ///
    /// `Σ⁺ = Σ + (k/(k+1))(ŵ−μ)(ŵ−μ)ᵀ`, `μ⁺ = (kμ + ŵ)/(k+1)`, `k⁺ = k+1`, `ν⁺ = ν+1`,
    /// `α⁺ = α + n/2`, `β⁺ = β + q/2` (docs/model.md §5).
    pub fn add_task(&mut self, w: &DVector<f64>, n: f64, q: f64) -> Result<()> {
        let u = w - &self.mean;
        let c = self.strength / (self.strength + 1.0);
        self.scale_factor
            .rank_one_update(&u, c, "posterior scale Σ'")?;
        self.scale.ger(c, &u, &u, 1.0);
        self.mean = (&self.mean * self.strength + w) / (self.strength + 1.0);
        self.strength += 1.0;
        self.dof += 1.0;
        self.shape += n / 2.0;
        self.rate += q / 2.0;
        Ok(())
    }

    /// The inverse of [`Hyperprior::add_task`]: removes a task added with the same values.
    ///
    /// A downdate that round-off makes indefinite is reported as an error and leaves `self`
    /// unchanged; the caller then rebuilds the posterior from its sums.
    pub fn remove_task(&mut self, w: &DVector<f64>, n: f64, q: f64) -> Result<()> {
        let strength = self.strength - 1.0;
        let mean = (&self.mean * self.strength - w) / strength;
        let u = w - &mean;
        let c = strength / self.strength;
        self.scale_factor
            .rank_one_update(&u, -c, "posterior scale Σ'")?;
        self.scale.ger(-c, &u, &u, 1.0);
        self.mean = mean;
        self.strength = strength;
        self.dof -= 1.0;
        self.shape -= n / 2.0;
        self.rate -= q / 2.0;
        Ok(())
    }

    /// `ln p(data_S | ψ)`, the evidence of a set of tasks: the chain of predictives in
    /// closed form, with `post = self.posterior(sums)` (docs/model.md §5, Gibbs trace).
    ///
    /// # Formula
    ///
    /// `−(Kd/2) ln π + (d/2) ln(k0/k') + (ν0/2) ln|Σ0| − (ν'/2) ln|Σ'| + ln Γ_d(ν'/2) − ln Γ_d(ν0/2)
    ///  + ln Γ(α') − ln Γ(α0) + α0 ln β0 − α' ln β'`.
    pub fn ln_evidence(
        &self,
        count: usize,
        post_ln_det: f64,
        post_shape: f64,
        post_rate: f64,
    ) -> f64 {
        let d = self.dim();
        let df = d as f64;
        let k_post = self.strength + count as f64;
        let nu_post = self.dof + count as f64;
        -(count as f64 * df / 2.0) * PI.ln()
            + df / 2.0 * (self.strength / k_post).ln()
            + self.dof / 2.0 * self.scale_factor.ln_det()
            - nu_post / 2.0 * post_ln_det
            + ln_multigamma(nu_post / 2.0, d)
            - ln_multigamma(self.dof / 2.0, d)
            + ln_gamma(post_shape)
            - ln_gamma(self.shape)
            + self.shape * self.rate.ln()
            - post_shape * post_rate.ln()
    }

    /// `ln p(θ | ψ) = ln N(μ; μ0, Σ/k0) + ln IW(Σ; ν0, Σ0) + ln IG(σ²; α0, β0)`, with all
    /// normalising constants.
    pub fn ln_density(&self, class: &PreparedClass) -> f64 {
        self.ln_density_niw(class) + self.ln_density_noise(class.params().noise_var)
    }

    /// `ln N(μ; μ0, Σ/k0) + ln IW(Σ; ν0, Σ0)`, the NIW part of [`Hyperprior::ln_density`].
    pub fn ln_density_niw(&self, class: &PreparedClass) -> f64 {
        let d = self.dim() as f64;
        let u = &class.params().mean - &self.mean;
        let ln_det_sigma = class.ln_det_cov();
        let normal = -d / 2.0 * (2.0 * PI).ln() + d / 2.0 * self.strength.ln()
            - 0.5 * ln_det_sigma
            - 0.5 * self.strength * class.cov_factor().quad_inv(&u);
        // tr(Σ⁻¹Σ0) as Σ_ij (Σ⁻¹)_ij (Σ0)_ij from the prepared inverse: O(d²), not a solve.
        let trace = class.cov_inv().dot(&self.scale);
        let inv_wishart = self.dof / 2.0 * self.scale_factor.ln_det()
            - self.dof * d / 2.0 * 2f64.ln()
            - ln_multigamma(self.dof / 2.0, self.dim())
            - (self.dof + d + 1.0) / 2.0 * ln_det_sigma
            - 0.5 * trace;
        normal + inv_wishart
    }

    /// `ln IG(σ²; α0, β0)`, the noise part of [`Hyperprior::ln_density`].
    pub fn ln_density_noise(&self, noise_var: f64) -> f64 {
        self.shape * self.rate.ln()
            - ln_gamma(self.shape)
            - (self.shape + 1.0) * noise_var.ln()
            - self.rate / noise_var
    }
}

/// The predictive `ln p(ŵ, R | ψ)` of docs/model.md §5, split into the terms that depend on ψ only
/// (computed once per class state and cached by the Gibbs sampler) and those of the task.
///
/// # Formula
///
/// With `k⁺ = k+1, ν⁺ = ν+1, ln|Σ⁺| = ln|Σ| + ln(1 + (k/k⁺) uᵀΣ⁻¹u)` (matrix-determinant
/// lemma, `u = ŵ − μ`), `α⁺ = α + n/2, β⁺ = β + q/2`:
///
/// `−(d/2) ln π + (d/2) ln(k/k⁺) + (ν/2) ln|Σ| − (ν⁺/2) ln|Σ⁺| + ln Γ((ν+1)/2) − ln Γ((ν+1−d)/2)
///  + ln Γ(α⁺) − ln Γ(α) + α ln β − α⁺ ln β⁺`,
///
/// where `ln Γ_d(ν⁺/2) − ln Γ_d(ν/2) = ln Γ((ν+1)/2) − ln Γ((ν+1−d)/2)` (the product telescopes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictiveTerms {
    /// `ln |Σ|` of ψ's scale.
    pub ln_det: f64,
    strength: f64,
    dof: f64,
    shape: f64,
    rate: f64,
    /// The ψ-only terms: `−(d/2) ln π + (d/2) ln(k/k⁺) + (ν/2) ln|Σ| + ln Γ((ν+1)/2)
    /// − ln Γ((ν+1−d)/2) − ln Γ(α) + α ln β`.
    base: f64,
}

impl PredictiveTerms {
    /// The terms of `ψ`.
    pub fn new(h: &Hyperprior) -> Self {
        Self::from_parts(
            h.dim(),
            h.strength,
            h.dof,
            h.scale_factor.ln_det(),
            h.shape,
            h.rate,
        )
    }

    /// The terms of a ψ given by its scalars and `ln |Σ|`.
    pub fn from_parts(
        d: usize,
        strength: f64,
        dof: f64,
        ln_det: f64,
        shape: f64,
        rate: f64,
    ) -> Self {
        let df = d as f64;
        let base = -df / 2.0 * PI.ln()
            + df / 2.0 * (strength / (strength + 1.0)).ln()
            + dof / 2.0 * ln_det
            + ln_gamma((dof + 1.0) / 2.0)
            - ln_gamma((dof + 1.0 - df) / 2.0)
            - ln_gamma(shape)
            + shape * rate.ln();
        PredictiveTerms {
            ln_det,
            strength,
            dof,
            shape,
            rate,
            base,
        }
    }

    /// `ln Γ(α + n/2)`, the one task-dependent special function (cacheable per n).
    pub fn ln_gamma_shape_plus(&self, n: f64) -> f64 {
        ln_gamma(self.shape + n / 2.0)
    }

    /// The predictive given `uᵀΣ⁻¹u`, and `ln Γ(α + n/2)` from [`Self::ln_gamma_shape_plus`].
    pub fn ln_predictive(
        &self,
        mahalanobis_sq: f64,
        n: f64,
        q: f64,
        ln_gamma_shape_plus: f64,
    ) -> f64 {
        let ln_det_plus =
            self.ln_det + (self.strength / (self.strength + 1.0) * mahalanobis_sq).ln_1p();
        self.ln_predictive_given_det_plus(ln_det_plus, n, q, ln_gamma_shape_plus)
    }

    /// The predictive given `ln |Σ⁺|` directly (the Gibbs sampler knows it when the task is
    /// still inside the class: `Σ⁺` is then the class's current scale).
    pub fn ln_predictive_given_det_plus(
        &self,
        ln_det_plus: f64,
        n: f64,
        q: f64,
        ln_gamma_shape_plus: f64,
    ) -> f64 {
        let shape_plus = self.shape + n / 2.0;
        self.base - (self.dof + 1.0) / 2.0 * ln_det_plus + ln_gamma_shape_plus
            - shape_plus * (self.rate + q / 2.0).ln()
    }
}

/// Running sums over the tasks of one class, so that adding or removing a task is O(d²):
/// count K, `Σŵ`, `Σŵŵᵀ`, `Σn`, `Σq(ŵ)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassSums {
    /// K, the number of tasks.
    pub count: usize,
    /// `Σ ŵ`.
    pub sum_w: DVector<f64>,
    /// `Σ ŵŵᵀ`.
    pub sum_wwt: DMatrix<f64>,
    /// `Σ n`.
    pub sum_n: f64,
    /// `Σ q(ŵ)`.
    pub sum_q: f64,
}

impl ClassSums {
    /// The sums of an empty set.
    pub fn empty(d: usize) -> Self {
        ClassSums {
            count: 0,
            sum_w: DVector::zeros(d),
            sum_wwt: DMatrix::zeros(d, d),
            sum_n: 0.0,
            sum_q: 0.0,
        }
    }

    /// Adds a task with weights `w`, `n` samples and residual `q`.
    pub fn add(&mut self, w: &DVector<f64>, n: f64, q: f64) {
        self.count += 1;
        self.sum_w += w;
        self.sum_wwt.ger(1.0, w, w, 1.0);
        self.sum_n += n;
        self.sum_q += q;
    }

    /// Removes a task previously added with the same values.
    pub fn remove(&mut self, w: &DVector<f64>, n: f64, q: f64) {
        self.count -= 1;
        self.sum_w -= w;
        self.sum_wwt.ger(-1.0, w, w, 1.0);
        self.sum_n -= n;
        self.sum_q -= q;
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, format!("{v} must be > 0 and finite")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn prior(d: usize) -> Hyperprior {
        let mut scale = DMatrix::identity(d, d) * 2.0;
        scale[(0, 1)] = 0.3;
        scale[(1, 0)] = 0.3;
        Hyperprior::new(
            DVector::from_fn(d, |i, _| i as f64 * 0.5),
            1.5,
            d as f64 + 1.0,
            scale,
            2.0,
            1.5,
        )
        .unwrap()
    }

    fn random_task(d: usize, rng: &mut ChaCha8Rng) -> (DVector<f64>, f64, f64) {
        (
            DVector::from_fn(d, |_, _| rng.random_range(-2.0..2.0)),
            rng.random_range(5..30) as f64,
            rng.random_range(0.5..20.0),
        )
    }

    fn evidence(p: &Hyperprior, sums: &ClassSums) -> f64 {
        let post = p.posterior(sums).unwrap();
        p.ln_evidence(
            sums.count,
            post.scale_factor().ln_det(),
            post.shape(),
            post.rate(),
        )
    }

    #[test]
    fn predictive_is_ratio_of_marginals() {
        let d = 3;
        let p = prior(d);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut sums = ClassSums::empty(d);
        for _ in 0..4 {
            let (w, n, q) = random_task(d, &mut rng);
            let before = evidence(&p, &sums);
            let pred = p.posterior(&sums).unwrap().ln_predictive(&w, n, q);
            sums.add(&w, n, q);
            let after = evidence(&p, &sums);
            assert!(
                (after - before - pred).abs() < 1e-9,
                "{after} − {before} ≠ {pred}"
            );
        }
    }

    #[test]
    fn evidence_of_nothing_is_zero_and_posterior_scale_matches_scatter_form() {
        let d = 2;
        let p = prior(d);
        assert!(evidence(&p, &ClassSums::empty(d)).abs() < 1e-12);
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let tasks: Vec<_> = (0..5).map(|_| random_task(d, &mut rng)).collect();
        let mut sums = ClassSums::empty(d);
        tasks.iter().for_each(|(w, n, q)| sums.add(w, *n, *q));
        let k = tasks.len() as f64;
        let mean_w = &sums.sum_w / k;
        let mut scatter = p.scale().clone();
        for (w, _, _) in &tasks {
            scatter += (w - &mean_w) * (w - &mean_w).transpose();
        }
        let dev = &mean_w - p.mean();
        scatter += &dev * dev.transpose() * (p.strength() * k / (p.strength() + k));
        assert!((p.posterior(&sums).unwrap().scale() - scatter).norm() < 1e-10);
    }

    #[test]
    fn one_dimensional_predictive_matches_student_t_times_gamma_ratio() {
        // d = 1: the NIW predictive of w is Student-t with ν − d + 1 = ν degrees of freedom,
        // location μ and squared scale Σ(k+1)/(kν) (Murphy 2007, "Conjugate Bayesian
        // analysis of the Gaussian distribution", §9); the IG part is the Gamma-ratio.
        let p = Hyperprior::new(
            DVector::from_vec(vec![0.5]),
            2.0,
            3.0,
            DMatrix::from_element(1, 1, 1.7),
            2.5,
            1.2,
        )
        .unwrap();
        let (w, n, q) = (1.3, 4.0, 2.2);
        let nu = 3.0;
        let s2 = 1.7 * 3.0 / (2.0 * nu);
        let z = (w - 0.5f64).powi(2) / (nu * s2);
        let ln_t = ln_gamma((nu + 1.0) / 2.0)
            - ln_gamma(nu / 2.0)
            - 0.5 * (nu * PI * s2).ln()
            - (nu + 1.0) / 2.0 * z.ln_1p();
        let ln_ig = 2.5 * 1.2f64.ln() - ln_gamma(2.5) + ln_gamma(2.5 + n / 2.0)
            - (2.5 + n / 2.0) * (1.2 + q / 2.0f64).ln();
        let got = p.ln_predictive(&DVector::from_vec(vec![w]), n, q);
        assert!(
            (got - ln_t - ln_ig).abs() < 1e-10,
            "{got} vs {}",
            ln_t + ln_ig
        );
    }

    #[test]
    fn incremental_add_and_remove_match_batch_posterior() {
        let d = 3;
        let p = prior(d);
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        let tasks: Vec<_> = (0..4).map(|_| random_task(d, &mut rng)).collect();
        let mut sums = ClassSums::empty(d);
        let mut post = p.clone();
        for (w, n, q) in &tasks {
            sums.add(w, *n, *q);
            post.add_task(w, *n, *q).unwrap();
        }
        let (w, n, q) = &tasks[1];
        sums.remove(w, *n, *q);
        post.remove_task(w, *n, *q).unwrap();
        let batch = p.posterior(&sums).unwrap();
        assert!((post.mean() - batch.mean()).norm() < 1e-10);
        assert!((post.scale() - batch.scale()).norm() < 1e-9);
        assert!((post.scale_factor().matrix() - batch.scale()).norm() < 1e-9);
        assert!(
            (post.strength() - batch.strength()).abs() < 1e-12
                && (post.dof() - batch.dof()).abs() < 1e-12
        );
        assert!(
            (post.shape() - batch.shape()).abs() < 1e-12
                && (post.rate() - batch.rate()).abs() < 1e-12
        );
        let mut scratch = vec![0.0; d];
        let (w2, n2, q2) = &tasks[0];
        let slow = batch.ln_predictive(w2, *n2, *q2);
        assert!(
            (post.ln_predictive_with(w2.as_slice(), *n2, *q2, &mut scratch) - slow).abs() < 1e-9
        );
    }

    #[test]
    fn sums_remove_undoes_add() {
        let d = 3;
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        let mut sums = ClassSums::empty(d);
        let a = random_task(d, &mut rng);
        let b = random_task(d, &mut rng);
        sums.add(&a.0, a.1, a.2);
        let only_a = sums.clone();
        sums.add(&b.0, b.1, b.2);
        sums.remove(&b.0, b.1, b.2);
        assert!((sums.sum_wwt - only_a.sum_wwt).norm() < 1e-12 && sums.count == 1);
    }

    #[test]
    fn invalid_hyperpriors_name_the_field() {
        let d = 3;
        let cfg = |nu0: f64, k0: f64| HyperpriorConfig {
            mu0: vec![0.0; d],
            k0,
            nu0,
            sigma0: vec![
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 1.0],
            ],
            alpha0: 1.0,
            beta0: 1.0,
        };
        assert!(
            cfg(2.0, 1.0)
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("hyperprior.nu0")
        );
        assert!(
            cfg(4.0, 0.0)
                .validate()
                .unwrap_err()
                .to_string()
                .starts_with("hyperprior.k0")
        );
        let mut bad = cfg(4.0, 1.0);
        bad.sigma0[2][2] = -1.0;
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .starts_with("hyperprior.sigma0")
        );
        bad.sigma0.pop();
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .starts_with("hyperprior.sigma0")
        );
        assert!(cfg(4.0, 1.0).validate().is_ok());
    }
}
