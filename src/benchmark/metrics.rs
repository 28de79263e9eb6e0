//! Metrics of the regression benchmark (docs/model.md §7): the MSE of a weight estimate over test
//! inputs, the relative improvement over STL, the adjusted Rand index of a clustering, and
//! mean ± standard error over runs.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::benchmark::features::{POLYNOMIAL_DIM, polynomial_features};
use crate::error::{Error, Result};

/// The MSE of `φ(x)ᵀ(w − ŵ)` over a fixed set of test inputs.
///
/// # Formula
///
/// `MSE(w, ŵ) = (1/T) Σ_t (φ(x_t)ᵀ(w − ŵ))² = eᵀ Q e`, `e = w − ŵ`,
/// `Q = (1/T) Σ_t φ(x_t) φ(x_t)ᵀ` (d×d), so Q is formed once per set of test inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct MseMetric {
    second_moment: DMatrix<f64>,
}

impl MseMetric {
    /// The metric over these test inputs; errors on an empty set.
    pub fn new(test_inputs: &[f64]) -> Result<Self> {
        if test_inputs.is_empty() {
            return Err(Error::invalid("test_inputs", "must not be empty"));
        }
        let mut second_moment = DMatrix::zeros(POLYNOMIAL_DIM, POLYNOMIAL_DIM);
        for &x in test_inputs {
            let phi = polynomial_features(x);
            second_moment.ger(1.0, &phi, &phi, 1.0);
        }
        second_moment /= test_inputs.len() as f64;
        Ok(MseMetric { second_moment })
    }

    /// `eᵀ Q e` with `e = truth − estimate`.
    pub fn mse(&self, truth: &DVector<f64>, estimate: &DVector<f64>) -> f64 {
        let e = truth - estimate;
        e.dot(&(&self.second_moment * &e))
    }

    /// The mean MSE over tasks; `truths[m]` pairs with `estimates[m]`.
    pub fn mean_mse(&self, truths: &[&DVector<f64>], estimates: &[DVector<f64>]) -> f64 {
        let total: f64 = truths
            .iter()
            .zip(estimates)
            .map(|(w, w_hat)| self.mse(w, w_hat))
            .sum();
        total / truths.len().max(1) as f64
    }
}

/// The relative improvement of a method over STL.
///
/// # Formula
///
/// `(MSE_STL − MSE_X) / MSE_STL` (docs/model.md §7); 1 is perfect, 0 no better than STL, < 0 worse.
pub fn relative_improvement(mse_stl: f64, mse_method: f64) -> f64 {
    (mse_stl - mse_method) / mse_stl
}

/// The adjusted Rand index of two partitions of the same items (Hubert & Arabie 1985).
///
/// Labels are arbitrary: only which items share a label matters, so the index is invariant
/// to relabelling either partition.
///
/// # Formula
///
/// With the contingency table `n_ij` (items labelled i in `a` and j in `b`), row sums `a_i`,
/// column sums `b_j`, `S = Σ_ij C(n_ij, 2)`, `A = Σ_i C(a_i, 2)`, `B = Σ_j C(b_j, 2)`,
/// `E = A·B / C(n, 2)`:
///
/// `ARI = (S − E) / (½(A + B) − E)`.
///
/// The denominator vanishes only when both partitions are all-singletons or both a single
/// block (`A = B ∈ {0, C(n, 2)}`), i.e. identical partitions: ARI = 1 there, as in scikit-learn.
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> Result<f64> {
    if a.len() != b.len() {
        return Err(Error::invalid(
            "partition",
            format!("lengths differ: {} and {}", a.len(), b.len()),
        ));
    }
    let pairs = |k: usize| (k * k.saturating_sub(1) / 2) as f64;
    let mut table: HashMap<(usize, usize), usize> = HashMap::new();
    let mut rows: HashMap<usize, usize> = HashMap::new();
    let mut cols: HashMap<usize, usize> = HashMap::new();
    for (&i, &j) in a.iter().zip(b) {
        *table.entry((i, j)).or_default() += 1;
        *rows.entry(i).or_default() += 1;
        *cols.entry(j).or_default() += 1;
    }
    let same: f64 = table.values().map(|&k| pairs(k)).sum();
    let row_pairs: f64 = rows.values().map(|&k| pairs(k)).sum();
    let col_pairs: f64 = cols.values().map(|&k| pairs(k)).sum();
    let total = pairs(a.len());
    if total == 0.0 {
        return Ok(1.0);
    }
    let expected = row_pairs * col_pairs / total;
    let max = 0.5 * (row_pairs + col_pairs);
    if max == expected {
        return Ok(1.0);
    }
    Ok((same - expected) / (max - expected))
}

