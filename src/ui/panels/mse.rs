//! MSE-improvement panel: SCMTL and MCMTL over STL per policy iteration (docs/model.md §8),
//! the legend in a row of its own above the chart.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType};

use crate::ui::app::App;
use crate::ui::panels::{bounds, drawable, end_labels, fit_title, labels, with_legend};
use crate::ui::theme::METHOD_COLOURS;

/// Renders the chart into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let block = Block::bordered().title(fit_title(
        area.width,
        " MSE improvement vs STL ",
        " MSE vs STL ",
    ));
    let Some(s) = &app.snapshot else {
        frame.render_widget(block, area);
        return;
    };
    let scmtl = drawable(
        s.mse_improvement
            .iter()
            .map(|i| (i.iteration as f64, i.scmtl)),
    );
    let mcmtl = drawable(
        s.mse_improvement
            .iter()
            .map(|i| (i.iteration as f64, i.mcmtl)),
    );
    let x = [1.0, s.config.policy_iterations.max(2) as f64];
    let y = bounds(scmtl.iter().chain(&mcmtl).map(|p| p.1).chain([0.0]));
    let chart_area = with_legend(
        frame,
        area,
        block,
        &[("SCMTL", METHOD_COLOURS[1]), ("MCMTL", METHOD_COLOURS[2])],
    );
    frame.render_widget(
        Chart::new(vec![
            line("SCMTL", &scmtl, METHOD_COLOURS[1]),
            line("MCMTL", &mcmtl, METHOD_COLOURS[2]),
        ])
        .legend_position(None)
        .x_axis(Axis::default().title("k").bounds(x).labels(end_labels(x)))
        .y_axis(Axis::default().bounds(y).labels(labels(y))),
        chart_area,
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
