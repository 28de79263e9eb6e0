//! Figures as pictures: a small description of a figure ([`Figure`]: panels of line or bar
//! charts with ± 1 s.e. error bars, reference markers, or a task × class strip) and its
//! rendering to SVG and PNG with plotters ([`render`]). Colours come from
//! [`crate::palette`], axis ticks from [`ticks`]; every line is clipped to its plot area
//! ([`geometry`]).
//!
//! This layer knows nothing of experiments: `experiment::reproduce` builds the paper's
//! figures from its reports and `dashboard::figures` the dashboard's charts from a
//! snapshot. The bitmap backend draws text with the DejaVu Sans font shipped in
//! `assets/fonts/` (embedded in the binary), so a machine without system fonts renders the
//! same PNG; the SVG names the generic `sans-serif` family.

mod geometry;
mod markers;
mod render;
pub mod ticks;

pub use render::{png, svg};

/// The layout of `figure`'s line charts (plot areas in pixels, ticks), for tests of the
/// pictures.
#[cfg(test)]
pub(crate) fn render_layout(figure: &Figure) -> Vec<render::ChartLayout> {
    render::layout(figure).expect("the figure renders")
}

/// One point of a series: `y` at `x`, with its standard error `se` (drawn as a ± 1 s.e.
/// bar; NaN or 0 draws no bar).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Abscissa.
    pub x: f64,
    /// Ordinate (the mean over runs).
    pub y: f64,
    /// Standard error of `y`.
    pub se: f64,
}

impl Point {
    /// A point without an error bar.
    pub fn exact(x: f64, y: f64) -> Self {
        Point { x, y, se: f64::NAN }
    }

    /// Whether the point can be drawn (finite `x` and `y`).
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// A line through the points with a marker on each.
    LineAndMarkers,
    /// Markers only (categories, or runs that are not a curve).
    Markers,
    /// Markers only, drawn hollow: a second group of points beside [`Mark::Markers`] in the
    /// same colours and shapes (the runs of another model).
    HollowMarkers,
    /// A line only (long traces).
    Line,
    /// A bar from 0 to each point (categories); the series of a chart stand side by side.
    Bars,
}

/// Where a series takes its colour, marker and dash from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// The method of this index (STL, SCMTL, MCMTL, LSPI): [`crate::palette::method`].
    Method(usize),
    /// The `i`-th of ordered series that are not methods (a line per M):
    /// [`crate::palette::ordered`].
    Ordered(usize),
}

/// A named series; its colour, marker and dash come from its [`Style`], so the methods
/// stay apart in grey-scale too.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<Point>,
    /// How it is drawn.
    pub mark: Mark,
    /// Its colour, marker and dash; `None` is the method of the series' position in its
    /// chart. A method keeps one style across panels this way.
    pub style: Option<Style>,
}

impl Series {
    /// A series drawn as a line with markers.
    pub fn line(name: impl Into<String>, points: Vec<Point>) -> Self {
        Series {
            name: name.into(),
            points,
            mark: Mark::LineAndMarkers,
            style: None,
        }
    }

    /// The same series drawn as `mark`.
    pub fn marked(self, mark: Mark) -> Self {
        Series { mark, ..self }
    }

    /// The same series in the style of method `index` ([`Style::Method`]).
    pub fn styled(self, index: usize) -> Self {
        Series {
            style: Some(Style::Method(index)),
            ..self
        }
    }

    /// The same series as the `index`-th ordered series ([`Style::Ordered`]).
    pub fn ordered(self, index: usize) -> Self {
        Series {
            style: Some(Style::Ordered(index)),
            ..self
        }
    }
}

/// A value the paper reports, drawn in black as hollow diamonds with their error bars
/// (`points`) or as a dashed horizontal line (`level`) when the paper gives no abscissa.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// Points at known abscissae.
    Points {
        /// The legend entry.
        name: String,
        /// The values.
        points: Vec<Point>,
    },
    /// A level without an abscissa (e.g. the end of a range the paper quotes).
    Level {
        /// The legend entry.
        name: String,
        /// The value.
        y: f64,
    },
}

impl Reference {
    /// The legend entry.
    pub fn name(&self) -> &str {
        match self {
            Reference::Points { name, .. } | Reference::Level { name, .. } => name,
        }
    }
}

