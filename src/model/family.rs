//! The class models of docs/model.md §10 behind one interface: a resolved [`ModelPrior`]
//! (the paper's hyper-prior, mapped to the chosen covariance family, possibly rescaled), and
//! [`ComponentFamily`] — adding and removing a task's observations to a class's sums, the
//! predictive of one more task and the evidence of the class — implemented by the full NIW
//! family ([`FullFamily`]) and the Normal-inverse-Gamma families ([`VarianceFamily`]:
//! diagonal and isotropic covariance).
//!
//! Used by EM (prior densities, modes), by the generic Gibbs sampler and split–merge moves
//! (families), and by the empirical-Bayes scale search (evidence of a set of weights).

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::{ln_gamma, squared_distance};
use crate::model::settings::{ClassCov, ModelSettings, NoiseScope};
use crate::model::{ClassParams, ClassSums, Hyperprior, PreparedClass};

/// Up/downdates of a full-family component between rebuilds from its sums (bounds the
/// round-off drift of rank-one updates, as in the paper's sampler).
const REFRESH_AFTER_UPDATES: usize = 32;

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
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::invalid(
                "hyperprior scale s",
                format!("{scale} must be > 0 and finite"),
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
                    DMatrix::identity(h.dim(), h.dim()) * scale,
                    h.shape(),
                    h.rate(),
                )?;
            }
            ClassCov::Diag | ClassCov::Iso => out.variance.rates.fill(scale),
        }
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

/// The noise part of an evidence: `ln Γ(α + n/2) − ln Γ(α) + α ln β − (α + n/2) ln(β + q/2)`,
/// exactly 0 for `n = q = 0`.
fn ln_noise_evidence(shape: f64, rate: f64, n: f64, q: f64) -> f64 {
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
}

/// The evidence of a set of tasks under one family: the sum of their class's evidence.
pub fn set_evidence<F: ComponentFamily>(family: &F, obs: &[TaskObs]) -> Result<f64> {
    let mut class = family.empty();
    for o in obs {
        family.add(&mut class, &family.observe(o))?;
    }
    Ok(family.ln_evidence(&class))
}

/// The paper's NIW × IG family (docs/model.md §5), for the generic sampler and split–merge moves.
#[derive(Debug, Clone, Copy)]
pub struct FullFamily<'a> {
    prior: &'a Hyperprior,
}

impl<'a> FullFamily<'a> {
    /// The family of ψ0.
    pub fn new(prior: &'a Hyperprior) -> Self {
        FullFamily { prior }
    }
}

/// One class of the full family: its sums and its conjugate posterior ψ_c (with the
/// Cholesky factor of Σ', kept by rank-one updates and rebuilt from the sums every
/// [`REFRESH_AFTER_UPDATES`] updates or when a downdate fails).
#[derive(Debug, Clone)]
pub struct FullComponent {
    sums: ClassSums,
    posterior: Hyperprior,
    updates: usize,
}

impl FullFamily<'_> {
    fn after_update(&self, class: &mut FullComponent, updated: bool) -> Result<()> {
        class.updates += 1;
        if !updated || class.updates >= REFRESH_AFTER_UPDATES {
            class.posterior = self.prior.posterior(&class.sums)?;
            class.updates = 0;
        }
        Ok(())
    }
}

impl ComponentFamily for FullFamily<'_> {
    type Component = FullComponent;
    type Obs = TaskObs;

    fn observe(&self, obs: &TaskObs) -> TaskObs {
        obs.clone()
    }

    fn empty(&self) -> FullComponent {
        FullComponent {
            sums: ClassSums::empty(self.prior.dim()),
            posterior: self.prior.clone(),
            updates: 0,
        }
    }

    fn add(&self, class: &mut FullComponent, obs: &TaskObs) -> Result<()> {
        class.sums.add(&obs.w, obs.n, obs.q);
        let updated = class.posterior.add_task(&obs.w, obs.n, obs.q).is_ok();
        self.after_update(class, updated)
    }

    fn remove(&self, class: &mut FullComponent, obs: &TaskObs) -> Result<()> {
        class.sums.remove(&obs.w, obs.n, obs.q);
        if class.sums.count == 0 {
            *class = self.empty();
            return Ok(());
        }
        let updated = class.posterior.remove_task(&obs.w, obs.n, obs.q).is_ok();
        self.after_update(class, updated)
    }

    fn count(&self, class: &FullComponent) -> usize {
        class.sums.count
    }

    fn ln_predictive(&self, class: &FullComponent, obs: &TaskObs) -> f64 {
        class.posterior.ln_predictive(&obs.w, obs.n, obs.q)
    }

    fn ln_evidence(&self, class: &FullComponent) -> f64 {
        let post = &class.posterior;
        self.prior.ln_evidence(
            class.sums.count,
            post.scale_factor().ln_det(),
            post.shape(),
            post.rate(),
        )
    }
}

