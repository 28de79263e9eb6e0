//! The `?` overlay: every key of the key table with its explanation.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::widgets::{Block, Clear, Row, Table};

use crate::ui::keys::BINDINGS;

/// Renders the help overlay into `area`.
pub fn render(frame: &mut Frame, area: Rect) {
    let rows = BINDINGS.iter().map(|b| Row::new(vec![b.label, b.help]));
    frame.render_widget(Clear, area);
    frame.render_widget(
        Table::new(rows, [Constraint::Length(9), Constraint::Min(20)])
            .block(Block::bordered().title(" keys (? closes) ")),
        area,
    );
}
