//! Header panel: scenario, model, seed, state, progress, τ, N, M and elapsed time.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::ui::app::{App, Mode};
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
    if app.pause_requested && s.state == crate::experiment::dashboard::snapshot::RunState::Running {
        state.push_str(" (pausing)");
    }
    let first = Line::from(vec![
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
        Span::raw(format!(
            " · policy iteration {}/{} · MCMTL {}/{} · sweep {}",
            s.progress.policy_iteration,
            s.config.policy_iterations,
            s.progress.mcmtl_iteration,
            s.config.n_outer,
            s.progress.gibbs_sweep
        )),
    ]);
    let elapsed = s.elapsed_seconds as u64;
    let mut second = format!(
        "τ {:.3} · N {} · M {} · elapsed {:02}:{:02}",
        s.config.tau,
        s.config.samples_per_task,
        s.tasks.len(),
        elapsed / 60,
        elapsed % 60
    );
    if let Some(tau) = app.tau_requested {
        second.push_str(&format!(" · τ → {tau:.3} pending"));
    }
    if let Some(n) = app.samples_requested {
        second.push_str(&format!(" · N → {n} pending"));
    }
    frame.render_widget(
        Paragraph::new(vec![first, Line::raw(second)]).block(block),
        area,
    );
}
