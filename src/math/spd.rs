//! A Cholesky factor of a symmetric positive-definite matrix, used for every solve and
//! log-determinant in bmtl (docs/model.md §3: "factor once, solve from the factor").

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, SymmetricEigen};

use crate::error::{Error, Result};

/// The Cholesky factor `L` (`A = L Lᵀ`) of a d×d SPD matrix `A`.
///
/// Besides nalgebra's factor it keeps `L` packed row by row (`d(d+1)/2` entries), so the
/// forward substitution of [`SpdFactor::mahalanobis_sq`] runs over contiguous rows, and
/// `ln |A|`, so that neither is recomputed per query.
#[derive(Debug, Clone)]
pub struct SpdFactor {
    chol: Cholesky<f64, Dyn>,
    packed_rows: Vec<f64>,
    ln_det: f64,
}

impl SpdFactor {
    /// Factors `a`; `what` names the matrix in the error if it is not SPD or not finite.
    pub fn new(a: DMatrix<f64>, what: &str) -> Result<Self> {
        if a.iter().any(|v| !v.is_finite()) {
            return Err(Error::non_finite(what));
        }
        Cholesky::new(a)
            .map(Self::from_cholesky)
            .ok_or_else(|| Error::not_spd(what))
    }

    fn from_cholesky(chol: Cholesky<f64, Dyn>) -> Self {
        let l = chol.l_dirty();
        let d = l.nrows();
        let mut packed_rows = Vec::with_capacity(d * (d + 1) / 2);
        for i in 0..d {
            packed_rows.extend((0..=i).map(|j| l[(i, j)]));
        }
        let ln_det = 2.0 * (0..d).map(|i| l[(i, i)].ln()).sum::<f64>();
        SpdFactor {
            chol,
            packed_rows,
            ln_det,
        }
    }

    /// The dimension d.
    pub fn dim(&self) -> usize {
        self.chol.l_dirty().nrows()
    }

    /// `A⁻¹ b`, by two triangular solves: O(d²).
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        self.chol.solve(b)
    }

    /// `A⁻¹ B` for a matrix right-hand side.
    pub fn solve_mat(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        self.chol.solve(b)
    }

    /// `bᵀ A⁻¹ b = ‖L⁻¹ b‖²`, by one triangular solve: O(d²).
    pub fn quad_inv(&self, b: &DVector<f64>) -> f64 {
        let mut y: Vec<f64> = b.iter().copied().collect();
        self.forward_solve_norm_sq(&mut y)
    }

    /// `(x − c)ᵀ A⁻¹ (x − c)` without allocating: `scratch` (length d) receives `L⁻¹(x − c)`.
    ///
    /// The hot loop of the Gibbs sampler: one column-oriented forward substitution, O(d²).
    pub fn mahalanobis_sq(&self, x: &[f64], centre: &[f64], scratch: &mut [f64]) -> f64 {
        for ((s, a), b) in scratch.iter_mut().zip(x).zip(centre) {
            *s = a - b;
        }
        self.forward_solve_norm_sq(scratch)
    }

    /// Solves `L y = b` in place, row by row over the packed rows, and returns `‖y‖²`.
    fn forward_solve_norm_sq(&self, y: &mut [f64]) -> f64 {
        let mut norm = 0.0;
        let mut offset = 0;
        for i in 0..y.len() {
            let row = &self.packed_rows[offset..=offset + i];
            let (done, rest) = y.split_at_mut(i);
            let dot: f64 = row[..i].iter().zip(done.iter()).map(|(l, v)| l * v).sum();
            let yi = (rest[0] - dot) / row[i];
            rest[0] = yi;
            norm += yi * yi;
            offset += i + 1;
        }
        norm
    }

    /// `ln |A| = 2 Σ ln L_ii`.
    pub fn ln_det(&self) -> f64 {
        self.ln_det
    }

    /// `A⁻¹` — only for reporting a covariance; never used to solve.
    pub fn inverse(&self) -> DMatrix<f64> {
        symmetrize(self.chol.inverse())
    }

    /// The reconstructed matrix `L Lᵀ`.
    pub fn matrix(&self) -> DMatrix<f64> {
        let l = self.chol.l();
        &l * l.transpose()
    }

    /// Replaces the factor of `A` by the factor of `A + σ x xᵀ` in O(d²).
    ///
    /// A downdate (`σ < 0`) that would leave `A` not positive definite, or any non-finite
    /// result, is reported as an error and leaves `self` unchanged.
    pub fn rank_one_update(&mut self, x: &DVector<f64>, sigma: f64, what: &str) -> Result<()> {
        let mut updated = self.chol.clone();
        updated.rank_one_update(x, sigma);
        let l = updated.l_dirty();
        let ok = (0..l.nrows()).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0);
        if !ok {
            return Err(Error::not_spd(what));
        }
        *self = Self::from_cholesky(updated);
        Ok(())
    }
}