/// The diagonal (`Σ_c = diag(v_c)`) or isotropic (`Σ_c = v_c·I`) Normal-inverse-Gamma
/// family, times the class noise factor `IG(σ²; α0, β0)` (docs/model.md §10.2).
#[derive(Debug, Clone, PartialEq)]
pub struct VarianceFamily {
    mean: DVector<f64>,
    strength: f64,
    shape: f64,
    rates: DVector<f64>,
    isotropic: bool,
    noise_shape: f64,
    noise_rate: f64,
}

/// Running sums of one class of a [`VarianceFamily`]: K, `Σŵ`, `Σŵ²` (per dimension), `Σn`,
/// `Σq`; O(d) to update.
#[derive(Debug, Clone, PartialEq)]
pub struct VarianceSums {
    count: usize,
    sum_w: DVector<f64>,
    sum_w2: DVector<f64>,
    sum_n: f64,
    sum_q: f64,
}

impl VarianceFamily {
    /// Per dimension j, the posterior `(k', μ'_j, 2(b'_j − b_vj))` given the sums: the
    /// scatter term `Σ(ŵ_j − x̄_j)² + k0 K (x̄_j − μ0j)²/k' = Σŵ_j² + k0 μ0j² − k' μ'_j²`.
    fn scatter(&self, sums: &VarianceSums, j: usize) -> (f64, f64) {
        let k = self.strength + sums.count as f64;
        let mu0 = self.mean[j];
        let mu = (self.strength * mu0 + sums.sum_w[j]) / k;
        let scatter = sums.sum_w2[j] + self.strength * mu0 * mu0 - k * mu * mu;
        (mu, scatter.max(0.0))
    }
}

impl ComponentFamily for VarianceFamily {
    type Component = VarianceSums;
    type Obs = TaskObs;

    fn observe(&self, obs: &TaskObs) -> TaskObs {
        obs.clone()
    }

    fn empty(&self) -> VarianceSums {
        let d = self.mean.len();
        VarianceSums {
            count: 0,
            sum_w: DVector::zeros(d),
            sum_w2: DVector::zeros(d),
            sum_n: 0.0,
            sum_q: 0.0,
        }
    }

    fn add(&self, class: &mut VarianceSums, obs: &TaskObs) -> Result<()> {
        class.count += 1;
        class.sum_w += &obs.w;
        class.sum_w2 += obs.w.component_mul(&obs.w);
        class.sum_n += obs.n;
        class.sum_q += obs.q;
        Ok(())
    }

    fn remove(&self, class: &mut VarianceSums, obs: &TaskObs) -> Result<()> {
        if class.count == 0 {
            return Err(Error::invalid(
                "class",
                "removing a task from an empty class",
            ));
        }
        class.count -= 1;
        if class.count == 0 {
            *class = self.empty();
            return Ok(());
        }
        class.sum_w -= &obs.w;
        class.sum_w2 -= obs.w.component_mul(&obs.w);
        class.sum_n -= obs.n;
        class.sum_q -= obs.q;
        Ok(())
    }

    fn count(&self, class: &VarianceSums) -> usize {
        class.count
    }

