//! A two-way choice from two log weights: `P(first) = σ(x)`, `x = w_first − w_second`.
//!
//! Its log probabilities equal the direct evaluation `ln σ(x) = −ln(1 + e^{−x})` (x ≥ 0),
//! `x − ln(1 + e^x)` (x < 0), and `ln σ(−x)` for the second option, bit for bit, from one
//! `exp` and one `ln_1p` for both; a draw `u < e^{ln σ(x)}` is decided from `1/(1 + e^{−x})`
//! and needs no further `exp` unless `u` lies within [`DRAW_MARGIN`] of it.

/// How close a uniform may come to the approximate probability before a draw evaluates
/// `e^{ln σ(x)}` itself. `1/(1 + e^{−|x|})` (or `e^{−|x|}/(1 + e^{−|x|})`) and `e^{ln σ(x)}`
/// as evaluated both lie within a few units in the last place of σ(x) ≤ 1, under 1e-15
/// apart; the margin leaves six orders of magnitude, so the draw decides as
/// `u < e^{ln σ(x)}` would.
pub const DRAW_MARGIN: f64 = 1e-9;

/// The two-way choice of log-weight difference `x` (not NaN).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoWay {
    x: f64,
    /// `e^{−|x|}`.
    tail: f64,
    /// `σ(x)`, to within a few units in the last place.
    p_first: f64,
}

impl TwoWay {
    /// The choice between log weights `w_first` and `w_second` (whose difference must not
    /// be NaN).
    pub fn new(w_first: f64, w_second: f64) -> Self {
        let x = w_first - w_second;
        if x >= 0.0 {
            let tail = (-x).exp();
            TwoWay {
                x,
                tail,
                p_first: 1.0 / (1.0 + tail),
            }
        } else {
            let tail = x.exp();
            TwoWay {
                x,
                tail,
                p_first: tail / (1.0 + tail),
            }
        }
    }

    /// `ln P(first)` for `first`, else `ln P(second)`.
    pub fn ln_p(&self, first: bool) -> f64 {
        let ln_1p = self.tail.ln_1p();
        match (self.x >= 0.0, first) {
            (true, true) | (false, false) => -ln_1p,
            (true, false) => -self.x - ln_1p,
            (false, true) => self.x - ln_1p,
        }
    }

    /// Whether the uniform `u` picks the first option: `u < e^{ln P(first)}`.
    pub fn draw_first(&self, u: f64) -> bool {
        if u <= self.p_first - DRAW_MARGIN {
            true
        } else if u >= self.p_first + DRAW_MARGIN {
            false
        } else {
            u < self.ln_p(true).exp()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The direct evaluation `ln σ(x)`.
    fn ln_sigmoid(x: f64) -> f64 {
        if x >= 0.0 {
            -(-x).exp().ln_1p()
        } else {
            x - x.exp().ln_1p()
        }
    }

    fn weight_pairs() -> Vec<(f64, f64)> {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut pairs = vec![
            (0.0, 0.0),
            (-0.0, 0.0),
            (3.5, 3.5),
            (f64::NEG_INFINITY, -2.0),
            (-2.0, f64::NEG_INFINITY),
            (1e300, -1e300),
            (-800.0, 0.0),
            (0.0, -800.0),
            (36.0, 0.0),
            (-36.0, 0.0),
            (1e-300, 0.0),
        ];
        for scale in [1e-12, 1e-3, 1.0, 10.0, 40.0, 1e3] {
            for _ in 0..2000 {
                pairs.push((
                    scale * rng.random_range(-1.0..1.0) - 50.0,
                    scale * rng.random_range(-1.0..1.0) - 50.0,
                ));
            }
        }
        pairs
    }

    #[test]
    fn log_probabilities_equal_the_direct_evaluation_to_the_bit() {
        for (a, b) in weight_pairs() {
            let choice = TwoWay::new(a, b);
            let (first, second) = (ln_sigmoid(a - b), ln_sigmoid(b - a));
            assert_eq!(choice.ln_p(true).to_bits(), first.to_bits(), "{a}, {b}");
            assert_eq!(choice.ln_p(false).to_bits(), second.to_bits(), "{a}, {b}");
        }
    }

    #[test]
    fn draws_equal_the_direct_comparison_at_and_near_the_boundary() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut near = 0;
        for (a, b) in weight_pairs() {
            let choice = TwoWay::new(a, b);
            let p = ln_sigmoid(a - b).exp();
            let mut us = vec![0.0, p, p.next_up(), p.next_down(), 1.0f64.next_down()];
            us.extend((0..8).map(|_| rng.random::<f64>()));
            us.extend((0..8).map(|_| p + rng.random_range(-1e-8..1e-8)));
            for u in us.into_iter().filter(|u| (0.0..1.0).contains(u)) {
                near += usize::from((u - p).abs() < DRAW_MARGIN);
                assert_eq!(choice.draw_first(u), u < p, "{a}, {b}, u = {u}, p = {p}");
            }
        }
        assert!(near > 10_000, "only {near} uniforms near the boundary");
    }
}
