//! The inverted pendulum on a cart (docs/model.md §8; Lagoudakis & Parr 2003): pure dynamics, one
//! RK4 step per control interval, and the task classes tasks are drawn from.
//!
//! Used by [`crate::rl`] (sample collection, evaluation); knows nothing about learning.

mod dynamics;
mod tasks;

pub use dynamics::{
    ACTION_FORCES, Dynamics, FAILURE_ANGLE, GRAVITY, N_ACTIONS, PendulumParams, RK4_STAGES, Rk4,
    STEP_SECONDS, StepOutcome, angle_has_failed, derivative, has_failed, noisy_force, rk4_step,
    step,
};
pub use tasks::{
    MIN_LENGTH, MIN_MASS, ParamDistribution, PendulumClasses, TaskClass, default_classes,
};
