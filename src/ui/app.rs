//! The dashboard's state and its one `update`: key presses and worker snapshots come in as
//! [`Message`]s, commands for the worker go out as [`Effect`]s; panels render from `&App`.

use std::path::PathBuf;

use crossterm::event::KeyEvent;

use crate::dashboard::config::{SAMPLES_RANGE, TAU_RANGE, check_tau, tau_text};
use crate::dashboard::protocol::{Command, NEW_SAMPLES_DEFAULT, NewTaskRequest, Pace};
use crate::dashboard::runs::RunLedger;
use crate::dashboard::snapshot::{LogKind, RunState, Snapshot};
use crate::ui::keys::{self, Action, MIN_SAMPLES, SAMPLES_STEP, TAU_FACTOR};
use crate::ui::layout::{self, Content, Shown, Viewport};
use crate::ui::theme::Theme;
use crate::ui::view::View;

/// Where the dashboard's data comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// A worker computes; keys send it commands.
    Live,
    /// An exported snapshot, read-only; the string is the file shown in the header.
    Replay(String),
}

/// Which part of the Gibbs trace the chart shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TraceView {
    /// Every sweep of the run.
    Full,
    /// The last [`RECENT_SWEEPS`] sweeps.
    Recent,
}

/// The panel the scroll keys move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Focus {
    /// The task table.
    Tasks,
    /// The event log.
    Log,
}

/// Sweeps in the recent view of the Gibbs trace.
pub const RECENT_SWEEPS: usize = 200;

/// Everything that can change the dashboard.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A key was pressed.
    Key(KeyEvent),
    /// The worker published a snapshot.
    Snapshot(Box<Snapshot>),
    /// The worker's channel closed.
    WorkerStopped,
    /// The terminal has this size (columns, rows): at start and after every resize.
    Resize(u16, u16),
    /// The screen must be drawn afresh (back from a suspension).
    Redraw,
}

/// What the event loop must do after an update.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Nothing.
    None,
    /// Send this command to the worker.
    Send(Command),
    /// Write the charts of the current snapshot as pictures into [`App::figures_dir`].
    WriteFigures,
    /// Give the terminal back to the shell and stop until continued.
    Suspend,
}

/// The dashboard's state.
#[derive(Debug, Clone)]
pub struct App {
    /// Live or replay.
    pub mode: Mode,
    /// The latest snapshot, `None` before the first.
    pub snapshot: Option<Snapshot>,
    /// The footer's message.
    pub message: String,
    /// Whether the help overlay is shown.
    pub show_help: bool,
    /// The Gibbs trace view.
    pub trace_view: TraceView,
    /// Whether the user left.
    pub quit: bool,
    /// Whether a pause was asked for (toggled by space, cleared when a run ends).
    pub pause_requested: bool,
    /// τ last asked for, until the worker has handled every command sent.
    pub tau_requested: Option<f64>,
    /// N last asked for, until the worker has handled every command sent.
    pub samples_requested: Option<usize>,
    /// The worker's pace (the UI sets it: `--pace`, `<`, `>`).
    pub pace: Pace,
    /// N_new of the new tasks `n`, `1` and `2` draw (`--new-samples`).
    pub new_samples: usize,
    /// The panel the scroll keys move.
    pub focus: Focus,
    /// First task row shown.
    pub task_scroll: usize,
    /// First event-log line shown (0 = the newest).
    pub log_scroll: usize,
    /// The terminal's size (columns, rows); the panels' page sizes follow from it.
    pub size: (u16, u16),
    /// Where `p` writes the pictures (the snapshot exports' directory).
    pub figures_dir: PathBuf,
    /// Colours or plain text (`NO_COLOR`).
    pub theme: Theme,
    /// The panels shown and the balanced-steps chart.
    pub view: View,
    /// Every run of the session seen so far (the runs table, the summary on leaving).
    pub runs: RunLedger,
    /// The τ of `+` / `-` as (base, k): τ = base × [`TAU_FACTOR`]^k, so that k back at 0
    /// gives the base exactly however many presses went by.
    tau_ladder: Option<(f64, i32)>,
    /// Commands sent to the worker (compared with [`Snapshot::commands_received`]).
    commands_sent: u64,
    /// [`Snapshot::logged`] of the last snapshot received.
    logged_seen: u64,
}

