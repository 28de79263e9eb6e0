//! Colours of the dashboard: one per class, and the state colours of the header.

use ratatui::style::Color;

use crate::dashboard::snapshot::RunState;

/// Class colours, cycled when there are more classes.
const CLASS_COLOURS: [Color; 6] = [
    Color::Cyan,
    Color::Magenta,
    Color::Yellow,
    Color::Green,
    Color::LightBlue,
    Color::LightRed,
];

/// The colour of class `class` (0-based).
pub fn class_colour(class: usize) -> Color {
    CLASS_COLOURS[class % CLASS_COLOURS.len()]
}

/// The colour of a run state label.
pub fn state_colour(state: RunState) -> Color {
    match state {
        RunState::Running => Color::Green,
        RunState::Paused => Color::Yellow,
        RunState::Done => Color::Cyan,
        RunState::Error => Color::Red,
    }
}

/// Colours of the three methods in the charts: STL, SCMTL, MCMTL.
pub const METHOD_COLOURS: [Color; 3] = [Color::Gray, Color::Blue, Color::Magenta];
