//! Cluster-assignments panel: every task with its current class (coloured), its true class
//! and parameters; K and the adjusted Rand index in the title; the event log below.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::Line;
use ratatui::widgets::{Block, Cell, Paragraph, Row, Table};

use crate::experiment::dashboard::config::Scenario;
use crate::ui::app::App;
use crate::ui::theme::class_colour;

/// Renders the table and the event log into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let Some(s) = &app.snapshot else {
        frame.render_widget(Block::bordered().title(" Cluster assignments "), area);
        return;
    };
    let table_height = (s.tasks.len() as u16 + 3).min(area.height.saturating_sub(3));
    let [table_area, events_area] =
        Layout::vertical([Constraint::Length(table_height), Constraint::Min(3)]).areas(area);
    let ari = s.ari.map_or("–".to_string(), |a| format!("{a:.2}"));
    let title = format!(" Cluster assignments · K {} · ARI {ari} ", s.class_count());
    let header = match s.config.scenario {
        Scenario::Pendulum => Row::new(["task", "class", "true", "m", "l", "M_c", "η"]),
        Scenario::Regression => Row::new(["task", "class", "true"]),
    }
    .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = s.tasks.iter().enumerate().map(|(m, t)| {
        let class = match t.class {
            Some(c) => Cell::from(format!("c{}", c + 1)).style(Style::new().fg(class_colour(c))),
            None => Cell::from("–"),
        };
        let mut cells = vec![
            Cell::from(format!("{m:>3}")),
            class,
            Cell::from(format!("c{}", t.true_class + 1)),
        ];
        if let Some(p) = &t.params {
            cells.extend(
                [p.pole_mass, p.pole_length, p.cart_mass, p.noise]
                    .map(|v| Cell::from(format!("{v:.2}"))),
            );
        }
        Row::new(cells)
    });
    let widths = [
        Constraint::Length(4),
        Constraint::Length(5),
        Constraint::Length(4),
        Constraint::Length(5),
        Constraint::Length(5),
        Constraint::Length(6),
        Constraint::Length(6),
    ];
    frame.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::bordered().title(title)),
        table_area,
    );
    let shown = events_area.height.saturating_sub(2) as usize;
    let lines: Vec<Line> = s
        .events
        .iter()
        .rev()
        .take(shown)
        .rev()
        .map(|e| Line::raw(format!("sweep {:>5}: {}", e.sweep, e.outcome)))
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" Events ")),
        events_area,
    );
}
