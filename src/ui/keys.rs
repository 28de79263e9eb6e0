//! The key table: one list that maps keys to [`Action`]s and also builds the footer's hint
//! bar and the `?` help overlay, so the three can never disagree.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

/// What a key asks the dashboard to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Pause or resume the worker.
    TogglePause,
    /// Step to the next slower pace.
    Slower,
    /// Step to the next faster pace.
    Faster,
    /// While paused: one Gibbs sweep (or one step of policy iteration outside Gibbs).
    Step,
    /// Scroll the focused panel one row up.
    ScrollUp,
    /// Scroll the focused panel one row down.
    ScrollDown,
    /// Scroll the focused panel one page up.
    PageUp,
    /// Scroll the focused panel one page down.
    PageDown,
    /// Scroll the focused panel to its first row.
    ScrollHome,
    /// Scroll the focused panel to its last row.
    ScrollEnd,
    /// Move the scroll focus between the task table and the event log.
    SwitchFocus,
    /// Multiply τ by [`TAU_FACTOR`].
    TauUp,
    /// Divide τ by [`TAU_FACTOR`].
    TauDown,
    /// Raise N by [`SAMPLES_STEP`].
    SamplesUp,
    /// Lower N by [`SAMPLES_STEP`] (not below [`MIN_SAMPLES`]).
    SamplesDown,
    /// Export a snapshot.
    Export,
    /// Write the charts as one SVG and one PNG.
    Figures,
    /// Restart with the next seed.
    Restart,
    /// Restart on the same tasks and samples with the other model.
    ToggleModel,
    /// Switch the Gibbs trace between the full and the recent view.
    ToggleTrace,
    /// Show or hide the clusters: contingency table, task table, heat map.
    ToggleClusters,
    /// Show or hide the runs table.
    ToggleRuns,
    /// Show or hide the event log.
    ToggleLog,
    /// Balanced steps: per policy iteration, or the final ones vs N.
    ToggleStepsView,
    /// Draw a new task (of the scenario's class given, 0-based; else of a random one) and
    /// learn it alone and under the transferred prior.
    NewTask(Option<usize>),
    /// Show or hide the help overlay.
    Help,
    /// Suspend the dashboard (Ctrl-Z): back to the shell until `fg`.
    Suspend,
    /// Leave the dashboard.
    Quit,
}

/// Factor of one `+` / `-` press on τ.
pub const TAU_FACTOR: f64 = 1.5;
/// Step of one `]` / `[` press on N.
pub const SAMPLES_STEP: usize = 50;
/// Lowest N reachable with `[`.
pub const MIN_SAMPLES: usize = 10;

/// A key: a plain key code or Ctrl + a character.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    /// The key without Ctrl.
    Plain(KeyCode),
    /// Ctrl + the character.
    Ctrl(char),
}

/// One row of the key table.
#[derive(Debug, Clone, Copy)]
pub struct Binding {
    /// The keys that trigger the action.
    pub keys: &'static [Key],
    /// How the keys are written in the help.
    pub label: &'static str,
    /// Short text for the footer's hint bar; empty to leave the key out of the bar.
    pub hint: &'static str,
    /// Sentence for the help overlay.
    pub help: &'static str,
    /// The action.
    pub action: Action,
}

