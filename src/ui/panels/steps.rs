//! Balanced-steps panel: STL, SCMTL and MCMTL per policy iteration; once runs with another
//! N have finished, also the final balanced steps vs N (the paper's Fig. 5b, docs/model.md §8). In
//! the regression scenario it gives way to the MSE of each method per true class (docs/model.md §7).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Cell, Chart, Dataset, GraphType, Row, Table};

use crate::dashboard::config::Scenario;
use crate::dashboard::snapshot::{MethodScores, Snapshot};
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

/// Inner width the full per-class MSE table needs: columns 2, 3 and 3 × 5, spaced by one.
const FULL_CLASS_TABLE: u16 = 24;

/// The per-class MSE table of the regression scenario; where it does not fit (80×24) the
/// task count goes and the MSEs get three characters each ([`three_chars`]).
fn render_class_mse(frame: &mut Frame, area: Rect, s: &Snapshot) {
    let full = area.width.saturating_sub(2) >= FULL_CLASS_TABLE;
    let (names, widths): (Vec<&str>, Vec<Constraint>) = if full {
        (
            vec!["c", "M", "STL", "SCMTL", "MCMTL"],
            [2, 3, 5, 5, 5].map(Constraint::Length).to_vec(),
        )
    } else {
        (
            vec!["c", "STL", "SC", "MC"],
            [2, 3, 3, 3].map(Constraint::Length).to_vec(),
        )
    };
    let header = Row::new(names).style(Style::new().add_modifier(Modifier::BOLD));
    let rows = s.class_mse.iter().map(|c| {
        let mut cells = vec![Cell::from(format!("c{}", c.class + 1))];
        if full {
            cells.push(Cell::from(c.tasks.to_string()));
        }
        cells.extend([c.stl, c.scmtl, c.mcmtl].map(|v| {
            Cell::from(if full {
                format!("{v:.3}")
            } else {
                three_chars(v)
            })
        }));
        Row::new(cells)
    });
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

/// A non-negative number in at most three characters: `.50`, `5.3`, `12`, `1e3`.
fn three_chars(v: f64) -> String {
    for decimals in [2, 1, 0] {
        let text = format!("{v:.decimals$}");
        let text = text
            .strip_prefix("0.")
            .map_or(text.clone(), |rest| format!(".{rest}"));
        if text.chars().count() <= 3 {
            return text;
        }
    }
    format!("{v:.0e}")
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_fit_three_characters() {
        for (v, text) in [
            (0.5, ".50"),
            (0.996, "1.0"),
            (5.3, "5.3"),
            (9.97, "10"),
            (12.3, "12"),
            (999.0, "999"),
            (1234.0, "1e3"),
        ] {
            assert_eq!(three_chars(v), text, "{v}");
        }
    }
}
