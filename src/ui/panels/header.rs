//! Header panel: scenario, model, seed, state, elapsed time and pace; then progress in the
//! scenario's own words (policy iteration for the pendulum, one fit for regression), τ, N, M.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::dashboard::config::Scenario;
use crate::ui::app::{App, Mode, tau_text};
use crate::ui::theme::state_colour;

/// Renders the header into `area` (4 rows).
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let title = match &app.mode {
        Mode::Live => " bmtl-tui ".to_string(),
        Mode::Replay(file) => format!(" bmtl-tui · replay of {file} "),
    };
    let block = Block::bordered().title(title);
    let Some(s) = &app.snapshot else {
        frame.render_widget(
            Paragraph::new("waiting for the first snapshot…").block(block),
            area,
        );
        return;
    };
    let mut state = s.state.label().to_string();
    if app.pause_requested && s.state == crate::dashboard::snapshot::RunState::Running {
        state.push_str(" (pausing)");
    }
    let elapsed = s.elapsed_seconds as u64;
    let mut first = vec![
        Span::raw(format!(
            "{} · model {} · seed {} · ",
            s.config.scenario.name(),
            s.config.model.label(),
            s.seed
        )),
        Span::styled(
            state,
            Style::new()
                .fg(state_colour(s.state))
                .add_modifier(Modifier::BOLD),
        ),
        Span::raw(format!(" · {:02}:{:02}", elapsed / 60, elapsed % 60)),
    ];
    if app.mode == Mode::Live {
        first.push(Span::raw(format!(" · pace {} (< >)", app.pace)));
    }
    let mut second = format!(
        "{}MCMTL outer {}/{} · sweep {} · τ {} · N {} · M {}",
        match s.config.scenario {
            Scenario::Pendulum => format!(
                "policy iteration {}/{} · ",
                s.progress.policy_iteration, s.config.policy_iterations
            ),
            Scenario::Regression => "one fit · ".to_string(),
        },
        s.progress.mcmtl_iteration,
        s.config.n_outer,
        s.progress.gibbs_sweep,
        tau_text(s.config.tau),
        s.config.samples_per_task,
        s.config.tasks,
    );
    if let Some(tau) = app.tau_requested {
        second.push_str(&format!(" · τ → {} pending", tau_text(tau)));
    }
    if let Some(n) = app.samples_requested {
        second.push_str(&format!(" · N → {n} pending"));
    }
    frame.render_widget(
        Paragraph::new(vec![Line::from(first), Line::raw(second)]).block(block),
        area,
    );
}
