//! The colours of bmtl, defined once: one palette for the methods (STL, SCMTL, MCMTL and a
//! plain LSPI baseline), another for the classes, and an ordered one for series that are
//! neither (a line per M). The pictures (`figures`) and the terminal draw from here; each
//! colour has its 24-bit value and the nearest colour of the xterm 256-colour table, for
//! terminals without true colour.
//!
//! A leaf module: it knows no other part of the crate, so anything may use it.

/// A 24-bit colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rgb {
    /// Red, 0–255.
    pub red: u8,
    /// Green, 0–255.
    pub green: u8,
    /// Blue, 0–255.
    pub blue: u8,
}

impl Rgb {
    /// The colour `(red, green, blue)`.
    pub const fn new(red: u8, green: u8, blue: u8) -> Self {
        Rgb { red, green, blue }
    }

    /// The index of the nearest colour of the xterm 256-colour table's 6 × 6 × 6 cube
    /// (indices 16–231; channel levels 0, 95, 135, 175, 215, 255).
    pub fn xterm256(self) -> u8 {
        let level = |c: u8| -> u8 {
            let c = i32::from(c);
            (0..6u8)
                .min_by_key(|&i| (i32::from(CUBE_LEVELS[usize::from(i)]) - c).abs())
                .unwrap_or(0)
        };
        16 + 36 * level(self.red) + 6 * level(self.green) + level(self.blue)
    }

    /// Euclidean distance of the two colours in RGB space (0–441).
    pub fn distance(self, other: Rgb) -> f64 {
        let d = |a: u8, b: u8| f64::from(a) - f64::from(b);
        (d(self.red, other.red).powi(2)
            + d(self.green, other.green).powi(2)
            + d(self.blue, other.blue).powi(2))
        .sqrt()
    }
}

/// Channel levels of the xterm 256-colour cube.
const CUBE_LEVELS: [u8; 6] = [0, 95, 135, 175, 215, 255];

/// The methods' colours, in the order of their index (STL, SCMTL, MCMTL, LSPI): Okabe & Ito
/// (2008), "Color Universal Design" — blue, vermillion, bluish green, reddish purple —
/// which colour-blind readers tell apart; pictures add a marker and a dash per method so
/// that grey-scale prints do too.
pub const METHODS: [Rgb; 4] = [
    Rgb::new(0, 114, 178),
    Rgb::new(213, 94, 0),
    Rgb::new(0, 158, 115),
    Rgb::new(204, 121, 167),
];

/// The classes' colours, by shown (matched) label c1, c2, …: Paul Tol's "light" scheme
/// (light blue, orange, light yellow, pink, light cyan, mint, pear, olive), made for cells
/// with black text on them and far from every method colour.
pub const CLASSES: [Rgb; 8] = [
    Rgb::new(119, 170, 221),
    Rgb::new(238, 136, 102),
    Rgb::new(238, 221, 136),
    Rgb::new(255, 170, 187),
    Rgb::new(153, 221, 255),
    Rgb::new(68, 187, 153),
    Rgb::new(187, 204, 51),
    Rgb::new(170, 170, 0),
];

/// Colours of ordered series that are neither methods nor classes (one line per M): five
/// steps of the viridis map, dark purple to yellow-green, so that the order reads in the
/// colour.
pub const ORDERED: [Rgb; 5] = [
    Rgb::new(68, 1, 84),
    Rgb::new(59, 82, 139),
    Rgb::new(33, 145, 140),
    Rgb::new(94, 201, 98),
    Rgb::new(170, 200, 30),
];

/// The colour of reference values (the paper's numbers): black.
pub const REFERENCE: Rgb = Rgb::new(0, 0, 0);

/// The colour of method `index` (its position in the method list); cycles past the end.
pub fn method(index: usize) -> Rgb {
    METHODS[index % METHODS.len()]
}

/// The colour of class `label` (0-based shown label: 0 is c1); cycles past the end.
pub fn class(label: usize) -> Rgb {
    CLASSES[label % CLASSES.len()]
}

/// The colour of the `index`-th ordered series; cycles past the end.
pub fn ordered(index: usize) -> Rgb {
    ORDERED[index % ORDERED.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Smallest distance between two colours of `a` and `b` (pairs of one colour with
    /// itself left out).
    fn closest(a: &[Rgb], b: &[Rgb]) -> f64 {
        a.iter()
            .flat_map(|x| b.iter().map(move |y| (x, y)))
            .filter(|(x, y)| x != y)
            .map(|(x, y)| x.distance(*y))
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn methods_and_classes_never_share_a_colour() {
        // 60 of 441: two colours this far apart do not read as one on a chart.
        assert!(closest(&METHODS, &METHODS) > 60.0);
        assert!(closest(&CLASSES, &CLASSES) > 40.0);
        assert!(closest(&METHODS, &CLASSES) > 60.0);
        for colour in METHODS.iter().chain(&CLASSES) {
            assert!(colour.distance(REFERENCE) > 60.0, "{colour:?}");
            assert!(
                colour.distance(Rgb::new(255, 255, 255)) > 60.0,
                "{colour:?}"
            );
        }
    }

    #[test]
    fn terminal_colours_stay_apart_too() {
        let methods: Vec<u8> = METHODS.iter().map(|c| c.xterm256()).collect();
        let classes: Vec<u8> = CLASSES.iter().map(|c| c.xterm256()).collect();
        let mut all: Vec<u8> = methods.iter().chain(&classes).copied().collect();
        all.sort_unstable();
        all.dedup();
        assert_eq!(
            all.len(),
            METHODS.len() + CLASSES.len(),
            "{methods:?} {classes:?}"
        );
    }

    #[test]
    fn the_xterm_cube_maps_its_own_corners_and_levels() {
        assert_eq!(Rgb::new(0, 0, 0).xterm256(), 16);
        assert_eq!(Rgb::new(255, 255, 255).xterm256(), 231);
        assert_eq!(Rgb::new(255, 0, 0).xterm256(), 196);
        // 0, 114, 178 → levels 0, 1 (95 is nearer than 135), 3 (175).
        assert_eq!(METHODS[0].xterm256(), 16 + 6 + 3);
    }

    #[test]
    fn lookups_cycle() {
        assert_eq!(method(4), METHODS[0]);
        assert_eq!(class(9), CLASSES[1]);
        assert_eq!(ordered(5), ORDERED[0]);
    }
}
