//! The dashboard's state and its one `update`: key presses and worker snapshots come in as
//! [`Message`]s, commands for the worker go out as [`Effect`]s; panels render from `&App`.

use crossterm::event::KeyEvent;

use crate::experiment::dashboard::config::{SAMPLES_RANGE, TAU_RANGE};
use crate::experiment::dashboard::protocol::Command;
use crate::experiment::dashboard::snapshot::{RunState, Snapshot};
use crate::ui::keys::{self, Action, MIN_SAMPLES, SAMPLES_STEP, TAU_FACTOR};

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
    /// The terminal was resized (only a redraw).
    Resize,
}

/// What the event loop must do after an update.
#[derive(Debug, Clone, PartialEq)]
pub enum Effect {
    /// Nothing.
    None,
    /// Send this command to the worker.
    Send(Command),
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
            Message::Resize => Effect::None,
        }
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
        self.snapshot = Some(snapshot);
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
            _ => {}
        }
        if matches!(self.mode, Mode::Replay(_)) {
            self.message = "replay is read-only: only t, ?, q work".into();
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
                    self.message = format!("τ must stay in 1e-6..=1e6 (now {tau:.3})");
                    return Effect::None;
                }
                self.tau_requested = Some(new);
                self.message = format!("τ → {new:.3} at the next sweep");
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
                self.pause_requested = false;
                self.message = format!("N → {new}: restarting policy iteration");
                Command::SetSamples(new)
            }
            Action::Export => {
                self.message = "exporting at the next sweep…".into();
                Command::Export
            }
            Action::Restart => {
                self.pause_requested = false;
                self.message = "restarting with the next seed…".into();
                Command::Restart
            }
            Action::ToggleModel => {
                self.pause_requested = false;
                self.message = "restarting with the other model…".into();
                Command::ToggleModel
            }
            Action::Quit | Action::Help | Action::ToggleTrace => return Effect::None,
        };
        Effect::Send(command)
    }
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
    fn tau_keys_compound_before_the_worker_confirms() {
        let mut app = live();
        assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(3.0)));
        assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(4.5)));
        assert_eq!(app.update(key('-')), Effect::Send(Command::SetTau(3.0)));
        assert!(app.message.contains("τ → 3.000"));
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
    fn replay_ignores_commands() {
        let mut app = App::new(Mode::Replay("x.json".into()));
        app.update(Message::Snapshot(Box::new(sample())));
        assert_eq!(app.update(key(' ')), Effect::None);
        assert!(app.message.contains("read-only"));
        assert_eq!(app.update(key('q')), Effect::None);
        assert!(app.quit);
    }
}