/// `(A + Aᵀ)/2`: removes the round-off asymmetry of covariance updates.
pub fn symmetrize(a: DMatrix<f64>) -> DMatrix<f64> {
    (&a + a.transpose()) * 0.5
}

/// Moore–Penrose pseudo-inverse of a symmetric positive semi-definite matrix.
///
/// # Formula
///
/// `A⁺ = Σ_{λ_i > tol} u_i u_iᵀ / λ_i`, with `A = Σ λ_i u_i u_iᵀ` and the relative
/// threshold `tol = d · ε · max λ` (the usual numerical-rank rule of LAPACK's `gelsd`).
/// Eigenvalues at or below `tol` are treated as zero.
pub fn pseudo_inverse_sym(a: &DMatrix<f64>) -> DMatrix<f64> {
    let d = a.nrows();
    let eig = SymmetricEigen::new(symmetrize(a.clone()));
    let max = eig.eigenvalues.iter().fold(0.0_f64, |m, &v| m.max(v.abs()));
    let tol = d as f64 * f64::EPSILON * max;
    let mut out = DMatrix::zeros(d, d);
    for (i, &lambda) in eig.eigenvalues.iter().enumerate() {
        if lambda > tol {
            let u = eig.eigenvectors.column(i);
            out += (u * u.transpose()) / lambda;
        }
    }
    symmetrize(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(d: usize) -> DMatrix<f64> {
        let b = DMatrix::from_fn(d, d, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + (i == j) as u8 as f64
        });
        &b * b.transpose() + DMatrix::identity(d, d)
    }

    #[test]
    fn solve_and_ln_det_match_dense() {
        let a = spd(5);
        let f = SpdFactor::new(a.clone(), "A").unwrap();
        let b = DVector::from_fn(5, |i, _| i as f64 - 1.5);
        let x = f.solve(&b);
        assert!((&a * &x - &b).norm() < 1e-10);
        assert!((f.ln_det() - a.determinant().ln()).abs() < 1e-10);
        assert!((f.quad_inv(&b) - b.dot(&x)).abs() < 1e-10);
        let c = DVector::from_fn(5, |i, _| 0.1 * i as f64);
        let mut scratch = vec![0.0; 5];
        let direct = (&b - &c).dot(&f.solve(&(&b - &c)));
        assert!(
            (f.mahalanobis_sq(b.as_slice(), c.as_slice(), &mut scratch) - direct).abs() < 1e-10
        );
        assert!((f.inverse() * &a - DMatrix::identity(5, 5)).norm() < 1e-10);
    }

    #[test]
    fn rank_one_update_matches_refactor() {
        let a = spd(6);
        let x = DVector::from_fn(6, |i, _| (i as f64).sin());
        let mut f = SpdFactor::new(a.clone(), "A").unwrap();
        f.rank_one_update(&x, 0.7, "A").unwrap();
        let direct = SpdFactor::new(&a + &x * x.transpose() * 0.7, "A").unwrap();
        assert!((f.matrix() - direct.matrix()).norm() < 1e-10);
        f.rank_one_update(&x, -0.7, "A").unwrap();
        assert!((f.matrix() - a).norm() < 1e-9);
    }

    #[test]
    fn downdate_to_indefinite_is_an_error_and_keeps_factor() {
        let a = DMatrix::identity(3, 3);
        let mut f = SpdFactor::new(a.clone(), "A").unwrap();
        let x = DVector::from_vec(vec![2.0, 0.0, 0.0]);
        assert!(f.rank_one_update(&x, -1.0, "A").is_err());
        assert!((f.matrix() - a).norm() < 1e-12);
    }

    #[test]
    fn not_spd_and_nan_are_reported() {
        let mut a = DMatrix::identity(2, 2);
        a[(1, 1)] = -1.0;
        assert!(matches!(SpdFactor::new(a, "A"), Err(Error::Numerical(_))));
        let mut b = DMatrix::identity(2, 2);
        b[(0, 1)] = f64::NAN;
        assert!(
            SpdFactor::new(b, "B")
                .unwrap_err()
                .to_string()
                .contains("B is not finite")
        );
    }

    #[test]
    fn pseudo_inverse_of_singular_matrix_satisfies_penrose() {
        let v = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 1.0, 1.0, 0.0, 1.0]);
        let a = &v * v.transpose();
        let p = pseudo_inverse_sym(&a);
        assert!((&a * &p * &a - &a).norm() < 1e-10);
        assert!((&p * &a * &p - &p).norm() < 1e-10);
        let full = spd(4);
        assert!((pseudo_inverse_sym(&full) * &full - DMatrix::identity(4, 4)).norm() < 1e-9);
    }
}