impl App {
    /// A dashboard with no data yet.
    pub fn new(mode: Mode) -> Self {
        let message = match &mode {
            Mode::Live => "starting the worker…".to_string(),
            Mode::Replay(_) => "replay: read-only".to_string(),
        };
        App {
            mode,
            snapshot: None,
            message,
            show_help: false,
            trace_view: TraceView::Full,
            quit: false,
            pause_requested: false,
            tau_requested: None,
            samples_requested: None,
            pace: Pace::DEFAULT,
            new_samples: NEW_SAMPLES_DEFAULT,
            focus: Focus::Tasks,
            task_scroll: 0,
            log_scroll: 0,
            size: (layout::MIN_WIDTH, layout::MIN_HEIGHT),
            figures_dir: PathBuf::from("."),
            theme: Theme::default(),
            view: View::default(),
            runs: RunLedger::default(),
            tau_ladder: None,
            commands_sent: 0,
            logged_seen: 0,
        }
    }

    /// Applies one message; the only place the dashboard's state changes.
    pub fn update(&mut self, message: Message) -> Effect {
        match message {
            Message::Key(key) => {
                let effect = match keys::action_for(&key) {
                    Some(action) => self.act(action),
                    None => Effect::None,
                };
                if matches!(effect, Effect::Send(_)) {
                    self.commands_sent += 1;
                }
                effect
            }
            Message::Snapshot(snapshot) => {
                self.receive(*snapshot);
                Effect::None
            }
            Message::WorkerStopped => {
                if self.mode == Mode::Live && !self.quit {
                    self.message = "the worker stopped unexpectedly".into();
                }
                Effect::None
            }
            Message::Resize(width, height) => {
                self.size = (width, height);
                self.clamp_scroll();
                Effect::None
            }
            Message::Redraw => Effect::None,
        }
    }

    /// What of the current snapshot shapes the screen's layout.
    pub fn content(&self) -> Content {
        self.snapshot
            .as_ref()
            .map_or(Content::default(), |s| Content {
                true_classes: s.true_classes().len(),
                heat_map_tasks: s.co_clustering.len(),
                tasks_per_line: if self.theme.colour { 2 } else { 1 },
                new_tasks: !s.new_tasks.is_empty(),
            })
    }

    /// The panels shown at the terminal's size.
    pub fn shown(&self) -> Shown {
        self.view.shown(self.size)
    }

    /// The page sizes of the scrollable panels at the terminal's size.
    pub fn viewport(&self) -> Viewport {
        layout::viewport(self.size, self.content(), self.shown())
    }

    /// The panel the scroll keys move: the one shown when only one is, else [`App::focus`].
    pub fn scroll_focus(&self) -> Focus {
        let shown = self.shown();
        match (shown.side == Some(layout::Side::Clusters), shown.log) {
            (true, false) => Focus::Tasks,
            (false, true) => Focus::Log,
            _ => self.focus,
        }
    }

    /// Whether `action` does something now (the footer lists only those keys).
    pub fn works(&self, action: Action) -> bool {
        let state = self.snapshot.as_ref().map(|s| s.state);
        let over = matches!(state, Some(RunState::Done | RunState::Error));
        let live = self.mode == Mode::Live;
        match action {
            Action::TogglePause | Action::Slower | Action::Faster => live && !over,
            Action::Step => live && state == Some(RunState::Paused),
            Action::TauUp | Action::TauDown => live && !over,
            Action::SamplesUp
            | Action::SamplesDown
            | Action::Restart
            | Action::ToggleModel
            | Action::Export => live && state.is_some(),
            Action::Figures => state.is_some(),
            Action::ToggleStepsView => self.is_pendulum(),
            Action::NewTask(_) => live && self.is_pendulum(),
            Action::SwitchFocus => {
                let shown = self.shown();
                shown.log && shown.side == Some(layout::Side::Clusters)
            }
            _ => true,
        }
    }