    /// # Formula
    ///
    /// With the class's posterior `k, a, μ_j, b_j` (docs/model.md §10.2):
    ///
    /// ```text
    /// diag: Σ_j [ln Γ(a + ½) − ln Γ(a) + a ln b_j − (a + ½) ln(b_j + k(x_j − μ_j)²/(2(k+1)))
    ///            + ½ ln(k/(k+1))] − (d/2) ln 2π                  (a Student-t per dimension)
    /// iso:  ln Γ(a + d/2) − ln Γ(a) + a ln b − (a + d/2) ln(b + k‖x − μ‖²/(2(k+1)))
    ///       + (d/2) ln(k/(k+1)) − (d/2) ln 2π                    (a multivariate t)
    /// noise: + ln Γ(α' + n/2) − ln Γ(α') + α' ln β' − (α' + n/2) ln(β' + q/2)
    /// ```
    fn ln_predictive(&self, class: &VarianceSums, obs: &TaskObs) -> f64 {
        let d = self.mean.len();
        let df = d as f64;
        let k = self.strength + class.count as f64;
        let shrink = k / (k + 1.0);
        let per_dim = if self.isotropic { df / 2.0 } else { 0.5 };
        let a = self.shape + class.count as f64 * per_dim;
        let gamma_ratio = ln_gamma(a + per_dim) - ln_gamma(a);
        let mut total = df / 2.0 * shrink.ln() - df / 2.0 * (2.0 * PI).ln();
        if self.isotropic {
            let mut b = self.rates[0];
            let mut dist = 0.0;
            for j in 0..d {
                let (mu, scatter) = self.scatter(class, j);
                b += 0.5 * scatter;
                dist += (obs.w[j] - mu).powi(2);
            }
            total += gamma_ratio + a * b.ln() - (a + per_dim) * (b + shrink * dist / 2.0).ln();
        } else {
            for j in 0..d {
                let (mu, scatter) = self.scatter(class, j);
                let b = self.rates[j] + 0.5 * scatter;
                let b_plus = b + shrink * (obs.w[j] - mu).powi(2) / 2.0;
                total += gamma_ratio + a * b.ln() - (a + 0.5) * b_plus.ln();
            }
        }
        let alpha = self.noise_shape + class.sum_n / 2.0;
        let beta = self.noise_rate + class.sum_q / 2.0;
        total + ln_noise_evidence(alpha, beta, obs.n, obs.q)
    }

    /// # Formula
    ///
    /// `k' = k0 + K`; diag: `a' = a_v + K/2`, `ln p = Σ_j [ln Γ(a') − ln Γ(a_v) + a_v ln b_vj
    /// − a' ln b'_j + ½ ln(k0/k')] − (Kd/2) ln 2π` with
    /// `b'_j = b_vj + ½ Σ(ŵ_j − x̄_j)² + k0 K (x̄_j − μ0j)²/(2k')`; iso: `a' = a_v + Kd/2`, `b' = b_v + Σ_j (b'_j − b_v)`,
    /// `ln p = ln Γ(a') − ln Γ(a_v) + a_v ln b_v − a' ln b' + (d/2) ln(k0/k') − (Kd/2) ln 2π`;
    /// plus the noise part `ln Γ(α0 + ½Σn) − ln Γ(α0) + α0 ln β0 − α' ln β'`
    /// (docs/model.md §10.2).
    fn ln_evidence(&self, class: &VarianceSums) -> f64 {
        if class.count == 0 {
            return 0.0;
        }
        let d = self.mean.len();
        let df = d as f64;
        let count = class.count as f64;
        let k = self.strength + count;
        let mut total = df / 2.0 * (self.strength / k).ln() - count * df / 2.0 * (2.0 * PI).ln();
        if self.isotropic {
            let a = self.shape + count * df / 2.0;
            let b0 = self.rates[0];
            let b = b0 + 0.5 * (0..d).map(|j| self.scatter(class, j).1).sum::<f64>();
            total += ln_gamma(a) - ln_gamma(self.shape) + self.shape * b0.ln() - a * b.ln();
        } else {
            let a = self.shape + count / 2.0;
            let gamma_ratio = ln_gamma(a) - ln_gamma(self.shape);
            for j in 0..d {
                let b0 = self.rates[j];
                let b = b0 + 0.5 * self.scatter(class, j).1;
                total += gamma_ratio + self.shape * b0.ln() - a * b.ln();
            }
        }
        total + ln_noise_evidence(self.noise_shape, self.noise_rate, class.sum_n, class.sum_q)
    }
}

