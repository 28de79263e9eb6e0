//! Gibbs-trace panel: MCMTL's log joint and number of classes K per sweep, over the whole
//! run or the recent sweeps (`t` switches), with dotted vertical markers where an outer
//! MCMTL iteration starts (EM re-estimates the classes there, so the trace jumps) and where
//! a new policy iteration starts; the legend sits in a row of its own, the axes have nice
//! ticks (whole ones for sweeps and K).

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::Style;
use ratatui::symbols::Marker;
use ratatui::widgets::{Chart, Dataset, GraphType};

use crate::dashboard::snapshot::TraceEntry;
use crate::rl::Method;
use crate::ui::app::{App, RECENT_SWEEPS, TraceView};
use crate::ui::panels::chart::{Scale, drawable, render_empty, with_legend, x_labels, y_labels};
use crate::ui::theme::Accent;

/// Most outer-iteration markers drawn; with more in view only policy-iteration steps are
/// marked, so the markers never hide the trace.
const MAX_OUTER_MARKERS: usize = 20;
/// Points per marker line: few, so that the line is dotted and reads as a marker.
const MARKER_POINTS: usize = 8;

/// Renders the two trace charts into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let view = match app.trace_view {
        TraceView::Full => "full",
        TraceView::Recent => "recent",
    };
    let (long, short) = (
        format!(" Gibbs trace of MCMTL ({view}, t switches) "),
        format!(" Gibbs trace ({view}, t) "),
    );
    if area.height == 0 {
        return;
    }
    let line = app.theme.method(Method::Mcmtl.index());
    let em_marker = app.theme.accent(Accent::Quiet);
    let step_marker = app.theme.accent(Accent::Marker);
    let mut legend = vec![("log joint", line), ("K", line), ("┊ EM", em_marker)];
    let iterates = app
        .snapshot
        .as_ref()
        .is_none_or(|s| s.config.scenario.iterates());
    if iterates {
        legend.push(("┊ new iteration", step_marker));
    }
    let inner = with_legend(frame, area, (&long, &short), &legend);
    let Some(s) = &app.snapshot else {
        render_empty(frame, inner, app);
        return;
    };
    let skip = match app.trace_view {
        TraceView::Full => 0,
        TraceView::Recent => s.gibbs_trace.len().saturating_sub(RECENT_SWEEPS),
    };
    let entries = &s.gibbs_trace[skip..];
    if entries.is_empty() {
        render_empty(frame, inner, app);
        return;
    }
    let joint = drawable(entries.iter().map(|e| (e.sweep as f64, e.log_joint)));
    let classes = drawable(entries.iter().map(|e| (e.sweep as f64, e.classes as f64)));
    let (outer_starts, step_starts) = markers(entries);
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(65), Constraint::Percentage(35)]).areas(inner);
    // One x scale for both charts, with as many labels as the narrower holds (about six
    // characters each, the y labels taking about eight columns).
    let x_room = right.width.saturating_sub(8);
    let x = Scale::of(joint.iter().map(|p| p.0), x_labels(x_room, 6), true);
    for (data, chart_area, counts) in [(&joint, left, false), (&classes, right, true)] {
        let plot_rows = chart_area.height.saturating_sub(2);
        let y = Scale::of(data.iter().map(|p| p.1), y_labels(plot_rows), counts);
        let em = marker_points(&outer_starts, y.bounds);
        let steps = marker_points(&step_starts, y.bounds);
        let styles = [em_marker, step_marker, line];
        frame.render_widget(chart(data, &em, &steps, &x, &y, styles), chart_area);
    }
}

/// The sweeps where an outer iteration starts (only when at most [`MAX_OUTER_MARKERS`]
/// are in view) and where a policy-iteration step starts, after the first entry.
fn markers(entries: &[TraceEntry]) -> (Vec<f64>, Vec<f64>) {
    let mut outer = Vec::new();
    let mut steps = Vec::new();
    for pair in entries.windows(2) {
        let x = pair[1].sweep as f64 - 0.5;
        if pair[1].policy_iteration != pair[0].policy_iteration {
            steps.push(x);
        } else if pair[1].outer != pair[0].outer {
            outer.push(x);
        }
    }
    if outer.len() > MAX_OUTER_MARKERS {
        outer.clear();
    }
    (outer, steps)
}

/// Dotted vertical lines at each `x` across the y range.
fn marker_points(xs: &[f64], y: [f64; 2]) -> Vec<(f64, f64)> {
    xs.iter()
        .flat_map(|&x| {
            (0..MARKER_POINTS).map(move |i| {
                let t = i as f64 / (MARKER_POINTS - 1) as f64;
                (x, y[0] + t * (y[1] - y[0]))
            })
        })
        .collect()
}

/// The trace chart: the EM markers, the policy-iteration markers and the line, in the
/// `styles` of those three.
fn chart<'a>(
    data: &'a [(f64, f64)],
    em: &'a [(f64, f64)],
    steps: &'a [(f64, f64)],
    x: &Scale,
    y: &Scale,
    styles: [Style; 3],
) -> Chart<'a> {
    let marker_set = |points: &'a [(f64, f64)], style: Style| {
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Scatter)
            .style(style)
            .data(points)
    };
    let graph = if data.len() < 2 {
        GraphType::Scatter
    } else {
        GraphType::Line
    };
    // Markers first, so the trace is drawn over them.
    Chart::new(vec![
        marker_set(em, styles[0]),
        marker_set(steps, styles[1]),
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(graph)
            .style(styles[2])
            .data(data),
    ])
    .legend_position(None)
    .x_axis(x.axis(""))
    .y_axis(y.axis(""))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(sweep: usize, policy_iteration: usize, outer: usize) -> TraceEntry {
        TraceEntry {
            sweep,
            policy_iteration,
            outer,
            classes: 2,
            log_joint: 0.0,
        }
    }

    #[test]
    fn markers_sit_between_the_last_sweep_before_and_the_first_after() {
        let entries = [
            entry(1, 1, 1),
            entry(2, 1, 1),
            entry(3, 1, 2),
            entry(4, 2, 1),
            entry(5, 2, 2),
        ];
        let (outer, steps) = markers(&entries);
        assert_eq!(outer, [2.5, 4.5]);
        assert_eq!(steps, [3.5], "a new step is not also an outer marker");
        let many: Vec<TraceEntry> = (1..=30).map(|o| entry(o, 1, o)).collect();
        assert!(markers(&many).0.is_empty(), "too many outer markers: none");
        let points = marker_points(&[3.5], [0.0, 2.3]);
        assert_eq!(points.len(), MARKER_POINTS);
        assert_eq!(points[0], (3.5, 0.0));
        assert_eq!(points[MARKER_POINTS - 1], (3.5, 2.3));
    }
}