/// A line chart: series against a numeric (or categorical) x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    /// Whether x counts something (N, M, a sweep): ticks at whole numbers only.
    pub x_integer: bool,
    /// Whether y counts something (classes K): ticks at whole numbers only.
    pub y_integer: bool,
    /// The range the quantity cannot leave (an improvement ≤ 100 %, at most 3000
    /// balanced steps): the axis stops there unless the data goes beyond.
    pub y_limits: (Option<f64>, Option<f64>),
    /// What an empty chart says: "no data", or "waiting for data" while a run goes on.
    pub empty_note: String,
    /// The panel's caption.
    pub caption: String,
    /// The x axis label.
    pub x_label: String,
    /// The y axis label.
    pub y_label: String,
    /// Names of the categories at x = 1, 2, … (a categorical axis), or empty.
    pub categories: Vec<String>,
    /// The series.
    pub series: Vec<Series>,
    /// The paper's values.
    pub references: Vec<Reference>,
}

impl LineChart {
    /// A chart with no series yet.
    pub fn new(caption: impl Into<String>, x_label: &str, y_label: &str) -> Self {
        LineChart {
            caption: caption.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            categories: Vec::new(),
            series: Vec::new(),
            references: Vec::new(),
            x_integer: false,
            y_integer: false,
            y_limits: (None, None),
            empty_note: "no data".into(),
        }
    }

    /// The same chart with integer ticks on x (`x`) and on y (`y`).
    pub fn counting(self, x: bool, y: bool) -> Self {
        LineChart {
            x_integer: x,
            y_integer: y,
            ..self
        }
    }

    /// The same chart with the quantity bounded to `lower..=upper`.
    pub fn limited(self, lower: Option<f64>, upper: Option<f64>) -> Self {
        LineChart {
            y_limits: (lower, upper),
            ..self
        }
    }

    /// Whether any series or reference point is finite (a level alone is not data).
    pub fn has_data(&self) -> bool {
        let references = self.references.iter().flat_map(|r| match r {
            Reference::Points { points, .. } => points.as_slice(),
            Reference::Level { .. } => &[],
        });
        self.series
            .iter()
            .flat_map(|s| &s.points)
            .chain(references)
            .any(Point::is_finite)
    }
}

/// A task × class strip: one row of coloured cells per labelling (e.g. the class found and
/// the true class), one column per task. A cell's colour and text come from its label
/// ([`crate::palette::class`], "c1" for 0): rows meant to be compared must use matched
/// labels, so that a perfect recovery shows the same cells in both rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Strip {
    /// The panel's caption.
    pub caption: String,
    /// `(row label, class of each task)`; `None` is a task not yet assigned.
    pub rows: Vec<(String, Vec<Option<usize>>)>,
}

/// One panel of a figure.
#[derive(Debug, Clone, PartialEq)]
pub enum Panel {
    /// A line chart.
    Lines(LineChart),
    /// A task × class strip.
    Strip(Strip),
}

/// A figure: a title, a subtitle (experiment, runs, seed, model) and panels on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The title.
    pub title: String,
    /// The second line under the title.
    pub subtitle: String,
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Panels per row (≥ 1).
    pub columns: usize,
}

impl Figure {
    /// A figure of one line chart.
    pub fn single(title: impl Into<String>, subtitle: impl Into<String>, chart: LineChart) -> Self {
        Figure {
            title: title.into(),
            subtitle: subtitle.into(),
            panels: vec![Panel::Lines(chart)],
            columns: 1,
        }
    }

    /// Rows of the panel grid.
    pub fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.columns.max(1)).max(1)
    }

    /// The picture's size in pixels, from the panel grid: 800 × 520 per panel plus the
    /// title band.
    pub fn size(&self) -> (u32, u32) {
        let columns = self.columns.clamp(1, self.panels.len().max(1)) as u32;
        (
            PANEL_WIDTH * columns,
            TITLE_HEIGHT + PANEL_HEIGHT * self.rows() as u32,
        )
    }

    /// Every legend entry of every panel (series and references), in drawing order; a
    /// chart without data shows its [`LineChart::empty_note`] and no legend.
    pub fn legend_entries(&self) -> Vec<&str> {
        self.panels
            .iter()
            .flat_map(|p| match p {
                Panel::Lines(c) if c.has_data() => c
                    .series
                    .iter()
                    .map(|s| s.name.as_str())
                    .chain(c.references.iter().map(Reference::name))
                    .collect::<Vec<_>>(),
                Panel::Lines(_) | Panel::Strip(_) => Vec::new(),
            })
            .collect()
    }
}

