//! Polynomial features of the regression benchmark (docs/model.md §7): `φ(x) = (1, x, …, x⁵)`.
//!
//! Used by task generation ([`crate::benchmark::tasks`]) and the MSE metric.

use nalgebra::{DMatrix, DVector};

/// The polynomial degree of the features.
pub const DEGREE: usize = 5;

/// The feature dimension `d = DEGREE + 1`.
pub const POLYNOMIAL_DIM: usize = DEGREE + 1;

/// The feature vector of one input.
///
/// # Formula
///
/// `φ(x) = (1, x, x², x³, x⁴, x⁵)ᵀ` (docs/model.md §7).
pub fn polynomial_features(x: f64) -> DVector<f64> {
    let mut power = 1.0;
    DVector::from_fn(POLYNOMIAL_DIM, |_, _| {
        let value = power;
        power *= x;
        value
    })
}

/// The design matrix of a set of inputs: N×d, row n is `φ(x_n)ᵀ`.
pub fn design_matrix(inputs: &[f64]) -> DMatrix<f64> {
    let mut design = DMatrix::zeros(inputs.len(), POLYNOMIAL_DIM);
    for (row, &x) in inputs.iter().enumerate() {
        design
            .row_mut(row)
            .copy_from(&polynomial_features(x).transpose());
    }
    design
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn features_are_the_powers_of_x() {
        let phi = polynomial_features(-2.0);
        assert_eq!(phi.as_slice(), &[1.0, -2.0, 4.0, -8.0, 16.0, -32.0]);
        assert_eq!(polynomial_features(0.0)[0], 1.0);
    }

    #[test]
    fn design_rows_are_feature_vectors() {
        let design = design_matrix(&[0.5, -1.0]);
        assert_eq!(design.shape(), (2, POLYNOMIAL_DIM));
        assert_eq!(design.row(1).transpose(), polynomial_features(-1.0));
        assert!((design[(0, 5)] - 0.03125).abs() < 1e-15);
    }
}
