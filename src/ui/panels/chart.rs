//! What every chart panel shares: a legend on the top border, axes with the pictures'
//! nice-number ticks ([`crate::figures::ticks`]) fitted to the cells they have, the
//! "waiting for data" note of an empty chart, and the clamping of values ratatui can draw.

use ratatui::Frame;
use ratatui::layout::{Alignment, Constraint, Layout, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Dataset, GraphType, Paragraph};

use crate::dashboard::snapshot::{DRAWABLE_MAX, RunState, Snapshot};
use crate::figures::ticks::nice_ticks;
use crate::ui::app::App;

/// The methods' names in the palette's order ([`crate::rl::Estimator::ALL`]), as legends
/// write them.
pub const METHOD_NAMES: [&str; 4] = ["STL", "SCMTL", "MCMTL", "lspi"];

/// An axis: its bounds (the outermost ticks) and the labels, evenly spaced as ratatui
/// draws them.
#[derive(Debug, Clone, PartialEq)]
pub struct Scale {
    /// `[first tick, last tick]`, covering the data.
    pub bounds: [f64; 2],
    /// One label per tick.
    pub labels: Vec<String>,
}

impl Scale {
    /// Nice ticks covering `lo..=hi`, at most `max_labels` of them (at least 2), integer
    /// steps for counts; the bounds are the outermost ticks, so the evenly spaced labels
    /// sit on their values. A single value gets a range of one step around it.
    pub fn new(lo: f64, hi: f64, max_labels: usize, integer: bool) -> Scale {
        let (lo, hi) = (
            lo.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
            hi.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
        );
        if !(lo.is_finite() && hi.is_finite()) || hi < lo {
            return Scale::new(0.0, 1.0, max_labels, integer);
        }
        let max_labels = max_labels.max(2);
        let mut step = nice_ticks(lo, hi, max_labels, integer).step;
        if !(step.is_finite() && step > 0.0) {
            step = 1.0;
        }
        while step.is_finite() {
            let first = (lo / step).floor();
            let last = ((hi / step).ceil()).max(first + 1.0);
            if last - first < max_labels as f64 {
                let (a, b) = (first * step + 0.0, last * step + 0.0);
                let ticks = nice_ticks(a, b, (last - first) as usize + 1, integer);
                return Scale {
                    bounds: [a, b],
                    labels: ticks.labels,
                };
            }
            step = next_step(step);
        }
        Scale {
            bounds: [lo, hi.max(lo + 1.0)],
            labels: Vec::new(),
        }
    }

    /// The scale of `values` (none: `0..=1`).
    pub fn of(values: impl Iterator<Item = f64>, max_labels: usize, integer: bool) -> Scale {
        match range(values) {
            Some((lo, hi)) => Scale::new(lo, hi, max_labels, integer),
            None => Scale::new(0.0, 1.0, max_labels, integer),
        }
    }

    /// The scale of `values` widened by [`PADDING`] of their span on each side (of the
    /// value, for a single one), so that points drawn at the extremes sit inside the plot
    /// rather than on its edges: for charts of points (a point per run), not of lines.
    pub fn padded(values: impl Iterator<Item = f64>, max_labels: usize, integer: bool) -> Scale {
        let Some((lo, hi)) = range(values) else {
            return Scale::new(0.0, 1.0, max_labels, integer);
        };
        let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
        let pad = PADDING * span;
        Scale::new(lo - pad, hi + pad, max_labels, integer)
    }

    /// The ratatui axis, titled `title` (empty: none).
    pub fn axis<'a>(&self, title: &'a str) -> Axis<'a> {
        let axis = Axis::default()
            .bounds(self.bounds)
            .labels(self.labels.clone());
        if title.is_empty() {
            axis
        } else {
            axis.title(title)
        }
    }
}

/// The share of the data's span [`Scale::padded`] adds on each side.
pub const PADDING: f64 = 0.05;

/// The smallest and largest finite value of `values`, if any.
fn range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    (lo <= hi).then_some((lo, hi))
}

/// The next larger step of the 1, 2, 5 × 10^k sequence.
fn next_step(step: f64) -> f64 {
    let decade = 10f64.powf(step.log10().floor());
    match (step / decade).round() as u32 {
        1 => 2.0 * decade,
        2 => 5.0 * decade,
        _ => 10.0 * decade,
    }
}

/// Most y labels a plot `rows` high holds with a blank row between two.
pub fn y_labels(rows: u16) -> usize {
    usize::from(rows).div_ceil(2).clamp(2, 6)
}

/// Most x labels a plot `width` wide holds with labels of about `label_width` characters
/// and two blanks between.
pub fn x_labels(width: u16, label_width: usize) -> usize {
    (usize::from(width) / (label_width + 2)).clamp(2, 8)
}

/// The legend's spans: each name in its colour after a line mark (`━`), or, `short`, the
/// name alone with `…MTL` cut to `…`; a marker's name (`┊ EM`) already shows its mark.
fn legend_spans<'a>(entries: &[(&'a str, Style)], short: bool) -> Vec<Span<'a>> {
    entries
        .iter()
        .flat_map(|&(name, style)| {
            let bold = style.add_modifier(Modifier::BOLD);
            let mut spans = Vec::new();
            if short {
                spans.push(Span::styled(name.strip_suffix("MTL").unwrap_or(name), bold));
            } else if name.starts_with(['┊', '•', '█']) {
                spans.push(Span::styled(name, bold));
            } else {
                spans.push(Span::styled("━ ", style));
                spans.push(Span::styled(name, bold));
            }
            spans.push(Span::raw(" "));
            spans
        })
        .collect()
}

