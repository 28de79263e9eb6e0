//! A Cholesky factor of a symmetric positive-definite matrix, used for every solve and
//! log-determinant in bmtl (docs/model.md §3: "factor once, solve from the factor").
//!
//! The factorisation, the vector solve and the inverse run on plain column-major slices in
//! exactly nalgebra's order of floating-point operations (`Cholesky::new`, `solve`,
//! `inverse`), so their results are bit-identical to nalgebra's, without its per-column view
//! and dispatch overhead, and the inverse skips the known zeros of `L⁻¹`'s upper triangle
//! (docs/model.md §3.1).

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
        let mut a = a;
        let d = a.nrows();
        if !factor_in_place(a.as_mut_slice(), d) {
            return Err(Error::not_spd(what));
        }
        Ok(Self::from_cholesky(Cholesky::pack_dirty(a)))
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
        let mut x = b.clone();
        let l = self.chol.l_dirty().as_slice();
        let d = x.len();
        forward_in_place(l, d, x.as_mut_slice(), 0);
        backward_in_place(l, d, x.as_mut_slice());
        x
    }

    /// `A⁻¹ B` for a matrix right-hand side.
    pub fn solve_mat(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let mut x = b.clone();
        let l = self.chol.l_dirty().as_slice();
        let d = self.dim();
        for column in x.as_mut_slice().chunks_exact_mut(d.max(1)) {
            forward_in_place(l, d, column, 0);
            backward_in_place(l, d, column);
        }
        x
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

    /// `A⁻¹` — for a covariance that is needed as a matrix (a task posterior's `Σ_w`, the
    /// class's `Σ⁻¹`); never used to solve. Exactly symmetric.
    ///
    /// Column j solves `L Lᵀ x = e_j` with nalgebra's operations (docs/model.md §3.1), for
    /// [`LANES`] columns at a time: the columns' operation sequences are independent, so
    /// interleaving them hides the latency of each sequence's divisions and dot-product
    /// reductions. Only the lower triangle is solved for: the forward pass of a block starts
    /// at its first column's row, since `(L⁻¹ e_j)_i = 0` for i < j, and the backward pass
    /// stops there, since row i of the backward pass reads only rows below i. The upper
    /// triangle is the mirror of the lower. Cost `d³/3` multiply–adds, against `2d³/3`
    /// for full solves (whose upper triangle agrees with the mirror up to rounding).
    pub fn inverse(&self) -> DMatrix<f64> {
        let d = self.dim();
        let l = self.chol.l_dirty().as_slice();
        let mut inv = DMatrix::<f64>::zeros(d, d);
        let mut x = vec![[0.0; LANES]; d];
        for first in (0..d).step_by(LANES) {
            let width = LANES.min(d - first);
            for (k, row) in x.iter_mut().enumerate() {
                *row = std::array::from_fn(|c| f64::from(u8::from(c < width && k == first + c)));
            }
            forward_lanes(l, d, &mut x, first);
            backward_lanes(l, d, &mut x, first);
            let data = inv.as_mut_slice();
            for c in 0..width {
                let j = first + c;
                for (i, row) in x.iter().enumerate().skip(j) {
                    data[i + j * d] = row[c];
                    data[j + i * d] = row[c];
                }
            }
        }
        inv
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

/// Cholesky factorisation `A = L Lᵀ` in place on the column-major d×d `a` (lower triangle
/// read and overwritten, upper left as is), in the order of nalgebra's `Cholesky::new`:
/// column j gets `a[j.., j] += (−L_jk) L[j.., k]` for k < j, then `L_jj = √a_jj` and the
/// rest of the column is divided by it. False when a pivot is not positive.
fn factor_in_place(a: &mut [f64], d: usize) -> bool {
    for j in 0..d {
        let (done, rest) = a.split_at_mut(j * d);
        let column = &mut rest[j..d];
        for k in 0..j {
            let previous = &done[k * d + j..k * d + d];
            let factor = -previous[0];
            for (y, x) in column.iter_mut().zip(previous) {
                *y += factor * x;
            }
        }
        let diag = column[0];
        // nalgebra refuses a zero pivot and takes `try_sqrt` of the rest: only > 0 passes.
        if diag.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let root = diag.sqrt();
        column[0] = root;
        for v in &mut column[1..] {
            *v /= root;
        }
    }
    true
}

/// Solves `L y = b` in place from row `start` on (rows above it must be zero in `b` and
/// stay zero), column-oriented as nalgebra's `solve_lower_triangular`.
fn forward_in_place(l: &[f64], d: usize, b: &mut [f64], start: usize) {
    for i in start..d {
        let coeff = b[i] / l[i + i * d];
        b[i] = coeff;
        let below = &l[i * d + i + 1..i * d + d];
        for (y, x) in b[i + 1..].iter_mut().zip(below) {
            *y += -coeff * x;
        }
    }
}

/// Solves `Lᵀ x = y` in place, by dot products as nalgebra's `ad_solve_lower_triangular`.
fn backward_in_place(l: &[f64], d: usize, b: &mut [f64]) {
    for i in (0..d).rev() {
        let dot = dot_unrolled(&l[i * d + i + 1..i * d + d], &b[i + 1..]);
        b[i] = (b[i] - dot) / l[i + i * d];
    }
}

/// Right-hand sides solved side by side by [`SpdFactor::inverse`].
const LANES: usize = 4;

/// [`forward_in_place`] for [`LANES`] right-hand sides at once, `x[k][c]` = row k of
/// column c; each lane sees exactly the operations of [`forward_in_place`].
fn forward_lanes(l: &[f64], d: usize, x: &mut [[f64; LANES]], start: usize) {
    for i in start..d {
        let diag = l[i + i * d];
        let coeff: [f64; LANES] = std::array::from_fn(|c| x[i][c] / diag);
        x[i] = coeff;
        let below = &l[i * d + i + 1..i * d + d];
        for (row, &lk) in x[i + 1..].iter_mut().zip(below) {
            for c in 0..LANES {
                row[c] += -coeff[c] * lk;
            }
        }
    }
}

/// [`backward_in_place`] for [`LANES`] right-hand sides at once, rows `d−1` down to `stop`
/// (the rows above keep their input); each lane's dot product has the accumulators and
/// reduction order of [`dot_unrolled`].
fn backward_lanes(l: &[f64], d: usize, x: &mut [[f64; LANES]], stop: usize) {
    for i in (stop..d).rev() {
        let column = &l[i * d + i + 1..i * d + d];
        let (head, rest) = x.split_at_mut(i + 1);
        let mut acc = [[0.0_f64; LANES]; 8];
        let mut l_chunks = column.chunks_exact(8);
        let mut x_chunks = rest.chunks_exact(8);
        for (a, b) in (&mut l_chunks).zip(&mut x_chunks) {
            for r in 0..8 {
                for c in 0..LANES {
                    acc[r][c] += a[r] * b[r][c];
                }
            }
        }
        let mut res = [0.0_f64; LANES];
        for c in 0..LANES {
            res[c] += acc[0][c] + acc[4][c];
            res[c] += acc[1][c] + acc[5][c];
            res[c] += acc[2][c] + acc[6][c];
            res[c] += acc[3][c] + acc[7][c];
        }
        for (a, b) in l_chunks.remainder().iter().zip(x_chunks.remainder()) {
            for c in 0..LANES {
                res[c] += a * b[c];
            }
        }
        let diag = l[i + i * d];
        let xi = &mut head[i];
        for c in 0..LANES {
            xi[c] = (xi[c] - res[c]) / diag;
        }
    }
}

/// `xᵀy` with nalgebra's eight accumulators (`dotx`) and its order of reduction, so the
/// sum is bit-identical to `DVector::dot`.
fn dot_unrolled(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0_f64; 8];
    let mut x_chunks = x.chunks_exact(8);
    let mut y_chunks = y.chunks_exact(8);
    for (a, b) in (&mut x_chunks).zip(&mut y_chunks) {
        for r in 0..8 {
            acc[r] += a[r] * b[r];
        }
    }
    let mut res = 0.0;
    res += acc[0] + acc[4];
    res += acc[1] + acc[5];
    res += acc[2] + acc[6];
    res += acc[3] + acc[7];
    for (a, b) in x_chunks.remainder().iter().zip(y_chunks.remainder()) {
        res += a * b;
    }
    res
}

/// `(A + Aᵀ)/2`: removes the round-off asymmetry of covariance updates.
pub fn symmetrize(a: DMatrix<f64>) -> DMatrix<f64> {
    (&a + a.transpose()) * 0.5
}

/// Singular values at or below this fraction of the largest are dropped by [`min_norm_solve`].
pub const MIN_NORM_RCOND: f64 = 1e-10;

/// The minimum-norm least-squares solution `x = A⁺ b` of `A x = b`, by SVD, with singular
/// values at or below [`MIN_NORM_RCOND`] `· max σ` dropped: finite for every `A`, exact when
/// `A` is invertible and well conditioned. A non-finite solution is an error naming `what`.
pub fn min_norm_solve(a: &DMatrix<f64>, b: &DVector<f64>, what: &str) -> Result<DVector<f64>> {
    let svd = a.clone().svd(true, true);
    let max = svd.singular_values.max();
    let x = svd
        .solve(b, MIN_NORM_RCOND * max)
        .map_err(|e| Error::non_finite(format!("{what}: {e}")))?;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::non_finite(what.to_string()));
    }
    Ok(x)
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

    /// A random SPD matrix with a wide spread of eigenvalues, so rounding differs by order.
    fn random_spd(d: usize, seed: u64) -> DMatrix<f64> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let b = DMatrix::from_fn(d, d + 3, |_, _| rng.random_range(-1.0..1.0));
        &b * b.transpose() + DMatrix::identity(d, d) * 1e-3
    }

    #[test]
    fn factor_solve_and_inverse_are_bit_identical_to_nalgebra() {
        for d in [1, 2, 3, 7, 8, 9, 16, 17, 30, 33] {
            let a = random_spd(d, d as u64);
            let ours = SpdFactor::new(a.clone(), "A").unwrap();
            let theirs = Cholesky::new(a.clone()).unwrap();
            assert_eq!(ours.chol.l_dirty(), theirs.l_dirty(), "factor, d = {d}");
            let b = DVector::from_fn(d, |i, _| (i as f64 * 0.37).sin());
            assert_eq!(ours.solve(&b), theirs.solve(&b), "solve, d = {d}");
            let m = DMatrix::from_fn(d, 3, |i, j| (i as f64 - j as f64 * 0.5).cos());
            assert_eq!(ours.solve_mat(&m), theirs.solve(&m), "solve_mat, d = {d}");
            // The lower triangle is nalgebra's solve bit for bit; the upper its mirror.
            let (inv, full) = (ours.inverse(), theirs.inverse());
            for j in 0..d {
                for i in j..d {
                    assert_eq!(inv[(i, j)].to_bits(), full[(i, j)].to_bits(), "d = {d}");
                    assert_eq!(inv[(j, i)].to_bits(), inv[(i, j)].to_bits(), "d = {d}");
                }
            }
            assert!((&inv * &a - DMatrix::identity(d, d)).amax() < 1e-6);
        }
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
