//! Balanced-steps panel: STL, SCMTL and MCMTL per policy iteration; once runs with another
//! N have finished, also the final balanced steps vs N (the paper's Fig. 5b, docs/model.md §8). In
//! the regression scenario it gives way to the MSE of each method per true class (docs/model.md §7).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Cell, Chart, Dataset, GraphType, Row, Table};

use crate::experiment::dashboard::config::Scenario;
use crate::experiment::dashboard::snapshot::{MethodScores, Snapshot};
use crate::ui::app::App;
use crate::ui::panels::{drawable, end_labels, fit_title, labels, with_legend, x_range};
use crate::ui::theme::METHOD_COLOURS;

/// Renders the chart(s) into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let Some(s) = &app.snapshot else {
        frame.render_widget(Block::bordered().title(" Balanced steps "), area);
        return;
    };
    if s.config.scenario == Scenario::Regression {
        render_class_mse(frame, area, s);
        return;
    }
    let per_iteration: Vec<(f64, &MethodScores)> = s
        .balanced_steps
        .iter()
        .map(|b| (b.iteration as f64, b))
        .collect();
    let mut by_n: Vec<(f64, &MethodScores)> = s
        .history
        .iter()
        .map(|h| (h.samples_per_task as f64, &h.balanced_steps))
        .collect();
    by_n.sort_by(|a, b| a.0.total_cmp(&b.0));
    let several_n = by_n.windows(2).any(|w| w[0].0 != w[1].0);
    let iterations = [1.0, s.config.policy_iterations.max(2) as f64];
    if several_n {
        let [top, bottom] =
            Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
        render_scores(
            frame,
            top,
            fit_title(area.width, " Balanced steps per k ", " Bal. steps "),
            &per_iteration,
            iterations,
        );
        let n = x_range(by_n.iter().map(|p| p.0));
        let title = fit_title(area.width, " Final balanced steps vs N ", " Final vs N ");
        render_scores(frame, bottom, title, &by_n, n);
    } else {
        render_scores(
            frame,
            area,
            fit_title(area.width, " Balanced steps per k ", " Bal. steps "),
            &per_iteration,
            iterations,
        );
    }
}

/// The per-class MSE table of the regression scenario.
fn render_class_mse(frame: &mut Frame, area: Rect, s: &Snapshot) {
    let header = Row::new(["c", "M", "STL", "SCMTL", "MCMTL"])
        .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = s.class_mse.iter().map(|c| {
        Row::new(vec![
            Cell::from(format!("c{}", c.class + 1)),
            Cell::from(c.tasks.to_string()),
            Cell::from(format!("{:.3}", c.stl)),
            Cell::from(format!("{:.3}", c.scmtl)),
            Cell::from(format!("{:.3}", c.mcmtl)),
        ])
    });
    let widths = [
        Constraint::Length(2),
        Constraint::Length(3),
        Constraint::Length(5),
        Constraint::Length(5),
        Constraint::Length(5),
    ];
    frame.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::bordered().title(fit_title(
                area.width,
                " MSE per true class ",
                " MSE/class ",
            ))),
        area,
    );
}

fn render_scores(
    frame: &mut Frame,
    area: Rect,
    title: &str,
    points: &[(f64, &MethodScores)],
    x: [f64; 2],
) {
    let series: [Vec<(f64, f64)>; 3] = [
        drawable(points.iter().map(|(x, s)| (*x, s.stl))),
        drawable(points.iter().map(|(x, s)| (*x, s.scmtl))),
        drawable(points.iter().map(|(x, s)| (*x, s.mcmtl))),
    ];
    // Balanced steps are counts ≥ 0: start the axis at 0, leave 5 % headroom.
    let top = series.iter().flatten().map(|p| p.1).fold(1.0, f64::max);
    let y = [0.0, top * 1.05];
    let datasets = ["STL", "SCMTL", "MCMTL"]
        .into_iter()
        .zip(&series)
        .zip(METHOD_COLOURS)
        .map(|((name, data), colour)| {
            Dataset::default()
                .name(name)
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::new().fg(colour))
                .data(data)
        })
        .collect();
    let entries: Vec<(&str, Color)> = ["STL", "SCMTL", "MCMTL"]
        .into_iter()
        .zip(METHOD_COLOURS)
        .collect();
    let chart_area = with_legend(
        frame,
        area,
        Block::bordered().title(title.to_string()),
        &entries,
    );
    frame.render_widget(
        Chart::new(datasets)
            .legend_position(None)
            .x_axis(Axis::default().bounds(x).labels(end_labels(x)))
            .y_axis(Axis::default().bounds(y).labels(labels(y))),
        chart_area,
    );
}