/// The Gaussian family of a class mean under a known covariance Σ shared by all classes
/// (`tied`, docs/model.md §10.6): `ŵ_m ~ N(μ_c, Σ)`, `μ_c ~ N(μ0, Σ/k0)`, times the class
/// noise factor `IG(σ²; α0, β0)`. Computed in whitened coordinates `z = L⁻¹ŵ` (`Σ = LLᵀ`),
/// where Σ becomes the identity.
#[derive(Debug, Clone)]
pub struct KnownCovFamily {
    factor: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    ln_det: f64,
    mean0: DVector<f64>,
    strength: f64,
    noise_shape: f64,
    noise_rate: f64,
}

/// A task's observations for a [`KnownCovFamily`]: `z = L⁻¹ŵ`, `‖z‖²`, n and q.
#[derive(Debug, Clone, PartialEq)]
pub struct WhitenedObs {
    z: DVector<f64>,
    z2: f64,
    n: f64,
    q: f64,
}

/// Running sums of one class of a [`KnownCovFamily`]: K, `Σz`, `Σ‖z‖²`, `Σn`, `Σq`, and
/// what its predictive needs of them, refreshed on every change: the whitened posterior
/// mean `μ'`, `k' = k0 + K` and the predictive's normaliser.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownCovSums {
    count: usize,
    sum_z: DVector<f64>,
    sum_z2: f64,
    sum_n: f64,
    sum_q: f64,
    mean: DVector<f64>,
    strength: f64,
    ln_norm: f64,
}

impl KnownCovFamily {
    /// The family of the shared covariance `cov` under ψ0's `μ0, k0, α0, β0`.
    pub fn new(prior: &Hyperprior, cov: &DMatrix<f64>) -> Result<Self> {
        let factor = nalgebra::Cholesky::new(cov.clone())
            .ok_or_else(|| Error::not_spd("shared class covariance Σ"))?;
        let ln_det = 2.0 * factor.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
        let mean0 = factor
            .l()
            .solve_lower_triangular(prior.mean())
            .ok_or_else(|| Error::non_finite("whitened μ0"))?;
        Ok(KnownCovFamily {
            factor,
            ln_det,
            mean0,
            strength: prior.strength(),
            noise_shape: prior.shape(),
            noise_rate: prior.rate(),
        })
    }

    fn whiten(&self, w: &DVector<f64>) -> DVector<f64> {
        self.factor
            .l()
            .solve_lower_triangular(w)
            .unwrap_or_else(|| DVector::from_element(w.len(), f64::NAN))
    }

    /// Recomputes the class's posterior mean (whitened), `k' = k0 + K` and the predictive's
    /// normaliser `−(d/2) ln(2π(1 + 1/k')) − ½ ln|Σ|` from its sums.
    fn refresh(&self, class: &mut KnownCovSums) {
        let df = self.mean0.len() as f64;
        let k = self.strength + class.count as f64;
        for ((mean, &mean0), &sum) in class.mean.iter_mut().zip(&self.mean0).zip(&class.sum_z) {
            *mean = (mean0 * self.strength + sum) / k;
        }
        class.strength = k;
        let inflate = 1.0 + 1.0 / k;
        class.ln_norm = -0.5 * df * (2.0 * PI * inflate).ln() - 0.5 * self.ln_det;
    }
}

impl ComponentFamily for KnownCovFamily {
    type Component = KnownCovSums;
    type Obs = WhitenedObs;

    fn observe(&self, obs: &TaskObs) -> WhitenedObs {
        let z = self.whiten(&obs.w);
        WhitenedObs {
            z2: z.norm_squared(),
            z,
            n: obs.n,
            q: obs.q,
        }
    }

    fn empty(&self) -> KnownCovSums {
        let mut class = KnownCovSums {
            count: 0,
            sum_z: DVector::zeros(self.mean0.len()),
            sum_z2: 0.0,
            sum_n: 0.0,
            sum_q: 0.0,
            mean: DVector::zeros(self.mean0.len()),
            strength: 0.0,
            ln_norm: 0.0,
        };
        self.refresh(&mut class);
        class
    }

    fn add(&self, class: &mut KnownCovSums, obs: &WhitenedObs) -> Result<()> {
        class.count += 1;
        class.sum_z2 += obs.z2;
        class.sum_z += &obs.z;
        class.sum_n += obs.n;
        class.sum_q += obs.q;
        self.refresh(class);
        Ok(())
    }

