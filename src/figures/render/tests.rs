//! Tests of `render.rs`.

use super::frame::padded;
use super::*;
use crate::figures::tests::every_element;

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
fn limits_stop_the_axis_but_never_cut_data() {
    let mut chart = LineChart::new("c", "x", "%").limited(None, Some(100.0));
    chart.series.push(Series::line(
        "a",
        vec![Point::exact(1.0, 50.0), Point::exact(2.0, 99.0)],
    ));
    let (_, y) = ranges(&chart);
    assert!(y.1 > 100.0);
    assert_eq!(limit(&chart, y).1, 100.0);
    chart.series[0].points.push(Point::exact(3.0, 120.0));
    let (_, y) = ranges(&chart);
    assert_eq!(limit(&chart, y).1, y.1.min(120.0));
}

#[test]
fn bars_stand_side_by_side_within_their_category() {
    assert_eq!(bar_offset(0, 1), 0.0);
    let three: Vec<f64> = (0..3).map(|j| bar_offset(j, 3)).collect();
    assert!(
        (three[0] + 0.8 / 3.0).abs() < 1e-12 && three[1].abs() < 1e-12,
        "{three:?}"
    );
    // Bars reach down to 0: the y range holds it.
    let mut chart = LineChart::new("c", "class", "%");
    chart.categories = vec!["c1".into()];
    chart
        .series
        .push(Series::line("a", vec![Point::exact(1.0, 40.0)]).marked(Mark::Bars));
    assert!(ranges(&chart).1.0 < 0.0);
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
fn an_empty_chart_says_so_and_shows_no_ticks() {
    let mut chart = LineChart::new("c", "x", "y");
    chart.empty_note = "waiting for data".into();
    chart.series.push(Series::line("STL", Vec::new()));
    let figure = Figure::single("t", "s", chart);
    assert!(svg(&figure).unwrap().contains("waiting for data"));
    let layout = layout(&figure).unwrap();
    assert!(layout[0].x.values.is_empty() && layout[0].y.values.is_empty());
}
