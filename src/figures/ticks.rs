//! Axis ticks by the nice-number rule: steps of 1, 2 or 5 × 10^k, at whole multiples of
//! the step, at most a given number of them; integer steps only for counts (K, M, N). The
//! labels carry exactly the decimals the step needs, so two ticks never share a label,
//! and no label reads "-0". Pictures use it; so can any other axis (a terminal chart).

/// Ticks of one axis: the values and their labels, one each, in increasing order.
#[derive(Debug, Clone, PartialEq)]
pub struct Ticks {
    /// The tick values: whole multiples of `step` inside the range.
    pub values: Vec<f64>,
    /// The label of each value.
    pub labels: Vec<String>,
    /// The step between two ticks (1, 2 or 5 × 10^k).
    pub step: f64,
}

impl Ticks {
    /// No ticks (an axis without data).
    pub fn none() -> Self {
        Ticks {
            values: Vec::new(),
            labels: Vec::new(),
            step: f64::NAN,
        }
    }

    /// The label of the tick nearest `value` (empty when there are none).
    pub fn label_at(&self, value: f64) -> &str {
        self.values
            .iter()
            .zip(&self.labels)
            .min_by(|a, b| (a.0 - value).abs().total_cmp(&(b.0 - value).abs()))
            .map_or("", |(_, l)| l.as_str())
    }

    /// The longest label in characters.
    pub fn widest(&self) -> usize {
        self.labels
            .iter()
            .map(|l| l.chars().count())
            .max()
            .unwrap_or(0)
    }
}