    fn remove(&self, class: &mut KnownCovSums, obs: &WhitenedObs) -> Result<()> {
        if class.count == 0 {
            return Err(Error::invalid(
                "class",
                "removing a task from an empty class",
            ));
        }
        class.count -= 1;
        if class.count == 0 {
            *class = self.empty();
            return Ok(());
        }
        class.sum_z2 -= obs.z2;
        class.sum_z -= &obs.z;
        class.sum_n -= obs.n;
        class.sum_q -= obs.q;
        self.refresh(class);
        Ok(())
    }

    fn count(&self, class: &KnownCovSums) -> usize {
        class.count
    }

    /// # Formula
    ///
    /// `N(ŵ; μ'_c, Σ(1 + 1/k'))` with `μ'_c = (k0 μ0 + Σŵ)/k'`, `k' = k0 + K`, plus the noise
    /// part `ln Γ(α' + n/2) − ln Γ(α') + α' ln β' − (α' + n/2) ln(β' + q/2)`.
    fn ln_predictive(&self, class: &KnownCovSums, obs: &WhitenedObs) -> f64 {
        let inflate = 1.0 + 1.0 / class.strength;
        let dist = squared_distance(obs.z.as_slice(), class.mean.as_slice());
        let alpha = self.noise_shape + class.sum_n / 2.0;
        let beta = self.noise_rate + class.sum_q / 2.0;
        class.ln_norm - dist / (2.0 * inflate) + ln_noise_evidence(alpha, beta, obs.n, obs.q)
    }

