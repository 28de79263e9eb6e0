//! Inference over tasks' sufficient statistics (docs/model.md §3–§6): STL, SCMTL (EM for one shared
//! class), MCMTL (Dirichlet-process mixture: EM per class alternated with collapsed Gibbs
//! sampling over assignments), and transfer to a new task.
//!
//! Everything here consumes [`crate::model::TaskStats`] only; it knows nothing about where
//! the statistics came from.

mod averaged_transfer;
mod averaging;
mod em;
mod empirical;
mod families;
#[cfg(test)]
mod geweke;
mod gibbs;
mod learner;
mod mcmtl;
mod partition;
mod pooling;
mod split_merge;
mod task_transfer;
mod transfer;

pub use averaged_transfer::AveragedTransfer;
pub use averaging::{AveragingSettings, KeptDraws, PointPartition};
pub use em::{ClassFit, EmReport, EmSettings, e_step, fit_class, fit_classes, m_step, objective};
pub use empirical::{LN_SCALE_RANGE, LN_SCALE_TOLERANCE, ResolvedPrior, empirical_scale};
pub use gibbs::Gibbs;
pub use learner::{Learner, Method};
pub use mcmtl::{
    Directive, EmSummary, GibbsTraceEntry, InitialAssignment, McmtlClass, McmtlFit, McmtlObserver,
    McmtlSettings, NoObserver, SweepInfo, log_joint_given_weights, mcmtl, partition_log_joint,
    refit_partition,
};
pub use pooling::{
    LN_STRENGTH_RANGE, LN_STRENGTH_TOLERANCE, PooledMeans, PseudoTasks, STRENGTH_SCAN_POINTS,
};
pub use split_merge::LAUNCH_SCANS;
pub use task_transfer::Transfer;
pub use transfer::{
    TransferClass, TransferFit, TransferMode, is_papers_model, new_task_posterior, transfer_mcmtl,
    transfer_scmtl,
};
