//! The "MSE improvement" of docs/model.md §8: each task's Q-function against a reference from LSTD on
//! a large independent sample of that task under the same policy, over fixed test
//! state–action pairs.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::env::{N_ACTIONS, PendulumParams};
use crate::error::{Error, Result};
use crate::rl::features::{BLOCK_LEN, StateBlock, state_block};
use crate::rl::lstd::{lstd_moments, lstd_weights, next_actions};
use crate::rl::policy::Policy;
use crate::rl::samples::collect_samples;
use crate::rl::streams::{Purpose, stream_rng};
use crate::rl::transitions::FeaturedSamples;

/// Sizes of the reference sample and of the test set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MseSettings {
    /// Transitions of the independent reference sample (default 20 000), ≥ 1.
    pub reference_samples: usize,
    /// Test states, each paired with all three actions (default 300), ≥ 1.
    pub test_states: usize,
}

impl Default for MseSettings {
    fn default() -> Self {
        MseSettings {
            reference_samples: 20_000,
            test_states: 300,
        }
    }
}

impl MseSettings {
    /// Checks both sizes are ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if self.reference_samples == 0 {
            return Err(Error::invalid("mse.reference_samples", "must be ≥ 1"));
        }
        if self.test_states == 0 {
            return Err(Error::invalid("mse.test_states", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// The reference data of one task: its large sample, and the state blocks of its test
/// states (drawn from random-action episodes, the training distribution).
#[derive(Debug, Clone)]
pub struct MseReference {
    samples: FeaturedSamples,
    test_blocks: Vec<StateBlock>,
    seed: u64,
    task: u64,
}

/// Task-averaged MSEs of one policy-iteration step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MseReport {
    /// Mean over tasks of the method's MSE.
    pub method: f64,
    /// Mean over tasks of STL's MSE on the same statistics.
    pub stl: f64,
    /// `(MSE_STL − MSE_method) / MSE_STL` (docs/model.md §7).
    pub improvement: f64,
}

impl MseReference {
    /// Draws the reference sample and test states of task `task` from their own streams.
    pub fn new(params: &PendulumParams, settings: &MseSettings, seed: u64, task: u64) -> Self {
        let samples = collect_samples(
            params,
            settings.reference_samples,
            &mut stream_rng(seed, task, Purpose::Reference),
        );
        let samples = FeaturedSamples::pendulum(&samples);
        let test_blocks = collect_samples(
            params,
            settings.test_states,
            &mut stream_rng(seed, task, Purpose::TestStates),
        )
        .iter()
        .map(|t| state_block(t.state))
        .collect();
        MseReference {
            samples,
            test_blocks,
            seed,
            task,
        }
    }

    /// LSTD weights of the policy on the reference sample (random next actions from this
    /// task's own stream).
    pub fn reference_weights(&self, policy: &Policy, gamma: f64) -> Result<DVector<f64>> {
        let mut rng = stream_rng(self.seed, self.task, Purpose::ReferenceNextActions);
        let next = next_actions(&self.samples, policy, &mut rng);
        lstd_weights(&lstd_moments(&self.samples, &next, gamma)?)
    }

    /// Mean of `(φ(s, a)ᵀ (w − w_ref))²` over the test states × all actions.
    pub fn mse(&self, weights: &DVector<f64>, reference: &DVector<f64>) -> f64 {
        let diff = weights - reference;
        let mut total = 0.0;
        for block in &self.test_blocks {
            for a in 0..N_ACTIONS {
                let q: f64 = diff.as_slice()[BLOCK_LEN * a..BLOCK_LEN * (a + 1)]
                    .iter()
                    .zip(block)
                    .map(|(w, f)| w * f)
                    .sum();
                total += q * q;
            }
        }
        total / (self.test_blocks.len() * N_ACTIONS) as f64
    }
}
