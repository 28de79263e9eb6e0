//! Rendering a [`Figure`] with plotters, to an SVG document ([`svg`]) or PNG bytes ([`png`]).
//!
//! Both backends draw the same elements. A series takes its colour from
//! [`crate::palette`] by its [`Style`] (a method keeps its colour in every figure), and the
//! marker and dash pattern of the same index, so methods stay apart printed in grey-scale.
//! Ticks follow [`nice_ticks`] (integers for counts), as many as fit without touching.
//! Points that are not finite are left out (a line breaks there), so a figure never holds
//! a NaN coordinate; every line is clipped to its plot area and cut at sharp turns
//! ([`geometry`](super::geometry)). The legend goes into the corner of the plot with the
//! fewest points.

use std::ops::Range;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::error::{Error, Result};
use crate::figures::geometry::{Bounds, XY, clip, dodge_offsets, segments, split_sharp_turns};
use crate::figures::markers::{MARKER, diamond, diamond_at, marker, marker_parts};
use crate::figures::ticks::Ticks;
use crate::figures::{
    Figure, LineChart, Mark, PANEL_HEIGHT, PANEL_WIDTH, Panel, Point, Reference, Series, Strip,
    Style, TITLE_HEIGHT,
};
use crate::palette;

mod frame;
use frame::{axis_ticks, legend_layout, light_points, limit, ranges};

/// DejaVu Sans (Bitstream Vera licence, `assets/fonts/LICENSE_DEJAVU`), the bitmap
/// backend's only font: plotters' `ab_glyph` text needs a registered face.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The one font family every text names.
const FAMILY: &str = "sans-serif";

/// Dash and gap lengths in pixels of series `i % 3`; `None` is a solid line.
const DASHES: [Option<(i32, i32)>; 3] = [None, Some((10, 6)), Some((3, 4))];

/// Size of the tick labels in pixels, and the width of one of their characters (DejaVu
/// Sans digits advance 0.64 em).
const TICK_FONT: u32 = 15;
const TICK_CHAR: f64 = 9.6;

/// The plot area of a panel in pixels, about: the panel less its margins, caption and
/// axis label areas.
const PLOT: (f64, f64) = (
    PANEL_WIDTH as f64 - 2.0 * 14.0 - 78.0,
    PANEL_HEIGHT as f64 - 2.0 * 14.0 - 52.0 - 34.0,
);

/// A linear axis whose ticks (bold grid lines, labelled) and light grid lines are given,
/// rather than chosen by plotters.
struct Axis {
    linear: RangedCoordf64,
    ticks: Vec<f64>,
    light: Vec<f64>,
}

impl Axis {
    fn new(range: (f64, f64), ticks: &Ticks) -> Self {
        Axis {
            linear: (range.0..range.1).into(),
            ticks: ticks.values.clone(),
            light: light_points(ticks, range),
        }
    }
}

impl Ranged for Axis {
    type ValueType = f64;
    type FormatOption = DefaultFormatting;

    fn range(&self) -> Range<f64> {
        self.linear.range()
    }

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.linear.map(value, limit)
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            self.light.clone()
        } else {
            self.ticks.clone()
        }
    }
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis, Axis>>;
type DrawResult<T, DB> =
    std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Where a line chart was drawn: its plot area in pixels (x and y ranges of the backend)
/// and its ticks. The tests check the pictures against it.
#[derive(Debug, Clone)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) struct ChartLayout {
    /// The plot area, `(x pixels, y pixels)`.
    pub area: (Range<i32>, Range<i32>),
    /// Ticks of the x axis.
    pub x: Ticks,
    /// Ticks of the y axis.
    pub y: Ticks,
}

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
    Ok(render_svg(figure)?.0)
}

/// The SVG document and the layout of its line charts, in panel order.
fn render_svg(figure: &Figure) -> Result<(String, Vec<ChartLayout>)> {
    register_font()?;
    let mut out = String::new();
    let layout;
    {
        let root = SVGBackend::with_string(&mut out, figure.size()).into_drawing_area();
        layout = draw(&root, figure).map_err(drawing_failed)?;
        root.present().map_err(drawing_failed)?;
    }
    Ok((out, layout))
}

/// The layout of the figure's line charts, in panel order (the same in both backends).
#[cfg(test)]
pub(crate) fn layout(figure: &Figure) -> Result<Vec<ChartLayout>> {
    Ok(render_svg(figure)?.1)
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

/// A palette colour as plotters' colour.
pub(crate) fn colour(c: palette::Rgb) -> RGBColor {
    RGBColor(c.red, c.green, c.blue)
}

/// The colour of a series of `style`.
pub(crate) fn series_colour(style: Style) -> RGBColor {
    colour(match style {
        Style::Method(i) => palette::method(i),
        Style::Ordered(i) => palette::ordered(i),
    })
}

/// The marker and dash index of `style`.
fn style_index(style: Style) -> usize {
    match style {
        Style::Method(i) | Style::Ordered(i) => i,
    }
}

fn text_style(size: u32, pos: Pos) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK).pos(pos)
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
) -> DrawResult<Vec<ChartLayout>, DB> {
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
    let mut layout = Vec::new();
    for (area, panel) in cells.iter().zip(&figure.panels) {
        match panel {
            Panel::Lines(chart) => layout.push(draw_lines(area, chart)?),
            Panel::Strip(strip) => draw_strip(area, strip)?,
        }
    }
    Ok(layout)
}

