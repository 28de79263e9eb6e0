//! Tests of `figures.rs`.

use super::*;
use crate::dashboard::snapshot::tests::{assign, sample};
use crate::dashboard::snapshot::{HistoryEntry, Improvement, TaskRecord};
use crate::figures::tests::assert_renders;
use crate::model::ModelSettings;

/// [`sample`] with two policy iterations and finished runs at N = 300 (two) and 350.
fn with_history() -> Snapshot {
    let mut snapshot = sample();
    for k in 1..=2 {
        let scores = MethodScores {
            iteration: k,
            stl: 100.0 * k as f64,
            scmtl: 300.0,
            mcmtl: 310.0,
            lspi: None,
        };
        snapshot.balanced_steps.push(scores);
        snapshot.mse_improvement.push(Improvement {
            iteration: k,
            scmtl: 0.4,
            mcmtl: 0.5,
        });
    }
    for (samples, stl) in [(300, 800.0), (300, 900.0), (350, 1000.0)] {
        snapshot.history.push(HistoryEntry {
            seed: 0,
            samples_per_task: samples,
            tau: 2.0,
            model: ModelSettings::paper(),
            balanced_steps: MethodScores {
                iteration: 10,
                stl,
                scmtl: 2000.0,
                mcmtl: 2100.0,
                lspi: None,
            },
            ari: Some(1.0),
        });
    }
    snapshot
}

#[test]
fn the_dashboard_figure_has_every_chart() {
    let snapshot = with_history();
    let figure = dashboard_figure(&snapshot);
    assert_eq!(figure.panels.len(), 6);
    // Two traces (MCMTL), MSE improvement (2), balanced steps (3), history (3).
    assert_eq!(figure.legend_entries().len(), 1 + 1 + 2 + 3 + 3);
    assert_renders(&figure);
    let Panel::Lines(history) = &figure.panels[5] else {
        panic!("the last panel is the history")
    };
    let stl: Vec<(f64, f64)> = history.series[0]
        .points
        .iter()
        .map(|p| (p.x, p.y))
        .collect();
    // A point per run: both runs at N = 300, not their mean, and no error bars.
    assert_eq!(stl, [(300.0, 800.0), (300.0, 900.0), (350.0, 1000.0)]);
    assert!(history.series[0].points.iter().all(|p| p.se.is_nan()));
    let Panel::Strip(strip) = &figure.panels[2] else {
        panic!("the third panel is the strip")
    };
    assert_eq!(strip.rows[0].1, [Some(0), Some(0)]);
    assert_eq!(strip.rows[1].1, [Some(0), Some(1)]);
    let Panel::Lines(improvement) = &figure.panels[3] else {
        panic!("the fourth panel is the MSE improvement")
    };
    // Fractions 0.4 and 0.5 drawn as percent.
    assert_eq!(improvement.series[0].points[0].y, 40.0);
    assert_eq!(improvement.series[1].points[0].y, 50.0);
}

/// `#RRGGBB` of method `index`, as the SVG writes it.
fn method_fill(index: usize) -> String {
    let c = crate::palette::METHODS[index];
    format!("#{:02X}{:02X}{:02X}", c.red, c.green, c.blue)
}

/// How many polygons of the SVG of `chart` alone are filled with `fill` (markers and
/// their legend samples).
fn filled_polygons(chart: LineChart, fill: &str) -> usize {
    let figure = Figure::single("t", "s", chart);
    let svg = crate::figures::svg(&figure).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("polygon") && n.attribute("fill") == Some(fill))
        .count()
}

#[test]
fn runs_at_the_same_n_are_drawn_apart_and_models_never_pooled() {
    let mut snapshot = with_history();
    // Three STL markers (800 and 900 at N = 300, 1000 at N = 350) and the legend's.
    let stl = method_fill(Method::Stl.index());
    assert_eq!(filled_polygons(history_chart(&snapshot), &stl), 3 + 1);
    let mut other = snapshot.history[0].clone();
    other.model = ModelSettings::extended();
    other.balanced_steps.stl = 850.0;
    snapshot.history.push(other);
    let chart = history_chart(&snapshot);
    let names: Vec<&str> = chart.series.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "STL · paper",
            "SCMTL · paper",
            "MCMTL · paper",
            "STL · extended",
            "SCMTL · extended",
            "MCMTL · extended"
        ]
    );
    let extended = &chart.series[3].points;
    assert_eq!(
        (extended.len(), extended[0].x, extended[0].y),
        (1, 300.0, 850.0)
    );
    let marks: Vec<Mark> = chart.series.iter().map(|s| s.mark).collect();
    assert_eq!(marks[..3], [Mark::Markers; 3]);
    assert_eq!(marks[3..], [Mark::HollowMarkers; 3]);
    // The extended run is hollow: still three filled STL markers.
    assert_eq!(filled_polygons(chart.clone(), &stl), 3 + 1);
    assert_renders(&Figure::single("t", "s", chart));
}

/// The fill colours of the strip's cells (class colours), in drawing order: the found
/// row, then the true row.
fn strip_fills(svg: &str) -> Vec<String> {
    let classes: Vec<String> = crate::palette::CLASSES
        .iter()
        .map(|c| format!("#{:02X}{:02X}{:02X}", c.red, c.green, c.blue))
        .collect();
    let doc = roxmltree::Document::parse(svg).unwrap();
    doc.descendants()
        .filter(|n| n.has_tag_name("rect"))
        .filter_map(|n| n.attribute("fill"))
        .filter(|f| classes.iter().any(|c| c == f))
        .map(String::from)
        .collect()
}

