//! Policies over the three pendulum actions: uniformly random, and greedy on
//! `Q(s, a) = φ(s, a)ᵀ w` with ties broken towards the lowest action index (docs/model.md §8).

use nalgebra::DVector;
use rand::Rng;

use crate::env::N_ACTIONS;
use crate::error::{Error, Result};
use crate::rl::features::{BLOCK_LEN, FEATURE_DIM, StateBlock};

/// The greedy policy of a linear Q-function; weights held in a fixed-size array so that
/// acting allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GreedyPolicy {
    weights: [f64; FEATURE_DIM],
}

impl GreedyPolicy {
    /// Checks that `weights` has length 30 and is finite.
    pub fn new(weights: &DVector<f64>) -> Result<Self> {
        if weights.len() != FEATURE_DIM {
            return Err(Error::invalid(
                "weights",
                format!("length {} must be {FEATURE_DIM}", weights.len()),
            ));
        }
        if weights.iter().any(|w| !w.is_finite()) {
            return Err(Error::non_finite("Q-function weights"));
        }
        let mut out = [0.0; FEATURE_DIM];
        out.copy_from_slice(weights.as_slice());
        Ok(GreedyPolicy { weights: out })
    }

    /// `Q(s, a) = φ(s, a)ᵀ w` for the three actions, from the state block of s.
    #[inline]
    pub fn q_values(&self, block: &StateBlock) -> [f64; N_ACTIONS] {
        std::array::from_fn(|a| {
            let w = &self.weights[BLOCK_LEN * a..BLOCK_LEN * (a + 1)];
            w.iter().zip(block).map(|(w, f)| w * f).sum()
        })
    }

    /// Whether both policies have the same weights bit for bit (so they act alike in every
    /// state; `==` would also equate 0.0 with −0.0).
    pub fn bits_eq(&self, other: &GreedyPolicy) -> bool {
        self.weights
            .iter()
            .zip(&other.weights)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    }

    /// `argmax_a Q(s, a)`, ties to the lowest index.
    #[inline]
    pub fn action(&self, block: &StateBlock) -> usize {
        let q = self.q_values(block);
        let mut best = 0;
        for a in 1..N_ACTIONS {
            if q[a] > q[best] {
                best = a;
            }
        }
        best
    }
}

/// The policy being evaluated in one policy-iteration step.
// 240 bytes inline on purpose: a policy is built once per task and step, then read in hot
// loops; boxing the weights would add an indirection per action and lose `Copy`.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Policy {
    /// Every action with probability 1/3.
    Random,
    /// Greedy on the previous step's Q-function.
    Greedy(GreedyPolicy),
}

impl Policy {
    /// The action in the state with block `block`; only [`Policy::Random`] draws from `rng`.
    pub fn action(&self, block: &StateBlock, rng: &mut impl Rng) -> usize {
        match self {
            Policy::Random => rng.random_range(0..N_ACTIONS),
            Policy::Greedy(greedy) => greedy.action(block),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_picks_the_largest_q_and_breaks_ties_low() {
        let mut w = DVector::zeros(FEATURE_DIM);
        let block = [1.0; BLOCK_LEN];
        let p = GreedyPolicy::new(&w).unwrap();
        assert_eq!(p.action(&block), 0, "all equal → action 0");
        w[BLOCK_LEN] = 2.0; // constant of action 1
        w[2 * BLOCK_LEN] = 2.0; // constant of action 2: tie with action 1
        let p = GreedyPolicy::new(&w).unwrap();
        assert_eq!(p.q_values(&block), [0.0, 2.0, 2.0]);
        assert_eq!(p.action(&block), 1);
        assert!(GreedyPolicy::new(&DVector::zeros(3)).is_err());
    }
}
