//! Transitions and their collection from random-action episodes (docs/model.md §8), prefix-stable
//! (docs/model.md §9): episodes come from one stream until N transitions, the last one truncated, so a
//! task's first N samples are the same for every larger N.

use nalgebra::Vector2;
use rand::Rng;

use crate::env::{N_ACTIONS, PendulumParams, step};

/// Episodes start at `(0, 0) + U[−w, w]²` with this `w`.
pub const START_HALF_WIDTH: f64 = 0.2;

/// One sample `(s, a, r, s')` and whether `s'` is absorbing (failed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// s.
    pub state: Vector2<f64>,
    /// a, an index into [`crate::env::ACTION_FORCES`].
    pub action: usize,
    /// r ∈ {0, −1}.
    pub reward: f64,
    /// s'.
    pub next_state: Vector2<f64>,
    /// s' has failed: no bootstrap term.
    pub absorbing: bool,
}

/// A start state `(0, 0) + U[−0.2, 0.2]²`.
pub fn random_start(rng: &mut impl Rng) -> Vector2<f64> {
    Vector2::new(
        rng.random_range(-START_HALF_WIDTH..=START_HALF_WIDTH),
        rng.random_range(-START_HALF_WIDTH..=START_HALF_WIDTH),
    )
}

/// `n` transitions from episodes with uniformly random actions, each run until failure (the
/// failing transition is kept); the last episode is cut at `n`.
pub fn collect_samples(params: &PendulumParams, n: usize, rng: &mut impl Rng) -> Vec<Transition> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut state = random_start(rng);
        while out.len() < n {
            let action = rng.random_range(0..N_ACTIONS);
            let o = step(params, state, action, rng);
            out.push(Transition {
                state,
                action,
                reward: o.reward,
                next_state: o.next,
                absorbing: o.failed,
            });
            if o.failed {
                break;
            }
            state = o.next;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::{Purpose, stream_rng};

    #[test]
    fn samples_are_prefix_stable() {
        let p = PendulumParams::NOMINAL;
        let short = collect_samples(&p, 37, &mut stream_rng(5, 2, Purpose::Samples));
        let long = collect_samples(&p, 400, &mut stream_rng(5, 2, Purpose::Samples));
        assert_eq!(short.len(), 37);
        assert_eq!(&long[..37], &short[..]);
    }

    /// docs/model.md §8 expects ~8–9 transitions per random episode. Measured on 20 000 transitions
    /// of the nominal task (≈ 2 300 episodes, seeds 1–3): mean 8.58–8.64, per-episode standard
    /// deviation 2.7, so the standard error of the mean is ≈ 0.055. The window [8.0, 9.3]
    /// covers that range and lies more than 10 standard errors from the measured mean on
    /// either side, so the fixed seed cannot flip the test while a physics change that
    /// moves the mean by ~0.6 transitions (7 %) is caught.
    #[test]
    fn random_episodes_have_the_expected_mean_length() {
        let p = PendulumParams::NOMINAL;
        let samples = collect_samples(&p, 20_000, &mut stream_rng(1, 0, Purpose::Samples));
        let episodes = samples.iter().filter(|t| t.absorbing).count();
        let mean = samples.len() as f64 / episodes as f64;
        assert!((8.0..=9.3).contains(&mean), "mean episode length {mean}");
        assert!(samples.iter().all(|t| (t.reward == -1.0) == t.absorbing));
    }
}
