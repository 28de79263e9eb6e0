//! MSE-improvement panel: SCMTL and MCMTL over STL per policy iteration (docs/model.md §8).

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, LegendPosition};

use crate::ui::app::App;
use crate::ui::panels::{bounds, end_labels, labels};
use crate::ui::theme::METHOD_COLOURS;

/// Renders the chart into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let block = Block::bordered().title(" MSE improvement vs STL ");
    let Some(s) = &app.snapshot else {
        frame.render_widget(block, area);
        return;
    };
    let scmtl: Vec<(f64, f64)> = s
        .mse_improvement
        .iter()
        .map(|i| (i.iteration as f64, i.scmtl))
        .collect();
    let mcmtl: Vec<(f64, f64)> = s
        .mse_improvement
        .iter()
        .map(|i| (i.iteration as f64, i.mcmtl))
        .collect();
    let x = [1.0, s.config.policy_iterations.max(2) as f64];
    let y = bounds(scmtl.iter().chain(&mcmtl).map(|p| p.1).chain([0.0]));
    frame.render_widget(
        Chart::new(vec![
            line("SCMTL", &scmtl, METHOD_COLOURS[1]),
            line("MCMTL", &mcmtl, METHOD_COLOURS[2]),
        ])
        .block(block)
        // A lone first point sits on the left edge: keep the legend off it.
        .legend_position(Some(if s.mse_improvement.len() < 2 {
            LegendPosition::TopRight
        } else {
            LegendPosition::TopLeft
        }))
        .hidden_legend_constraints((Constraint::Percentage(60), Constraint::Percentage(60)))
        .x_axis(Axis::default().title("k").bounds(x).labels(end_labels(x)))
        .y_axis(Axis::default().bounds(y).labels(labels(y))),
        area,
    );
}

/// One method's line; a single point is drawn as a dot (a line through it draws nothing).
fn line<'a>(name: &'a str, data: &'a [(f64, f64)], colour: Color) -> Dataset<'a> {
    Dataset::default()
        .name(name)
        .marker(Marker::Braille)
        .graph_type(if data.len() < 2 {
            GraphType::Scatter
        } else {
            GraphType::Line
        })
        .style(Style::new().fg(colour))
        .data(data)
}
