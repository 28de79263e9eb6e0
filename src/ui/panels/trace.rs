//! Gibbs-trace panel: log joint and K per sweep, over the whole run or the recent sweeps
//! (`t` switches).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType};

use crate::ui::app::{App, RECENT_SWEEPS, TraceView};
use crate::ui::panels::{bounds, end_labels, labels, x_range};

/// Renders the two trace charts into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let view = match app.trace_view {
        TraceView::Full => "full",
        TraceView::Recent => "recent",
    };
    let block = Block::bordered().title(format!(" Gibbs trace ({view}, t switches) "));
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let Some(s) = &app.snapshot else {
        return;
    };
    let skip = match app.trace_view {
        TraceView::Full => 0,
        TraceView::Recent => s.gibbs_trace.len().saturating_sub(RECENT_SWEEPS),
    };
    let entries = &s.gibbs_trace[skip..];
    let joint: Vec<(f64, f64)> = entries
        .iter()
        .map(|e| (e.sweep as f64, e.log_joint))
        .collect();
    let classes: Vec<(f64, f64)> = entries
        .iter()
        .map(|e| (e.sweep as f64, e.classes as f64))
        .collect();
    let x = x_range(joint.iter().map(|p| p.0));
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(65), Constraint::Percentage(35)]).areas(inner);
    frame.render_widget(chart("log joint", &joint, x, Color::Cyan), left);
    frame.render_widget(chart("K", &classes, x, Color::Yellow), right);
}

fn chart<'a>(name: &'a str, data: &'a [(f64, f64)], x: [f64; 2], colour: Color) -> Chart<'a> {
    let y = bounds(data.iter().map(|p| p.1));
    Chart::new(vec![
        Dataset::default()
            .name(name)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::new().fg(colour))
            .data(data),
    ])
    .x_axis(Axis::default().bounds(x).labels(end_labels(x)))
    .y_axis(Axis::default().bounds(y).labels(labels(y)))
}
