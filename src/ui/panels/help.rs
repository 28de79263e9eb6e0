//! The `?` overlay: every key of the key table with its explanation, keys that share one
//! (`<` `>`, the scroll keys) on one row, sized to fit the terminal.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::widgets::{Block, Clear, Row, Table};

use crate::ui::keys::help_rows;
use crate::ui::panels::centered;

/// Renders the help overlay centred in `screen`, as large as its rows need and the
/// screen allows.
pub fn render(frame: &mut Frame, screen: Rect) {
    let rows = help_rows();
    let keys = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
    let text = rows.iter().map(|r| r.1.chars().count()).max().unwrap_or(0);
    let area = centered(screen, (keys + text + 3) as u16, rows.len() as u16 + 2);
    frame.render_widget(Clear, area);
    frame.render_widget(
        Table::new(
            rows.into_iter()
                .map(|(k, help)| Row::new(vec![k, help.to_string()])),
            [Constraint::Length(keys as u16), Constraint::Min(10)],
        )
        .block(Block::bordered().title(" keys (? closes) ")),
        area,
    );
}
