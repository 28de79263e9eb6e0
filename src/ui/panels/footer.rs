//! Footer: the key hints (from the key table) and the last message.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::Line;
use ratatui::widgets::Paragraph;

use crate::ui::app::App;
use crate::ui::keys::hint_bar;

/// Renders the footer into `area` (2 rows).
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let style = if app.message.starts_with("error") || app.message.contains("failed") {
        Style::new().fg(Color::Red)
    } else {
        Style::new().fg(Color::Yellow)
    };
    frame.render_widget(
        Paragraph::new(vec![
            Line::styled(hint_bar(), Style::new().fg(Color::DarkGray)),
            Line::styled(app.message.clone(), style),
        ]),
        area,
    );
}
