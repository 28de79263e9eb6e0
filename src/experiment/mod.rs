//! Experiments: validated configurations, runners (parallel where it pays) and reports.
//!
//! - [`regression`] — the regression benchmark of the paper's §6.1 (`bmtl-tui reproduce regression`).

pub mod regression;
