//! Experiments and jobs on top of the library: raw configs → validated settings, runners
//! (synchronous, parallel over independent runs), and the serialisable inputs, outputs and
//! reports of the command line.
//!
//! - [`fit`] — `bmtl-tui fit`: STL, SCMTL or MCMTL on tasks read from JSON.
//! - [`regression`] — the regression benchmark of the paper's §6.1 (`reproduce regression`).
//! - [`pendulum`] — multi-task policy iteration on pendulum tasks, §6.2 (`reproduce pendulum`).
//! - [`config`], [`snapshot`], [`worker`], [`jobs`], [`headless`] — the dashboard's settings,
//!   cumulative snapshot (serde), worker thread with its command / snapshot channels, jobs,
//!   and the `--headless` runner.
//!
//! Only this layer knows threads and channels; it knows nothing about ratatui.

pub mod config;
pub mod fit;
pub mod headless;
pub mod jobs;
pub mod pendulum;
pub mod regression;
pub mod snapshot;
pub mod worker;