/// The nice ticks of `lo..=hi`: the smallest step of 1, 2 or 5 × 10^k (at least 1 when
/// `integer`) that gives at most `max_count` ticks (at least 2 asked for). A range that
/// is not finite, or empty, has none; a single value gets one tick.
pub fn nice_ticks(lo: f64, hi: f64, max_count: usize, integer: bool) -> Ticks {
    if !(lo.is_finite() && hi.is_finite()) || hi < lo {
        return Ticks::none();
    }
    let max_count = max_count.max(2);
    let span = hi - lo;
    let mut exponent = if span > 0.0 {
        (span / max_count as f64).log10().floor() as i32
    } else {
        0
    };
    if integer {
        exponent = exponent.max(0);
    }
    let step = loop {
        let candidate = [1.0, 2.0, 5.0]
            .iter()
            .map(|m| m * 10f64.powi(exponent))
            .find(|&step| count(lo, hi, step) <= max_count);
        match candidate {
            Some(step) => break step,
            None => exponent += 1,
        }
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // A whole multiple of the step, computed from its index so that no error builds up;
    // `+ 0.0` turns −0 into 0.
    let values: Vec<f64> = (first..=last).map(|i| i as f64 * step + 0.0).collect();
    let labels = labels(&values, step);
    Ticks {
        values,
        labels,
        step,
    }
}

/// Ticks in `lo..=hi` at multiples of `step`.
fn count(lo: f64, hi: f64, step: f64) -> usize {
    let first = (lo / step).ceil();
    let last = (hi / step).floor();
    if last < first {
        0
    } else {
        (last - first) as usize + 1
    }
}

/// Decimals that write every multiple of `step` exactly (step 0.05 → 2, 20 → 0).
fn decimals(step: f64) -> usize {
    let exponent = step.log10().floor() as i32;
    // 1, 2 and 5 × 10^k need −k decimals when k < 0.
    (-exponent).max(0) as usize
}

/// Labels of `values` (multiples of `step`): plain numbers with the decimals the step
/// needs; thousands as "k" and millions as "M" when the largest value is at least ten of
/// them and the step at least a tenth of one (so one decimal at most: "12.5k"), which
/// keeps them distinct and short.
fn labels(values: &[f64], step: f64) -> Vec<String> {
    let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let unit = [(1e6, "M"), (1e3, "k")]
        .into_iter()
        .find(|&(unit, _)| largest >= 10.0 * unit && step >= unit / 10.0);
    let (scale, suffix) = unit.unwrap_or((1.0, ""));
    let places = decimals(step / scale);
    values
        .iter()
        .map(|v| {
            let text = format!("{:.*}", places, v / scale);
            // No "-0", "-0.0", … and no "0k": a value that rounds to zero is zero.
            if text
                .trim_start_matches('-')
                .chars()
                .all(|c| c == '0' || c == '.')
            {
                text.trim_start_matches('-').to_string()
            } else {
                format!("{text}{suffix}")
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether `step` is 1, 2 or 5 × 10^k.
    fn is_nice(step: f64) -> bool {
        let exponent = step.log10().floor();
        let mantissa = step / 10f64.powf(exponent);
        [1.0, 2.0, 5.0, 10.0]
            .iter()
            .any(|m| (mantissa - m).abs() < 1e-9)
    }

    #[test]
    fn steps_are_one_two_or_five_times_a_power_of_ten() {
        let t = nice_ticks(0.0, 1.0, 6, false);
        assert_eq!(t.labels, ["0.0", "0.2", "0.4", "0.6", "0.8", "1.0"]);
        // 150 wide, 8 ticks at most: a step of 10 would give 16, 20 gives 8; below
        // 10 000, no "k" (it would need "28.08k").
        let t = nice_ticks(28_080.0, 28_230.0, 8, false);
        assert_eq!(t.step, 20.0);
        assert_eq!(t.labels[0], "28080");
        let t = nice_ticks(0.0, 25_000.0, 6, false);
        assert_eq!(t.labels, ["0", "5k", "10k", "15k", "20k", "25k"]);
        let t = nice_ticks(-3.5e6, 1.2e7, 5, false);
        assert_eq!(t.labels, ["0", "5M", "10M"]);
        let t = nice_ticks(-0.004, 0.004, 5, false);
        assert_eq!(t.labels, ["-0.004", "-0.002", "0.000", "0.002", "0.004"]);
    }

    #[test]
    fn every_range_gets_nice_distinct_ticks_within_the_budget() {
        let ranges = [
            (1.92, 3.08),
            (28_080.0, 28_230.0),
            (19_750.0, 20_050.0),
            (-0.004, 0.004),
            (-1.0, 1.0),
            (6770.0, 6940.0),
            (0.5, 10.5),
            (299.0, 301.0),
            (1e-7, 3e-7),
            (-3.5e6, 1.2e7),
        ];
        let negative_zero =
            |l: &str| l.starts_with('-') && l[1..].chars().all(|c| c == '0' || c == '.');
        for (lo, hi) in ranges {
            for max in [3, 5, 8, 10] {
                for integer in [false, true] {
                    let t = nice_ticks(lo, hi, max, integer);
                    let what = format!("{lo}..{hi}, {max}, {integer}: {t:?}");
                    assert!(is_nice(t.step), "{what}");
                    assert!(t.values.len() <= max, "{what}");
                    assert!(t.values.iter().all(|&v| v >= lo && v <= hi), "{what}");
                    if integer {
                        assert!(t.step >= 1.0, "{what}");
                        assert!(t.values.iter().all(|v| v.fract() == 0.0), "{what}");
                    }
                    let mut labels = t.labels.clone();
                    labels.sort();
                    labels.dedup();
                    assert_eq!(labels.len(), t.labels.len(), "{what}");
                    assert!(!t.labels.iter().any(|l| negative_zero(l)), "{what}");
                }
            }
        }
    }

    #[test]
    fn counts_get_integer_ticks() {
        // The K trace between 2 and 3 classes, padded.
        assert_eq!(nice_ticks(1.92, 3.08, 8, true).labels, ["2", "3"]);
        assert_eq!(
            nice_ticks(0.5, 20.5, 8, true).labels,
            ["5", "10", "15", "20"]
        );
    }

    #[test]
    fn degenerate_ranges() {
        assert_eq!(nice_ticks(5.0, 5.0, 5, false).labels, ["5"]);
        assert!(nice_ticks(1.0, 0.0, 5, false).values.is_empty());
        assert!(nice_ticks(f64::NAN, 1.0, 5, false).values.is_empty());
        let t = nice_ticks(0.0, 10.0, 5, false);
        assert_eq!(t.label_at(4.9), "5");
        assert_eq!(t.widest(), 2);
    }
}
