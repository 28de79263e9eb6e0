//! What a chart's frame spans before anything is drawn: the axis ranges from the data
//! (padded, within the chart's limits), the ticks that fit without touching, the light
//! grid, and the legend's corner — the one with the least ink under it, or a band made
//! for it above the data.

use plotters::prelude::SeriesLabelPosition;

use crate::figures::geometry::{XY, segments};
use crate::figures::render::{PLOT, TICK_CHAR};
use crate::figures::ticks::{Ticks, nice_ticks};
use crate::figures::{LineChart, Mark, Point, Reference};

/// `lo..hi` widened by `pad` of its length on both sides; a degenerate range becomes
/// `lo − 1 .. lo + 1`.
pub(super) fn padded((lo, hi): (f64, f64), pad: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= f64::EPSILON * lo.abs().max(1.0) {
        return (lo - 1.0, lo + 1.0);
    }
    (lo - pad * span, hi + pad * span)
}

fn extend((lo, hi): (f64, f64), v: f64) -> (f64, f64) {
    if v.is_finite() {
        (lo.min(v), hi.max(v))
    } else {
        (lo, hi)
    }
}

/// The drawn points of a chart (series and reference points), finite only.
fn drawn_points(chart: &LineChart) -> impl Iterator<Item = &Point> {
    let references = chart.references.iter().flat_map(|r| match r {
        Reference::Points { points, .. } => points.as_slice(),
        Reference::Level { .. } => &[],
    });
    chart
        .series
        .iter()
        .flat_map(|s| &s.points)
        .chain(references)
        .filter(|p| p.is_finite())
}

/// The x and y extents of the data: every point with its error bar, every level, and 0
/// when there are bars.
fn extents(chart: &LineChart) -> ((f64, f64), (f64, f64)) {
    let empty = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut x, mut y) = (empty, empty);
    for p in drawn_points(chart) {
        x = extend(x, p.x);
        y = extend(y, p.y);
        if p.se.is_finite() {
            y = extend(extend(y, p.y - p.se), p.y + p.se);
        }
    }
    for r in &chart.references {
        if let Reference::Level { y: level, .. } = r {
            y = extend(y, *level);
        }
    }
    if chart.series.iter().any(|s| s.mark == Mark::Bars) {
        y = extend(y, 0.0);
    }
    (x, y)
}

/// The x and y ranges: the extents, padded.
pub(super) fn ranges(chart: &LineChart) -> ((f64, f64), (f64, f64)) {
    let (x, y) = extents(chart);
    let x = if chart.categories.is_empty() {
        padded(x, 0.04)
    } else {
        (0.5, chart.categories.len() as f64 + 0.5)
    };
    (x, padded(y, 0.08))
}

/// `y` kept within the chart's limits, but never cutting off its data.
pub(super) fn limit(chart: &LineChart, y: (f64, f64)) -> (f64, f64) {
    let (_, data) = extents(chart);
    let (lower, upper) = chart.y_limits;
    let lo = lower.map_or(y.0, |l| y.0.max(l.min(data.0)));
    let hi = upper.map_or(y.1, |u| y.1.min(u.max(data.1)));
    (lo, hi)
}

/// The ticks of both axes: as many nice ticks as the plot holds without two labels
/// touching (x: the widest label plus a gap; y: 45 pixels a tick); the categories on a
/// categorical axis; none on an empty chart.
pub(super) fn axis_ticks(chart: &LineChart, x: (f64, f64), y: (f64, f64)) -> (Ticks, Ticks) {
    if !chart.has_data() {
        return (Ticks::none(), Ticks::none());
    }
    let y_ticks = nice_ticks(y.0, y.1, (PLOT.1 / 45.0) as usize, chart.y_integer);
    let x_ticks = if chart.categories.is_empty() {
        let mut budget = 10;
        loop {
            let t = nice_ticks(x.0, x.1, budget, chart.x_integer);
            let needed = t.values.len() as f64 * (t.widest() as f64 * TICK_CHAR + 24.0);
            if needed <= PLOT.0 || budget <= 2 {
                break t;
            }
            budget -= 1;
        }
    } else {
        Ticks {
            values: (1..=chart.categories.len()).map(|i| i as f64).collect(),
            labels: chart.categories.clone(),
            step: 1.0,
        }
    };
    (x_ticks, y_ticks)
}

