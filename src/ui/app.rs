//! The dashboard's state and its one `update`: key presses and worker snapshots come in as
//! [`Message`]s, commands for the worker go out as [`Effect`]s; panels render from `&App`.

use std::path::PathBuf;

use crossterm::event::KeyEvent;

use crate::experiment::dashboard::config::{SAMPLES_RANGE, TAU_RANGE};
use crate::experiment::dashboard::protocol::{Command, Pace};
use crate::experiment::dashboard::snapshot::{RunState, Snapshot};
use crate::ui::keys::{self, Action, MIN_SAMPLES, SAMPLES_STEP, TAU_FACTOR};
use crate::ui::panels;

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
    /// τ last asked for, until the worker confirms it.
    pub tau_requested: Option<f64>,
    /// N last asked for, until the worker confirms it.
    pub samples_requested: Option<usize>,
    /// The worker's pace (the UI sets it: `--pace`, `<`, `>`).
    pub pace: Pace,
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
    events_seen: usize,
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
            focus: Focus::Tasks,
            task_scroll: 0,
            log_scroll: 0,
            size: (panels::MIN_WIDTH, panels::MIN_HEIGHT),
            figures_dir: PathBuf::from("."),
            events_seen: 0,
        }
    }

    /// Applies one message; the only place the dashboard's state changes.
    pub fn update(&mut self, message: Message) -> Effect {
        match message {
            Message::Key(key) => match keys::action_for(&key) {
                Some(action) => self.act(action),
                None => Effect::None,
            },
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
        }
    }

    /// Rows of the focused panel, rows it shows at a time, and its scroll offset.
    fn focused(&mut self) -> (usize, usize, &mut usize) {
        let view = panels::viewport(self);
        let (tasks, log) = self
            .snapshot
            .as_ref()
            .map_or((0, 0), |s| (s.tasks.len(), s.log.len()));
        match self.focus {
            Focus::Tasks => (tasks, view.task_rows, &mut self.task_scroll),
            Focus::Log => (log, view.log_rows, &mut self.log_scroll),
        }
    }

    /// Keeps both offsets within their panels (after a resize or new data).
    fn clamp_scroll(&mut self) {
        let view = panels::viewport(self);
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
        // Counted, not compared: a second export of a stopped run logs an equal event.
        if snapshot.events.len() != self.events_seen
            && let Some(event) = snapshot.events.last()
        {
            self.message = event.outcome.clone();
        }
        self.events_seen = snapshot.events.len();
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
        if self.tau_requested == Some(snapshot.config.tau) {
            self.tau_requested = None;
        }
        if self.samples_requested == Some(snapshot.config.samples_per_task) {
            self.samples_requested = None;
        }
        let new_lines = match &self.snapshot {
            Some(old) => snapshot.log.len().saturating_sub(old.log.len()),
            None => 0,
        };
        if self.log_scroll > 0 {
            // Keep the lines being read in place while newer ones arrive on top.
            self.log_scroll += new_lines;
        }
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

    /// τ as the next command will see it: the last request, else the snapshot's.
    fn tau(&self) -> Option<f64> {
        self.tau_requested
            .or_else(|| self.snapshot.as_ref().map(|s| s.config.tau))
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
            self.message = "replay is read-only: only t, p, ?, q, Tab and scrolling work".into();
            return Effect::None;
        }
        let command = match action {
            Action::TogglePause => {
                let state = self.snapshot.as_ref().map(|s| s.state);
                if matches!(state, Some(RunState::Done | RunState::Error)) {
                    self.message = "the run is over: r restarts, ] / [ change N".into();
                    return Effect::None;
                }
                self.pause_requested = !self.pause_requested;
                if self.pause_requested {
                    self.message = "pausing at the next sweep…".into();
                    Command::Pause
                } else {
                    self.message = "resuming…".into();
                    Command::Resume
                }
            }
            Action::Slower | Action::Faster => {
                let new = if action == Action::Slower {
                    self.pace.slower()
                } else {
                    self.pace.faster()
                };
                if new == self.pace {
                    self.message = format!("the pace stays at {new}");
                    return Effect::None;
                }
                self.pace = new;
                self.message = format!("pace → {new}");
                Command::SetPace(new)
            }
            Action::Step => {
                let state = self.snapshot.as_ref().map(|s| s.state);
                if state != Some(RunState::Paused) {
                    self.message = ". steps while paused: space pauses first".into();
                    return Effect::None;
                }
                self.message = "one step…".into();
                Command::Step
            }
            Action::TauUp | Action::TauDown => {
                let Some(tau) = self.tau() else {
                    return Effect::None;
                };
                let new = if action == Action::TauUp {
                    tau * TAU_FACTOR
                } else {
                    tau / TAU_FACTOR
                };
                if !TAU_RANGE.contains(&new) {
                    self.message = format!("τ must stay in 1e-6..=1e6 (now {})", tau_text(tau));
                    return Effect::None;
                }
                self.tau_requested = Some(new);
                self.message = format!("τ → {} at the next sweep", tau_text(new));
                Command::SetTau(new)
            }
            Action::SamplesUp | Action::SamplesDown => {
                let Some(n) = self.samples() else {
                    return Effect::None;
                };
                let new = if action == Action::SamplesUp {
                    (n + SAMPLES_STEP).min(*SAMPLES_RANGE.end())
                } else {
                    n.saturating_sub(SAMPLES_STEP).max(MIN_SAMPLES)
                };
                if new == n {
                    self.message = format!("N stays in {MIN_SAMPLES}..=100000 (now {n})");
                    return Effect::None;
                }
                self.samples_requested = Some(new);
                let note = self.end_pause();
                self.message = format!("N → {new}: restarting policy iteration{note}");
                Command::SetSamples(new)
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
            Action::Quit
            | Action::Help
            | Action::ToggleTrace
            | Action::ScrollUp
            | Action::ScrollDown
            | Action::PageUp
            | Action::PageDown
            | Action::ScrollHome
            | Action::ScrollEnd
            | Action::SwitchFocus
            | Action::Figures => return Effect::None,
        };
        Effect::Send(command)
    }
}

