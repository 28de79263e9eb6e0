//! Experiments as the dashboard and `--headless` run them: validated settings, the
//! cumulative snapshot (serde), and the worker thread with its command / snapshot channels.
//!
//! Only this layer knows threads and channels; it knows nothing about ratatui.

pub mod config;
pub mod snapshot;
pub mod worker;
