//! Clustering metrics for MCMTL's recovered classes: the adjusted Rand index.

use std::collections::HashMap;

/// The adjusted Rand index of two labelings of the same items (Hubert & Arabie 1985).
///
/// # Formula
///
/// With the contingency table `n_ij`, row sums `a_i`, column sums `b_j`, `n` items and
/// `C(x) = x(x−1)/2`:
///
/// ```text
/// ARI = (Σ C(n_ij) − E) / (½(Σ C(a_i) + Σ C(b_j)) − E),  E = Σ C(a_i) Σ C(b_j) / C(n)
/// ```
///
/// 1 for identical partitions (up to relabelling), ≈ 0 for independent ones. When both
/// partitions are trivial in the same way (the denominator is 0, e.g. both one class) the
/// index is defined as 1 if they are identical and 0 otherwise.
///
/// `a` and `b` must have the same length; fewer than two items give 1.
pub fn adjusted_rand_index(a: &[usize], b: &[usize]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let n = a.len().min(b.len());
    if n < 2 {
        return 1.0;
    }
    let choose2 = |x: usize| (x * x.saturating_sub(1)) as f64 / 2.0;
    let mut table: HashMap<(usize, usize), usize> = HashMap::new();
    let mut rows: HashMap<usize, usize> = HashMap::new();
    let mut cols: HashMap<usize, usize> = HashMap::new();
    for (&x, &y) in a.iter().zip(b) {
        *table.entry((x, y)).or_default() += 1;
        *rows.entry(x).or_default() += 1;
        *cols.entry(y).or_default() += 1;
    }
    let index: f64 = table.values().map(|&v| choose2(v)).sum();
    let sum_a: f64 = rows.values().map(|&v| choose2(v)).sum();
    let sum_b: f64 = cols.values().map(|&v| choose2(v)).sum();
    let expected = sum_a * sum_b / choose2(n);
    let max = (sum_a + sum_b) / 2.0;
    if (max - expected).abs() < 1e-12 {
        let same = rows.len() == table.len() && cols.len() == table.len();
        return if same { 1.0 } else { 0.0 };
    }
    (index - expected) / (max - expected)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ari_known_values() {
        assert_eq!(adjusted_rand_index(&[0, 0, 1, 1], &[5, 5, 2, 2]), 1.0);
        // By hand: Σ C(n_ij) = 1, Σ C(a_i) = 2, Σ C(b_j) = 1, C(4) = 6, E = 1/3:
        // (1 − 1/3) / (3/2 − 1/3) = 4/7.
        assert!((adjusted_rand_index(&[0, 0, 1, 1], &[0, 0, 1, 2]) - 4.0 / 7.0).abs() < 1e-12);
        // By hand: Σ C(n_ij) = 0, Σ C(a_i) = 6, Σ C(b_j) = 3, C(6) = 15, E = 6/5:
        // (0 − 6/5) / (9/2 − 6/5) = −4/11 (worse than chance).
        let ari = adjusted_rand_index(&[0, 0, 0, 1, 1, 1], &[0, 1, 2, 0, 1, 2]);
        assert!((ari + 4.0 / 11.0).abs() < 1e-12, "{ari}");
        // One class against two true classes: no agreement beyond chance.
        assert_eq!(adjusted_rand_index(&[0, 0, 0, 0], &[0, 0, 1, 1]), 0.0);
        assert_eq!(adjusted_rand_index(&[0, 0, 0], &[1, 1, 1]), 1.0);
    }
}
