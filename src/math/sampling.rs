//! Log-domain helpers: log-sum-exp and drawing an index from unnormalised log-weights.

use rand::Rng;

/// `ln Σ exp(x_i)`, stable for large or very negative inputs; `−∞` for an empty slice.
pub fn ln_sum_exp(xs: &[f64]) -> f64 {
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + xs.iter().map(|x| (x - max).exp()).sum::<f64>().ln()
}

/// Draws index `i` with probability `exp(w_i) / Σ exp(w_j)`.
///
/// Entries of `−∞` have probability zero. The caller guarantees at least one finite weight.
pub fn sample_ln_weights(ln_weights: &[f64], rng: &mut impl Rng) -> usize {
    let max = ln_weights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let total: f64 = ln_weights.iter().map(|w| (w - max).exp()).sum();
    let mut u = rng.random::<f64>() * total;
    for (i, w) in ln_weights.iter().enumerate() {
        u -= (w - max).exp();
        if u < 0.0 {
            return i;
        }
    }
    // Round-off left u ≥ 0: return the last index with positive weight.
    ln_weights
        .iter()
        .rposition(|w| (w - max).exp() > 0.0)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ln_sum_exp_is_stable() {
        assert!((ln_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert!((ln_sum_exp(&[-1000.0, f64::NEG_INFINITY]) + 1000.0).abs() < 1e-12);
        assert_eq!(ln_sum_exp(&[]), f64::NEG_INFINITY);
    }

    #[test]
    fn samples_follow_weights() {
        // 3:1 weights; 40 000 draws; s.e. of the frequency ≈ 0.0022, tolerance ≈ 4.5 s.e.
        let w = [3f64.ln() - 500.0, -500.0, f64::NEG_INFINITY];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 40_000;
        let hits = (0..n)
            .filter(|_| sample_ln_weights(&w, &mut rng) == 0)
            .count();
        assert!((hits as f64 / n as f64 - 0.75).abs() < 0.01);
    }
}
