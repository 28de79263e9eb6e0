//! bmtl — Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
//!
//! The library learns the value functions of many related tasks jointly under a
//! hierarchical Bayesian prior:
//!
//! - [`inference::stl`] — single-task learning, each task alone (the baseline);
//! - [`inference::scmtl`] — one shared class, EM for the MAP class parameters (docs/model.md §4);
//! - [`inference::mcmtl`] — an unknown number of classes, a Dirichlet-process mixture
//!   fitted by EM per class alternated with collapsed Gibbs sampling (docs/model.md §5);
//! - [`inference::transfer`] — transfer of what was learned to a new task (docs/model.md §6).
//!
//! Layers point downward: `experiment → inference → model → math`; [`figures`] (pictures
//! of results, below `experiment`) knows nothing of the maths; [`palette`], a leaf, holds
//! the colours of pictures and terminal alike. The seam between data and inference
//! is [`model::TaskStats`]: the regression benchmark and the pendulum learner both produce
//! it, and inference consumes nothing else.

pub mod benchmark;
pub mod dashboard;
pub mod env;
pub mod error;
pub mod experiment;
pub mod figures;
pub mod inference;
pub mod math;
pub mod model;
pub mod palette;
pub mod rl;
#[cfg(test)]
pub(crate) mod testing;
pub mod ui;

pub use error::{Error, Result};
