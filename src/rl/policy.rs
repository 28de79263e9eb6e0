//! Policies of policy iteration: uniformly random, and greedy on `Q(s, a) = φ(s, a)ᵀ w` with
//! ties broken towards the lowest action index (docs/model.md §8), for any block feature map
//! ([`Policy`]); and the pendulum's greedy policy in fixed-size arrays for its simulator
//! ([`GreedyPolicy`]), which acts exactly as [`Policy::Greedy`] on the same weights.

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
#[derive(Debug, Clone, PartialEq)]
pub enum Policy {
    /// Every action with probability 1/A.
    Random,
    /// Greedy on the previous step's Q-function, with these weights w (length d = A·B).
    Greedy(DVector<f64>),
}

impl Policy {
    /// The action in the state with block `block` (length B), among `actions` actions; only
    /// [`Policy::Random`] draws from `rng`.
    pub fn action(&self, block: &[f64], actions: usize, rng: &mut impl Rng) -> usize {
        match self {
            Policy::Random => rng.random_range(0..actions),
            Policy::Greedy(weights) => greedy_action(weights.as_slice(), block),
        }
    }

    /// Whether both policies are the same policy bit for bit (so they act alike in every
    /// state; `==` would also equate 0.0 with −0.0).
    pub fn bits_eq(&self, other: &Policy) -> bool {
        match (self, other) {
            (Policy::Random, Policy::Random) => true,
            (Policy::Greedy(a), Policy::Greedy(b)) => {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => false,
        }
    }
}

/// `argmax_a φ(s, a)ᵀ w` from the block of s, ties to the lowest index.
///
/// # Formula
///
/// `Q(s, a) = Σ_i w[a·B + i] · block_i(s)`, `B = block.len()`, `A = weights.len() / B`.
#[inline]
pub fn greedy_action(weights: &[f64], block: &[f64]) -> usize {
    let q = |a: usize| -> f64 {
        let w = &weights[block.len() * a..block.len() * (a + 1)];
        w.iter().zip(block).map(|(w, f)| w * f).sum()
    };
    let mut best = (0, q(0));
    for a in 1..weights.len() / block.len() {
        let value = q(a);
        if value > best.1 {
            best = (a, value);
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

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

    /// The generic greedy action is the pendulum policy's on the same weights and block.
    #[test]
    fn generic_greedy_acts_as_the_pendulum_policy() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..200 {
            let w = DVector::from_fn(FEATURE_DIM, |_, _| rng.random_range(-1.0..1.0));
            let block: StateBlock = std::array::from_fn(|_| rng.random_range(0.0..1.0));
            let pendulum = GreedyPolicy::new(&w).unwrap().action(&block);
            assert_eq!(Policy::Greedy(w).action(&block, 3, &mut rng), pendulum);
        }
        let tie = DVector::from_vec(vec![1.0, 2.0, 2.0]);
        assert_eq!(greedy_action(tie.as_slice(), &[1.0]), 1);
        assert!(Policy::Random.bits_eq(&Policy::Random));
        assert!(
            !Policy::Greedy(DVector::from_vec(vec![0.0]))
                .bits_eq(&Policy::Greedy(DVector::from_vec(vec![-0.0])))
        );
    }
}
