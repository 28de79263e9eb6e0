//! Reinforcement learning (docs/model.md §8, §9; docs/learn.md): feature maps, transitions from
//! any source and their prefix-stable collection on the pendulum, policies, LSTD statistics,
//! multi-task policy iteration whose evaluation step is STL, SCMTL, MCMTL or plain LSTD-Q
//! (`lspi`), and the pendulum's balanced-steps evaluation.
//!
//! Synchronous; progress is reported through observers. Used by [`crate::experiment`].

mod estimator;
mod evaluate;
mod features;
mod iteration;
mod lstd;
mod mse;
mod pendulum;
mod policy;
mod rbf;
mod samples;
mod streams;
mod transitions;

pub use crate::inference::Method;
pub use estimator::Estimator;
pub use evaluate::{
    EVALUATION_LANES, EvaluationJob, EvaluationSettings, balanced_steps, balanced_steps_batch,
};
pub use features::{
    BLOCK_LEN, FEATURE_DIM, N_RBF, RBF_CENTRES, StateBlock, feature_vector, state_block,
};
pub use iteration::{
    Evaluation, IterationObserver, IterationReport, IterationSummary, NoIterationObserver,
    PolicyIteration, PolicyIterationResult, PolicyIterationSettings, Step, evaluate,
    policy_iteration, task_moments, task_stats, transfer_of,
};
pub use lstd::{DISCOUNT, lstd_moments, lstd_weights, next_actions};
pub use mse::{MseReference, MseReport, MseSettings};
pub use pendulum::{PendulumTask, mean_over_tasks};
pub use policy::{GreedyPolicy, Policy, greedy_action};
pub use rbf::{MAX_FEATURE_DIM, RbfConfig, RbfFeatures};
pub use samples::{START_HALF_WIDTH, Transition, collect_samples, random_start};
pub use streams::{Purpose, stream_rng};
pub use transitions::{FeaturedSamples, LearningTask, TaskTransitions};
