//! The dashboard's back end: settings ([`config`]), the UI ↔ worker messages
//! ([`protocol`], a leaf both sides import), the cumulative snapshot ([`snapshot`], serde),
//! the worker thread and its channels ([`worker`]), the jobs it runs ([`jobs`]) and the
//! `--headless` runner ([`headless`]).

pub mod config;
pub mod headless;
pub mod jobs;
pub mod protocol;
pub mod snapshot;
#[cfg(test)]
mod soak;
pub mod worker;