/// Every key of the dashboard, in the order of the help overlay. A row with an empty
/// `help` joins the row above it in the overlay (`<` and `>`, the scroll keys).
pub const BINDINGS: &[Binding] = &[
    Binding {
        keys: &[Key::Plain(KeyCode::Char('?'))],
        label: "?",
        hint: "help",
        help: "show / hide this help",
        action: Action::Help,
    },
    Binding {
        keys: &[
            Key::Plain(KeyCode::Char('q')),
            Key::Plain(KeyCode::Esc),
            Key::Ctrl('c'),
        ],
        label: "q Esc ^C",
        hint: "quit",
        help: "quit, printing a summary of the runs",
        action: Action::Quit,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('c'))],
        label: "c",
        hint: "clusters",
        help: "show / hide the clusters: contingency, tasks, P_ij",
        action: Action::ToggleClusters,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('h'))],
        label: "h",
        hint: "runs",
        help: "show / hide the runs of the session side by side",
        action: Action::ToggleRuns,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('l'))],
        label: "l",
        hint: "log",
        help: "show / hide the event log",
        action: Action::ToggleLog,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('b'))],
        label: "b",
        hint: "vs N",
        help: "balanced steps: per policy iteration / final vs N",
        action: Action::ToggleStepsView,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('n'))],
        label: "n",
        hint: "new task",
        help: "a new task, of a random class / class 1 / class 2",
        action: Action::NewTask(None),
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('1'))],
        label: "1",
        hint: "",
        help: "",
        action: Action::NewTask(Some(0)),
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('2'))],
        label: "2",
        hint: "",
        help: "",
        action: Action::NewTask(Some(1)),
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char(' '))],
        label: "space",
        hint: "pause",
        help: "pause / resume (at the next Gibbs sweep)",
        action: Action::TogglePause,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('.'))],
        label: ".",
        hint: "step",
        help: "while paused: one sweep (or policy-iteration step)",
        action: Action::Step,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('<'))],
        label: "<",
        hint: "slower",
        help: "slower / faster: full, 2000, 500, 100, 20 sweeps/s",
        action: Action::Slower,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('>'))],
        label: ">",
        hint: "faster",
        help: "",
        action: Action::Faster,
    },
    Binding {
        keys: &[
            Key::Plain(KeyCode::Char('+')),
            Key::Plain(KeyCode::Char('=')),
        ],
        label: "+",
        hint: "τ×1.5",
        help: "multiply / divide the DP concentration τ by 1.5",
        action: Action::TauUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('-'))],
        label: "-",
        hint: "τ÷1.5",
        help: "",
        action: Action::TauDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char(']'))],
        label: "]",
        hint: "N+50",
        help: "N ± 50 (minimum 10): a new run on the same tasks",
        action: Action::SamplesUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('['))],
        label: "[",
        hint: "N-50",
        help: "",
        action: Action::SamplesDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('m'))],
        label: "m",
        hint: "model",
        help: "a new run with the other model: paper ↔ extended",
        action: Action::ToggleModel,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('r'))],
        label: "r",
        hint: "restart",
        help: "a new run with the next seed",
        action: Action::Restart,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('e'))],
        label: "e",
        hint: "export",
        help: "export the snapshot: bmtl-snapshot-run…-k….json",
        action: Action::Export,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('p'))],
        label: "p",
        hint: "pictures",
        help: "write the charts: bmtl-figures-run…-k….svg, .png",
        action: Action::Figures,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('t'))],
        label: "t",
        hint: "trace view",
        help: "Gibbs trace: the whole run / the recent sweeps",
        action: Action::ToggleTrace,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Tab)],
        label: "Tab",
        hint: "tasks/log",
        help: "scroll keys move the task table / the event log",
        action: Action::SwitchFocus,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Up)],
        label: "↑",
        hint: "scroll",
        help: "scroll by a row, a page, to the ends",
        action: Action::ScrollUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Down)],
        label: "↓",
        hint: "",
        help: "",
        action: Action::ScrollDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::PageUp)],
        label: "PgUp",
        hint: "",
        help: "",
        action: Action::PageUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::PageDown)],
        label: "PgDn",
        hint: "",
        help: "",
        action: Action::PageDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Home)],
        label: "Home",
        hint: "",
        help: "",
        action: Action::ScrollHome,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::End)],
        label: "End",
        hint: "",
        help: "",
        action: Action::ScrollEnd,
    },
    Binding {
        keys: &[Key::Ctrl('z')],
        label: "^Z",
        hint: "",
        help: "suspend to the shell (fg comes back)",
        action: Action::Suspend,
    },
];

/// The action of a key press, if any.
pub fn action_for(event: &KeyEvent) -> Option<Action> {
    let key = match event.code {
        KeyCode::Char(c) if event.modifiers.contains(KeyModifiers::CONTROL) => Key::Ctrl(c),
        code => Key::Plain(code),
    };
    BINDINGS
        .iter()
        .find(|b| b.keys.contains(&key))
        .map(|b| b.action)
}