/// τ for the screen: at most three decimals without trailing zeros (`2`, `4.5`, `1.333`),
/// or three significant digits in exponent form below 5e-4, where three decimals would
/// read `0` (`3.33e-4`, `1.00e-6`).
pub fn tau_text(v: f64) -> String {
    if v != 0.0 && v.abs() < 5e-4 {
        return format!("{v:.2e}");
    }
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::dashboard::snapshot::tests::sample;
    use crossterm::event::{KeyCode, KeyModifiers};

    fn key(c: char) -> Message {
        Message::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE))
    }

    #[test]
    fn a_second_equal_event_still_replaces_the_footer() {
        let mut app = live();
        let mut snapshot = sample();
        snapshot.state = RunState::Done;
        let export = crate::experiment::dashboard::snapshot::Event {
            sweep: 9,
            command: Command::Export,
            outcome: "exported to x.json".into(),
        };
        snapshot.events.push(export.clone());
        app.update(Message::Snapshot(Box::new(snapshot.clone())));
        assert_eq!(app.message, "exported to x.json");
        app.update(key('e'));
        assert!(app.message.starts_with("exporting"), "{}", app.message);
        snapshot.events.push(export);
        app.update(Message::Snapshot(Box::new(snapshot)));
        assert_eq!(app.message, "exported to x.json");
    }

    #[test]
    fn a_failed_run_in_replay_offers_no_restart() {
        let mut snapshot = sample();
        snapshot.state = RunState::Error;
        snapshot.error = Some("numerical error: x".into());
        let mut replay = App::new(Mode::Replay("f.json".into()));
        replay.update(Message::Snapshot(Box::new(snapshot.clone())));
        assert_eq!(replay.message, "error: numerical error: x (q quits)");
        let mut live = App::new(Mode::Live);
        live.update(Message::Snapshot(Box::new(snapshot)));
        assert!(live.message.contains("r restarts"), "{}", live.message);
    }

    fn live() -> App {
        let mut app = App::new(Mode::Live);
        app.update(Message::Snapshot(Box::new(sample())));
        app
    }

    #[test]
    fn space_toggles_pause_and_resume() {
        let mut app = live();
        assert_eq!(app.update(key(' ')), Effect::Send(Command::Pause));
        assert!(app.pause_requested);
        assert_eq!(app.update(key(' ')), Effect::Send(Command::Resume));
        assert!(!app.pause_requested);
    }

    #[test]
    fn tau_is_written_short_and_small_tau_stays_readable() {
        assert_eq!(tau_text(2.0), "2");
        assert_eq!(tau_text(4.5), "4.5");
        assert_eq!(tau_text(2.0 / 1.5), "1.333");
        assert_eq!(tau_text(100.0), "100");
        assert_eq!(tau_text(5e-4), "0.001");
        assert_eq!(tau_text(1e-3 / 3.0), "3.33e-4");
        assert_eq!(tau_text(1e-6), "1.00e-6");
        let mut app = live();
        let mut small = sample();
        small.config.tau = 1.2e-6;
        app.update(Message::Snapshot(Box::new(small)));
        assert_eq!(app.update(key('-')), Effect::None);
        assert_eq!(app.message, "τ must stay in 1e-6..=1e6 (now 1.20e-6)");
        assert_eq!(
            app.update(key('+')),
            Effect::Send(Command::SetTau(1.2e-6 * TAU_FACTOR))
        );
        assert_eq!(app.message, "τ → 1.80e-6 at the next sweep");
    }

    #[test]
    fn tau_keys_compound_before_the_worker_confirms() {
        let mut app = live();
        assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(3.0)));
        assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(4.5)));
        assert_eq!(app.update(key('-')), Effect::Send(Command::SetTau(3.0)));
        assert!(app.message.contains("τ → 3 at"), "{}", app.message);
        let mut confirmed = sample();
        confirmed.config.tau = 3.0;
        app.update(Message::Snapshot(Box::new(confirmed)));
        assert_eq!(app.tau_requested, None);
    }

    #[test]
    fn samples_keys_step_by_50_with_a_minimum_of_10() {
        let mut app = live();
        assert_eq!(app.update(key(']')), Effect::Send(Command::SetSamples(350)));
        let mut small = sample();
        small.config.samples_per_task = 40;
        app.update(Message::Snapshot(Box::new(small)));
        app.samples_requested = None;
        assert_eq!(app.update(key('[')), Effect::Send(Command::SetSamples(10)));
        assert_eq!(app.update(key('[')), Effect::None);
        assert!(app.message.contains("now 10"));
    }

    #[test]
    fn quit_export_restart_and_views() {
        let mut app = live();
        assert_eq!(app.update(key('e')), Effect::Send(Command::Export));
        assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
        app.update(key('t'));
        assert_eq!(app.trace_view, TraceView::Recent);
        app.update(key('?'));
        assert!(app.show_help);
        assert_eq!(app.update(key('q')), Effect::Send(Command::Quit));
        assert!(app.quit);
    }

    #[test]
    fn new_events_and_errors_reach_the_footer() {
        let mut app = App::new(Mode::Live);
        app.update(Message::Snapshot(Box::new(sample())));
        assert_eq!(app.message, "τ 2 → 3");
        let mut failed = sample();
        failed.state = RunState::Error;
        failed.error = Some("numerical error: Λ is not SPD".into());
        app.pause_requested = true;
        app.update(Message::Snapshot(Box::new(failed)));
        assert!(app.message.starts_with("error: numerical error"));
        assert!(!app.pause_requested);
        assert_eq!(app.update(key(' ')), Effect::None);
    }

    #[test]
    fn pace_keys_walk_the_ladder_and_step_needs_a_pause() {
        let mut app = live();
        assert_eq!(
            app.update(key('<')),
            Effect::Send(Command::SetPace(Pace::PerSecond(100)))
        );
        assert_eq!(
            app.update(key('<')),
            Effect::Send(Command::SetPace(Pace::PerSecond(20)))
        );
        assert_eq!(app.update(key('<')), Effect::None);
        assert!(
            app.message.contains("stays at 20 sweeps/s"),
            "{}",
            app.message
        );
        app.pace = Pace::PerSecond(2000);
        assert_eq!(
            app.update(key('>')),
            Effect::Send(Command::SetPace(Pace::Full))
        );
        assert_eq!(app.update(key('.')), Effect::None, "not paused");
        let mut paused = sample();
        paused.state = RunState::Paused;
        app.update(Message::Snapshot(Box::new(paused)));
        assert_eq!(app.update(key('.')), Effect::Send(Command::Step));
    }

    #[test]
    fn restarts_while_paused_say_that_the_pause_ends() {
        let mut app = live();
        assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
        assert_eq!(app.message, "restarting with the next seed…");
        let mut paused = sample();
        paused.state = RunState::Paused;
        app.update(Message::Snapshot(Box::new(paused)));
        assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
        assert_eq!(
            app.message,
            "restarting with the next seed, the pause ends…"
        );
        assert!(matches!(
            app.update(key(']')),
            Effect::Send(Command::SetSamples(_))
        ));
        assert!(
            app.message
                .ends_with("restarting policy iteration, the pause ends"),
            "{}",
            app.message
        );
        assert_eq!(app.update(key('m')), Effect::Send(Command::ToggleModel));
        assert_eq!(
            app.message,
            "restarting with the other model, the pause ends…"
        );
        let mut app = live();
        app.update(key(' '));
        assert!(app.pause_requested);
        app.update(key('r'));
        assert!(!app.pause_requested);
        assert_eq!(
            app.message,
            "restarting with the next seed, the pause ends…"
        );
    }

    fn press(code: KeyCode) -> Message {
        Message::Key(KeyEvent::new(code, KeyModifiers::NONE))
    }

    #[test]
    fn scroll_keys_move_the_focused_panel_within_its_rows() {
        let mut snapshot = sample();
        let task = snapshot.tasks[0].clone();
        snapshot.tasks = vec![task; 100];
        let mut app = live();
        app.update(Message::Resize(80, 24));
        app.update(Message::Snapshot(Box::new(snapshot)));
        let page = panels::viewport(&app).task_rows;
        assert!(page >= 5, "{page}");
        app.update(press(KeyCode::Down));
        assert_eq!(app.task_scroll, 1);
        app.update(press(KeyCode::PageDown));
        assert_eq!(app.task_scroll, 1 + page);
        app.update(press(KeyCode::End));
        assert_eq!(
            app.task_scroll,
            100 - page,
            "the last page ends at the last task"
        );
        app.update(press(KeyCode::Down));
        assert_eq!(app.task_scroll, 100 - page);
        app.update(press(KeyCode::PageUp));
        assert_eq!(app.task_scroll, 100 - 2 * page);
        app.update(press(KeyCode::Home));
        assert_eq!(app.task_scroll, 0);
        app.update(press(KeyCode::Up));
        assert_eq!(app.task_scroll, 0);
        app.update(press(KeyCode::Tab));
        assert_eq!(app.focus, Focus::Log);
        app.update(press(KeyCode::Down));
        assert_eq!(app.task_scroll, 0, "the log scrolls now");
        // A bigger terminal shows more rows: the offset shrinks to fit.
        app.task_scroll = 100 - page;
        app.update(Message::Resize(160, 48));
        let bigger = panels::viewport(&app).task_rows;
        assert!(bigger > page);
        assert_eq!(app.task_scroll, 100 - bigger);
    }

    #[test]
    fn p_writes_pictures_once_there_is_a_snapshot() {
        let mut empty = App::new(Mode::Live);
        assert_eq!(empty.update(key('p')), Effect::None);
        assert_eq!(empty.message, "no charts yet");
        assert_eq!(live().update(key('p')), Effect::WriteFigures);
        let mut replay = App::new(Mode::Replay("x.json".into()));
        replay.update(Message::Snapshot(Box::new(sample())));
        assert_eq!(replay.update(key('p')), Effect::WriteFigures);
    }

    #[test]
    fn replay_ignores_commands() {
        let mut app = App::new(Mode::Replay("x.json".into()));
        app.update(Message::Snapshot(Box::new(sample())));
        assert_eq!(app.update(key(' ')), Effect::None);
        assert!(app.message.contains("read-only"));
        assert_eq!(app.update(key('q')), Effect::None);
        assert!(app.quit);
    }
}
