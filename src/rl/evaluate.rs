//! Balanced-steps evaluation of a greedy policy (docs/model.md §8).

use rand::Rng;

use crate::env::{PendulumParams, step};
use crate::error::{Error, Result};
use crate::rl::features::state_block;
use crate::rl::policy::GreedyPolicy;
use crate::rl::samples::random_start;

/// Episodes and their length cap; the paper uses 30 episodes of at most 3000 steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EvaluationSettings {
    /// Number of episodes averaged, ≥ 1.
    pub episodes: usize,
    /// Steps after which an episode counts as fully balanced, ≥ 1.
    pub max_steps: usize,
}

impl Default for EvaluationSettings {
    fn default() -> Self {
        EvaluationSettings {
            episodes: 30,
            max_steps: 3000,
        }
    }
}

impl EvaluationSettings {
    /// Checks both fields are ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if self.episodes == 0 {
            return Err(Error::invalid("evaluation.episodes", "must be ≥ 1"));
        }
        if self.max_steps == 0 {
            return Err(Error::invalid("evaluation.max_steps", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// Mean number of balanced steps of the greedy policy over `settings.episodes` episodes from
/// `(0, 0) + U[−0.2, 0.2]²`. An episode's balanced steps are the steps whose next state has
/// not failed, so an episode that never fails scores `max_steps`.
pub fn balanced_steps(
    params: &PendulumParams,
    policy: &GreedyPolicy,
    settings: &EvaluationSettings,
    rng: &mut impl Rng,
) -> f64 {
    let mut total = 0usize;
    for _ in 0..settings.episodes {
        let mut state = random_start(rng);
        for _ in 0..settings.max_steps {
            let o = step(params, state, policy.action(&state_block(state)), rng);
            if o.failed {
                break;
            }
            total += 1;
            state = o.next;
        }
    }
    total as f64 / settings.episodes as f64
}