/// The footer's key bar for a terminal `width` wide: `? help  q quit` first, then the
/// hint of every key that does something now (`works`), as many as fit.
pub fn hint_bar(works: impl Fn(Action) -> bool, width: usize) -> String {
    let mut bar = String::new();
    for b in BINDINGS
        .iter()
        .filter(|b| !b.hint.is_empty() && works(b.action))
    {
        let entry = format!(
            "{} {}",
            b.label.split(' ').next().unwrap_or(b.label),
            b.hint
        );
        let gap = if bar.is_empty() { 0 } else { 2 };
        if bar.chars().count() + gap + entry.chars().count() > width {
            break;
        }
        if gap > 0 {
            bar.push_str("  ");
        }
        bar.push_str(&entry);
    }
    bar
}

/// The rows of the help overlay: (keys, explanation), a binding without `help` joined to
/// the row above it.
pub fn help_rows() -> Vec<(String, &'static str)> {
    let mut rows: Vec<(String, &'static str)> = Vec::new();
    for b in BINDINGS {
        match rows.last_mut() {
            Some((keys, _)) if b.help.is_empty() => {
                keys.push(' ');
                keys.push_str(b.label);
            }
            _ => rows.push((b.label.to_string(), b.help)),
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_to_actions() {
        let press = |code| KeyEvent::new(code, KeyModifiers::NONE);
        assert_eq!(
            action_for(&press(KeyCode::Char(' '))),
            Some(Action::TogglePause)
        );
        assert_eq!(action_for(&press(KeyCode::Char('+'))), Some(Action::TauUp));
        assert_eq!(action_for(&press(KeyCode::Esc)), Some(Action::Quit));
        assert_eq!(
            action_for(&press(KeyCode::Char('p'))),
            Some(Action::Figures)
        );
        assert_eq!(action_for(&press(KeyCode::Char('x'))), None);
        let ctrl_c = KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL);
        assert_eq!(action_for(&ctrl_c), Some(Action::Quit));
        let ctrl_z = KeyEvent::new(KeyCode::Char('z'), KeyModifiers::CONTROL);
        assert_eq!(action_for(&ctrl_z), Some(Action::Suspend));
        assert_eq!(
            action_for(&press(KeyCode::PageDown)),
            Some(Action::PageDown)
        );
        assert_eq!(action_for(&press(KeyCode::Char('<'))), Some(Action::Slower));
        assert_eq!(
            action_for(&press(KeyCode::Char('b'))),
            Some(Action::ToggleStepsView)
        );
        assert_eq!(
            action_for(&press(KeyCode::Char('n'))),
            Some(Action::NewTask(None))
        );
        assert_eq!(
            action_for(&press(KeyCode::Char('2'))),
            Some(Action::NewTask(Some(1)))
        );
        let all = hint_bar(|_| true, 1000);
        assert!(
            all.starts_with(
                "? help  q quit  c clusters  h runs  l log  b vs N  n new task  space pause"
            ),
            "{all}"
        );
        assert!(!all.contains("PgDn"), "one hint for the scroll keys");
        assert_eq!(hint_bar(|_| true, 14), "? help  q quit");
        let idle = hint_bar(|a| a != Action::ToggleRuns, 30);
        assert_eq!(idle, "? help  q quit  c clusters");
        let rows = help_rows();
        assert!(rows.contains(&(
            "n 1 2".into(),
            "a new task, of a random class / class 1 / class 2"
        )));
        assert!(rows.contains(&(
            "↑ ↓ PgUp PgDn Home End".into(),
            "scroll by a row, a page, to the ends"
        )));
        assert!(rows.iter().all(|(_, help)| !help.is_empty()));
        // Every row fits beside the widest keys in an 80-column overlay.
        let widest = rows.iter().map(|r| r.0.chars().count()).max().unwrap();
        assert!(
            rows.iter().all(|r| widest + 1 + r.1.chars().count() <= 76),
            "{rows:?}"
        );
    }
}