fn draw_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    chart: &LineChart,
) -> DrawResult<ChartLayout, DB> {
    let (x, y) = ranges(chart);
    let (corner, y) = legend_layout(chart, x, y);
    let y = limit(chart, y);
    let (x_ticks, y_ticks) = axis_ticks(chart, x, y);
    let (x_axis, y_axis) = (Axis::new(x, &x_ticks), Axis::new(y, &y_ticks));
    let mut cc = ChartBuilder::on(area)
        .caption(&chart.caption, (FAMILY, 20))
        .margin(14)
        .x_label_area_size(52)
        .y_label_area_size(78)
        .build_cartesian_2d(x_axis, y_axis)?;
    let x_label = |v: &f64| x_ticks.label_at(*v).to_string();
    let y_label = |v: &f64| y_ticks.label_at(*v).to_string();
    cc.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style((FAMILY, TICK_FONT))
        .axis_desc_style((FAMILY, 16))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_label_formatter(&x_label)
        .y_label_formatter(&y_label)
        .draw()?;
    let layout = ChartLayout {
        area: cc.plotting_area().get_pixel_range(),
        x: x_ticks.clone(),
        y: y_ticks.clone(),
    };
    if !chart.has_data() {
        let centre = Pos::new(HPos::Center, VPos::Center);
        let at = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
        cc.draw_series(std::iter::once(Text::new(
            chart.empty_note.clone(),
            at,
            text_style(18, centre),
        )))?;
        return Ok(layout);
    }
    let bounds = Bounds { x, y };
    let dodged = chart
        .series
        .iter()
        .filter(|s| {
            matches!(
                s.mark,
                Mark::Markers | Mark::HollowMarkers | Mark::LineAndMarkers
            )
        })
        .count();
    let mut dodge = dodge_offsets(dodged, x).into_iter();
    let bars = chart.series.iter().filter(|s| s.mark == Mark::Bars).count();
    let mut bar = 0;
    for (position, series) in chart.series.iter().enumerate() {
        let style = series.style.unwrap_or(Style::Method(position));
        let shift = match series.mark {
            Mark::Line => 0.0,
            Mark::Bars => {
                bar += 1;
                bar_offset(bar - 1, bars)
            }
            Mark::Markers | Mark::HollowMarkers | Mark::LineAndMarkers => {
                dodge.next().unwrap_or(0.0)
            }
        };
        draw_series(&mut cc, series, style, shift, bars, &bounds)?;
    }
    draw_references(&mut cc, chart, &bounds)?;
    cc.configure_series_labels()
        .position(corner)
        .margin(10)
        .legend_area_size(34)
        .label_font((FAMILY, 15))
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(160, 160, 160))
        .draw()?;
    Ok(layout)
}

/// The centre of bar `j` of `count` side by side in a category, relative to it: the
/// bars share 80 % of the category's width.
fn bar_offset(j: usize, count: usize) -> f64 {
    let width = 0.8 / count.max(1) as f64;
    -0.4 + (j as f64 + 0.5) * width
}

/// ± 1 s.e. bars with caps, in `style`, for the finite points that have one, clipped to
/// `bounds`.
fn error_bars<'a, DB: DrawingBackend + 'a>(
    cc: &mut Chart<'a, DB>,
    points: &[Point],
    style: ShapeStyle,
    bounds: &Bounds,
) -> DrawResult<(), DB> {
    let bars = points
        .iter()
        .filter(|p| p.is_finite() && p.se.is_finite() && p.se > 0.0);
    for p in bars {
        let clamp = |v: f64| v.clamp(bounds.y.0, bounds.y.1);
        let (low, high) = ((p.x, clamp(p.y - p.se)), (p.x, clamp(p.y + p.se)));
        cc.draw_series(std::iter::once(PathElement::new(vec![low, high], style)))?;
        let cap = |at| EmptyElement::at(at) + PathElement::new(vec![(-4, 0), (4, 0)], style);
        cc.draw_series([cap(low), cap(high)])?;
    }
    Ok(())
}

