//! A task's transitions `(s, a, r, s', done)` with k-dimensional states, whatever produced them
//! (the built-in pendulum, a CSV file), and the same transitions with the feature blocks of
//! s and s' computed once ([`FeaturedSamples`]): the policy-independent part of every
//! policy-iteration step.

use crate::error::{Error, Result};
use crate::rl::rbf::RbfFeatures;
use crate::rl::samples::Transition;

/// One task's transitions, in sample order; states are stored row by row (n × k).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TaskTransitions {
    state_dim: usize,
    states: Vec<f64>,
    next_states: Vec<f64>,
    actions: Vec<usize>,
    rewards: Vec<f64>,
    absorbing: Vec<bool>,
}

impl TaskTransitions {
    /// No transitions yet, for states of dimension `state_dim` (k).
    pub fn new(state_dim: usize) -> Self {
        TaskTransitions {
            state_dim,
            ..Self::default()
        }
    }

    /// The pendulum's samples, states `(θ, θ̇)`.
    pub fn from_pendulum(samples: &[Transition]) -> Self {
        let mut out = TaskTransitions::new(2);
        for t in samples {
            out.push(
                t.state.as_slice(),
                t.action,
                t.reward,
                t.next_state.as_slice(),
                t.absorbing,
            );
        }
        out
    }

    /// Appends one transition; `state` and `next_state` have length k (callers validate
    /// values at the boundary).
    pub fn push(
        &mut self,
        state: &[f64],
        action: usize,
        reward: f64,
        next_state: &[f64],
        absorbing: bool,
    ) {
        debug_assert_eq!(
            (state.len(), next_state.len()),
            (self.state_dim, self.state_dim)
        );
        self.states.extend_from_slice(state);
        self.next_states.extend_from_slice(next_state);
        self.actions.push(action);
        self.rewards.push(reward);
        self.absorbing.push(absorbing);
    }

    /// n, the number of transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// k.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// s of transition `i`.
    pub fn state(&self, i: usize) -> &[f64] {
        &self.states[i * self.state_dim..(i + 1) * self.state_dim]
    }

    /// s' of transition `i`.
    pub fn next_state(&self, i: usize) -> &[f64] {
        &self.next_states[i * self.state_dim..(i + 1) * self.state_dim]
    }

    /// The actions taken, one per transition.
    pub fn actions(&self) -> &[usize] {
        &self.actions
    }

    /// The rewards, one per transition.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Whether each s' is absorbing.
    pub fn absorbing(&self) -> &[bool] {
        &self.absorbing
    }

    /// Every state s, row by row (n × k).
    pub fn states(&self) -> &[f64] {
        &self.states
    }

    /// The first `n` transitions (all of them when there are fewer).
    pub fn truncated(&self, n: usize) -> Self {
        let n = n.min(self.len());
        let k = self.state_dim;
        TaskTransitions {
            state_dim: k,
            states: self.states[..n * k].to_vec(),
            next_states: self.next_states[..n * k].to_vec(),
            actions: self.actions[..n].to_vec(),
            rewards: self.rewards[..n].to_vec(),
            absorbing: self.absorbing[..n].to_vec(),
        }
    }
}

/// A task's transitions with the feature blocks of s and s' (docs/learn.md): what LSTD and
/// the greedy next actions read in every policy-iteration step.
#[derive(Debug, Clone, PartialEq)]
pub struct FeaturedSamples {
    actions: usize,
    block_len: usize,
    blocks: Vec<f64>,
    next_blocks: Vec<f64>,
    taken: Vec<usize>,
    rewards: Vec<f64>,
    absorbing: Vec<bool>,
}

impl FeaturedSamples {
    /// The blocks of every s and s' under `features`; the state dimension must be the
    /// map's k and every action below its A.
    pub fn new(transitions: &TaskTransitions, features: &RbfFeatures) -> Result<Self> {
        if transitions.state_dim() != features.state_dim() {
            return Err(Error::invalid(
                "features",
                format!(
                    "states have k = {} dimensions, the features k = {}",
                    transitions.state_dim(),
                    features.state_dim()
                ),
            ));
        }
        if let Some(&a) = transitions
            .actions()
            .iter()
            .find(|&&a| a >= features.actions())
        {
            return Err(Error::invalid(
                "actions",
                format!("action {a} is not below A = {}", features.actions()),
            ));
        }
        Ok(Self::compute(transitions, features))
    }

