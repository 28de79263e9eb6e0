//! The dashboard's charts as one picture ([`dashboard_figure`]): the Gibbs trace (log joint
//! and K), the cluster assignments as a task × class strip (found classes under their
//! matched labels), and then for the pendulum the MSE improvement over STL and balanced
//! steps per policy iteration and the final balanced steps vs N of the finished runs; for
//! the regression scenario (one fit) the MSE improvement and the MSE per true class as
//! bars. Improvements are in percent; the subtitle gives the run's computing time (pauses
//! excluded, [`Snapshot::elapsed_seconds`]). Written by the dashboard's `p` key and by
//! `replay FILE --figures DIR` through [`export_figures`].

use std::path::{Path, PathBuf};

use crate::dashboard::config::{Scenario, tau_text};
use crate::dashboard::snapshot::{ClassMse, HistoryEntry, RunState, computing_time};
use crate::dashboard::snapshot::{MethodScores, Snapshot, TraceEntry};
use crate::error::Result;
use crate::experiment::files;
use crate::figures::{Figure, LineChart, Mark, Panel, Point, Series, Strip};
use crate::rl::{Estimator, Method};

/// Most points drawn of a Gibbs trace; longer traces are thinned evenly (the last sweep
/// always kept), which a 800-pixel-wide panel cannot tell apart.
pub const TRACE_POINTS: usize = 2000;

/// Every `stride`-th entry of `len` (and the last), `stride` chosen to keep at most
/// [`TRACE_POINTS`].
fn thinned(len: usize) -> impl Iterator<Item = usize> {
    let stride = len.div_ceil(TRACE_POINTS).max(1);
    (0..len)
        .step_by(stride)
        .chain((len > 0 && !(len - 1).is_multiple_of(stride)).then(|| len - 1))
}

fn trace_chart(
    snapshot: &Snapshot,
    caption: &str,
    y_label: &str,
    value: fn(&TraceEntry) -> f64,
) -> LineChart {
    let trace = &snapshot.gibbs_trace;
    let mut chart = waiting(
        snapshot,
        LineChart::new(caption, "Gibbs sweep (whole run)", y_label),
    );
    let points = thinned(trace.len())
        .map(|i| Point::exact(trace[i].sweep as f64, value(&trace[i])))
        .collect();
    let mcmtl = Method::Mcmtl;
    chart.series.push(
        Series::line(mcmtl.to_string(), points)
            .marked(Mark::Line)
            .styled(mcmtl.index()),
    );
    chart
}

/// `chart` with integer ticks on x and the note of an empty chart while the run goes on.
fn waiting(snapshot: &Snapshot, chart: LineChart) -> LineChart {
    let mut chart = chart.counting(true, false);
    if matches!(snapshot.state, RunState::Running | RunState::Paused) {
        chart.empty_note = "waiting for data".into();
    }
    chart
}

fn balanced_steps_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new(
            "balanced steps per policy iteration",
            "policy iteration",
            "balanced steps",
        ),
    )
    .limited(Some(0.0), None);
    let scores: Vec<&MethodScores> = snapshot.balanced_steps.iter().collect();
    for estimator in scored(&scores) {
        let points = scores
            .iter()
            .filter_map(|s| {
                Some(Point::exact(
                    s.iteration as f64,
                    method_score(s, estimator)?,
                ))
            })
            .collect();
        chart
            .series
            .push(Series::line(estimator.to_string(), points).styled(estimator.index()));
    }
    chart
}

/// The policy change of each method per policy iteration (`transitions` scenario), in
/// percent of the sample states.
fn policy_change_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new(
            "greedy actions changed per policy iteration",
            "policy iteration",
            "sample states changed (%)",
        ),
    )
    .limited(Some(0.0), Some(100.0));
    for method in Method::ALL {
        let points = snapshot
            .policy_change
            .iter()
            .map(|p| Point::exact(p.iteration as f64, 100.0 * p.named()[method.index()].1))
            .collect();
        chart
            .series
            .push(Series::line(method.to_string(), points).styled(method.index()));
    }
    chart
}

/// The estimators `scores` hold: STL, SCMTL, MCMTL, and lspi when any score has it.
fn scored(scores: &[&MethodScores]) -> Vec<Estimator> {
    Estimator::ALL
        .into_iter()
        .filter(|&e| e != Estimator::Lspi || scores.iter().any(|s| s.lspi.is_some()))
        .collect()
}