    /// # Formula
    ///
    /// `−(Kd/2) ln 2π − (K/2) ln|Σ| + (d/2) ln(k0/k') − ½ (Σ‖z‖² + k0‖z0‖² − k'‖μ'‖²)` in
    /// whitened coordinates (`z0 = L⁻¹μ0`), plus the noise part
    /// `ln Γ(α0 + ½Σn) − ln Γ(α0) + α0 ln β0 − α' ln β'`.
    fn ln_evidence(&self, class: &KnownCovSums) -> f64 {
        if class.count == 0 {
            return 0.0;
        }
        let df = self.mean0.len() as f64;
        let count = class.count as f64;
        let (mu, k) = (&class.mean, class.strength);
        let scatter =
            class.sum_z2 + self.strength * self.mean0.norm_squared() - k * mu.norm_squared();
        -count * df / 2.0 * (2.0 * PI).ln() - count / 2.0 * self.ln_det
            + df / 2.0 * (self.strength / k).ln()
            - 0.5 * scatter
            + ln_noise_evidence(self.noise_shape, self.noise_rate, class.sum_n, class.sum_q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::settings::HyperpriorScale;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn model(cov: ClassCov, noise: NoiseScope) -> ModelSettings {
        ModelSettings {
            noise_scope: noise,
            class_cov: cov,
            hyperprior_scale: HyperpriorScale::Fixed,
            split_merge: 0,
            tied: false,
            empirical_mean: false,
            paper_weights: false,
        }
    }

    fn prior(d: usize) -> Hyperprior {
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

    fn random_obs(d: usize, rng: &mut ChaCha8Rng) -> TaskObs {
        TaskObs {
            w: DVector::from_fn(d, |_, _| rng.random_range(-2.0..2.0)),
            n: rng.random_range(5..30) as f64,
            q: rng.random_range(0.5..20.0),
        }
    }

    /// `ln_predictive(c, x) = ln_evidence(c + x) − ln_evidence(c)`, for every family.
    fn check_predictive_is_ratio<F: ComponentFamily>(family: &F, d: usize, seed: u64) {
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

    #[test]
    fn predictive_is_ratio_of_set_evidences_for_every_family() {
        let d = 3;
        let p = prior(d);
        check_predictive_is_ratio(&FullFamily::new(&p), d, 1);
        for cov in [ClassCov::Diag, ClassCov::Iso] {
            let m = ModelPrior::new(&p, model(cov, NoiseScope::Class)).unwrap();
            check_predictive_is_ratio(&m.variance_family(), d, 2);
        }
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 + i as f64 } else { 0.3 });
        check_predictive_is_ratio(&KnownCovFamily::new(&p, &cov).unwrap(), d, 3);
    }

    #[test]
    fn known_cov_evidence_is_the_joint_gaussian_of_the_tasks() {
        // Independent dense check: with μ_c ~ N(μ0, Σ/k0) integrated out, (ŵ_1, …, ŵ_K) is
        // jointly Gaussian with mean 1⊗μ0 and covariance (I + 11ᵀ/k0) ⊗ Σ; noise factor
        // excluded by n = q = 0.
        let (d, k) = (2, 3);
        let p = prior(d);
        let cov = DMatrix::from_row_slice(2, 2, &[1.5, 0.4, 0.4, 0.8]);
        let family = KnownCovFamily::new(&p, &cov).unwrap();
        let ws = [[0.3, -0.2], [1.1, 0.7], [-0.5, 0.9]];
        let obs: Vec<TaskObs> = ws
            .iter()
            .map(|w| TaskObs {
                w: DVector::from_row_slice(w),
                n: 0.0,
                q: 0.0,
            })
            .collect();
        let k0 = p.strength();
        let big = DMatrix::from_fn(k * d, k * d, |r, c| {
            let between = if r / d == c / d { 1.0 } else { 0.0 } + 1.0 / k0;
            between * cov[(r % d, c % d)]
        });
        let x = DVector::from_fn(k * d, |r, _| ws[r / d][r % d] - p.mean()[r % d]);
        let inv = big.clone().try_inverse().unwrap();
        let dense = -0.5 * (k * d) as f64 * (2.0 * PI).ln()
            - 0.5 * big.determinant().ln()
            - 0.5 * x.dot(&(&inv * &x));
        let evidence = set_evidence(&family, &obs).unwrap();
        assert!((evidence - dense).abs() < 1e-10, "{evidence} vs {dense}");
    }

    #[test]
    fn one_dimensional_diag_evidence_is_a_student_t_chain() {
        // d = 1: the predictive of x given K earlier points under N-IG(μ0, k0, a, b) is a
        // Student-t with 2a' degrees of freedom, location μ', squared scale b'(k'+1)/(a'k')
        // (Murphy 2007, "Conjugate Bayesian analysis of the Gaussian distribution", §8.3).
        // Independent code: posterior by the scatter form, t density by its textbook formula.
        let p = Hyperprior::new(
            DVector::from_vec(vec![0.4]),
            2.0,
            4.0,
            DMatrix::from_element(1, 1, 3.0),
            2.0,
            1.0,
        )
        .unwrap();
        let m = ModelPrior::new(&p, model(ClassCov::Diag, NoiseScope::Task)).unwrap();
        let (a0, b0) = (2.0, 1.5); // (ν0 − d + 1)/2 and Σ0/2
        assert_eq!(m.variance().shape, a0);
        assert_eq!(m.variance().rates[0], b0);
        let xs = [1.3, -0.7, 2.2, 0.1];
        let mut chain = 0.0;
        for (i, &x) in xs.iter().enumerate() {
            let seen = &xs[..i];
            let kk = seen.len() as f64;
            let k = 2.0 + kk;
            let mean = if seen.is_empty() {
                0.0
            } else {
                seen.iter().sum::<f64>() / kk
            };
            let mu = (2.0 * 0.4 + kk * mean) / k;
            let scatter: f64 = seen.iter().map(|s| (s - mean).powi(2)).sum();
            let b = b0 + 0.5 * scatter + 2.0 * kk * (mean - 0.4f64).powi(2) / (2.0 * k);
            let a = a0 + kk / 2.0;
            let nu = 2.0 * a;
            let s2 = b * (k + 1.0) / (a * k);
            chain += ln_gamma((nu + 1.0) / 2.0)
                - ln_gamma(nu / 2.0)
                - 0.5 * (nu * PI * s2).ln()
                - (nu + 1.0) / 2.0 * ((x - mu).powi(2) / (nu * s2)).ln_1p();
        }
        let obs: Vec<TaskObs> = xs
            .iter()
            .map(|&x| m.class_obs(DVector::from_vec(vec![x]), 10.0, 3.0))
            .collect();
        let evidence = set_evidence(&m.variance_family(), &obs).unwrap();
        assert!((evidence - chain).abs() < 1e-10, "{evidence} vs {chain}");
    }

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