    /// The pendulum's samples under its Lagoudakis–Parr features
    /// ([`RbfFeatures::lagoudakis_parr`]).
    pub fn pendulum(samples: &[Transition]) -> Self {
        // Pendulum states have k = 2 and its actions index its 3 forces, as the map expects.
        Self::compute(
            &TaskTransitions::from_pendulum(samples),
            &RbfFeatures::lagoudakis_parr(),
        )
    }

    /// [`FeaturedSamples::new`] once the dimensions are known to agree.
    fn compute(transitions: &TaskTransitions, features: &RbfFeatures) -> Self {
        let (n, b) = (transitions.len(), features.block_len());
        let mut blocks = vec![0.0; n * b];
        let mut next_blocks = vec![0.0; n * b];
        for i in 0..n {
            features.block(transitions.state(i), &mut blocks[i * b..(i + 1) * b]);
            features.block(
                transitions.next_state(i),
                &mut next_blocks[i * b..(i + 1) * b],
            );
        }
        FeaturedSamples {
            actions: features.actions(),
            block_len: b,
            blocks,
            next_blocks,
            taken: transitions.actions().to_vec(),
            rewards: transitions.rewards().to_vec(),
            absorbing: transitions.absorbing().to_vec(),
        }
    }

    /// The first `n` samples (all if fewer).
    pub fn truncated(&self, n: usize) -> Self {
        let n = n.min(self.len());
        let b = self.block_len;
        FeaturedSamples {
            actions: self.actions,
            block_len: b,
            blocks: self.blocks[..n * b].to_vec(),
            next_blocks: self.next_blocks[..n * b].to_vec(),
            taken: self.taken[..n].to_vec(),
            rewards: self.rewards[..n].to_vec(),
            absorbing: self.absorbing[..n].to_vec(),
        }
    }

    /// n.
    pub fn len(&self) -> usize {
        self.taken.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.taken.is_empty()
    }

    /// A.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// B, one action's block.
    pub fn block_len(&self) -> usize {
        self.block_len
    }

    /// d = A·B.
    pub fn dim(&self) -> usize {
        self.actions * self.block_len
    }

    /// The block of s_i.
    pub fn block(&self, i: usize) -> &[f64] {
        &self.blocks[i * self.block_len..(i + 1) * self.block_len]
    }

    /// The block of s'_i.
    pub fn next_block(&self, i: usize) -> &[f64] {
        &self.next_blocks[i * self.block_len..(i + 1) * self.block_len]
    }

    /// a_i.
    pub fn action(&self, i: usize) -> usize {
        self.taken[i]
    }

    /// r_i.
    pub fn reward(&self, i: usize) -> f64 {
        self.rewards[i]
    }

    /// Whether s'_i is absorbing.
    pub fn is_absorbing(&self, i: usize) -> bool {
        self.absorbing[i]
    }
}

/// A task policy iteration can learn on: anything that holds featured samples.
pub trait LearningTask: Sync {
    /// The task's samples with their feature blocks.
    fn featured(&self) -> &FeaturedSamples;
}

impl LearningTask for FeaturedSamples {
    fn featured(&self) -> &FeaturedSamples {
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::rbf::RbfConfig;

    fn two() -> TaskTransitions {
        let mut t = TaskTransitions::new(1);
        t.push(&[0.0], 0, 1.0, &[1.0], false);
        t.push(&[1.0], 1, -1.0, &[2.0], true);
        t
    }

    #[test]
    fn blocks_are_the_feature_map_of_each_state() {
        let config = RbfConfig {
            centres: vec![vec![0.0], vec![2.0]],
            widths: vec![1.0],
            constant: true,
        };
        let features = RbfFeatures::new(&config, 2).unwrap();
        let f = FeaturedSamples::new(&two(), &features).unwrap();
        assert_eq!((f.len(), f.dim(), f.block_len()), (2, 6, 3));
        let e = |x: f64| (-x * x / 2.0).exp();
        assert_eq!(f.block(1), [1.0, e(1.0), e(1.0)]);
        assert_eq!(f.next_block(1), [1.0, e(2.0), 1.0]);
        assert_eq!(
            (f.action(1), f.reward(1), f.is_absorbing(1)),
            (1, -1.0, true)
        );
        assert_eq!(f.truncated(1).len(), 1);
        assert_eq!(f.truncated(1).block(0), f.block(0));
        let first = two().truncated(1);
        assert_eq!((first.len(), first.next_state(0)), (1, &[1.0][..]));
        assert_eq!(two().truncated(5), two());
        assert!(FeaturedSamples::new(&two(), &RbfFeatures::new(&config, 1).unwrap()).is_err());
        assert!(FeaturedSamples::new(&two(), &RbfFeatures::lagoudakis_parr()).is_err());
    }
}
