//! Inference over tasks' sufficient statistics (SPEC §3–§6): STL, SCMTL (EM for one shared
//! class), MCMTL (Dirichlet-process mixture: EM per class alternated with collapsed Gibbs
//! sampling over assignments), and transfer to a new task.
//!
//! Everything here consumes [`crate::model::TaskStats`] only; it knows nothing about where
//! the statistics came from.

mod em;
mod gibbs;
mod mcmtl;
mod method;
mod transfer;

pub use em::{ClassFit, EmReport, EmSettings, e_step, fit_class, m_step, objective, scmtl, stl};
pub use gibbs::GibbsState;
pub use mcmtl::{
    Directive, GibbsTraceEntry, InitialAssignment, McmtlClass, McmtlFit, McmtlObserver,
    McmtlSettings, NoObserver, SweepInfo, mcmtl, mcmtl_with_assignment,
};
pub use method::{Method, scmtl_means, stl_means};
pub use transfer::{TransferFit, transfer_mcmtl, transfer_scmtl};
