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
mod tests;
