//! Independent random streams per task and per purpose (docs/model.md §9), so that changing M or N
//! does not reshuffle another task's draws.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// What a random stream is used for; each purpose of each task gets its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// Drawing a task's class and physical parameters.
    TaskDraw = 1,
    /// The random-action episodes of a task's training samples.
    Samples = 2,
    /// The random next actions `a'` of policy-iteration step 1.
    RandomNextActions = 3,
    /// The balanced-steps evaluation episodes.
    Evaluation = 4,
    /// The large independent sample of the MSE reference.
    Reference = 5,
    /// The random next actions of the MSE reference sample.
    ReferenceNextActions = 6,
    /// The fixed test states of the MSE.
    TestStates = 7,
    /// MCMTL's Gibbs sampler; the index is the policy-iteration step, not a task.
    Mcmtl = 8,
    /// Per-run seeds of an experiment; the index is the run.
    Run = 9,
    /// The seed of a run's new tasks (transfer, docs/model.md §10.14); the index is 0.
    NewTasks = 10,
}

/// The ChaCha8 stream for `(seed, index, purpose)`.
///
/// # Formula
///
/// Key = `seed` (expanded by `seed_from_u64`), stream number = `index · 2⁸ + purpose`:
/// ChaCha's 64-bit stream id selects a disjoint keystream, so streams never overlap.
pub fn stream_rng(seed: u64, index: u64, purpose: Purpose) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream((index << 8) | purpose as u64);
    rng
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_by_index_and_purpose_and_repeat_by_seed() {
        let draw = |seed, index, purpose| stream_rng(seed, index, purpose).random::<u64>();
        let a = draw(1, 0, Purpose::Samples);
        assert_eq!(a, draw(1, 0, Purpose::Samples));
        assert_ne!(a, draw(1, 1, Purpose::Samples));
        assert_ne!(a, draw(1, 0, Purpose::Evaluation));
        assert_ne!(a, draw(2, 0, Purpose::Samples));
    }
}
