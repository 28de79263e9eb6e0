//! The paper's pendulum figures from a [`PendulumReport`]: Fig. 5b (balanced steps vs N,
//! every estimator, `lspi` included, ± 1 s.e. bars), its paired differences against `lspi`
//! (± 1 s.e.), and Fig. 5c (area ratio vs M, the median over runs: at small M a few runs in
//! which STL barely balances make the mean tens of times the typical ratio, so the mean, in
//! `fig5c.csv` and the tables, would flatten every other M). The paper reports no numbers
//! for them (docs/model.md §8), so they carry no reference markers.

use crate::experiment::reproduce::pendulum::PendulumReport;
use crate::experiment::reproduce::pendulum::report::OVER_STL;
use crate::experiment::reproduce::pendulum::transfer::LEARNER_NAMES;
use crate::figures::{Figure, LineChart, Point, Series};
use crate::rl::{Estimator, Method};

/// The median of the finite `values` (the mean of the middle two for an even count); NaN
/// when none is finite.
fn median(values: &[f64]) -> f64 {
    let mut finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    finite.sort_by(f64::total_cmp);
    let n = finite.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => finite[n / 2],
        _ => (finite[n / 2 - 1] + finite[n / 2]) / 2.0,
    }
}

impl PendulumReport {
    /// The subtitle of every figure: experiment, runs, seed and model.
    fn figure_subtitle(&self) -> String {
        let c = &self.config;
        format!(
            "inverted pendulum (docs/model.md §8) · {} runs · seed {} · {} policy-iteration steps · model {}",
            c.runs,
            c.seed,
            c.iterations,
            c.model.label()
        )
    }

    fn fig5b_figure(&self) -> Figure {
        let rows = self.fig5b();
        let mut chart = LineChart::new(
            format!("M = {} tasks", self.config.tasks),
            "samples per task N",
            "balanced steps (at most 3000)",
        );
        for estimator in Estimator::ALL {
            let points = rows
                .iter()
                .map(|(n, row)| {
                    let s = &row[estimator.index()];
                    Point {
                        x: *n as f64,
                        y: s.mean,
                        se: s.se,
                    }
                })
                .collect();
            chart
                .series
                .push(Series::line(estimator.to_string(), points));
        }
        Figure::single(
            "Fig. 5b — balanced steps of the final policies",
            self.figure_subtitle(),
            chart,
        )
    }

    fn fig5b_minus_lspi_figure(&self) -> Figure {
        let rows = self.fig5b_minus_lspi();
        let mut chart = LineChart::new(
            format!("M = {} tasks, paired per run", self.config.tasks),
            "samples per task N",
            "balanced steps X − lspi",
        );
        for method in Method::ALL {
            let points = rows
                .iter()
                .map(|(n, row)| Point {
                    x: *n as f64,
                    y: row[method.index()].mean,
                    se: row[method.index()].se,
                })
                .collect();
            chart
                .series
                .push(Series::line(method.to_string(), points).styled(method.index()));
        }
        Figure::single(
            "Fig. 5b against lspi — paired differences in balanced steps",
            self.figure_subtitle(),
            chart,
        )
    }

    fn fig5c_figure(&self) -> Figure {
        let ns = &self.config.samples;
        let one_class = self
            .runs
            .iter()
            .flat_map(|r| &r.cells)
            .all(|c| c.mcmtl_classes == 1);
        let note = if one_class {
            " · MCMTL found one class in every run, so it equals SCMTL"
        } else {
            ""
        };
        let excluded = self
            .excluded_runs(Method::Stl.into(), &self.fig5c())
            .map_or(String::new(), |n| format!(" · {n}"));
        let mut chart = LineChart::new(
            format!("N ∈ [{}, {}]{note}{excluded}", ns[0], ns[ns.len() - 1]),
            "tasks M",
            "area ratio (A − A_STL) / A_STL, median over runs",
        )
        .counting(true, false);
        for (k, estimator) in OVER_STL.iter().enumerate() {
            let points = self
                .fig5c_runs()
                .iter()
                .map(|(m, row)| Point::exact(*m as f64, median(&row[k])))
                .collect();
            chart
                .series
                .push(Series::line(estimator.to_string(), points).styled(estimator.index()));
        }
        Figure::single(
            "Fig. 5c — area under balanced steps vs N, relative to STL",
            self.figure_subtitle(),
            chart,
        )
    }

    /// The figures of the run: `(file stem, figure)`.
    pub fn figures(&self) -> Vec<(&'static str, Figure)> {
        let mut out = Vec::new();
        if self.config.figure.has_5b() {
            out.push(("fig5b", self.fig5b_figure()));
            out.push(("fig5b_minus_lspi", self.fig5b_minus_lspi_figure()));
        }
        if self.config.figure.has_5c() {
            out.push(("fig5c", self.fig5c_figure()));
        }
        if self.config.transfer.is_some() {
            out.push(("transfer", self.transfer_figure()));
        }
        out
    }

