//! Markers of the pictures: a filled circle, triangle, square and plus, then a hollow
//! diamond and a hollow inverted triangle (series `i` takes marker `i`), and the hollow
//! diamond of the paper's reference values; any marker may be drawn hollow (white inside).

use plotters::element::ComposedElement;
use plotters::prelude::*;

/// Marker radius in pixels.
pub const MARKER: i32 = 5;

/// A point in pixels, relative to an element's anchor.
type BackendCoord = (i32, i32);

/// A marker: its fill and its outline, at a point of any coordinate system.
pub type MarkerElement<C, DB> =
    ComposedElement<C, DB, Polygon<BackendCoord>, PathElement<BackendCoord>>;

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

/// The two parts of a marker: its fill (the colour, or white for a hollow one, and for
/// any marker drawn `hollow`) and its outline.
pub fn marker_parts(
    kind: usize,
    hollow: bool,
    offset: (i32, i32),
    colour: RGBColor,
) -> (Polygon<BackendCoord>, PathElement<BackendCoord>) {
    let (points, filled) = marker_shape(kind, offset);
    let fill = if filled && !hollow {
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

/// Marker `kind` at `at`, in `colour`; white inside if `hollow`.
pub fn marker<C, DB: DrawingBackend>(
    kind: usize,
    hollow: bool,
    at: C,
    colour: RGBColor,
) -> MarkerElement<C, DB> {
    let (fill, outline) = marker_parts(kind, hollow, (0, 0), colour);
    EmptyElement::at(at) + fill + outline
}

/// A diamond outline of half-diagonal `r` around the origin.
pub fn diamond(r: i32, style: ShapeStyle) -> PathElement<(i32, i32)> {
    diamond_at(r, (0, 0), style)
}

/// A diamond outline of half-diagonal `r` around `(dx, dy)`.
pub fn diamond_at(r: i32, (dx, dy): (i32, i32), style: ShapeStyle) -> PathElement<(i32, i32)> {
    let corners = [(0, -r), (r, 0), (0, r), (-r, 0), (0, -r)];
    PathElement::new(
        corners
            .iter()
            .map(|&(x, y)| (x + dx, y + dy))
            .collect::<Vec<_>>(),
        style,
    )
}
