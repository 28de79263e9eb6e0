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

/// A discrete distribution built from unnormalised log-weights, kept for repeated draws:
/// the cumulative sums of `exp(w_i − max w)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Categorical {
    cumulative: Vec<f64>,
}

impl Categorical {
    /// Rebuilds the distribution from `ln_weights` in place (reusing the buffer). Entries of
    /// `−∞` get probability zero; the caller guarantees at least one finite weight.
    pub fn fill(&mut self, ln_weights: &[f64]) {
        let max = ln_weights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.cumulative.clear();
        let mut total = 0.0;
        for w in ln_weights {
            total += (w - max).exp();
            self.cumulative.push(total);
        }
    }

    /// Draws index `i` with probability `exp(w_i) / Σ exp(w_j)`, from one uniform.
    pub fn sample(&self, rng: &mut impl Rng) -> usize {
        let total = self.cumulative.last().copied().unwrap_or(0.0);
        let u = rng.random::<f64>() * total;
        self.cumulative
            .iter()
            .position(|&c| u < c)
            .unwrap_or(self.cumulative.len().saturating_sub(1))
    }
}

/// Draws index `i` with probability `exp(w_i) / Σ exp(w_j)` (see [`Categorical`]).
pub fn sample_ln_weights(ln_weights: &[f64], rng: &mut impl Rng) -> usize {
    let mut dist = Categorical::default();
    dist.fill(ln_weights);
    dist.sample(rng)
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
