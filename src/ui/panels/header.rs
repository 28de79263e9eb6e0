//! Header (two lines, no border): the program, scenario, model, seed, run, state,
//! computing time and pace; then progress in the scenario's own words (policy iteration
//! for the pendulum and a transitions file, one fit for regression), τ, N, M, and the
//! classes found (K, ARI). A transitions run names its file, feature map and γ first.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::dashboard::config::{Scenario, tau_text};
use crate::dashboard::snapshot::{RunState, Snapshot, computing_time};
use crate::model::ClassMeans;
use crate::ui::app::{App, Mode};

/// Renders the header into `area` (2 rows).
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    // Below 100 columns the words that repeat what the numbers say go, so both lines fit.
    let narrow = area.width < 100;
    let title = match &app.mode {
        Mode::Live if narrow => String::new(),
        Mode::Live => "bmtl-tui · ".to_string(),
        Mode::Replay(file) => format!("replay of {file} · "),
    };
    let bold = Style::new().add_modifier(Modifier::BOLD);
    let Some(s) = &app.snapshot else {
        frame.render_widget(
            Paragraph::new(vec![
                Line::styled(format!("{title}starting"), bold),
                Line::raw("waiting for the first snapshot…"),
            ]),
            area,
        );
        return;
    };
    let first = FirstLine {
        app,
        s,
        title: &title,
        narrow,
        bold,
    }
    .fitted(area.width);
    let second = second_line(app, s, narrow);
    frame.render_widget(Paragraph::new(vec![first, Line::raw(second)]), area);
}

/// What the first line shows: the title, scenario, model, seed, run, state, computing time
/// and pace.
struct FirstLine<'a> {
    app: &'a App,
    s: &'a Snapshot,
    title: &'a str,
    narrow: bool,
    bold: Style,
}

impl FirstLine<'_> {
    /// The first line for a run whose scenario reads `scenario`.
    fn line(&self, scenario: String) -> Line<'static> {
        let (app, s) = (self.app, self.s);
        let mut state = s.state.label().to_string();
        if app.pause_requested && s.state == RunState::Running {
            state.push_str(" (pausing)");
        }
        let mut first = vec![
            Span::styled(self.title.to_string(), self.bold),
            Span::raw(format!(
                "{scenario} · model {} · seed {} · run {} · ",
                s.config.model.label(),
                s.seed,
                s.run
            )),
            Span::styled(state, app.theme.state(s.state).add_modifier(Modifier::BOLD)),
            Span::raw(format!(
                " · computing time {}",
                computing_time(s.elapsed_seconds)
            )),
        ];
        if app.mode == Mode::Live
            && !self.narrow
            && !matches!(s.state, RunState::Done | RunState::Error)
        {
            first.push(Span::raw(format!(" · pace {}", app.pace)));
        }
        Line::from(first)
    }

    /// The first line within `width` columns: a transitions run names its file, the path
    /// as given where it fits, else the file's name alone (the MSE panel names the feature
    /// map and γ).
    fn fitted(&self, width: u16) -> Line<'static> {
        let name = self.s.config.scenario.name();
        match &self.s.config.source {
            Some(f) => {
                let whole = self.line(format!("{name} {}", f.file));
                if whole.width() <= usize::from(width) {
                    whole
                } else {
                    let file = std::path::Path::new(&f.file)
                        .file_name()
                        .map_or(f.file.clone(), |n| n.to_string_lossy().into_owned());
                    self.line(format!("{name} {file}"))
                }
            }
            None => self.line(name.to_string()),
        }
    }
}

/// The second line: progress in the scenario's own words, τ, N, M, K and ARI, then any
/// pending change of τ or N.
fn second_line(app: &App, s: &Snapshot, narrow: bool) -> String {
    let ari = match s.ari {
        Some(a) => format!("{a:.2}"),
        None if !narrow && !s.config.has_true_classes() => "– (no class column)".to_string(),
        None => "–".to_string(),
    };
    // Narrow: the settings (τ, N, M) and the result (K, ARI) each in one group.
    let gap = if narrow { " " } else { " · " };
    let mut second = format!(
        "{}{} {}/{} · sweep {} · τ {}{gap}N {}{gap}M {} · K {}{gap}ARI {ari}",
        match s.config.scenario {
            Scenario::Pendulum | Scenario::Transitions => format!(
                "{} {}/{} · ",
                if narrow {
                    "policy it."
                } else {
                    "policy iteration"
                },
                s.progress.policy_iteration,
                s.config.policy_iterations
            ),
            Scenario::Regression => "one fit · ".to_string(),
        },
        if narrow { "outer" } else { "MCMTL outer" },
        s.progress.mcmtl_iteration,
        s.config.n_outer,
        s.progress.gibbs_sweep,
        tau_text(s.config.tau),
        s.config.samples_per_task,
        s.config.tasks,
        s.class_count(),
    );
    if let Some(strength) = s.pooling_strength {
        let name = match s.config.model.class_means {
            ClassMeans::Scmtl => "γ",
            ClassMeans::Independent | ClassMeans::Pooled => "κ",
        };
        second.push_str(&format!("{gap}{name} {}", strength_text(strength)));
    }
    if let Some(tau) = app.tau_requested {
        second.push_str(&format!(" · τ → {} pending", tau_text(tau)));
    }
    if let Some(n) = app.samples_requested {
        second.push_str(&format!(" · N → {n} pending"));
    }
    second
}

/// A pooling strength: to three decimals from 0.01 to 1000 (`0`, `1.375`), otherwise in
/// scientific notation (`2.5e5`).
fn strength_text(v: f64) -> String {
    if v == 0.0 || (1e-2..1e3).contains(&v) {
        tau_text(v)
    } else {
        format!("{v:.1e}")
    }
}