/// Light grid lines: fifths of the tick step inside `range` (none without ticks).
pub(super) fn light_points(ticks: &Ticks, range: (f64, f64)) -> Vec<f64> {
    if !ticks.step.is_finite() || ticks.values.len() < 2 {
        return Vec::new();
    }
    let step = ticks.step / 5.0;
    let first = (range.0 / step).ceil() as i64;
    let last = (range.1 / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// Everything drawn of a chart as points in its coordinates, for placing the legend: the
/// points, ten steps along each line segment and each bar, and each level across the x
/// range.
fn ink(chart: &LineChart, x: (f64, f64)) -> Vec<XY> {
    let mut out: Vec<XY> = drawn_points(chart).map(|p| (p.x, p.y)).collect();
    for series in &chart.series {
        match series.mark {
            Mark::Markers | Mark::HollowMarkers => {}
            Mark::Bars => {
                let tops = series.points.iter().filter(|p| p.is_finite());
                out.extend(tops.flat_map(|p| (0..10).map(|k| (p.x, p.y * f64::from(k) / 10.0))));
            }
            Mark::Line | Mark::LineAndMarkers => {
                for segment in segments(&series.points) {
                    for w in segment.windows(2) {
                        out.extend((1..10).map(|k| {
                            let t = f64::from(k) / 10.0;
                            (
                                w[0].0 + t * (w[1].0 - w[0].0),
                                w[0].1 + t * (w[1].1 - w[0].1),
                            )
                        }));
                    }
                }
            }
        }
    }
    for r in &chart.references {
        if let Reference::Level { y, .. } = r {
            out.extend((0..=20).map(|k| (x.0 + f64::from(k) / 20.0 * (x.1 - x.0), *y)));
        }
    }
    out
}

/// The legend box as fractions `(width, height)` of the plotting area: about 8.5 pixels a
/// character, 22 a line.
fn legend_box(chart: &LineChart) -> (f64, f64) {
    let entries = chart.series.len() + chart.references.len();
    let longest = chart
        .series
        .iter()
        .map(|s| s.name.chars().count())
        .chain(chart.references.iter().map(|r| r.name().chars().count()))
        .max()
        .unwrap_or(0);
    (
        (8.5 * longest as f64 + 70.0) / PLOT.0,
        (22.0 * entries as f64 + 24.0) / PLOT.1,
    )
}

/// The legend's corner and the y range: the corner whose legend box covers the least ink;
/// when every corner covers some, the y range grows upward to leave an empty band for it.
pub(super) fn legend_layout(
    chart: &LineChart,
    x: (f64, f64),
    y: (f64, f64),
) -> (SeriesLabelPosition, (f64, f64)) {
    let (w, h) = legend_box(chart);
    let points = ink(chart, x);
    let fraction = |(px, py): XY| ((px - x.0) / (x.1 - x.0), (py - y.0) / (y.1 - y.0));
    let corners = [
        (SeriesLabelPosition::UpperRight, 1.0 - w, 1.0 - h),
        (SeriesLabelPosition::UpperLeft, 0.0, 1.0 - h),
        (SeriesLabelPosition::LowerRight, 1.0 - w, 0.0),
        (SeriesLabelPosition::LowerLeft, 0.0, 0.0),
    ];
    let covered = |&(_, left, bottom): &(SeriesLabelPosition, f64, f64)| {
        points
            .iter()
            .map(|&p| fraction(p))
            .filter(|&(fx, fy)| fx >= left && fx <= left + w && fy >= bottom && fy <= bottom + h)
            .count()
    };
    let (best, count) = corners
        .iter()
        .map(|c| (c, covered(c)))
        .min_by_key(|&(_, n)| n)
        .unwrap_or((&corners[0], 0));
    if count == 0 || h >= 0.9 {
        return (best.0.clone(), y);
    }
    // Grow the top so that the old range fills the lower 1 − h of the new one.
    let top = y.0 + (y.1 - y.0) / (1.0 - h);
    (SeriesLabelPosition::UpperRight, (y.0, top))
}
