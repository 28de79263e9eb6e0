//! Balanced-steps panel (pendulum): STL, SCMTL, MCMTL and lspi per policy iteration, or
//! (`b` switches) the final balanced steps vs N of the finished runs, a point per run and
//! a mark per model, so neither models nor seeds are averaged together (the paper's
//! Fig. 5b, docs/model.md §8). In the regression scenario it gives way to the MSE of each
//! method per true class (docs/model.md §7); on a transitions file (no simulator to count
//! balanced steps in) to the policy change: the share of sample states whose greedy action
//! each method changed, per policy iteration (docs/learn.md).

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Block, Cell, Chart, Dataset, GraphType, Row, Table};

use crate::dashboard::config::Scenario;
use crate::dashboard::snapshot::{MethodScores, Snapshot};
use crate::ui::app::App;
use crate::ui::panels::chart::{
    METHOD_NAMES, Scale, drawable, iteration_scale, line, render_empty, with_legend, x_labels,
    y_labels,
};
use crate::ui::panels::fit_title;
use crate::ui::view::StepsView;

/// Marks of the models in the chart vs N, by first appearance: `•`, then `█`, then `•`.
const MODEL_MARKS: [(Marker, &str); 2] = [(Marker::Dot, "•"), (Marker::Block, "█")];

/// Renders the chart(s) into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    if area.height == 0 {
        return;
    }
    let Some(s) = &app.snapshot else {
        let block = Block::bordered().title(" Balanced steps ");
        let inner = block.inner(area);
        frame.render_widget(block, area);
        render_empty(frame, inner, app);
        return;
    };
    match s.config.scenario {
        Scenario::Regression => return render_class_mse(frame, area, app, s),
        Scenario::Transitions => return render_policy_change(frame, area, app, s),
        Scenario::Pendulum => {}
    }
    match app.view.steps {
        StepsView::PerIteration => render_per_iteration(frame, area, app, s),
        StepsView::ByN => render_by_n(frame, area, app, s),
    }
}

/// The methods a set of scores has: STL, SCMTL, MCMTL, and lspi when any has it or none
/// is there yet (a run computes lspi; only a snapshot of an older version lacks it), so the
/// legend does not change when the first scores come.
fn methods<'a>(scores: impl Iterator<Item = &'a MethodScores>) -> usize {
    let (mut any, mut lspi) = (false, false);
    for s in scores {
        any = true;
        lspi |= s.lspi.is_some();
    }
    if lspi || !any { 4 } else { 3 }
}

/// The value of method `index` in `s`.
fn score(s: &MethodScores, index: usize) -> Option<f64> {
    s.named().get(index).map(|p| p.1)
}

fn render_per_iteration(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    let titles = (
        " Balanced steps per policy iteration · n: vs N ",
        " Balanced steps ",
    );
    let count = methods(s.balanced_steps.iter());
    render_iteration_lines(frame, area, app, s, titles, count, |i| {
        s.balanced_steps
            .iter()
            .filter_map(|b| Some((b.iteration as f64, score(b, i)?)))
            .collect()
    });
}

/// The policy change of STL, SCMTL and MCMTL per policy iteration, in percent, from step 2
/// (step 1 evaluates the random policy, which has no greedy action to change).
fn render_policy_change(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    let titles = (
        " Greedy actions changed per policy iteration (%) ",
        " Actions changed (%) ",
    );
    render_iteration_lines(frame, area, app, s, titles, 3, |i| {
        s.policy_change
            .iter()
            .map(|p| (p.iteration as f64, 100.0 * p.named()[i].1))
            .collect()
    });
}