    /// Whether the snapshot is of the built-in pendulum scenario.
    fn is_pendulum(&self) -> bool {
        self.snapshot
            .as_ref()
            .is_some_and(|s| s.config.scenario == crate::dashboard::config::Scenario::Pendulum)
    }

    /// Rows of the focused panel, rows it shows at a time, and its scroll offset.
    fn focused(&mut self) -> (usize, usize, &mut usize) {
        let view = self.viewport();
        let (tasks, log) = self
            .snapshot
            .as_ref()
            .map_or((0, 0), |s| (s.tasks.len(), s.log.len()));
        match self.scroll_focus() {
            Focus::Tasks => (tasks, view.task_rows, &mut self.task_scroll),
            Focus::Log => (log, view.log_rows, &mut self.log_scroll),
        }
    }

    /// Keeps both offsets within their panels (after a resize or new data).
    fn clamp_scroll(&mut self) {
        let view = self.viewport();
        let (tasks, log) = self
            .snapshot
            .as_ref()
            .map_or((0, 0), |s| (s.tasks.len(), s.log.len()));
        self.task_scroll = self.task_scroll.min(tasks.saturating_sub(view.task_rows));
        self.log_scroll = self.log_scroll.min(log.saturating_sub(view.log_rows));
    }

    fn scroll(&mut self, action: Action) {
        let (len, page, offset) = self.focused();
        let last = len.saturating_sub(page);
        *offset = match action {
            Action::ScrollUp => offset.saturating_sub(1),
            Action::ScrollDown => *offset + 1,
            Action::PageUp => offset.saturating_sub(page.max(1)),
            Action::PageDown => *offset + page.max(1),
            Action::ScrollHome => 0,
            _ => last,
        }
        .min(last);
    }

    fn receive(&mut self, snapshot: Snapshot) {
        if self.snapshot.is_none() && self.mode == Mode::Live {
            self.message = "running: ? shows every key".into();
        }
        let was = self.snapshot.as_ref().map(|s| (s.run, s.state));
        if snapshot.state == RunState::Done && was != Some((snapshot.run, RunState::Done)) {
            self.message = match self.mode {
                Mode::Live => "done: e exports, r / ] / m start a new run, h shows the runs",
                Mode::Replay(_) => "replay of a finished run: read-only",
            }
            .into();
        }
        self.runs.observe(&snapshot);
        // Counted, not compared: a second export of a stopped run logs an equal line.
        let new_lines = snapshot.logged.saturating_sub(self.logged_seen);
        let newest_command = snapshot
            .log
            .iter()
            .rev()
            .take(usize::try_from(new_lines).unwrap_or(usize::MAX))
            .find_map(|e| match &e.kind {
                LogKind::Command { outcome, .. } => Some(outcome.clone()),
                _ => None,
            });
        if let Some(outcome) = newest_command {
            self.message = outcome;
        }
        if snapshot.state == RunState::Error
            && let Some(error) = &snapshot.error
        {
            let keys = match self.mode {
                Mode::Live => "r restarts, q quits",
                Mode::Replay(_) => "q quits",
            };
            self.message = format!("error: {error} ({keys})");
        }
        if matches!(snapshot.state, RunState::Done | RunState::Error) {
            self.pause_requested = false;
        }
        // Until the worker has handled every command sent, its τ and N are older than the
        // requests: the next `+` or `]` goes on from the request, never from a stale value.
        if snapshot.commands_received >= self.commands_sent {
            self.tau_requested = None;
            self.samples_requested = None;
            if self
                .tau_ladder
                .is_some_and(|l| ladder_value(l) != snapshot.config.tau)
            {
                self.tau_ladder = None;
            }
        }
        if self.log_scroll > 0 && self.snapshot.is_some() {
            // Keep the lines being read in place while newer ones arrive on top.
            self.log_scroll += usize::try_from(new_lines).unwrap_or(usize::MAX);
        }
        self.logged_seen = snapshot.logged;
        self.snapshot = Some(snapshot);
        self.clamp_scroll();
    }

