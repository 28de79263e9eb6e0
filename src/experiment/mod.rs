//! Experiments and jobs: validated settings built from raw configs, runners that report
//! progress (sync, parallel over independent runs), the serialisable inputs and outputs of
//! the command line, and the dashboard's cumulative snapshot and worker thread with its
//! command / snapshot channels.
//!
//! Only this layer knows threads and channels; it knows nothing about ratatui.

pub mod config;
pub mod fit;
pub mod headless;
pub mod jobs;
pub mod metrics;
pub mod pendulum;
pub mod snapshot;
pub mod worker;
