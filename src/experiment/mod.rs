//! Experiments and jobs on top of the library: raw configs → validated settings, runners
//! (synchronous, parallel over independent runs), and the serialisable inputs, outputs and
//! reports of the command line.
//!
//! - [`fit`] — `bmtl-tui fit`: STL, SCMTL or MCMTL on tasks read from JSON;
//!   [`fit_transfer`] — its transfer to new tasks (`--new`).
//! - [`learn`] — `bmtl-tui learn`: multi-task policy iteration on tasks read from a CSV of
//!   transitions.
//! - [`reproduce`] — the paper's experiments: the regression benchmark of §6.1 and
//!   multi-task policy iteration on pendulum tasks, §6.2; [`paper`] holds their settings
//!   (Tables 1 and 2, grids) and [`parallel`] the parallel map both run on.
//!
//! Batch runners only: the dashboard's live back end is [`crate::dashboard`]. This layer
//! knows nothing about ratatui.

pub mod files;
pub mod fit;
pub mod fit_transfer;
pub mod learn;
pub mod paper;
pub mod parallel;
pub mod reproduce;
