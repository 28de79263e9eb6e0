//! The geometry of drawn lines, before any backend sees them: the finite stretches of a
//! series, clipped to the plot's range (Liang–Barsky), then cut at sharp turns. The cut
//! is there because plotters strokes a thick polyline as one polygon whose inner corner
//! at a turn of almost 180° lies far from the line (a one-sweep spike of a trace would
//! otherwise paint a long needle across the next panel).

use crate::figures::Point;

/// A point of a chart, in its coordinates.
pub type XY = (f64, f64);

/// The rectangle `[x.0, x.1] × [y.0, y.1]` of a chart's ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// The x range.
    pub x: (f64, f64),
    /// The y range.
    pub y: (f64, f64),
}

impl Bounds {
    /// Whether `(x, y)` lies inside (edges included).
    pub fn contains(&self, (x, y): XY) -> bool {
        x >= self.x.0 && x <= self.x.1 && y >= self.y.0 && y <= self.y.1
    }
}

/// The finite stretches of `points`, each as chart coordinates; a point that is not
/// finite breaks the line.
pub fn segments(points: &[Point]) -> Vec<Vec<XY>> {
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

/// The part of the segment `a`–`b` inside `bounds` (Liang & Barsky 1984), or `None`.
fn clip_segment(a: XY, b: XY, bounds: &Bounds) -> Option<(XY, XY)> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    // p·t ≤ q for each of the four edges: left, right, bottom, top.
    let edges = [
        (-dx, a.0 - bounds.x.0),
        (dx, bounds.x.1 - a.0),
        (-dy, a.1 - bounds.y.0),
        (dy, bounds.y.1 - a.1),
    ];
    for (p, q) in edges {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then(|| {
        let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
        (at(t0), at(t1))
    })
}

/// `line` clipped to `bounds`: the pieces that stay inside, in order. A lone point is
/// kept if it lies inside.
pub fn clip(line: &[XY], bounds: &Bounds) -> Vec<Vec<XY>> {
    if line.len() == 1 {
        return if bounds.contains(line[0]) {
            vec![line.to_vec()]
        } else {
            Vec::new()
        };
    }
    let mut out: Vec<Vec<XY>> = Vec::new();
    let mut joined = false;
    for w in line.windows(2) {
        match clip_segment(w[0], w[1], bounds) {
            Some((a, b)) => {
                match out.last_mut() {
                    Some(piece) if joined && piece.last() == Some(&a) => piece.push(b),
                    _ => out.push(vec![a, b]),
                }
                // The next segment continues this piece only if this one ended uncut.
                joined = b == w[1];
            }
            None => joined = false,
        }
    }
    out
}

/// A point on the canvas.
type Pixel = (i32, i32);
/// A unit direction of travel.
type Heading = (f64, f64);

/// `line` (with its points in pixels, `pixels`, one per point) cut into pieces wherever it
/// turns back by more than 150°; consecutive points on the same pixel count as one.
pub fn split_sharp_turns(line: &[XY], pixels: &[(i32, i32)]) -> Vec<Vec<XY>> {
    // cos 150°: a turn sharper than this has an inner corner more than 2 stroke widths
    // away from the line.
    const SHARPEST: f64 = -0.866;
    let mut out: Vec<Vec<XY>> = Vec::new();
    let mut piece: Vec<XY> = Vec::new();
    let mut last: Option<(Pixel, Option<Heading>)> = None;
    for (&point, &pixel) in line.iter().zip(pixels) {
        let Some((previous, heading)) = last else {
            piece.push(point);
            last = Some((pixel, None));
            continue;
        };
        if pixel == previous {
            continue;
        }
        let d = (
            f64::from(pixel.0 - previous.0),
            f64::from(pixel.1 - previous.1),
        );
        let length = d.0.hypot(d.1);
        let direction = (d.0 / length, d.1 / length);
        if let Some(h) = heading
            && h.0 * direction.0 + h.1 * direction.1 < SHARPEST
        {
            let start = piece.last().copied();
            out.push(std::mem::take(&mut piece));
            piece.extend(start);
        }
        piece.push(point);
        last = Some((pixel, Some(direction)));
    }
    out.push(piece);
    out.retain(|p| !p.is_empty());
    out
}

/// Horizontal offsets of `count` series with markers, 1.2 % of the x range apart and
/// centred on 0, so that equal values (SCMTL = MCMTL when MCMTL finds one class) and their
/// error bars stay visible side by side.
pub fn dodge_offsets(count: usize, x: (f64, f64)) -> Vec<f64> {
    let step = 0.012 * (x.1 - x.0);
    let centre = (count as f64 - 1.0) / 2.0;
    (0..count).map(|j| (j as f64 - centre) * step).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const UNIT: Bounds = Bounds {
        x: (0.0, 1.0),
        y: (0.0, 1.0),
    };

    #[test]
    fn nan_points_break_a_line() {
        let p = |y| Point::exact(1.0, y);
        let parts = segments(&[p(1.0), p(f64::NAN), p(2.0), p(3.0), p(f64::NAN)]);
        assert_eq!(parts, vec![vec![(1.0, 1.0)], vec![(1.0, 2.0), (1.0, 3.0)]]);
    }

    #[test]
    fn a_line_leaving_and_reentering_is_cut_at_the_edges() {
        // Up through the top edge at x = 0.25, back in at x = 0.75.
        let line = [(0.0, 0.5), (0.5, 1.5), (1.0, 0.5)];
        let pieces = clip(&line, &UNIT);
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0], [(0.0, 0.5), (0.25, 1.0)]);
        assert_eq!(pieces[1], [(0.75, 1.0), (1.0, 0.5)]);
        // Inside throughout: one piece, unchanged.
        let inside = [(0.1, 0.1), (0.5, 0.9), (0.9, 0.1)];
        let kept = clip(&inside, &UNIT);
        assert_eq!(kept.len(), 1, "{kept:?}");
        // The same points, to rounding (a point is recomputed from its segment).
        for (a, b) in kept[0].iter().zip(&inside) {
            assert!(
                (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12,
                "{kept:?}"
            );
        }
        assert_eq!(kept[0].len(), inside.len());
        // Outside throughout, and lone points.
        assert!(clip(&[(2.0, 2.0), (3.0, 2.0)], &UNIT).is_empty());
        assert!(clip(&[(2.0, 0.5)], &UNIT).is_empty());
        assert_eq!(clip(&[(0.5, 0.5)], &UNIT), vec![vec![(0.5, 0.5)]]);
        // Every clipped point lies inside.
        let wild = [(-3.0, 0.2), (0.5, 9.0), (0.6, -4.0), (2.0, 0.5)];
        for piece in clip(&wild, &UNIT) {
            assert!(piece.iter().all(|&p| UNIT.contains(p)), "{piece:?}");
        }
    }

    #[test]
    fn a_spike_is_cut_at_its_tip_and_a_gentle_turn_is_not() {
        let line = [(0.0, 0.0), (1.0, 0.0), (1.1, 1.0), (1.2, 0.0), (2.0, 0.0)];
        let pixels = [(0, 300), (100, 300), (101, 100), (102, 300), (200, 300)];
        let pieces = split_sharp_turns(&line, &pixels);
        // Cut at the tip (a turn of ≈ 179°); the right angles at its foot stay joined.
        assert_eq!(pieces.len(), 2, "{pieces:?}");
        assert_eq!(pieces[0], line[..3]);
        assert_eq!(pieces[1], line[2..]);
        let gentle = [(0, 0), (10, 0), (20, 10), (30, 30)];
        assert_eq!(split_sharp_turns(&line[..4], &gentle).len(), 1);
    }

    #[test]
    fn dodging_centres_the_series() {
        assert_eq!(dodge_offsets(1, (0.0, 100.0)), [0.0]);
        let three = dodge_offsets(3, (0.0, 100.0));
        for (got, want) in three.iter().zip([-1.2, 0.0, 1.2]) {
            assert!((got - want).abs() < 1e-12, "{three:?}");
        }
    }
}
