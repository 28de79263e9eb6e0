//! Class parameters θ = (μ, Σ, σ²), and the Gaussian posterior and marginal likelihood of
//! one task's weights given θ (docs/model.md §3, §4).

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::math::SpdFactor;
use crate::model::TaskStats;

/// Class parameters `θ = (μ, Σ, σ²)`: `w_m ~ N(μ, Σ)`, `R_m | w_m ~ N(Ψ_m w_m, σ² P_m)`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClassParams {
    /// μ, length d.
    pub mean: DVector<f64>,
    /// Σ, d×d SPD.
    pub cov: DMatrix<f64>,
    /// σ² > 0.
    pub noise_var: f64,
}

/// Class parameters with their factorisations, computed once and shared by every task of
/// the class: the Cholesky factor of Σ, `Σ⁻¹` (needed as a matrix to form `Λ_m`), `Σ⁻¹μ`.
#[derive(Debug, Clone)]
pub struct PreparedClass {
    params: ClassParams,
    cov_factor: SpdFactor,
    cov_inv: DMatrix<f64>,
    cov_inv_mean: DVector<f64>,
}

/// The posterior `N(μ_w, Σ_w)` of one task's weights, and `ln p(R | θ)`.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskPosterior {
    /// `μ_w`, length d.
    pub mean: DVector<f64>,
    /// `Σ_w = Λ⁻¹`, d×d.
    pub cov: DMatrix<f64>,
    /// `ln p(R | θ)`, the marginal likelihood of the task's data (constant `−½ ln|P|` dropped).
    pub ln_marginal: f64,
}

impl ClassParams {
    /// Factors Σ once; errors if Σ is not SPD or σ² is not positive and finite.
    pub fn prepare(&self) -> Result<PreparedClass> {
        if !(self.noise_var.is_finite() && self.noise_var > 0.0) {
            return Err(Error::non_finite(format!("σ² = {}", self.noise_var)));
        }
        if self.mean.iter().any(|v| !v.is_finite()) {
            return Err(Error::non_finite("class mean μ"));
        }
        let cov_factor = SpdFactor::new(self.cov.clone(), "class covariance Σ")?;
        let cov_inv = cov_factor.inverse();
        let cov_inv_mean = cov_factor.solve(&self.mean);
        Ok(PreparedClass {
            params: self.clone(),
            cov_factor,
            cov_inv,
            cov_inv_mean,
        })
    }
}

impl PreparedClass {
    /// The parameters.
    pub fn params(&self) -> &ClassParams {
        &self.params
    }
    /// The Cholesky factor of Σ.
    pub fn cov_factor(&self) -> &SpdFactor {
        &self.cov_factor
    }
    /// `Σ⁻¹`, from the factor.
    pub fn cov_inv(&self) -> &DMatrix<f64> {
        &self.cov_inv
    }
    /// `ln |Σ|`.
    pub fn ln_det_cov(&self) -> f64 {
        self.cov_factor.ln_det()
    }

    /// The posterior of one task's weights and its marginal likelihood (docs/model.md §3, §4).
    ///
    /// # Formula
    ///
    /// `Λ = G/σ² + Σ⁻¹`, `h = g/σ² + Σ⁻¹μ`, `Σ_w = Λ⁻¹`, `μ_w = Λ⁻¹ h`;
    /// `ln p(R | θ) = −(n/2) ln(2πσ²) − ½ ln|Σ| − ½ ln|Λ| + ½ hᵀΛ⁻¹h − ρ/(2σ²) − ½ μᵀΣ⁻¹μ`.
    ///
    /// Cost: one d×d Cholesky factorisation, O(d³).
    pub fn posterior(&self, stats: &TaskStats) -> Result<TaskPosterior> {
        self.posterior_with_noise(stats, self.params.noise_var)
    }

    /// [`PreparedClass::posterior`] with the task's own noise variance `noise_var` in place
    /// of the class's σ² (docs/model.md §10.1: noise scope `task`).
    pub fn posterior_with_noise(&self, stats: &TaskStats, noise_var: f64) -> Result<TaskPosterior> {
        let s2 = noise_var;
        let precision = &stats.gram / s2 + &self.cov_inv;
        let factor = SpdFactor::new(precision, "posterior precision Λ")?;
        let h = &stats.cross / s2 + &self.cov_inv_mean;
        let mean = factor.solve(&h);
        let n = stats.n as f64;
        let ln_marginal = -n / 2.0 * (2.0 * std::f64::consts::PI * s2).ln()
            - 0.5 * self.ln_det_cov()
            - 0.5 * factor.ln_det()
            + 0.5 * h.dot(&mean)
            - stats.energy / (2.0 * s2)
            - 0.5 * self.params.mean.dot(&self.cov_inv_mean);
        if !ln_marginal.is_finite() || mean.iter().any(|v| !v.is_finite()) {
            return Err(Error::non_finite("task posterior"));
        }
        Ok(TaskPosterior {
            mean,
            cov: factor.inverse(),
            ln_marginal,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `ln N(y; m, S)` for a dense covariance.
    fn ln_normal(y: &DVector<f64>, m: &DVector<f64>, s: &DMatrix<f64>) -> f64 {
        let f = SpdFactor::new(s.clone(), "S").unwrap();
        let n = y.len() as f64;
        -n / 2.0 * (2.0 * std::f64::consts::PI).ln() - 0.5 * f.ln_det() - 0.5 * f.quad_inv(&(y - m))
    }

    #[test]
    fn marginal_and_posterior_match_dense_gaussian_formulas() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let (n, d) = (7, 3);
        let x = DMatrix::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
        let y = DVector::from_fn(n, |_, _| rng.random_range(-3.0..3.0));
        let stats = TaskStats::from_regression(&x, &y).unwrap();
        let params = ClassParams {
            mean: DVector::from_vec(vec![0.5, -1.0, 0.2]),
            cov: DMatrix::from_row_slice(3, 3, &[2.0, 0.3, 0.0, 0.3, 1.0, 0.1, 0.0, 0.1, 0.5]),
            noise_var: 0.7,
        };
        let post = params.prepare().unwrap().posterior(&stats).unwrap();
        // R ~ N(Xμ, XΣXᵀ + σ²I) marginally.
        let cov_r = &x * &params.cov * x.transpose() + DMatrix::identity(n, n) * params.noise_var;
        let direct = ln_normal(&y, &(&x * &params.mean), &cov_r);
        assert!((post.ln_marginal - direct).abs() < 1e-10);
        // Posterior by the Gaussian conditioning formula: μ_w = μ + ΣXᵀ C⁻¹ (y − Xμ).
        let gain = &params.cov * x.transpose() * cov_r.clone().try_inverse().unwrap();
        let mean = &params.mean + &gain * (&y - &x * &params.mean);
        let cov = &params.cov - &gain * &x * &params.cov;
        assert!((post.mean - mean).norm() < 1e-10);
        assert!((post.cov - cov).norm() < 1e-10);
    }

    #[test]
    fn bad_params_are_reported() {
        let p = ClassParams {
            mean: DVector::zeros(2),
            cov: DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
            noise_var: 1.0,
        };
        assert!(p.prepare().is_err());
        let q = ClassParams {
            cov: DMatrix::identity(2, 2),
            noise_var: f64::NAN,
            ..p
        };
        assert!(q.prepare().is_err());
    }
}