/// Width of one panel in pixels.
pub const PANEL_WIDTH: u32 = 800;
/// Height of one panel in pixels.
pub const PANEL_HEIGHT: u32 = 520;
/// Height of the title band in pixels.
pub const TITLE_HEIGHT: u32 = 70;

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Pixels a marker (radius 5, outline 2, diamond 8) or a cap may reach beyond the
    /// point it marks; a line clipped to its plot area stays within its half width.
    const INK_REACH: i32 = 10;

    /// The colours of series (methods and ordered series), as the SVG writes them.
    fn series_colours() -> Vec<String> {
        let hex = |c: &crate::palette::Rgb| format!("#{:02X}{:02X}{:02X}", c.red, c.green, c.blue);
        crate::palette::METHODS
            .iter()
            .chain(&crate::palette::ORDERED)
            .map(hex)
            .collect()
    }

    /// Whether `(x, y)` lies within one of the plot areas, give or take [`INK_REACH`].
    fn in_some_area(areas: &[render::ChartLayout], (x, y): (f64, f64)) -> bool {
        let reach = f64::from(INK_REACH);
        areas.iter().any(|l| {
            let (xs, ys) = &l.area;
            x >= f64::from(xs.start) - reach
                && x <= f64::from(xs.end) + reach
                && y >= f64::from(ys.start) - reach
                && y <= f64::from(ys.end) + reach
        })
    }

    /// The points of an SVG shape: a polyline's or polygon's points, a line's ends, a
    /// rectangle's corners, a circle's centre.
    fn shape_points(node: &roxmltree::Node) -> Vec<(f64, f64)> {
        let number = |name: &str| node.attribute(name).and_then(|v| v.parse::<f64>().ok());
        match node.tag_name().name() {
            "polyline" | "polygon" => node
                .attribute("points")
                .unwrap_or("")
                .split_whitespace()
                .filter_map(|pair| {
                    let (x, y) = pair.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect(),
            "line" => [("x1", "y1"), ("x2", "y2")]
                .iter()
                .filter_map(|(x, y)| Some((number(x)?, number(y)?)))
                .collect(),
            "rect" => match (number("x"), number("y"), number("width"), number("height")) {
                (Some(x), Some(y), Some(w), Some(h)) => vec![(x, y), (x + w, y + h)],
                _ => Vec::new(),
            },
            "circle" => match (number("cx"), number("cy")) {
                (Some(x), Some(y)) => vec![(x, y)],
                _ => Vec::new(),
            },
            _ => Vec::new(),
        }
    }

    /// Renders `figure` both ways and checks the pictures: the SVG parses as XML, shows each
    /// legend entry as often as the figure has it (one per series and reference) and has
    /// no NaN or infinite coordinate; every shape in a series colour lies inside a plot
    /// area, in the SVG and in the PNG's pixels alike; every axis has distinct tick labels,
    /// none "-0", each shown in the SVG; the PNG decodes to [`Figure::size`].
    pub fn assert_renders(figure: &Figure) {
        let svg = svg(figure).unwrap();
        let doc = roxmltree::Document::parse(&svg).expect("the SVG is valid XML");
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .map(str::trim)
            .collect();
        let entries = figure.legend_entries();
        for entry in &entries {
            let expected = entries.iter().filter(|e| *e == entry).count();
            let found = texts.iter().filter(|t| *t == entry).count();
            assert_eq!(found, expected, "legend entry {entry:?} in {texts:?}");
        }
        for node in doc.descendants() {
            for attribute in node.attributes() {
                let value = attribute.value();
                assert!(
                    !value.contains("NaN") && !value.contains("inf"),
                    "{}={value}",
                    attribute.name()
                );
            }
        }
        let layout = render::layout(figure).unwrap();
        let colours = series_colours();
        for node in doc.descendants() {
            let coloured = ["stroke", "fill"].iter().any(|a| {
                node.attribute(*a)
                    .is_some_and(|c| colours.iter().any(|s| s == c))
            });
            if coloured {
                for p in shape_points(&node) {
                    assert!(
                        in_some_area(&layout, p),
                        "{:?} at {p:?} outside every plot area",
                        node.tag_name()
                    );
                }
            }
        }
        for chart in &layout {
            for ticks in [&chart.x, &chart.y] {
                let mut labels = ticks.labels.clone();
                labels.sort();
                labels.dedup();
                assert_eq!(labels.len(), ticks.labels.len(), "{:?}", ticks.labels);
                for label in &ticks.labels {
                    let negative_zero =
                        label.starts_with('-') && label[1..].chars().all(|c| c == '0' || c == '.');
                    assert!(!negative_zero, "{label}");
                    assert!(
                        texts.contains(&label.as_str()),
                        "tick {label:?} in {texts:?}"
                    );
                }
            }
        }
        let png = png(figure).unwrap();
        let mut reader = ::png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .expect("the PNG decodes");
        let info = reader.info();
        let (width, height) = (info.width, info.height);
        assert_eq!((width, height), figure.size());
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        reader.next_frame(&mut pixels).unwrap();
        let series: Vec<[u8; 3]> = crate::palette::METHODS
            .iter()
            .chain(&crate::palette::ORDERED)
            .map(|c| [c.red, c.green, c.blue])
            .collect();
        for (k, rgb) in pixels.chunks_exact(3).enumerate() {
            if series.iter().any(|c| c == rgb) {
                let at = ((k as u32 % width) as f64, (k as u32 / width) as f64);
                assert!(
                    in_some_area(&layout, at),
                    "series ink {rgb:?} at pixel {at:?}, outside every plot area"
                );
            }
        }
    }

    /// A figure of every kind of element: two series (one with a NaN point and one single
    /// run), a reference of each kind, a categorical chart and a strip.
    pub fn every_element() -> Figure {
        let mut chart = LineChart::new("balanced steps", "N", "steps");
        chart.series.push(Series::line(
            "STL",
            vec![
                Point {
                    x: 100.0,
                    y: 300.0,
                    se: 20.0,
                },
                Point {
                    x: 200.0,
                    y: f64::NAN,
                    se: 1.0,
                },
                Point {
                    x: 300.0,
                    y: 800.0,
                    se: 35.0,
                },
            ],
        ));
        chart.series.push(Series::line(
            "SCMTL",
            vec![Point::exact(100.0, 400.0), Point::exact(300.0, 2100.0)],
        ));
        chart.references.push(Reference::Points {
            name: "paper".into(),
            points: vec![Point {
                x: 300.0,
                y: 1000.0,
                se: 50.0,
            }],
        });
        chart.references.push(Reference::Level {
            name: "paper, top of range".into(),
            y: 1500.0,
        });
        let mut classes = LineChart::new("per class", "class", "%");
        classes.categories = vec!["c1".into(), "c2".into()];
        classes.series.push(
            Series::line(
                "min",
                vec![
                    Point {
                        x: 1.0,
                        y: 40.0,
                        se: 1.0,
                    },
                    Point {
                        x: 2.0,
                        y: 70.0,
                        se: 1.0,
                    },
                ],
            )
            .marked(Mark::Markers),
        );
        let strip = Strip {
            caption: "classes".into(),
            rows: vec![
                ("found".into(), vec![Some(0), Some(1), None]),
                ("true".into(), vec![Some(1), Some(0), Some(0)]),
            ],
        };
        Figure {
            title: "Test figure".into(),
            subtitle: "runs 2 · seed 7 · model paper".into(),
            panels: vec![
                Panel::Lines(chart),
                Panel::Lines(classes),
                Panel::Strip(strip),
            ],
            columns: 2,
        }
    }

    #[test]
    fn the_size_follows_the_panel_grid() {
        let figure = every_element();
        assert_eq!(figure.rows(), 2);
        assert_eq!(
            figure.size(),
            (2 * PANEL_WIDTH, TITLE_HEIGHT + 2 * PANEL_HEIGHT)
        );
        let one = Figure::single("t", "s", LineChart::new("c", "x", "y"));
        assert_eq!(one.size(), (PANEL_WIDTH, TITLE_HEIGHT + PANEL_HEIGHT));
    }

    #[test]
    fn every_element_renders() {
        assert_renders(&every_element());
    }

    #[test]
    fn legend_entries_list_series_then_references() {
        assert_eq!(
            every_element().legend_entries(),
            ["STL", "SCMTL", "paper", "paper, top of range", "min"]
        );
    }
}