/// A line per method `0..count` (palette order) over the policy-iteration axis, from 0;
/// `points(i)` gives method i's.
fn render_iteration_lines(
    frame: &mut Frame,
    area: Rect,
    app: &App,
    s: &Snapshot,
    titles: (&str, &str),
    count: usize,
    points: impl Fn(usize) -> Vec<(f64, f64)>,
) {
    let legend: Vec<(&str, Style)> = (0..count)
        .map(|i| (METHOD_NAMES[i], app.theme.method(i)))
        .collect();
    let inner = with_legend(frame, area, titles, &legend);
    let series: Vec<Vec<(f64, f64)>> = (0..count)
        .map(|i| drawable(points(i).into_iter()))
        .collect();
    if series.iter().all(Vec::is_empty) {
        render_empty(frame, inner, app);
        return;
    }
    let x = iteration_scale(s, inner.width);
    let datasets = series
        .iter()
        .enumerate()
        .map(|(i, data)| line(data, app.theme.method(i)))
        .collect();
    render_counts(frame, inner, datasets, &series, x, "policy iteration");
}

/// A chart of balanced steps or percentages (from 0) with `x` below.
fn render_counts(
    frame: &mut Frame,
    area: Rect,
    datasets: Vec<Dataset>,
    series: &[Vec<(f64, f64)>],
    x: Scale,
    x_title: &str,
) {
    let y = Scale::of(
        series.iter().flatten().map(|p| p.1).chain([0.0]),
        y_labels(area.height.saturating_sub(2)),
        true,
    );
    frame.render_widget(
        Chart::new(datasets)
            .legend_position(None)
            .x_axis(x.axis(x_title))
            .y_axis(y.axis("")),
        area,
    );
}

fn render_by_n(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    let mut models: Vec<String> = Vec::new();
    for h in &s.history {
        let label = h.model.label();
        if !models.contains(&label) {
            models.push(label);
        }
    }
    let count = methods(s.history.iter().map(|h| &h.balanced_steps));
    let mut legend: Vec<(String, Style)> = (0..count)
        .map(|i| (METHOD_NAMES[i].to_string(), app.theme.method(i)))
        .collect();
    legend.extend(models.iter().enumerate().map(|(i, model)| {
        let mark = MODEL_MARKS[i % MODEL_MARKS.len()].1;
        (format!("{mark} {model}"), Style::new())
    }));
    let legend: Vec<(&str, Style)> = legend.iter().map(|(n, s)| (n.as_str(), *s)).collect();
    let titles = (
        " Final balanced steps vs N, a point per run · n ",
        " Final vs N ",
    );
    let inner = with_legend(frame, area, titles, &legend);
    if s.history.is_empty() {
        render_empty(frame, inner, app);
        return;
    }
    let mut series = Vec::new();
    let mut styles = Vec::new();
    for (m, model) in models.iter().enumerate() {
        for i in 0..count {
            series.push(drawable(
                s.history
                    .iter()
                    .filter(|h| &h.model.label() == model)
                    .filter_map(|h| {
                        Some((h.samples_per_task as f64, score(&h.balanced_steps, i)?))
                    }),
            ));
            styles.push((MODEL_MARKS[m % MODEL_MARKS.len()].0, app.theme.method(i)));
        }
    }
    let x = Scale::padded(
        s.history.iter().map(|h| h.samples_per_task as f64),
        x_labels(inner.width.saturating_sub(8), 4),
        true,
    );
    let datasets = series
        .iter()
        .zip(&styles)
        .map(|(data, (marker, style))| {
            Dataset::default()
                .marker(*marker)
                .graph_type(GraphType::Scatter)
                .style(*style)
                .data(data)
        })
        .collect();
    render_counts(frame, inner, datasets, &series, x, "N");
}

/// Inner width the full per-class MSE table needs: columns 2, 3 and 3 × 5, spaced by one.
const FULL_CLASS_TABLE: u16 = 24;

/// The per-class MSE table of the regression scenario; where it does not fit (80×24) the
/// task count goes and the MSEs get three characters each ([`three_chars`]).
fn render_class_mse(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    if s.class_mse.is_empty() {
        let block = Block::bordered().title(" MSE per true class ");
        let inner = block.inner(area);
        frame.render_widget(block, area);
        render_empty(frame, inner, app);
        return;
    }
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
    let rows = s.class_mse.iter().filter(|c| c.tasks > 0).map(|c| {
        let mut cells =
            vec![Cell::from(format!("c{}", c.class + 1)).style(app.theme.class(c.class))];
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
