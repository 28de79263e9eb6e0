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

/// Every key of the dashboard.
pub const BINDINGS: &[Binding] = &[
    Binding {
        keys: &[Key::Plain(KeyCode::Char('?'))],
        label: "?",
        hint: "help",
        help: "show / hide this help",
        action: Action::Help,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char(' '))],
        label: "space",
        hint: "pause",
        help: "pause / resume the computation (at the next Gibbs sweep)",
        action: Action::TogglePause,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('<'))],
        label: "<",
        hint: "slower",
        help: "slower: full speed → 2000 → 500 → 100 → 20 Gibbs sweeps per second",
        action: Action::Slower,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('>'))],
        label: ">",
        hint: "faster",
        help: "faster, up to full speed (the numbers are the same at every pace)",
        action: Action::Faster,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('.'))],
        label: ".",
        hint: "step",
        help: "while paused: one Gibbs sweep (or one step of policy iteration outside Gibbs)",
        action: Action::Step,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Up)],
        label: "↑",
        hint: "scroll",
        help: "scroll the task table (or the event log, see Tab) up one row",
        action: Action::ScrollUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Down)],
        label: "↓",
        hint: "",
        help: "scroll down one row",
        action: Action::ScrollDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::PageUp)],
        label: "PgUp",
        hint: "",
        help: "scroll up one page",
        action: Action::PageUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::PageDown)],
        label: "PgDn",
        hint: "",
        help: "scroll down one page",
        action: Action::PageDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Home)],
        label: "Home",
        hint: "",
        help: "scroll to the first row",
        action: Action::ScrollHome,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::End)],
        label: "End",
        hint: "",
        help: "scroll to the last row",
        action: Action::ScrollEnd,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Tab)],
        label: "Tab",
        hint: "tasks/log",
        help: "switch scrolling between the task table and the event log",
        action: Action::SwitchFocus,
    },
    Binding {
        keys: &[
            Key::Plain(KeyCode::Char('+')),
            Key::Plain(KeyCode::Char('=')),
        ],
        label: "+",
        hint: "τ×1.5",
        help: "multiply the DP concentration τ by 1.5",
        action: Action::TauUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('-'))],
        label: "-",
        hint: "τ÷1.5",
        help: "divide the DP concentration τ by 1.5",
        action: Action::TauDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char(']'))],
        label: "]",
        hint: "N+50",
        help: "raise N by 50 and restart policy iteration on the same tasks",
        action: Action::SamplesUp,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('['))],
        label: "[",
        hint: "N-50",
        help: "lower N by 50 (minimum 10) and restart policy iteration",
        action: Action::SamplesDown,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('e'))],
        label: "e",
        hint: "export",
        help: "export bmtl-snapshot-<seed>-<k>.json to the output directory",
        action: Action::Export,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('p'))],
        label: "p",
        hint: "pictures",
        help: "write the charts as bmtl-figures-<seed>-<k>.svg and .png to the output directory",
        action: Action::Figures,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('r'))],
        label: "r",
        hint: "restart",
        help: "restart with the next seed (keeps the history)",
        action: Action::Restart,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('m'))],
        label: "m",
        hint: "model",
        help: "restart on the same tasks with the other model: paper ↔ extended (keeps the history)",
        action: Action::ToggleModel,
    },
    Binding {
        keys: &[Key::Plain(KeyCode::Char('t'))],
        label: "t",
        hint: "trace view",
        help: "Gibbs trace: switch between the full run and the recent sweeps",
        action: Action::ToggleTrace,
    },
    Binding {
        keys: &[
            Key::Plain(KeyCode::Char('q')),
            Key::Plain(KeyCode::Esc),
            Key::Ctrl('c'),
        ],
        label: "q Esc ^C",
        hint: "quit",
        help: "quit",
        action: Action::Quit,
    },
    Binding {
        keys: &[Key::Ctrl('z')],
        label: "^Z",
        hint: "",
        help: "suspend to the shell (fg comes back); the worker stops too",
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

/// The footer's hint bar, e.g. `? help  space pause  < slower  …`.
pub fn hint_bar() -> String {
    BINDINGS
        .iter()
        .filter(|b| !b.hint.is_empty())
        .map(|b| {
            format!(
                "{} {}",
                b.label.split(' ').next().unwrap_or(b.label),
                b.hint
            )
        })
        .collect::<Vec<_>>()
        .join("  ")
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
        assert!(
            hint_bar().starts_with("? help  space pause  < slower  > faster  . step  ↑ scroll"),
            "{}",
            hint_bar()
        );
        assert!(!hint_bar().contains("PgDn"), "one hint for the scroll keys");
    }
}
