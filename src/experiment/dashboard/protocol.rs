//! The messages from the UI to the worker: a leaf module that both sides import (snapshots,
//! the other direction, live in [`crate::experiment::dashboard::snapshot`]).

use serde::{Deserialize, Serialize};

/// What the UI asks of the worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Command {
    /// Stop computing at the next sweep boundary.
    Pause,
    /// Continue after [`Command::Pause`].
    Resume,
    /// Set the DP concentration τ from the next sweep on.
    SetTau(f64),
    /// Restart policy iteration on the same tasks with N samples per task (keeps history).
    SetSamples(usize),
    /// Write the current snapshot to the output directory.
    Export,
    /// Start over with the next seed.
    Restart,
    /// Restart on the same tasks and samples with the other model: the paper's if the run
    /// uses an extended one, else `extended` (docs/model.md §10); keeps the history.
    ToggleModel,
    /// Stop the worker.
    Quit,
}
