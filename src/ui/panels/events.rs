//! The event log: class births, deaths and merges, each outer iteration's EM step, each
//! policy-iteration step's balanced steps, commands and their outcomes — newest first,
//! scrolled from [`crate::ui::app::App::log_scroll`].

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

use crate::dashboard::snapshot::LogKind;
use crate::ui::app::{App, Focus};
use crate::ui::panels::{block, has_focus, position};
use crate::ui::theme::Accent;

/// Renders the log into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let focused = has_focus(app, Focus::Log);
    if area.height == 0 {
        return;
    }
    let Some(s) = &app.snapshot else {
        frame.render_widget(block(app, " Events ", focused), area);
        return;
    };
    let shown = area.height.saturating_sub(2) as usize;
    let offset = app.log_scroll.min(s.log.len().saturating_sub(shown));
    let title = format!(
        " Events, newest first · {} · Tab ",
        position(offset, shown, s.log.len(), 1)
    );
    let lines: Vec<Line> = s
        .log
        .iter()
        .rev()
        .skip(offset)
        .take(shown)
        .map(|e| {
            let style = match e.kind {
                LogKind::Command { .. } => app.theme.accent(Accent::Focus),
                LogKind::Em { .. } => app.theme.accent(Accent::Quiet),
                LogKind::BalancedSteps(_) | LogKind::Finished { .. } => {
                    app.theme.accent(Accent::Result)
                }
                _ => Style::new(),
            };
            Line::from(vec![
                Span::styled(format!("{:>6} ", e.sweep), app.theme.accent(Accent::Quiet)),
                Span::styled(e.kind.describe(), style),
            ])
        })
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(block(app, title, focused)),
        area,
    );
}
