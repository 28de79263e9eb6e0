//! Experiments and jobs: validated settings built from raw configs, runners that report
//! progress, and the serialisable inputs and outputs of the command line.
//!
//! - [`fit`] — `bmtl-tui fit`: STL, SCMTL or MCMTL on tasks read from JSON.
//! - [`regression`] — the regression benchmark of the paper's §6.1 (`bmtl-tui reproduce regression`).

pub mod fit;
pub mod regression;
