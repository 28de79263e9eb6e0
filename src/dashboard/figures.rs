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
        Panel::Strip(assignment_strip(snapshot)),
    ];
    panels.extend(scenario_charts(snapshot).into_iter().map(Panel::Lines));
    Figure {
        title: figure_title(snapshot),
        subtitle: figure_subtitle(snapshot),
        panels,
        columns: 3,
    }
}

/// The cluster assignments found, with the true classes below where the run has them.
fn assignment_strip(snapshot: &Snapshot) -> Strip {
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
    if snapshot.config.has_true_classes() {
        strip.rows.push((
            "true".into(),
            snapshot.tasks.iter().map(|t| Some(t.true_class)).collect(),
        ));
    }
    strip
}

/// The charts of the run's scenario, after the Gibbs traces and the assignments.
fn scenario_charts(snapshot: &Snapshot) -> Vec<LineChart> {
    match snapshot.config.scenario {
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
    }
}

/// The figure's title: scenario (with a transitions run's file and feature map), seed and
/// state.
fn figure_title(snapshot: &Snapshot) -> String {
    let c = &snapshot.config;
    format!(
        "bmtl-tui · {}{} · seed {} · {}",
        c.scenario.name(),
        c.source
            .as_ref()
            .map_or(String::new(), |f| format!(" {} · φ {}", f.file, f.features)),
        snapshot.seed,
        snapshot.state.label()
    )
}

/// The figure's subtitle: model, τ, N, M, progress and computing time.
fn figure_subtitle(snapshot: &Snapshot) -> String {
    let c = &snapshot.config;
    format!(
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
    )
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
mod tests;