/// The y label of every MSE improvement: percent, at most 100.
const IMPROVEMENT: &str = "MSE improvement over STL (%)";

fn improvement_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new("MSE improvement vs STL", "policy iteration", IMPROVEMENT),
    )
    .limited(None, Some(100.0));
    for method in [Method::Scmtl, Method::Mcmtl] {
        let points = snapshot
            .mse_improvement
            .iter()
            .map(|i| {
                let y = if method == Method::Scmtl {
                    i.scmtl
                } else {
                    i.mcmtl
                };
                Point::exact(i.iteration as f64, 100.0 * y)
            })
            .collect();
        chart
            .series
            .push(Series::line(method.to_string(), points).styled(method.index()));
    }
    chart
}

fn method_score(s: &MethodScores, estimator: Estimator) -> Option<f64> {
    match estimator {
        Estimator::Bayesian(Method::Stl) => Some(s.stl),
        Estimator::Bayesian(Method::Scmtl) => Some(s.scmtl),
        Estimator::Bayesian(Method::Mcmtl) => Some(s.mcmtl),
        Estimator::Lspi => s.lspi,
    }
}

/// Final balanced steps vs N over the finished runs, a point per run (seeds are never
/// averaged) and a series per method and model (models are never pooled): the first
/// model's runs as filled markers, the next one's hollow, in the colours and shapes of the
/// methods; the series stand side by side at each N.
fn history_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new(
            "final balanced steps vs N, a point per run",
            "samples per task N",
            "balanced steps",
        ),
    )
    .limited(Some(0.0), None);
    let mut models: Vec<(String, Vec<&HistoryEntry>)> = Vec::new();
    for entry in &snapshot.history {
        let label = entry.model.label();
        match models.iter_mut().find(|(m, _)| *m == label) {
            Some((_, runs)) => runs.push(entry),
            None => models.push((label, vec![entry])),
        }
    }
    let named = models.len() > 1;
    for (i, (model, runs)) in models.iter().enumerate() {
        let scores: Vec<&MethodScores> = runs.iter().map(|r| &r.balanced_steps).collect();
        for estimator in scored(&scores) {
            let points = runs
                .iter()
                .filter_map(|r| {
                    let y = method_score(&r.balanced_steps, estimator)?;
                    Some(Point::exact(r.samples_per_task as f64, y))
                })
                .collect();
            let name = if named {
                format!("{estimator} · {model}")
            } else {
                estimator.to_string()
            };
            let mark = if i % 2 == 0 {
                Mark::Markers
            } else {
                Mark::HollowMarkers
            };
            chart.series.push(
                Series::line(name, points)
                    .marked(mark)
                    .styled(estimator.index()),
            );
        }
    }
    chart
}

/// The true classes that have tasks (an empty class has nothing to show), as categories
/// "c1 (n tasks)", "c2 (1 task)".
fn class_categories(snapshot: &Snapshot) -> (Vec<&ClassMse>, Vec<String>) {
    let classes: Vec<&ClassMse> = snapshot.class_mse.iter().filter(|c| c.tasks > 0).collect();
    let names = classes
        .iter()
        .map(|c| {
            let plural = if c.tasks == 1 { "" } else { "s" };
            format!("c{} ({} task{plural})", c.class + 1, c.tasks)
        })
        .collect();
    (classes, names)
}

fn class_value(c: &ClassMse, method: Method) -> f64 {
    match method {
        Method::Stl => c.stl,
        Method::Scmtl => c.scmtl,
        Method::Mcmtl => c.mcmtl,
    }
}

/// MSE of each method per true class (regression scenario), as bars.
fn class_mse_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new(
            "MSE vs the true weights, per true class",
            "true class",
            "MSE",
        ),
    );
    let (classes, names) = class_categories(snapshot);
    chart.categories = names;
    for method in Method::ALL {
        let points = classes
            .iter()
            .enumerate()
            .map(|(i, c)| Point::exact((i + 1) as f64, class_value(c, method)))
            .collect();
        chart.series.push(
            Series::line(method.to_string(), points)
                .marked(Mark::Bars)
                .styled(method.index()),
        );
    }
    chart
}

