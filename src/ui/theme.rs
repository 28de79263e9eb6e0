//! Colours of the dashboard, taken from [`crate::palette`] like the pictures' (methods one
//! palette, classes another), as the nearest xterm 256-colour indices; plus the few
//! colours of the frame (state labels, focus, messages). With `NO_COLOR` set (and not
//! empty, <https://no-color.org>) every style is plain: no panel relies on colour alone,
//! the legends name what the lines are and the heat map turns into shade characters.

use ratatui::style::{Color, Style};

use crate::dashboard::snapshot::RunState;
use crate::palette;

/// Colours of the frame that are neither methods nor classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accent {
    /// The border of the panel the scroll keys move; commands in the log.
    Focus,
    /// The footer's message.
    Message,
    /// Errors.
    Alarm,
    /// Hints, sweep numbers, EM markers: text that steps back.
    Quiet,
    /// Markers of a new policy iteration in the trace.
    Marker,
    /// Scores and the end of a run in the log.
    Result,
}

/// Coloured or plain styles for every panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Theme {
    /// Whether colours are drawn at all.
    pub colour: bool,
}

impl Default for Theme {
    fn default() -> Self {
        Theme { colour: true }
    }
}

/// The xterm colour nearest a palette colour.
fn indexed(rgb: palette::Rgb) -> Color {
    Color::Indexed(rgb.xterm256())
}

impl Theme {
    /// Plain when the environment has a non-empty `NO_COLOR`, else coloured.
    pub fn from_env() -> Self {
        Self::for_no_color(std::env::var_os("NO_COLOR").as_deref())
    }

    /// The theme for the value of `NO_COLOR` (`None`: unset).
    pub fn for_no_color(value: Option<&std::ffi::OsStr>) -> Self {
        Theme {
            colour: value.is_none_or(|v| v.is_empty()),
        }
    }

    /// A style with foreground `colour`, or the plain style.
    pub fn fg(self, colour: Color) -> Style {
        if self.colour {
            Style::new().fg(colour)
        } else {
            Style::new()
        }
    }

    /// The colour of method `index` (STL, SCMTL, MCMTL, lspi: [`crate::rl::Estimator`]'s
    /// order), as in the pictures.
    pub fn method(self, index: usize) -> Style {
        self.fg(indexed(palette::method(index)))
    }

    /// The colour of class label `label` (0-based matched label: 0 is c1), as in the
    /// pictures.
    pub fn class(self, label: usize) -> Style {
        self.fg(indexed(palette::class(label)))
    }

    /// The colour of a run state label.
    pub fn state(self, state: RunState) -> Style {
        self.fg(match state {
            RunState::Running => Color::Green,
            RunState::Paused => Color::Yellow,
            RunState::Done => Color::Cyan,
            RunState::Error => Color::Red,
        })
    }

    /// The colour of a frame accent.
    pub fn accent(self, accent: Accent) -> Style {
        self.fg(match accent {
            Accent::Focus | Accent::Message => Color::Yellow,
            Accent::Alarm => Color::Red,
            Accent::Quiet => Color::DarkGray,
            Accent::Marker => Color::White,
            Accent::Result => Color::Cyan,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;

    #[test]
    fn colours_come_from_the_one_palette() {
        let theme = Theme::default();
        for i in 0..palette::METHODS.len() {
            let expected = Color::Indexed(palette::METHODS[i].xterm256());
            assert_eq!(theme.method(i).fg, Some(expected));
        }
        for label in 0..palette::CLASSES.len() {
            let expected = Color::Indexed(palette::CLASSES[label].xterm256());
            assert_eq!(theme.class(label).fg, Some(expected));
        }
        // No method shares a colour with a class (the palette's own test keeps them apart).
        let methods: Vec<_> = (0..4).map(|i| theme.method(i).fg).collect();
        assert!((0..8).all(|c| !methods.contains(&theme.class(c).fg)));
    }

    #[test]
    fn no_color_makes_every_style_plain() {
        assert!(Theme::for_no_color(None).colour);
        assert!(Theme::for_no_color(Some(OsStr::new(""))).colour);
        let plain = Theme::for_no_color(Some(OsStr::new("1")));
        assert!(!plain.colour);
        assert_eq!(plain.method(1), Style::new());
        assert_eq!(plain.class(0), Style::new());
        assert_eq!(plain.state(RunState::Error), Style::new());
        assert_eq!(plain.accent(Accent::Focus), Style::new());
    }
}
