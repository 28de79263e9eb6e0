//! Tests of `report.rs`.

use super::*;

#[test]
fn cells_are_formatted_in_percent_with_significance_marks() {
    let s = MeanSe::of(&[0.5, 0.6, 0.7]);
    assert_eq!(format_cell(&s, Metric::Mcmtl), "60.00 ± 5.77");
    assert_eq!(format_cell(&s, Metric::McmtlMinusScmtl), "60.00 ± 5.77*");
    assert_eq!(
        format_cell(&MeanSe::of(&[4.0]), Metric::ClassesFound),
        "4.00"
    );
    let noisy = MeanSe::of(&[-0.01, 0.01, 0.001]);
    assert!(!format_cell(&noisy, Metric::OracleMinusMcmtl).ends_with('*'));
}

#[test]
fn metrics_sort_by_their_names() {
    let mut by_name = Metric::ALL;
    by_name.sort_by_key(|m| m.name());
    assert_eq!(by_name, Metric::ALL);
    assert!(Metric::ALL.windows(2).all(|w| w[0] < w[1]));
    for metric in Metric::ALL {
        let json = serde_json::to_string(&metric).unwrap();
        assert_eq!(json, format!("\"{}\"", metric.name()));
    }
}

#[test]
fn class_scopes_print_their_name_or_all() {
    let one = ClassScope::One("c2".into());
    assert_eq!(serde_json::to_string(&one).unwrap(), "\"c2\"");
    assert_eq!(ClassScope::All.to_string(), "all");
}