/// MSE improvement of SCMTL and MCMTL over STL per true class (regression scenario: one
/// fit), `(MSE_STL − MSE) / MSE_STL` of the class's mean MSEs, as bars.
fn class_improvement_chart(snapshot: &Snapshot) -> LineChart {
    let mut chart = waiting(
        snapshot,
        LineChart::new(
            "MSE improvement vs STL, per true class",
            "true class",
            IMPROVEMENT,
        ),
    )
    .limited(None, Some(100.0));
    let (classes, names) = class_categories(snapshot);
    chart.categories = names;
    for method in [Method::Scmtl, Method::Mcmtl] {
        let points = classes
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let y = 100.0 * (c.stl - class_value(c, method)) / c.stl;
                Point::exact((i + 1) as f64, y)
            })
            .collect();
        chart.series.push(
            Series::line(method.to_string(), points)
                .marked(Mark::Bars)
                .styled(method.index()),
        );
    }
    chart
}

/// The dashboard's charts of `snapshot` as one figure: six panels for the pendulum, five
/// for the regression scenario.
pub fn dashboard_figure(snapshot: &Snapshot) -> Figure {
    let c = &snapshot.config;
    let ari = snapshot.ari.map_or("–".to_string(), |a| format!("{a:.2}"));
    let mut strip = Strip {
        caption: format!(
            "cluster assignments · K {} · ARI {ari}",
            snapshot.class_count()
        ),
        rows: vec![(
            "found".into(),
            snapshot
                .tasks
                .iter()
                .map(|t| t.class.map(|c| snapshot.label_of(c)))
                .collect(),
        )],
    };
    if c.has_true_classes() {
        strip.rows.push((
            "true".into(),
            snapshot.tasks.iter().map(|t| Some(t.true_class)).collect(),
        ));
    }
    let mut panels = vec![
        Panel::Lines(trace_chart(
            snapshot,
            "Gibbs trace: log joint",
            "ln p(w, c | ψ, τ)",
            |e| e.log_joint,
        )),
        Panel::Lines(
            trace_chart(snapshot, "Gibbs trace: classes", "classes K", |e| {
                e.classes as f64
            })
            .counting(true, true),
        ),
        Panel::Strip(strip),
    ];
    let charts = match c.scenario {
        Scenario::Pendulum => [
            improvement_chart(snapshot),
            balanced_steps_chart(snapshot),
            history_chart(snapshot),
        ]
        .to_vec(),
        Scenario::Regression => {
            [class_improvement_chart(snapshot), class_mse_chart(snapshot)].to_vec()
        }
        Scenario::Transitions => vec![policy_change_chart(snapshot)],
    };
    panels.extend(charts.into_iter().map(Panel::Lines));
    Figure {
        title: format!(
            "bmtl-tui · {}{} · seed {} · {}",
            c.scenario.name(),
            c.source
                .as_ref()
                .map_or(String::new(), |f| format!(" {} · φ {}", f.file, f.features)),
            snapshot.seed,
            snapshot.state.label()
        ),
        subtitle: format!(
            "model {} · τ {} · N {} · M {} · {} · sweep {} · computing time {}",
            c.model.label(),
            tau_text(c.tau),
            c.samples_per_task,
            c.tasks,
            match c.scenario {
                Scenario::Pendulum | Scenario::Transitions => format!(
                    "policy iteration {}/{}",
                    snapshot.progress.policy_iteration, c.policy_iterations
                ),
                Scenario::Regression => "one fit".into(),
            },
            snapshot.progress.gibbs_sweep,
            computing_time(snapshot.elapsed_seconds)
        ),
        panels,
        columns: 3,
    }
}

/// The file stem `bmtl-figures-<key>`, beside the snapshot `bmtl-snapshot-<key>.json`
/// ([`Snapshot::file_key`]).
pub fn file_stem(snapshot: &Snapshot) -> String {
    format!("bmtl-figures-{}", snapshot.file_key())
}

/// Writes [`dashboard_figure`] of `snapshot` as `dir/<stem>.svg` and `.png` (atomically,
/// [`files::write_figure`]); returns the two paths.
pub fn export_figures(snapshot: &Snapshot, dir: &Path) -> Result<[PathBuf; 2]> {
    files::write_figure(dir, &file_stem(snapshot), &dashboard_figure(snapshot))
}

#[cfg(test)]
mod tests {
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
}
