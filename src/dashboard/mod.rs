//! The dashboard's back end: settings ([`config`]), the UI ↔ worker messages
//! ([`protocol`], a leaf both sides import), the cumulative snapshot ([`snapshot`], serde),
//! the worker thread and its channels ([`worker`]), the jobs it runs ([`jobs`]), the
//! `--headless` runner ([`headless`]), the runs of a session side by side ([`runs`]) and
//! the charts as a picture ([`figures`]).

pub mod config;
pub mod figures;
pub mod headless;
pub mod jobs;
pub mod protocol;
pub mod runs;
pub mod snapshot;
#[cfg(test)]
mod soak;
pub mod worker;
