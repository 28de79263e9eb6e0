//! The diagonal and isotropic class models (docs/model.md §10.2): a Normal-inverse-Gamma
//! prior on the class mean and its variances (one per dimension, or one for all), times the
//! class noise factor. O(d) sums, so a predictive is O(d).

use nalgebra::DVector;
use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::ln_gamma;
use crate::model::family::{ComponentFamily, TaskObs, ln_noise_evidence};

/// The diagonal (`Σ_c = diag(v_c)`) or isotropic (`Σ_c = v_c·I`) Normal-inverse-Gamma
/// family, times the class noise factor `IG(σ²; α0, β0)` (docs/model.md §10.2).
#[derive(Debug, Clone, PartialEq)]
pub struct VarianceFamily {
    /// μ0.
    pub(crate) mean: DVector<f64>,
    /// k0.
    pub(crate) strength: f64,
    /// a_v.
    pub(crate) shape: f64,
    /// b_v: length d (diag) or 1 (iso).
    pub(crate) rates: DVector<f64>,
    /// One variance for all dimensions.
    pub(crate) isotropic: bool,
    /// α0.
    pub(crate) noise_shape: f64,
    /// β0.
    pub(crate) noise_rate: f64,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::family::set_evidence;
    use crate::model::family::testing::{check_predictive_is_ratio, model, prior};
    use crate::model::{ClassCov, Hyperprior, ModelPrior, NoiseScope};
    use nalgebra::DMatrix;

    #[test]
    fn predictive_is_ratio_of_set_evidences() {
        let d = 3;
        for cov in [ClassCov::Diag, ClassCov::Iso] {
            let m = ModelPrior::new(&prior(d), model(cov, NoiseScope::Class)).unwrap();
            check_predictive_is_ratio(&m.variance_family(), d, 2);
        }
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
}
