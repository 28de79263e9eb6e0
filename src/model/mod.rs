//! The probabilistic model (SPEC §1–§3, §5): per-task sufficient statistics, the
//! Normal-inverse-Wishart × inverse-Gamma hyper-prior and its conjugate posterior, class
//! parameters, and the Gaussian posterior / marginal likelihood of one task's weights.
//!
//! Nothing here loops over EM iterations or Gibbs sweeps; see [`crate::inference`].

mod hyperprior;
mod params;
mod stats;

pub use hyperprior::{ClassSums, Hyperprior, HyperpriorConfig, PredictiveTerms};
pub use params::{ClassParams, PreparedClass, TaskPosterior};
pub use stats::{LstdMoments, NoiseModel, TaskStats, Transitions};
