//! Gibbs-trace panel: log joint and K per sweep, over the whole run or the recent sweeps
//! (`t` switches), with dotted vertical markers where an outer MCMTL iteration starts (EM
//! re-estimates the classes there, so the trace jumps) and where a policy-iteration step
//! starts; the legend sits in a row of its own.

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::symbols::Marker;
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType};

use crate::dashboard::config::Scenario;
use crate::dashboard::snapshot::TraceEntry;
use crate::ui::app::{App, RECENT_SWEEPS, TraceView};
use crate::ui::panels::{bounds, drawable, end_labels, labels, with_legend, x_range};

/// Most outer-iteration markers drawn; with more in view only policy-iteration steps are
/// marked, so the markers never hide the trace.
const MAX_OUTER_MARKERS: usize = 20;
/// Colour of an outer-iteration (EM) marker.
const EM_MARKER: Color = Color::DarkGray;
/// Colour of a policy-iteration marker.
const STEP_MARKER: Color = Color::White;
/// Points per marker line: few, so that the line is dotted and reads as a marker.
const MARKER_POINTS: usize = 8;

/// Renders the two trace charts into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let view = match app.trace_view {
        TraceView::Full => "full",
        TraceView::Recent => "recent",
    };
    let mut title = format!(" Gibbs trace ({view}, t switches) ");
    if title.chars().count() + 2 > area.width as usize {
        title = format!(" Gibbs trace ({view}, t) ");
    }
    let block = Block::bordered().title(title);
    let Some(s) = &app.snapshot else {
        frame.render_widget(block, area);
        return;
    };
    let mut legend = vec![
        ("log joint", Color::Cyan),
        ("K", Color::Yellow),
        ("┊ EM", EM_MARKER),
    ];
    if s.config.scenario == Scenario::Pendulum {
        legend.push(("┊ new k", STEP_MARKER));
    }
    let inner = with_legend(frame, area, block, &legend);
    let skip = match app.trace_view {
        TraceView::Full => 0,
        TraceView::Recent => s.gibbs_trace.len().saturating_sub(RECENT_SWEEPS),
    };
    let entries = &s.gibbs_trace[skip..];
    let joint = drawable(entries.iter().map(|e| (e.sweep as f64, e.log_joint)));
    let classes = drawable(entries.iter().map(|e| (e.sweep as f64, e.classes as f64)));
    let x = x_range(joint.iter().map(|p| p.0));
    let (outer_starts, step_starts) = markers(entries);
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(65), Constraint::Percentage(35)]).areas(inner);
    for (data, colour, chart_area) in [
        (&joint, Color::Cyan, left),
        (&classes, Color::Yellow, right),
    ] {
        let y = bounds(data.iter().map(|p| p.1));
        let em = marker_points(&outer_starts, y);
        let steps = marker_points(&step_starts, y);
        frame.render_widget(chart(data, &em, &steps, x, y, colour), chart_area);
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

fn chart<'a>(
    data: &'a [(f64, f64)],
    em: &'a [(f64, f64)],
    steps: &'a [(f64, f64)],
    x: [f64; 2],
    y: [f64; 2],
    colour: Color,
) -> Chart<'a> {
    let marker_set = |points: &'a [(f64, f64)], colour: Color| {
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Scatter)
            .style(Style::new().fg(colour))
            .data(points)
    };
    // Markers first, so the trace is drawn over them.
    Chart::new(vec![
        marker_set(em, EM_MARKER),
        marker_set(steps, STEP_MARKER),
        Dataset::default()
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::new().fg(colour))
            .data(data),
    ])
    .legend_position(None)
    .x_axis(Axis::default().bounds(x).labels(end_labels(x)))
    .y_axis(Axis::default().bounds(y).labels(labels(y)))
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
