//! Reinforcement learning on pendulum tasks (docs/model.md §8, §9): features, transitions and their
//! prefix-stable collection, policies, LSTD statistics, balanced-steps evaluation and
//! multi-task policy iteration whose evaluation step is STL, SCMTL, MCMTL or plain LSTD-Q
//! (`lspi`).
//!
//! Synchronous; progress is reported through observers. Used by [`crate::experiment`].

mod evaluate;
mod features;
mod iteration;
mod learner;
mod lstd;
mod mse;
mod policy;
mod samples;
mod streams;

pub use crate::inference::Method;
pub use evaluate::{
    EVALUATION_LANES, EvaluationJob, EvaluationSettings, balanced_steps, balanced_steps_batch,
};
pub use features::{
    BLOCK_LEN, FEATURE_DIM, N_RBF, RBF_CENTRES, StateBlock, feature_vector, state_block,
};
pub use iteration::{
    IterationObserver, IterationReport, IterationSummary, NoIterationObserver, PendulumTask,
    PolicyIteration, PolicyIterationResult, PolicyIterationSettings, Step, mean_over_tasks,
    policy_iteration, task_moments, task_stats,
};
pub use learner::Learner;
pub use lstd::{DISCOUNT, lstd_moments, lstd_weights, next_actions};
pub use mse::{MseReference, MseReport, MseSettings};
pub use policy::{GreedyPolicy, Policy};
pub use samples::{START_HALF_WIDTH, Transition, collect_samples, random_start};
pub use streams::{Purpose, stream_rng};
