//! The probabilistic model (docs/model.md §1–§3, §5): per-task sufficient statistics, the
//! Normal-inverse-Wishart × inverse-Gamma hyper-prior and its conjugate posterior, class
//! parameters, and the Gaussian posterior / marginal likelihood of one task's weights.
//!
//! Nothing here loops over EM iterations or Gibbs sweeps; see [`crate::inference`].

pub mod family;
mod hyperprior;
mod params;
mod prior;
mod settings;
mod stats;
mod units;

pub use family::{
    ComponentFamily, FullComponent, FullFamily, KnownCovFamily, KnownCovSums, TaskObs,
    VarianceFamily, VarianceSums, set_evidence,
};
pub use hyperprior::{ClassSums, Hyperprior, HyperpriorConfig, PredictiveTerms};
pub use params::{ClassParams, PreparedClass, TaskPosterior};
pub use prior::{ModelPrior, VariancePrior};
pub use settings::{
    ClassCov, ClassMeans, EmpiricalFrom, HyperpriorScale, MAX_SPLIT_MERGE, ModelSettings,
    NoiseScope, WEAK_PRIOR_FACTOR,
};
pub use stats::{LstdMoments, NoiseModel, TaskStats, Transitions};
pub use units::{Samples, Tau};