/// A mean with its standard error over independent runs.
///
/// # Formula
///
/// `mean = Σ v / n`, `se = s / √n`, `s² = Σ (v − mean)² / (n − 1)`; `se` is NaN when n < 2
/// (serialised as `null`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSe {
    /// The sample mean.
    #[serde(deserialize_with = "nan_if_null")]
    pub mean: f64,
    /// The standard error of the mean.
    #[serde(deserialize_with = "nan_if_null")]
    pub se: f64,
    /// The number of values.
    pub n: usize,
}

/// Reads a number written by serde_json, which writes NaN as `null`.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(deserializer)?.unwrap_or(f64::NAN))
}

impl MeanSe {
    /// Mean and standard error of `values` (mean NaN for an empty slice).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let se = if n < 2 {
            f64::NAN
        } else {
            let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
            (ss / (n - 1) as f64 / n as f64).sqrt()
        };
        MeanSe { mean, se, n }
    }

    /// Whether the mean is more than two standard errors from zero (≈ 5% two-sided).
    pub fn differs_from_zero(&self) -> bool {
        self.se.is_finite() && self.mean.abs() > 2.0 * self.se
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ari_matches_hand_computed_values() {
        // S = 1, A = 2, B = 1, C(4,2) = 6: E = 1/3, ARI = (1 − 1/3)/(3/2 − 1/3) = 4/7.
        let ari = adjusted_rand_index(&[0, 0, 1, 1], &[0, 0, 1, 2]).unwrap();
        assert!((ari - 4.0 / 7.0).abs() < 1e-12, "{ari}");
        // S = 0, A = B = 2: E = 2/3, ARI = (0 − 2/3)/(2 − 2/3) = −1/2.
        let ari = adjusted_rand_index(&[0, 0, 1, 1], &[0, 1, 0, 1]).unwrap();
        assert!((ari + 0.5).abs() < 1e-12, "{ari}");
        // n = 6, a = {0,1,2},{3,4,5}, b = {0,1},{2,3},{4,5}: S = 2, A = 6, B = 3, C = 15,
        // E = 18/15 = 1.2, ARI = (2 − 1.2)/(4.5 − 1.2) = 0.8/3.3.
        let ari = adjusted_rand_index(&[0, 0, 0, 1, 1, 1], &[0, 0, 1, 1, 2, 2]).unwrap();
        assert!((ari - 0.8 / 3.3).abs() < 1e-12, "{ari}");
    }

    #[test]
    fn ari_is_one_for_identical_partitions_and_invariant_to_relabelling() {
        let a = [3, 3, 1, 1, 7, 7, 7, 0];
        assert_eq!(adjusted_rand_index(&a, &a).unwrap(), 1.0);
        let relabelled = [9, 9, 4, 4, 2, 2, 2, 5];
        assert_eq!(adjusted_rand_index(&a, &relabelled).unwrap(), 1.0);
        let b = [0, 1, 1, 1, 2, 2, 0, 0];
        let permuted_b = [5, 8, 8, 8, 6, 6, 5, 5];
        let ari = adjusted_rand_index(&a, &b).unwrap();
        assert!((ari - adjusted_rand_index(&a, &permuted_b).unwrap()).abs() < 1e-15);
        assert!((ari - adjusted_rand_index(&b, &a).unwrap()).abs() < 1e-15);
        assert_eq!(adjusted_rand_index(&[0, 1, 2], &[5, 6, 7]).unwrap(), 1.0);
        assert_eq!(adjusted_rand_index(&[0, 0, 0], &[1, 1, 1]).unwrap(), 1.0);
        assert!(adjusted_rand_index(&[0, 1], &[0]).is_err());
    }

    #[test]
    fn mean_se_matches_hand_computation() {
        // mean 2.5, s² = (2.25 + 0.25 + 0.25 + 2.25)/3 = 5/3, se = sqrt(5/12).
        let m = MeanSe::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.mean, 2.5);
        assert!((m.se - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
        assert!(m.differs_from_zero());
        assert!(MeanSe::of(&[1.0]).se.is_nan());
        assert!(!MeanSe::of(&[1.0]).differs_from_zero());
    }

    #[test]
    fn mse_equals_the_average_over_test_points() {
        let inputs = [-0.9, -0.3, 0.1, 0.4, 0.95];
        let metric = MseMetric::new(&inputs).unwrap();
        let w = DVector::from_vec(vec![1.0, -2.0, 0.5, 3.0, 0.0, -1.0]);
        let w_hat = DVector::from_vec(vec![0.8, -1.5, 0.5, 2.0, 0.3, -1.2]);
        let direct: f64 = inputs
            .iter()
            .map(|&x| polynomial_features(x).dot(&(&w - &w_hat)).powi(2))
            .sum::<f64>()
            / inputs.len() as f64;
        assert!((metric.mse(&w, &w_hat) - direct).abs() < 1e-13);
        let mean = metric.mean_mse(&[&w, &w], &[w.clone(), w_hat.clone()]);
        assert!((mean - direct / 2.0).abs() < 1e-13);
        assert_eq!(relative_improvement(4.0, 1.0), 0.75);
        assert!(MseMetric::new(&[]).is_err());
    }
}