/// Draws a bordered chart panel titled `long` (or `short` where that does not fit) with
/// its legend on the top border, right of the title, and returns the inside, where the
/// chart goes: the legend never covers data and costs no row. Where title and legend do
/// not fit side by side the legend's names shorten, and where they still do not the
/// legend takes the first row inside.
pub fn with_legend(
    frame: &mut Frame,
    area: Rect,
    (long, short): (&str, &str),
    entries: &[(&str, Style)],
) -> Rect {
    let width = usize::from(area.width).saturating_sub(2);
    let fits = |title: &str, spans: &[Span]| {
        title.chars().count() + 1 + spans.iter().map(|s| s.width()).sum::<usize>() <= width
    };
    let choices = [(long, false), (short, false), (long, true), (short, true)];
    let on_border = choices
        .iter()
        .find(|(title, shorten)| fits(title, &legend_spans(entries, *shorten)));
    let block = |title: &str| Block::bordered().title(title.to_string());
    match on_border {
        Some(&(title, shorten)) => {
            let legend = Line::from(legend_spans(entries, shorten)).right_aligned();
            let block = block(title).title_top(legend);
            let inner = block.inner(area);
            frame.render_widget(block, area);
            inner
        }
        None => {
            let block = block(short);
            let inner = block.inner(area);
            frame.render_widget(block, area);
            let [legend, chart] =
                Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
            frame.render_widget(
                Paragraph::new(Line::from(legend_spans(entries, true))),
                legend,
            );
            chart
        }
    }
}

/// The note of a chart without data: "waiting for data" while the run goes on, else
/// "no data".
pub fn empty_note(app: &App) -> &'static str {
    match app.snapshot.as_ref().map(|s| s.state) {
        Some(RunState::Done | RunState::Error) => "no data",
        _ => "waiting for data",
    }
}

/// Writes the empty-chart note in the middle of `area`.
pub fn render_empty(frame: &mut Frame, area: Rect, app: &App) {
    let [_, middle, _] = Layout::vertical([
        Constraint::Fill(1),
        Constraint::Length(1),
        Constraint::Fill(1),
    ])
    .areas(area);
    frame.render_widget(
        Paragraph::new(empty_note(app)).alignment(Alignment::Center),
        middle,
    );
}

/// The chart points ratatui can draw: non-finite ones dropped, the rest clamped to
/// ±[`DRAWABLE_MAX`] (ratatui's line drawing never ends on coordinates of order 1e307).
pub fn drawable(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| {
            (
                x.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
                y.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
            )
        })
        .collect()
}

/// The policy-iteration axis 1 … K (at least 1 … 2) of a chart `width` columns wide.
pub(super) fn iteration_scale(s: &Snapshot, width: u16) -> Scale {
    Scale::new(
        1.0,
        s.config.policy_iterations.max(2) as f64,
        x_labels(width.saturating_sub(8), 3),
        true,
    )
}

/// One method's line; a single point is drawn as a dot (a line through it draws nothing).
pub(super) fn line<'a>(data: &'a [(f64, f64)], style: Style) -> Dataset<'a> {
    Dataset::default()
        .marker(Marker::Braille)
        .graph_type(if data.len() < 2 {
            GraphType::Scatter
        } else {
            GraphType::Line
        })
        .style(style)
        .data(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scales_use_nice_ticks_that_cover_the_data() {
        let s = Scale::new(19_812.0, 20_040.0, 3, true);
        assert!(s.bounds[0] <= 19_812.0 && s.bounds[1] >= 20_040.0, "{s:?}");
        assert!(s.labels.len() <= 3, "{s:?}");
        let mut unique = s.labels.clone();
        unique.dedup();
        assert_eq!(unique, s.labels, "no two ticks share a label");
        // Counts get whole ticks.
        let k = Scale::new(1.0, 3.0, 6, true);
        assert_eq!(k.labels, ["1", "2", "3"]);
        assert_eq!(k.bounds, [1.0, 3.0]);
        // No "-0".
        let around = Scale::new(-0.004, 0.31, 4, false);
        assert!(
            around
                .labels
                .iter()
                .all(|l| l != "-0" && !l.starts_with("-0.0")),
            "{around:?}"
        );
        assert_eq!(around.labels, ["-0.2", "0.0", "0.2", "0.4"]);
        assert_eq!(next_step(0.5), 1.0);
        assert_eq!(next_step(20.0), 50.0);
        // One value: a range of one step.
        let one = Scale::new(5.0, 5.0, 4, true);
        assert!(
            one.bounds[0] <= 5.0 && one.bounds[1] > one.bounds[0],
            "{one:?}"
        );
        // Huge values stay finite.
        let huge = Scale::new(-1e307, 1e307, 3, false);
        assert!(huge.bounds.iter().all(|b| b.is_finite()), "{huge:?}");
        let none = Scale::of(std::iter::empty(), 3, false);
        assert_eq!(none.bounds, [0.0, 1.0]);
    }

    #[test]
    fn padded_scales_keep_the_extremes_off_the_edges() {
        for values in [[300.0, 350.0], [300.0, 300.0], [10.0, 100_000.0]] {
            let s = Scale::padded(values.into_iter(), 4, true);
            let [lo, hi] = s.bounds;
            let margin = PADDING * (values[1] - values[0]).max(1.0);
            assert!(
                lo <= values[0] - margin && hi >= values[1] + margin,
                "{values:?}: {s:?}"
            );
            assert!(s.labels.len() <= 4, "{s:?}");
        }
        assert_eq!(
            Scale::padded(std::iter::empty(), 3, false).bounds,
            [0.0, 1.0]
        );
    }

    #[test]
    fn label_counts_follow_the_cells() {
        assert_eq!(y_labels(6), 3);
        assert_eq!(y_labels(1), 2);
        assert_eq!(x_labels(30, 5), 4);
    }
}
