//! The terminal dashboard (ratatui + crossterm), in The Elm Architecture: input events and
//! worker snapshots become [`app::Message`]s, [`app::App::update`] is the only place state
//! changes, and the panels render from `&App`.
//!
//! Only this layer imports ratatui and crossterm; it does no numerics.

pub mod app;
pub mod event_loop;
pub mod keys;
pub mod layout;
pub mod panels;
pub mod terminal;
pub mod theme;
pub mod view;

use std::io;
use std::path::Path;

use crate::dashboard::protocol::Pace;
use crate::dashboard::snapshot::Snapshot;
use crate::dashboard::worker::WorkerHandle;
use app::{App, Message, Mode};

/// Opens the dashboard on a running worker (started at `pace`) until the user quits; new
/// tasks get `new_samples` samples; `p` writes its pictures into `out_dir`, beside the
/// snapshot exports. The terminal is given
/// back first; the worker is then told to quit and not waited for (it may be inside a long
/// step), so leaving is immediate. Returns the summary of the session's runs, naming the
/// ones not saved, for the caller to print.
pub fn run_live(
    worker: WorkerHandle,
    pace: Pace,
    new_samples: usize,
    out_dir: &Path,
) -> io::Result<String> {
    let mut guard = terminal::TerminalGuard::enter()?;
    let input = event_loop::spawn_input_reader()?;
    let mut app = App::new(Mode::Live);
    app.pace = pace;
    app.new_samples = new_samples;
    app.figures_dir = out_dir.to_path_buf();
    app.theme = theme::Theme::from_env();
    let resumed = guard.resumed().clone();
    let outcome = event_loop::run(guard.terminal(), &mut app, &input, &resumed, Some(&worker));
    drop(guard);
    worker.detach();
    outcome.map(|()| app.runs.summary())
}

/// Opens an exported snapshot read-only; `file` is shown in the header; `p` writes its
/// pictures into the current directory.
pub fn run_replay(snapshot: Snapshot, file: &str) -> io::Result<()> {
    let mut guard = terminal::TerminalGuard::enter()?;
    let input = event_loop::spawn_input_reader()?;
    let mut app = App::new(Mode::Replay(file.to_string()));
    app.theme = theme::Theme::from_env();
    app.update(Message::Snapshot(Box::new(snapshot)));
    let resumed = guard.resumed().clone();
    event_loop::run(guard.terminal(), &mut app, &input, &resumed, None)
}
