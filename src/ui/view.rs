//! What the user has chosen to see: which panels are shown besides the charts (`c`, `h`,
//! `l`; by the terminal's size until one is pressed) and which balanced-steps chart (`b`).
//! Part of the [`crate::ui::app::App`] state, changed only from its `update`.

use crate::ui::keys::Action;
use crate::ui::layout::{Shown, Side, is_wide};

/// The balanced-steps chart shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepsView {
    /// Each method's balanced steps per policy iteration of the current run.
    PerIteration,
    /// The final balanced steps of the finished runs vs N, a point per run.
    ByN,
}

/// The panels shown and the balanced-steps chart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct View {
    /// The panels the user chose; `None` until a toggle key is pressed.
    chosen: Option<Shown>,
    /// The balanced-steps chart.
    pub steps: StepsView,
}

impl Default for View {
    fn default() -> Self {
        View {
            chosen: None,
            steps: StepsView::PerIteration,
        }
    }
}

impl View {
    /// The panels shown on a terminal of `size`.
    pub fn shown(&self, size: (u16, u16)) -> Shown {
        self.chosen.unwrap_or(Shown::default_for(size))
    }

    /// Applies `c`, `h`, `l` or `b` on a terminal of `size`; returns the footer's note.
    /// On a terminal that is not wide a shown panel takes the charts' place, so showing
    /// one hides the other.
    pub fn toggle(&mut self, action: Action, size: (u16, u16)) -> String {
        let mut shown = self.shown(size);
        let wide = is_wide(size);
        let side = |panel: Side, shown: &mut Shown| {
            shown.side = if shown.side == Some(panel) {
                None
            } else {
                Some(panel)
            };
            if !wide && shown.side.is_some() {
                shown.log = false;
            }
        };
        match action {
            Action::ToggleClusters => side(Side::Clusters, &mut shown),
            Action::ToggleRuns => side(Side::Runs, &mut shown),
            Action::ToggleLog => {
                shown.log = !shown.log;
                if !wide && shown.log {
                    shown.side = None;
                }
            }
            Action::ToggleStepsView => {
                self.steps = match self.steps {
                    StepsView::PerIteration => StepsView::ByN,
                    StepsView::ByN => StepsView::PerIteration,
                };
                return match self.steps {
                    StepsView::PerIteration => "balanced steps per policy iteration".into(),
                    StepsView::ByN => "final balanced steps vs N, a point per run".into(),
                };
            }
            _ => return String::new(),
        }
        self.chosen = Some(shown);
        let hidden = !wide && (shown.side.is_some() || shown.log);
        let mut note = match (shown.side, shown.log) {
            (Some(Side::Clusters), _) => "clusters shown".to_string(),
            (Some(Side::Runs), _) => "runs shown".to_string(),
            (None, true) => "event log shown".to_string(),
            (None, false) => "charts only".to_string(),
        };
        if hidden {
            note.push_str(" in place of the charts (press the key again for them)");
        }
        note
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_follow_the_size_until_a_key_is_pressed() {
        let mut view = View::default();
        assert_eq!(view.shown((80, 24)).side, None);
        assert_eq!(view.shown((160, 48)).side, Some(Side::Clusters));
        let note = view.toggle(Action::ToggleRuns, (80, 24));
        assert!(
            note.starts_with("runs shown in place of the charts"),
            "{note}"
        );
        assert_eq!(view.shown((160, 48)).side, Some(Side::Runs), "chosen now");
        view.toggle(Action::ToggleLog, (80, 24));
        assert_eq!(
            view.shown((80, 24)),
            Shown {
                side: None,
                log: true
            },
            "one at a time on a small terminal"
        );
        view.toggle(Action::ToggleClusters, (160, 48));
        assert_eq!(
            view.shown((160, 48)),
            Shown {
                side: Some(Side::Clusters),
                log: true
            },
            "side by side on a wide one"
        );
        assert_eq!(
            view.toggle(Action::ToggleClusters, (160, 48)),
            "event log shown"
        );
        view.toggle(Action::ToggleStepsView, (80, 24));
        assert_eq!(view.steps, StepsView::ByN);
    }
}
