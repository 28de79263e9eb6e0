//! Header (two lines, no border): the program, scenario, model, seed, run, state,
//! computing time and pace; then progress in the scenario's own words (policy iteration
//! for the pendulum and a transitions file, one fit for regression), τ, N, M, and the
//! classes found (K, ARI). A transitions run names its file, feature map and γ first.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::dashboard::config::{Scenario, tau_text};
use crate::dashboard::snapshot::{RunState, computing_time};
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
    let bold = ratatui::style::Style::new().add_modifier(Modifier::BOLD);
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
    let mut state = s.state.label().to_string();
    if app.pause_requested && s.state == RunState::Running {
        state.push_str(" (pausing)");
    }
    let first_line = |scenario: String| {
        let mut first = vec![
            Span::styled(title.clone(), bold),
            Span::raw(format!(
                "{scenario} · model {} · seed {} · run {} · ",
                s.config.model.label(),
                s.seed,
                s.run
            )),
            Span::styled(
                state.clone(),
                app.theme.state(s.state).add_modifier(Modifier::BOLD),
            ),
            Span::raw(format!(
                " · computing time {}",
                computing_time(s.elapsed_seconds)
            )),
        ];
        if app.mode == Mode::Live && !narrow && !matches!(s.state, RunState::Done | RunState::Error)
        {
            first.push(Span::raw(format!(" · pace {}", app.pace)));
        }
        Line::from(first)
    };
    let name = s.config.scenario.name();
    // A transitions run names its file: the path as given where it fits, else the file's
    // name alone (the MSE panel names the feature map and γ).
    let first = match &s.config.source {
        Some(f) => {
            let whole = first_line(format!("{name} {}", f.file));
            if whole.width() <= usize::from(area.width) {
                whole
            } else {
                let file = std::path::Path::new(&f.file)
                    .file_name()
                    .map_or(f.file.clone(), |n| n.to_string_lossy().into_owned());
                first_line(format!("{name} {file}"))
            }
        }
        None => first_line(name.to_string()),
    };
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
    if let Some(tau) = app.tau_requested {
        second.push_str(&format!(" · τ → {} pending", tau_text(tau)));
    }
    if let Some(n) = app.samples_requested {
        second.push_str(&format!(" · N → {n} pending"));
    }
    frame.render_widget(Paragraph::new(vec![first, Line::raw(second)]), area);
}