    /// Balanced steps of the new tasks' final policies vs N_new, one line per learner
    /// (± 1 s.e.), with the training tasks named in the caption.
    fn transfer_figure(&self) -> Figure {
        let rows = self.transfer_rows();
        let c = &self.config;
        let mut chart = LineChart::new(
            format!(
                "new tasks learn alone (STL, lspi) or from M = {} training tasks at N = {}",
                c.tasks,
                c.samples[c.samples.len() - 1]
            ),
            "samples per new task N_new",
            "balanced steps of the new tasks (at most 3000)",
        );
        // Each learner in the style of the estimator it extends: STL, lspi, SCMTL, MCMTL.
        let styles = [
            Estimator::Bayesian(Method::Stl),
            Estimator::Lspi,
            Estimator::Bayesian(Method::Scmtl),
            Estimator::Bayesian(Method::Mcmtl),
        ];
        for (k, (name, style)) in LEARNER_NAMES.iter().zip(styles).enumerate() {
            let points = rows
                .iter()
                .map(|row| Point {
                    x: row.new_samples as f64,
                    y: row.balanced[k].mean,
                    se: row.balanced[k].se,
                })
                .collect();
            chart
                .series
                .push(Series::line(name.to_string(), points).styled(style.index()));
        }
        Figure::single(
            "Transfer to new control tasks — new tasks' final policies",
            self.figure_subtitle(),
            chart,
        )
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::experiment::reproduce::pendulum::{
        CellResult, PartitionLogJoint, PendulumConfig, RunResult,
    };
    use crate::figures::Panel;
    use crate::figures::tests::assert_renders;

    /// Two runs of fixed balanced steps on N ∈ {100, 200}, M ∈ {2, 4} (M = 4 is Fig. 5b's):
    /// in run r, STL scores N + 10 r, SCMTL twice that, MCMTL three times, lspi four times.
    pub(in crate::experiment::reproduce::pendulum) fn fixed_report() -> PendulumReport {
        let config = PendulumConfig {
            runs: Some(2),
            tasks: Some(4),
            samples: Some(vec![100, 200]),
            task_counts: Some(vec![2, 4]),
            threads: Some(1),
            ..PendulumConfig::default()
        }
        .validate()
        .unwrap();
        let runs = (0..2)
            .map(|run| {
                let cells = [2, 4]
                    .iter()
                    .flat_map(|&tasks| [100, 200].map(|samples| (tasks, samples)))
                    .map(|(tasks, samples)| {
                        let stl = samples as f64 + 10.0 * run as f64;
                        CellResult {
                            tasks,
                            samples,
                            balanced: [stl, 2.0 * stl, 3.0 * stl],
                            lspi: 4.0 * stl,
                            mcmtl_classes: 1,
                            mcmtl_ari: 0.0,
                            true_classes: 2,
                            log_joint: PartitionLogJoint {
                                one_class: 0.0,
                                true_classes: 0.0,
                                singletons: 0.0,
                                one_class_rank_n: 0.0,
                                true_classes_rank_n: 0.0,
                                residual_one_class: 0.0,
                                prior_scale: None,
                            },
                            prior_scale: None,
                            pooling_strength: Vec::new(),
                        }
                    })
                    .collect();
                RunResult {
                    run,
                    seed: run as u64,
                    cells,
                    transfer: None,
                }
            })
            .collect();
        PendulumReport {
            config,
            wall_seconds: 1.0,
            runs,
        }
    }

    #[test]
    fn both_pendulum_figures_render_with_a_line_per_method() {
        let report = fixed_report();
        let figures = report.figures();
        let stems: Vec<&str> = figures.iter().map(|(s, _)| *s).collect();
        assert_eq!(stems, ["fig5b", "fig5b_minus_lspi", "fig5c"]);
        assert_eq!(
            figures[0].1.legend_entries(),
            ["STL", "SCMTL", "MCMTL", "lspi"]
        );
        assert_eq!(figures[1].1.legend_entries(), ["STL", "SCMTL", "MCMTL"]);
        assert_eq!(figures[2].1.legend_entries(), ["SCMTL", "MCMTL", "lspi"]);
        for (_, figure) in &figures {
            assert!(
                figure.subtitle.contains("2 runs · seed 2010"),
                "{}",
                figure.subtitle
            );
            assert_renders(figure);
        }
        let Panel::Lines(fig5b) = &figures[0].1.panels[0] else {
            panic!("one line chart")
        };
        // STL at N = 100: runs 100 and 110, mean 105 ± 5.
        let p = fig5b.series[0].points[0];
        assert_eq!((p.x, p.y, p.se), (100.0, 105.0, 5.0));
        let Panel::Lines(paired) = &figures[1].1.panels[0] else {
            panic!("one line chart")
        };
        // SCMTL − lspi = 2·STL − 4·STL at N = 100: runs −200 and −220, mean −210 ± 10.
        let p = paired.series[1].points[0];
        assert_eq!((p.x, p.y, p.se), (100.0, -210.0, 10.0));
        let Panel::Lines(fig5c) = &figures[2].1.panels[0] else {
            panic!("one line chart")
        };
        // SCMTL doubles STL everywhere, so its area ratio is exactly 1 in every run: the
        // median is 1, drawn without a bar; lspi's is 3.
        let p = fig5c.series[0].points[0];
        assert_eq!((p.x, p.y), (2.0, 1.0));
        assert!(p.se.is_nan());
        assert_eq!(fig5c.series[2].points[0].y, 3.0);
        // MCMTL found one class in every cell: the caption says why the curves coincide.
        assert!(
            fig5c.caption.contains("one class in every run"),
            "{}",
            fig5c.caption
        );
    }

    #[test]
    fn the_median_is_the_middle_value() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        // One huge ratio (STL barely balancing) moves the mean, not the median.
        assert_eq!(median(&[0.1, 0.2, 117.0]), 0.2);
        assert_eq!(median(&[f64::NAN, 5.0]), 5.0);
        assert!(median(&[]).is_nan());
    }
}