#[test]
fn a_perfect_recovery_draws_found_as_true() {
    let mut snapshot = sample();
    snapshot.tasks.truncate(1);
    let task = snapshot.tasks[0].clone();
    // True classes 1 1 0 0 1, found 0 0 1 1 0: the same partition under other names.
    snapshot.tasks = [1, 1, 0, 0, 1]
        .map(|true_class| TaskRecord {
            true_class,
            ..task.clone()
        })
        .to_vec();
    assign(&mut snapshot, &[0, 0, 1, 1, 0]);
    let figure = dashboard_figure(&snapshot);
    let Panel::Strip(strip) = &figure.panels[2] else {
        panic!("the third panel is the strip")
    };
    let truth: Vec<Option<usize>> = [1, 1, 0, 0, 1].map(Some).to_vec();
    assert_eq!(strip.rows[0].1, truth);
    assert_eq!(strip.rows[1].1, truth);
    let fills = strip_fills(&crate::figures::svg(&figure).unwrap());
    assert_eq!(fills.len(), 10);
    assert_eq!(fills[..5], fills[5..]);
    assert_renders(&figure);
}

#[test]
fn the_class_trace_stays_in_its_panel() {
    // 20 000 sweeps at K = 2 with one-sweep jumps to 3 (the default run's trace):
    // thinned, each jump is a needle of one point.
    let mut snapshot = with_history();
    snapshot.gibbs_trace = (1..=20_000)
        .map(|sweep| TraceEntry {
            sweep,
            policy_iteration: 1 + sweep / 2000,
            outer: 1,
            classes: if sweep % 1770 == 0 { 3 } else { 2 },
            log_joint: 6800.0 + if sweep % 1770 == 0 { 40.0 } else { 0.0 },
        })
        .collect();
    let figure = dashboard_figure(&snapshot);
    assert_renders(&figure);
    let layout = crate::figures::render_layout(&figure);
    // The K axis counts: whole, distinct ticks that include both levels.
    let labels = &layout[1].y.labels;
    assert!(
        labels.iter().all(|l| l.parse::<u32>().is_ok()),
        "{labels:?}"
    );
    assert!(labels.windows(2).all(|w| w[0] != w[1]), "{labels:?}");
    assert!(labels.contains(&"2".to_string()) && labels.contains(&"3".to_string()));
}

#[test]
fn the_regression_figure_is_one_fit_in_bars_without_empty_classes() {
    let mut snapshot = sample();
    snapshot.config.scenario = Scenario::Regression;
    snapshot.class_mse = [
        (0, 6, 0.4, 0.2, 0.1),
        (1, 0, 0.0, 0.0, 0.0),
        (2, 4, 0.5, 0.25, 0.5),
        (3, 1, 0.5, 0.25, 0.5),
    ]
    .map(|(class, tasks, stl, scmtl, mcmtl)| ClassMse {
        class,
        tasks,
        stl,
        scmtl,
        mcmtl,
    })
    .to_vec();
    let figure = dashboard_figure(&snapshot);
    assert_eq!(figure.panels.len(), 5);
    let Panel::Lines(improvement) = &figure.panels[3] else {
        panic!("the fourth panel is the per-class improvement")
    };
    assert_eq!(
        improvement.categories,
        ["c1 (6 tasks)", "c3 (4 tasks)", "c4 (1 task)"]
    );
    assert!(!improvement.x_label.contains("policy iteration"));
    assert!(improvement.series.iter().all(|s| s.mark == Mark::Bars));
    let percent: Vec<f64> = improvement
        .series
        .iter()
        .flat_map(|s| &s.points)
        .map(|p| p.y)
        .collect();
    // SCMTL: 50 %, 50 % and 50 %; MCMTL: 75 %, 0 % and 0 %.
    assert_eq!(percent, [50.0, 50.0, 50.0, 75.0, 0.0, 0.0]);
    assert_renders(&figure);
}

#[test]
fn the_subtitle_gives_the_computing_time() {
    let mut snapshot = sample();
    snapshot.elapsed_seconds = 0.654;
    let figure = dashboard_figure(&snapshot);
    assert!(
        figure
            .subtitle
            .ends_with("policy iteration 1/10 · sweep 1 · computing time 0.7 s"),
        "{}",
        figure.subtitle
    );
}

#[test]
fn a_snapshot_before_the_first_sweep_renders() {
    let (config, seed) = crate::dashboard::config::RunConfig::default()
        .validate()
        .unwrap();
    assert_renders(&dashboard_figure(&Snapshot::new(seed, config, Vec::new())));
}

#[test]
fn long_traces_are_thinned_to_at_most_the_limit_keeping_the_last() {
    let kept: Vec<usize> = thinned(10).collect();
    assert_eq!(kept, (0..10).collect::<Vec<_>>());
    let kept: Vec<usize> = thinned(20_001).collect();
    assert!(kept.len() <= TRACE_POINTS + 1, "{}", kept.len());
    assert_eq!(kept.last(), Some(&20_000));
    assert_eq!(thinned(0).count(), 0);
}

#[test]
fn export_writes_both_pictures_beside_the_snapshot() {
    let dir = crate::testing::temp_dir();
    let [svg, png] = export_figures(&sample(), dir.path()).unwrap();
    assert_eq!(
        svg.file_name().unwrap(),
        "bmtl-figures-run1-seed0-N300-extended-k1.svg"
    );
    assert_eq!(
        png.file_name().unwrap(),
        "bmtl-figures-run1-seed0-N300-extended-k1.png"
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let missing = dir.path().join("missing");
    let error = export_figures(&sample(), &missing).unwrap_err().to_string();
    assert!(
        error.contains("bmtl-figures-run1-seed0-N300-extended-k1.svg"),
        "{error}"
    );
}