/// One series: its error bars, its line (clipped, cut at sharp turns), its markers or
/// bars, and its legend entry. `shift` moves it sideways (dodging, or its place among
/// `bars` bar series).
fn draw_series<'a, DB: DrawingBackend + 'a>(
    cc: &mut Chart<'a, DB>,
    series: &Series,
    style: Style,
    shift: f64,
    bars: usize,
    bounds: &Bounds,
) -> DrawResult<(), DB> {
    let i = style_index(style);
    let colour = series_colour(style);
    let stroke = colour.stroke_width(2);
    let points: Vec<Point> = series
        .points
        .iter()
        .map(|p| Point {
            x: p.x + shift,
            ..*p
        })
        .collect();
    if series.mark == Mark::Bars {
        let half = 0.4 * 0.9 / bars.max(1) as f64;
        let rectangles: Vec<_> = points
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| {
                let clamp = |v: f64| v.clamp(bounds.y.0, bounds.y.1);
                Rectangle::new(
                    [(p.x - half, clamp(0.0)), (p.x + half, clamp(p.y))],
                    colour.filled(),
                )
            })
            .collect();
        cc.draw_series(rectangles)?
            .label(series.name.clone())
            .legend(move |(px, py)| {
                Rectangle::new([(px, py - 6), (px + 20, py + 6)], colour.filled())
            });
        return error_bars(cc, &points, BLACK.stroke_width(1), bounds);
    }
    error_bars(cc, &points, colour.stroke_width(1), bounds)?;
    // A long trace stays solid: dashes on thousands of short steps read as noise.
    let dashes = match series.mark {
        Mark::Line => None,
        _ => DASHES[i % DASHES.len()],
    };
    if !matches!(series.mark, Mark::Markers | Mark::HollowMarkers) {
        for segment in segments(&points) {
            for piece in clip(&segment, bounds) {
                let pixels: Vec<(i32, i32)> = piece.iter().map(|p| cc.backend_coord(p)).collect();
                for part in split_sharp_turns(&piece, &pixels) {
                    match dashes {
                        None => cc.draw_series(LineSeries::new(part, stroke))?,
                        Some((dash, gap)) => {
                            cc.draw_series(DashedLineSeries::new(part, dash, gap, stroke))?
                        }
                    };
                }
            }
        }
    }
    let markers: Vec<XY> = match series.mark {
        Mark::Line => Vec::new(),
        _ => points
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| (p.x, p.y))
            .filter(|&p| bounds.contains(p))
            .collect(),
    };
    let hollow = series.mark == Mark::HollowMarkers;
    let anno = cc
        .draw_series(markers.into_iter().map(|at| marker(i, hollow, at, colour)))?
        .label(series.name.clone());
    // The legend sample: a stretch of the line (if any) with the marker (if any).
    let line = vec![(0, 0), (24, 0)];
    match (series.mark, dashes) {
        (Mark::Markers | Mark::HollowMarkers | Mark::Bars, _) => {
            anno.legend(move |at| marker(i, hollow, at, colour))
        }
        (Mark::Line, _) => {
            anno.legend(move |at| EmptyElement::at(at) + PathElement::new(line.clone(), stroke))
        }
        (Mark::LineAndMarkers, None) => anno.legend(move |at| {
            let (fill, outline) = marker_parts(i, false, (12, 0), colour);
            EmptyElement::at(at) + PathElement::new(line.clone(), stroke) + fill + outline
        }),
        (Mark::LineAndMarkers, Some((dash, gap))) => anno.legend(move |at| {
            let (fill, outline) = marker_parts(i, false, (12, 0), colour);
            EmptyElement::at(at)
                + DashedPathElement::new(line.clone(), dash, gap, stroke)
                + fill
                + outline
        }),
    };
    Ok(())
}

/// The paper's values: black hollow diamonds with their error bars, dashed grey levels.
fn draw_references<'a, DB: DrawingBackend + 'a>(
    cc: &mut Chart<'a, DB>,
    chart: &LineChart,
    bounds: &Bounds,
) -> DrawResult<(), DB> {
    let ink = colour(palette::REFERENCE);
    for reference in &chart.references {
        match reference {
            Reference::Points { name, points } => {
                error_bars(cc, points, ink.stroke_width(2), bounds)?;
                let at: Vec<XY> = points
                    .iter()
                    .filter(|p| p.is_finite())
                    .map(|p| (p.x, p.y))
                    .filter(|&p| bounds.contains(p))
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
                let x = bounds.x;
                let line: Vec<XY> = clip(&[(x.0, *level), (x.1, *level)], bounds)
                    .into_iter()
                    .flatten()
                    .collect();
                cc.draw_series(DashedLineSeries::new(line, 14, 5, style))?
                    .label(name.clone())
                    .legend(move |(px, py)| {
                        DashedPathElement::new(vec![(px, py), (px + 24, py)], 14, 5, style)
                    });
            }
        }
    }
    Ok(())
}

fn draw_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    strip: &Strip,
) -> DrawResult<(), DB> {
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
                Some(c) => colour(palette::class(*c)).filled(),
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
mod tests;