    /// For a command that restarts the run, which always starts running: forgets a
    /// requested pause and returns the footer's note when the run is or is about to be
    /// paused (`, the pause ends`), else nothing.
    fn end_pause(&mut self) -> &'static str {
        let paused = self.pause_requested
            || self.snapshot.as_ref().map(|s| s.state) == Some(RunState::Paused);
        self.pause_requested = false;
        if paused { ", the pause ends" } else { "" }
    }

    /// τ one press of `+` (`up`) or `-` away, on the ladder of the last request (or of
    /// the snapshot's τ when nothing is pending): `(τ now, new ladder)`.
    fn tau_step(&self, up: bool) -> Option<(f64, (f64, i32))> {
        let (base, k) = self
            .tau_ladder
            .or_else(|| self.snapshot.as_ref().map(|s| (s.config.tau, 0)))?;
        let now = ladder_value((base, k));
        Some((now, (base, if up { k + 1 } else { k - 1 })))
    }

    fn samples(&self) -> Option<usize> {
        self.samples_requested
            .or_else(|| self.snapshot.as_ref().map(|s| s.config.samples_per_task))
    }

    fn act(&mut self, action: Action) -> Effect {
        match action {
            Action::Quit => {
                self.quit = true;
                return match self.mode {
                    Mode::Live => Effect::Send(Command::Quit),
                    Mode::Replay(_) => Effect::None,
                };
            }
            Action::Help => {
                self.show_help = !self.show_help;
                return Effect::None;
            }
            Action::Suspend => return Effect::Suspend,
            Action::ToggleClusters
            | Action::ToggleRuns
            | Action::ToggleLog
            | Action::ToggleStepsView => {
                self.message = self.view.toggle(action, self.size);
                self.clamp_scroll();
                return Effect::None;
            }
            Action::ToggleTrace => {
                self.trace_view = match self.trace_view {
                    TraceView::Full => TraceView::Recent,
                    TraceView::Recent => TraceView::Full,
                };
                return Effect::None;
            }
            Action::ScrollUp
            | Action::ScrollDown
            | Action::PageUp
            | Action::PageDown
            | Action::ScrollHome
            | Action::ScrollEnd => {
                self.scroll(action);
                return Effect::None;
            }
            Action::SwitchFocus => {
                self.focus = match self.focus {
                    Focus::Tasks => Focus::Log,
                    Focus::Log => Focus::Tasks,
                };
                return Effect::None;
            }
            Action::Figures => {
                if self.snapshot.is_none() {
                    self.message = "no charts yet".into();
                    return Effect::None;
                }
                self.message = "writing the pictures…".into();
                return Effect::WriteFigures;
            }
            _ => {}
        }
        if matches!(self.mode, Mode::Replay(_)) {
            self.message =
                "replay is read-only: only t, p, c, h, l, b, ?, q, Tab and scrolling work".into();
            return Effect::None;
        }
        self.command_for(action).map_or(Effect::None, Effect::Send)
    }

    /// The worker command of a key in a live dashboard (`None`: the footer says why not).
    fn command_for(&mut self, action: Action) -> Option<Command> {
        let command = match action {
            Action::TogglePause => return self.pause_command(),
            Action::Slower | Action::Faster => return self.pace_command(action == Action::Slower),
            Action::Step => {
                let state = self.snapshot.as_ref().map(|s| s.state);
                if state != Some(RunState::Paused) {
                    self.message = ". steps while paused: space pauses first".into();
                    return None;
                }
                self.message = "one step…".into();
                Command::Step
            }
            Action::TauUp | Action::TauDown => return self.tau_command(action == Action::TauUp),
            Action::SamplesUp | Action::SamplesDown => {
                return self.samples_command(action == Action::SamplesUp);
            }
            Action::Export => {
                self.message = "exporting at the next sweep…".into();
                Command::Export
            }
            Action::Restart => {
                let note = self.end_pause();
                self.message = format!("restarting with the next seed{note}…");
                Command::Restart
            }
            Action::ToggleModel => {
                let note = self.end_pause();
                self.message = format!("restarting with the other model{note}…");
                Command::ToggleModel
            }
            Action::NewTask(class) => return self.new_task_command(class),
            Action::Quit
            | Action::Help
            | Action::Suspend
            | Action::ToggleTrace
            | Action::ToggleClusters
            | Action::ToggleRuns
            | Action::ToggleLog
            | Action::ToggleStepsView
            | Action::ScrollUp
            | Action::ScrollDown
            | Action::PageUp
            | Action::PageDown
            | Action::ScrollHome
            | Action::ScrollEnd
            | Action::SwitchFocus
            | Action::Figures => return None,
        };
        Some(command)
    }

    /// Space: pause, or resume a paused run; nothing once the run is over.
    fn pause_command(&mut self) -> Option<Command> {
        let state = self.snapshot.as_ref().map(|s| s.state);
        if matches!(state, Some(RunState::Done | RunState::Error)) {
            self.message = "the run is over: r restarts, ] / [ change N".into();
            return None;
        }
        self.pause_requested = !self.pause_requested;
        if self.pause_requested {
            self.message = "pausing at the next sweep…".into();
            Some(Command::Pause)
        } else {
            self.message = "resuming…".into();
            Some(Command::Resume)
        }
    }

    /// `<` (`slower`) or `>`: the pace one rung down or up, if it moves.
    fn pace_command(&mut self, slower: bool) -> Option<Command> {
        let new = if slower {
            self.pace.slower()
        } else {
            self.pace.faster()
        };
        if new == self.pace {
            self.message = format!("the pace stays at {new}");
            return None;
        }
        self.pace = new;
        self.message = format!("pace → {new}");
        Some(Command::SetPace(new))
    }

    /// `n` (`class` None), `1`, `2`: a new task of `--new-samples` samples, pendulum only.
    fn new_task_command(&mut self, class: Option<usize>) -> Option<Command> {
        if !self.is_pendulum() {
            self.message = "new tasks are drawn in the pendulum scenario only".into();
            return None;
        }
        let of = class.map_or("a random class".to_string(), |c| format!("class {}", c + 1));
        self.message = format!("drawing a new task of {of}, N_new = {}…", self.new_samples);
        Some(Command::NewTask(NewTaskRequest {
            class,
            samples: self.new_samples,
        }))
    }

    /// `+` (`up`) or `-`: τ one rung up or down the ladder, if it stays in range.
    fn tau_command(&mut self, up: bool) -> Option<Command> {
        let (tau, ladder) = self.tau_step(up)?;
        let new = ladder_value(ladder);
        if check_tau(new).is_err() {
            self.message = format!(
                "τ must stay in {:e}..={:e} (now {})",
                TAU_RANGE.start(),
                TAU_RANGE.end(),
                tau_text(tau)
            );
            return None;
        }
        self.tau_ladder = Some(ladder);
        self.tau_requested = Some(new);
        self.message = format!("τ → {} at the next sweep", tau_text(new));
        Some(Command::SetTau(new))
    }

    /// `]` (`up`) or `[`: N one step up or down, within range; restarts the run.
    fn samples_command(&mut self, up: bool) -> Option<Command> {
        let n = self.samples()?;
        let range = self
            .snapshot
            .as_ref()
            .map_or(SAMPLES_RANGE, |s| s.config.samples_range());
        let (low, high) = (MIN_SAMPLES.min(*range.start()), *range.end());
        let new = if up {
            (n + SAMPLES_STEP).min(high)
        } else {
            n.saturating_sub(SAMPLES_STEP).max(low)
        };
        if new == n {
            self.message = format!("N stays in {low}..={high} (now {n})");
            return None;
        }
        self.samples_requested = Some(new);
        let note = self.end_pause();
        self.message = format!("N → {new}: restarting policy iteration{note}");
        Some(Command::SetSamples(new))
    }
}

/// τ at rung k of a ladder: base × [`TAU_FACTOR`]^k, a division for k < 0 (so one `-`
/// from the base is exactly base / factor).
fn ladder_value((base, k): (f64, i32)) -> f64 {
    if k >= 0 {
        base * TAU_FACTOR.powi(k)
    } else {
        base / TAU_FACTOR.powi(-k)
    }
}

#[cfg(test)]
mod tests;
