//! Rendering a [`Figure`] with plotters, to an SVG document ([`svg`]) or PNG bytes ([`png`]).
//!
//! Both backends draw the same elements. Series `i` gets colour `i` of the Okabe–Ito
//! palette (readable by colour-blind readers), marker `i` and dash pattern `i`, so methods
//! stay apart printed in grey-scale. Points that are not finite are left out (a line breaks
//! there), so a figure never holds a NaN coordinate. The legend goes into the corner of the
//! plot with the fewest points.

use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::{ComposedElement, DashedPathElement};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{Error, Result};
use crate::figures::{
    Figure, LineChart, Mark, PANEL_HEIGHT, PANEL_WIDTH, Panel, Point, Reference, Strip,
    TITLE_HEIGHT,
};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE_DEJAVU`), the bitmap
/// backend's only font: plotters' `ab_glyph` text needs a registered face.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The one font family every text names.
const FAMILY: &str = "sans-serif";

/// Okabe & Ito (2008), "Color Universal Design": blue, vermillion, bluish green, reddish
/// purple, orange, sky blue.
const PALETTE: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];

/// Dash and gap lengths in pixels of series `i % 3`; `None` is a solid line.
const DASHES: [Option<(i32, i32)>; 3] = [None, Some((10, 6)), Some((3, 4))];

/// Marker radius in pixels.
const MARKER: i32 = 5;

/// A point in pixels, relative to an element's anchor.
type BackendCoord = (i32, i32);

/// A marker: its fill and its outline, at a point of any coordinate system.
type MarkerElement<C, DB> =
    ComposedElement<C, DB, Polygon<BackendCoord>, PathElement<BackendCoord>>;

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Registers [`FONT`] as [`FAMILY`] once per process.
fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::Internal(
            "the embedded font is not a valid TrueType font".into(),
        ))
    }
}

fn drawing_failed(e: impl std::fmt::Display) -> Error {
    Error::Internal(format!("drawing a figure: {e}"))
}

/// The figure as an SVG document of [`Figure::size`].
pub fn svg(figure: &Figure) -> Result<String> {
    register_font()?;
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, figure.size()).into_drawing_area();
        draw(&root, figure).map_err(drawing_failed)?;
        root.present().map_err(drawing_failed)?;
    }
    Ok(out)
}

/// The figure as a PNG (8-bit RGB) of [`Figure::size`].
pub fn png(figure: &Figure) -> Result<Vec<u8>> {
    register_font()?;
    let (width, height) = figure.size();
    let mut rgb = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        draw(&root, figure).map_err(drawing_failed)?;
        root.present().map_err(drawing_failed)?;
    }
    let mut bytes = Vec::new();
    let mut encoder = ::png::Encoder::new(&mut bytes, width, height);
    encoder.set_color(::png::ColorType::Rgb);
    encoder.set_depth(::png::BitDepth::Eight);
    let encode = |e: ::png::EncodingError| Error::Internal(format!("encoding a PNG: {e}"));
    let mut writer = encoder.write_header().map_err(encode)?;
    writer.write_image_data(&rgb).map_err(encode)?;
    writer.finish().map_err(encode)?;
    Ok(bytes)
}

fn text_style(size: u32, pos: Pos) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK).pos(pos)
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, figure: &Figure) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (width, _) = root.dim_in_pixel();
    let top = Pos::new(HPos::Center, VPos::Top);
    let middle = width as i32 / 2;
    root.draw(&Text::new(
        figure.title.clone(),
        (middle, 10),
        text_style(26, top),
    ))?;
    root.draw(&Text::new(
        figure.subtitle.clone(),
        (middle, 42),
        text_style(17, top),
    ))?;
    let body = root.margin(TITLE_HEIGHT, 0, 0, 0);
    let cells = body.split_evenly((figure.rows(), figure.columns.max(1)));
    for (area, panel) in cells.iter().zip(&figure.panels) {
        match panel {
            Panel::Lines(chart) => draw_lines(area, chart)?,
            Panel::Strip(strip) => draw_strip(area, strip)?,
        }
    }
    Ok(())
}

/// `lo..hi` widened by `pad` of its length on both sides; a degenerate range becomes
/// `lo − 1 .. lo + 1`.
fn padded((lo, hi): (f64, f64), pad: f64) -> (f64, f64) {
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

/// The x and y ranges: every point with its error bar and every level, padded.
fn ranges(chart: &LineChart) -> ((f64, f64), (f64, f64)) {
    let empty = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut x, mut y) = (empty, empty);
    for p in drawn_points(chart) {
        x = extend(x, p.x);
        y = extend(extend(y, p.y), p.y);
        if p.se.is_finite() {
            y = extend(extend(y, p.y - p.se), p.y + p.se);
        }
    }
    for r in &chart.references {
        if let Reference::Level { y: level, .. } = r {
            y = extend(y, *level);
        }
    }
    let x = if chart.categories.is_empty() {
        padded(x, 0.04)
    } else {
        (0.5, chart.categories.len() as f64 + 0.5)
    };
    (x, padded(y, 0.08))
}

/// A tick label: integers as such, others with at most three significant decimals.
fn tick(v: f64) -> String {
    if v.abs() >= 1000.0 || v == v.round() {
        return format!("{v:.0}");
    }
    let text = format!("{v:.3}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The outline of marker `kind` around `(dx, dy)` and whether it is filled: filled circle,
/// triangle, square and plus, then hollow diamond and hollow inverted triangle.
fn marker_shape(kind: usize, (dx, dy): (i32, i32)) -> (Vec<(i32, i32)>, bool) {
    let r = MARKER;
    let circle = || {
        (0..16)
            .map(|k| {
                let a = f64::from(k) * std::f64::consts::PI / 8.0;
                (
                    (f64::from(r) * a.cos()).round() as i32,
                    (f64::from(r) * a.sin()).round() as i32,
                )
            })
            .collect()
    };
    let (points, filled): (Vec<(i32, i32)>, bool) = match kind % 6 {
        0 => (circle(), true),
        1 => (vec![(0, -r - 1), (r + 1, r), (-r - 1, r)], true),
        2 => (vec![(-r, -r), (r, -r), (r, r), (-r, r)], true),
        3 => {
            let t = 2;
            let plus = [
                (-t, -r - 1),
                (t, -r - 1),
                (t, -t),
                (r + 1, -t),
                (r + 1, t),
                (t, t),
                (t, r + 1),
                (-t, r + 1),
                (-t, t),
                (-r - 1, t),
                (-r - 1, -t),
                (-t, -t),
            ];
            (plus.to_vec(), true)
        }
        4 => (
            vec![(0, -r - 2), (r + 2, 0), (0, r + 2), (-r - 2, 0)],
            false,
        ),
        _ => (vec![(-r - 1, -r), (r + 1, -r), (0, r + 1)], false),
    };
    (
        points.into_iter().map(|(x, y)| (x + dx, y + dy)).collect(),
        filled,
    )
}

/// The two parts of a marker: its fill (the colour, or white for a hollow one) and its
/// outline.
fn marker_parts(
    kind: usize,
    offset: (i32, i32),
    colour: RGBColor,
) -> (Polygon<BackendCoord>, PathElement<BackendCoord>) {
    let (points, filled) = marker_shape(kind, offset);
    let fill = if filled {
        colour.filled()
    } else {
        WHITE.filled()
    };
    let mut outline = points.clone();
    outline.push(points[0]);
    (
        Polygon::new(points, fill),
        PathElement::new(outline, colour.stroke_width(2)),
    )
}

/// Marker `kind` at `at`, in `colour`.
fn marker<C, DB: DrawingBackend>(kind: usize, at: C, colour: RGBColor) -> MarkerElement<C, DB> {
    let (fill, outline) = marker_parts(kind, (0, 0), colour);
    EmptyElement::at(at) + fill + outline
}

/// A diamond outline of half-diagonal `r` around the origin.
fn diamond(r: i32, style: ShapeStyle) -> PathElement<(i32, i32)> {
    diamond_at(r, (0, 0), style)
}

/// A diamond outline of half-diagonal `r` around `(dx, dy)`.
fn diamond_at(r: i32, (dx, dy): (i32, i32), style: ShapeStyle) -> PathElement<(i32, i32)> {
    let corners = [(0, -r), (r, 0), (0, r), (-r, 0), (0, -r)];
    PathElement::new(
        corners
            .iter()
            .map(|&(x, y)| (x + dx, y + dy))
            .collect::<Vec<_>>(),
        style,
    )
}

/// The finite stretches of `points`, each as chart coordinates.
fn segments(points: &[Point]) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for p in points {
        match (p.is_finite(), out.last_mut()) {
            (true, Some(last)) => last.push((p.x, p.y)),
            (false, Some(last)) if !last.is_empty() => out.push(Vec::new()),
            _ => {}
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// ± 1 s.e. bars with caps, in `style`, for the finite points that have one.
fn error_bars<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    points: &[Point],
    style: ShapeStyle,
) -> DrawResult<DB> {
    let bars = points
        .iter()
        .filter(|p| p.is_finite() && p.se.is_finite() && p.se > 0.0);
    for p in bars {
        let (low, high) = ((p.x, p.y - p.se), (p.x, p.y + p.se));
        chart.draw_series(std::iter::once(PathElement::new(vec![low, high], style)))?;
        let cap = |at| EmptyElement::at(at) + PathElement::new(vec![(-4, 0), (4, 0)], style);
        chart.draw_series([cap(low), cap(high)])?;
    }
    Ok(())
}

/// Horizontal offsets of `count` series with markers, 1.2 % of the x range apart and
/// centred on 0, so that equal values (SCMTL = MCMTL when MCMTL finds one class) and their
/// error bars stay visible side by side.
fn dodge_offsets(count: usize, x: (f64, f64)) -> Vec<f64> {
    let step = 0.012 * (x.1 - x.0);
    let centre = (count as f64 - 1.0) / 2.0;
    (0..count).map(|j| (j as f64 - centre) * step).collect()
}

/// Everything drawn of a chart as points in its coordinates, for placing the legend: the
/// points, ten steps along each line segment, and each level across the x range.
fn ink(chart: &LineChart, x: (f64, f64)) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = drawn_points(chart).map(|p| (p.x, p.y)).collect();
    for series in chart.series.iter().filter(|s| s.mark != Mark::Markers) {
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
    for r in &chart.references {
        if let Reference::Level { y, .. } = r {
            out.extend((0..=20).map(|k| (x.0 + f64::from(k) / 20.0 * (x.1 - x.0), *y)));
        }
    }
    out
}

/// The legend box as fractions `(width, height)` of the plotting area: about 8.5 pixels a
/// character, 22 a line, in a panel of [`PANEL_WIDTH`] × [`PANEL_HEIGHT`] less its axes.
fn legend_box(chart: &LineChart) -> (f64, f64) {
    let entries = chart.series.len() + chart.references.len();
    let longest = chart
        .series
        .iter()
        .map(|s| s.name.chars().count())
        .chain(chart.references.iter().map(|r| r.name().chars().count()))
        .max()
        .unwrap_or(0);
    let plot = (
        f64::from(PANEL_WIDTH) - 120.0,
        f64::from(PANEL_HEIGHT) - 140.0,
    );
    (
        (8.5 * longest as f64 + 70.0) / plot.0,
        (22.0 * entries as f64 + 24.0) / plot.1,
    )
}

/// The legend's corner and the y range: the corner whose legend box covers the least ink;
/// when every corner covers some, the y range grows upward to leave an empty band for it.
fn legend_layout(
    chart: &LineChart,
    x: (f64, f64),
    y: (f64, f64),
) -> (SeriesLabelPosition, (f64, f64)) {
    let (w, h) = legend_box(chart);
    let points = ink(chart, x);
    let fraction = |(px, py): (f64, f64)| ((px - x.0) / (x.1 - x.0), (py - y.0) / (y.1 - y.0));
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

fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &LineChart,
) -> DrawResult<DB> {
    let (x, y) = ranges(chart);
    let (corner, y) = legend_layout(chart, x, y);
    let mut cc = ChartBuilder::on(area)
        .caption(&chart.caption, (FAMILY, 20))
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    let categories = &chart.categories;
    let category = |v: &f64| {
        let i = v.round();
        if (v - i).abs() < 1e-6 && i >= 1.0 {
            categories.get(i as usize - 1).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let number = |v: &f64| tick(*v);
    let mut mesh = cc.configure_mesh();
    mesh.x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .y_label_formatter(&number);
    if categories.is_empty() {
        mesh.x_label_formatter(&number);
    } else {
        mesh.x_labels(categories.len()).x_label_formatter(&category);
    }
    mesh.draw()?;
    if !chart.has_data() {
        let centre = Pos::new(HPos::Center, VPos::Center);
        let at = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
        cc.draw_series(std::iter::once(Text::new(
            "no data yet",
            at,
            text_style(18, centre),
        )))?;
        return Ok(());
    }
    let dodged = chart.series.iter().filter(|s| s.mark != Mark::Line).count();
    let mut dodge = dodge_offsets(dodged, x).into_iter();
    for (position, series) in chart.series.iter().enumerate() {
        let i = series.style.unwrap_or(position);
        let colour = PALETTE[i % PALETTE.len()];
        let style = colour.stroke_width(2);
        let shift = if series.mark == Mark::Line {
            0.0
        } else {
            dodge.next().unwrap_or(0.0)
        };
        let points: Vec<Point> = series
            .points
            .iter()
            .map(|p| Point {
                x: p.x + shift,
                ..*p
            })
            .collect();
        error_bars(&mut cc, &points, colour.stroke_width(1))?;
        // A long trace stays solid: dashes on thousands of short steps read as noise.
        let dashes = match series.mark {
            Mark::Line => None,
            _ => DASHES[i % DASHES.len()],
        };
        if series.mark != Mark::Markers {
            for segment in segments(&points) {
                match dashes {
                    None => cc.draw_series(LineSeries::new(segment, style))?,
                    Some((dash, gap)) => {
                        cc.draw_series(DashedLineSeries::new(segment, dash, gap, style))?
                    }
                };
            }
        }
        let markers: Vec<(f64, f64)> = match series.mark {
            Mark::Line => Vec::new(),
            _ => points
                .iter()
                .filter(|p| p.is_finite())
                .map(|p| (p.x, p.y))
                .collect(),
        };
        let anno = cc
            .draw_series(markers.into_iter().map(|at| marker(i, at, colour)))?
            .label(series.name.clone());
        // The legend sample: a stretch of the line (if any) with the marker (if any).
        let line = vec![(0, 0), (24, 0)];
        match (series.mark, dashes) {
            (Mark::Markers, _) => anno.legend(move |at| marker(i, at, colour)),
            (Mark::Line, _) => {
                anno.legend(move |at| EmptyElement::at(at) + PathElement::new(line.clone(), style))
            }
            (Mark::LineAndMarkers, None) => anno.legend(move |at| {
                let (fill, outline) = marker_parts(i, (12, 0), colour);
                EmptyElement::at(at) + PathElement::new(line.clone(), style) + fill + outline
            }),
            (Mark::LineAndMarkers, Some((dash, gap))) => anno.legend(move |at| {
                let (fill, outline) = marker_parts(i, (12, 0), colour);
                EmptyElement::at(at)
                    + DashedPathElement::new(line.clone(), dash, gap, style)
                    + fill
                    + outline
            }),
        };
    }
    for reference in &chart.references {
        let ink = RGBColor(0, 0, 0);
        match reference {
            Reference::Points { name, points } => {
                error_bars(&mut cc, points, ink.stroke_width(2))?;
                let at: Vec<(f64, f64)> = points
                    .iter()
                    .filter(|p| p.is_finite())
                    .map(|p| (p.x, p.y))
                    .collect();
                let style = ink.stroke_width(2);
                cc.draw_series(
                    at.into_iter()
                        .map(|c| EmptyElement::at(c) + diamond(MARKER + 3, style)),
                )?
                .label(name.clone())
                .legend(move |c| EmptyElement::at(c) + diamond_at(MARKER + 3, (12, 0), style));
            }
            Reference::Level { name, y: level } => {
                let style = RGBColor(90, 90, 90).stroke_width(2);
                let line = vec![(x.0, *level), (x.1, *level)];
                cc.draw_series(DashedLineSeries::new(line, 14, 5, style))?
                    .label(name.clone())
                    .legend(move |(px, py)| {
                        DashedPathElement::new(vec![(px, py), (px + 24, py)], 14, 5, style)
                    });
            }
        }
    }
    cc.configure_series_labels()
        .position(corner)
        .margin(10)
        .legend_area_size(34)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .draw()
}

fn draw_strip<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, strip: &Strip) -> DrawResult<DB> {
    let tasks = strip
        .rows
        .iter()
        .map(|(_, row)| row.len())
        .max()
        .unwrap_or(0);
    let rows = strip.rows.len();
    // Column −2..0 holds the row labels, row `rows` the task numbers.
    let mut cc = ChartBuilder::on(area)
        .caption(&strip.caption, (FAMILY, 20))
        .margin(14)
        .build_cartesian_2d(-2.0..tasks.max(1) as f64, -0.2..rows as f64 + 1.0)?;
    let centre = Pos::new(HPos::Center, VPos::Center);
    let font = if tasks > 40 { 10 } else { 14 };
    let task_every = tasks.div_ceil(25).max(1);
    for t in (0..tasks).step_by(task_every) {
        let at = (t as f64 + 0.5, rows as f64 + 0.45);
        cc.draw_series(std::iter::once(Text::new(
            t.to_string(),
            at,
            text_style(font, centre),
        )))?;
    }
    cc.draw_series(std::iter::once(Text::new(
        "task",
        (-1.0, rows as f64 + 0.45),
        text_style(15, centre),
    )))?;
    for (r, (label, classes)) in strip.rows.iter().enumerate() {
        let y = (rows - 1 - r) as f64;
        cc.draw_series(std::iter::once(Text::new(
            label.clone(),
            (-1.0, y + 0.5),
            text_style(15, centre),
        )))?;
        for (t, class) in classes.iter().enumerate() {
            let fill = match class {
                Some(c) => PALETTE[c % PALETTE.len()].mix(0.6).filled(),
                None => RGBColor(220, 220, 220).filled(),
            };
            let (x0, y0) = (t as f64 + 0.04, y + 0.06);
            cc.draw_series(std::iter::once(Rectangle::new(
                [(x0, y0), (x0 + 0.92, y0 + 0.88)],
                fill,
            )))?;
            let text = class.map_or("–".to_string(), |c| format!("c{}", c + 1));
            if tasks <= 40 {
                cc.draw_series(std::iter::once(Text::new(
                    text,
                    (t as f64 + 0.5, y + 0.5),
                    text_style(font, centre),
                )))?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::Series;
    use crate::figures::tests::every_element;

    #[test]
    fn ticks_are_short() {
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(0.30000000000000004), "0.3");
        assert_eq!(tick(12345.6), "12346");
        assert_eq!(tick(-0.5), "-0.5");
    }

    #[test]
    fn ranges_cover_error_bars_and_levels() {
        let figure = every_element();
        let Panel::Lines(chart) = &figure.panels[0] else {
            unreachable!()
        };
        let ((x0, x1), (y0, y1)) = ranges(chart);
        assert!(x0 < 100.0 && x1 > 300.0);
        // 280 = 300 − 20 (lowest bar end), 2100 the highest point; padded by 8 %.
        let span = 2100.0 - 280.0;
        assert!((y0 - (280.0 - 0.08 * span)).abs() < 1e-9, "{y0}");
        assert!((y1 - (2100.0 + 0.08 * span)).abs() < 1e-9, "{y1}");
        assert_eq!(padded((5.0, 5.0), 0.1), (4.0, 6.0));
        assert_eq!(padded((f64::INFINITY, f64::NEG_INFINITY), 0.1), (0.0, 1.0));
    }

    #[test]
    fn dodging_centres_the_series() {
        assert_eq!(dodge_offsets(1, (0.0, 100.0)), [0.0]);
        let three = dodge_offsets(3, (0.0, 100.0));
        for (got, want) in three.iter().zip([-1.2, 0.0, 1.2]) {
            assert!((got - want).abs() < 1e-12, "{three:?}");
        }
    }

    #[test]
    fn nan_points_break_a_line() {
        let p = |y| Point::exact(1.0, y);
        let parts = segments(&[p(1.0), p(f64::NAN), p(2.0), p(3.0), p(f64::NAN)]);
        assert_eq!(parts, vec![vec![(1.0, 1.0)], vec![(1.0, 2.0), (1.0, 3.0)]]);
    }

    #[test]
    fn the_legend_avoids_the_crowded_corner() {
        let mut chart = LineChart::new("c", "x", "y");
        let points = (0..10)
            .map(|i| Point::exact(i as f64, 10.0 - i as f64))
            .collect();
        chart.series.push(Series::line("falling", points));
        let (x, y) = ranges(&chart);
        // A falling line fills the upper-left and lower-right corners.
        let (corner, same) = legend_layout(&chart, x, y);
        assert!(
            matches!(corner, SeriesLabelPosition::UpperRight),
            "{corner:?}"
        );
        assert_eq!(same, y);
        // A point in every corner: the range grows upward, the legend goes above the data.
        let mut crowded = LineChart::new("c", "x", "y");
        let corners = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0), (1.0, 1.0)];
        let points = corners.iter().map(|&(a, b)| Point::exact(a, b)).collect();
        crowded
            .series
            .push(Series::line("corners", points).marked(Mark::Markers));
        let (x, y) = ranges(&crowded);
        let (corner, grown) = legend_layout(&crowded, x, y);
        assert!(matches!(corner, SeriesLabelPosition::UpperRight));
        assert_eq!(grown.0, y.0);
        assert!(grown.1 > y.1);
    }

    #[test]
    fn nan_points_leave_no_nan_in_the_svg() {
        let svg = svg(&every_element()).unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..40]);
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn an_empty_chart_says_so() {
        let figure = Figure::single("t", "s", LineChart::new("c", "x", "y"));
        assert!(svg(&figure).unwrap().contains("no data yet"));
    }
}
