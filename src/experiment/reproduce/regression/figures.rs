//! The paper's regression figures from a [`RegressionReport`]: Fig. 3b (E1, min and max
//! per class), Fig. 3c (E1, improvement vs N per M, one panel per class), Fig. 4a/4b (E2,
//! SCMTL and MCMTL vs N per M) and Fig. 4c (E3 vs M), each with ± 1 s.e. bars and the
//! paper's values quoted in docs/results.md (docs/model.md §7.4) as reference markers.

use crate::benchmark::MeanSe;
use crate::experiment::reproduce::regression::Experiment;
use crate::experiment::reproduce::regression::report::{ClassScope, Metric, RegressionReport};
use crate::figures::{Figure, LineChart, Mark, Panel, Point, Reference, Series};
use crate::rl::Method;

/// Fig. 3c's extremes (paper §6.1, one class) as `(N, %, s.e.)`: 29.86 ± 0.9 % at
/// (N, M) = (100, 20) and 67.64 ± 0.8 % at (20, 100).
const PAPER_E1: [(f64, f64, f64); 2] = [(100.0, 29.86, 0.9), (20.0, 67.64, 0.8)];
/// Fig. 4a's range, SCMTL (the paper gives no cells): 30.15 ± 4.8 % to 54.05 ± 1.2 %.
const PAPER_E2_SCMTL: [f64; 2] = [30.15, 54.05];
/// Fig. 4b's range, MCMTL: 45.64 ± 5.6 % to 77.65 ± 0.8 %.
const PAPER_E2_MCMTL: [f64; 2] = [45.64, 77.65];

const IMPROVEMENT: &str = "improvement over STL (%)";

/// A chart of improvements in percent against a count (N or M, or categories): integer
/// ticks on x, the axis no higher than 100 % unless the data goes there.
fn improvement_chart(caption: impl Into<String>, x_label: &str) -> LineChart {
    LineChart::new(caption, x_label, IMPROVEMENT)
        .counting(true, false)
        .limited(None, Some(100.0))
}

/// A summary as a point in percent.
fn percent(x: f64, s: &MeanSe) -> Point {
    Point {
        x,
        y: 100.0 * s.mean,
        se: 100.0 * s.se,
    }
}

impl RegressionReport {
    /// The subtitle of every figure: experiment, runs, seed and model.
    fn figure_subtitle(&self, experiment: &str) -> String {
        let c = &self.config;
        format!(
            "{experiment} · regression benchmark (docs/model.md §7) · {} runs · seed {} · model {}{}",
            c.runs,
            c.seed,
            c.mcmtl.model.label(),
            if c.quick { " · quick grid" } else { "" }
        )
    }

    /// One series per M of `metric` against N.
    fn per_m_vs_n(
        &self,
        experiment: Experiment,
        class: &ClassScope,
        metric: Metric,
    ) -> Vec<Series> {
        let c = &self.config;
        c.grid_m
            .iter()
            .enumerate()
            .map(|(i, &m)| {
                let points = c
                    .grid_n
                    .iter()
                    .filter_map(|&n| {
                        self.summary(experiment, class, n, m, metric)
                            .map(|s| percent(n as f64, s))
                    })
                    .collect();
                Series::line(format!("M = {m}"), points).ordered(i)
            })
            .collect()
    }

    /// Fig. 3b: each class's lowest and highest E1 improvement over the grid.
    fn fig3b(&self) -> Figure {
        let classes = &self.config.classes.classes;
        let mut chart =
            improvement_chart("SCMTL: lowest and highest cell of the N × M grid", "class");
        chart.categories = classes.iter().map(|c| c.name.clone()).collect();
        let mut lows = Vec::new();
        let mut highs = Vec::new();
        for (i, class) in classes.iter().enumerate() {
            let scope = ClassScope::One(class.name.clone());
            if let Some((lo, hi)) = self.e1_extremes(&scope) {
                let x = (i + 1) as f64;
                lows.push(percent(x, &lo.summary));
                highs.push(percent(x, &hi.summary));
            }
        }
        for (i, (name, points)) in [("lowest cell", lows), ("highest cell", highs)]
            .into_iter()
            .enumerate()
        {
            chart.series.push(
                Series::line(name, points)
                    .marked(Mark::Markers)
                    .ordered(2 * i),
            );
        }
        Figure::single(
            "Fig. 3b — E1: tasks of one class",
            self.figure_subtitle("E1"),
            chart,
        )
    }

    /// Fig. 3c: E1 improvement vs N, one line per M, one panel per class; the paper's two
    /// extreme cells on each.
    fn fig3c(&self) -> Figure {
        let panels = self
            .config
            .classes
            .classes
            .iter()
            .map(|class| {
                let scope = ClassScope::One(class.name.clone());
                let mut chart =
                    improvement_chart(format!("class {}", class.name), "samples per task N");
                chart.series = self.per_m_vs_n(Experiment::E1, &scope, Metric::Scmtl);
                chart.references = vec![Reference::Points {
                    name: "paper, one class: (N, M) = (100, 20), (20, 100)".into(),
                    points: PAPER_E1
                        .iter()
                        .map(|&(x, y, se)| Point { x, y, se })
                        .collect(),
                }];
                Panel::Lines(chart)
            })
            .collect();
        Figure {
            title: "Fig. 3c — E1: SCMTL vs STL per class".into(),
            subtitle: self.figure_subtitle("E1"),
            panels,
            columns: 2,
        }
    }

    /// Fig. 4a (SCMTL) or 4b (MCMTL): E2 improvement vs N per M, the paper's range as two
    /// levels.
    fn fig4(&self, metric: Metric, title: &str, paper: [f64; 2]) -> Figure {
        let mut chart = improvement_chart("tasks from the four classes", "samples per task N");
        chart.series = self.per_m_vs_n(Experiment::E2, &ClassScope::All, metric);
        chart.references = [("lowest", paper[0]), ("highest", paper[1])]
            .into_iter()
            .map(|(end, y)| Reference::Level {
                name: format!("paper, {end} cell ({y:.2} %)"),
                y,
            })
            .collect();
        Figure::single(title, self.figure_subtitle("E2"), chart)
    }

    /// Fig. 4c: E3 transfer improvement of SCMTL and MCMTL vs the training tasks M.
    fn fig4c(&self) -> Figure {
        let c = &self.config;
        let mut chart = improvement_chart(
            format!(
                "transfer to {} new tasks, N = {}",
                c.transfer_tasks, c.transfer_samples
            ),
            "training tasks M",
        );
        for (method, metric) in [
            (Method::Scmtl, Metric::Scmtl),
            (Method::Mcmtl, Metric::Mcmtl),
        ] {
            let points = c
                .grid_m_transfer
                .iter()
                .filter_map(|&m| {
                    self.summary(
                        Experiment::E3,
                        &ClassScope::All,
                        c.transfer_samples,
                        m,
                        metric,
                    )
                    .map(|s| percent(m as f64, s))
                })
                .collect();
            chart
                .series
                .push(Series::line(method.to_string(), points).styled(method.index()));
        }
        Figure::single(
            "Fig. 4c — E3: transfer to new tasks",
            self.figure_subtitle("E3"),
            chart,
        )
    }

    /// The figures of the experiments run: `(file stem, figure)`.
    pub fn figures(&self) -> Vec<(&'static str, Figure)> {
        let has = |e| self.rows.iter().any(|r| r.experiment == e);
        let mut out = Vec::new();
        if has(Experiment::E1) {
            out.push(("fig3b", self.fig3b()));
            out.push(("fig3c", self.fig3c()));
        }
        if has(Experiment::E2) {
            out.push((
                "fig4a",
                self.fig4(Metric::Scmtl, "Fig. 4a — E2: SCMTL vs STL", PAPER_E2_SCMTL),
            ));
            out.push((
                "fig4b",
                self.fig4(Metric::Mcmtl, "Fig. 4b — E2: MCMTL vs STL", PAPER_E2_MCMTL),
            ));
        }
        if has(Experiment::E3) {
            out.push(("fig4c", self.fig4c()));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::reproduce::regression::RegressionConfig;
    use crate::experiment::reproduce::regression::report::ResultRow;
    use crate::figures::tests::assert_renders;

    /// A report of fixed values on a 2 × 2 grid (E3 with M ∈ {4, 8}), two runs per cell;
    /// one E2 cell is missing, which its line must skip.
    fn fixed_report() -> RegressionReport {
        let config = RegressionConfig {
            runs: Some(2),
            grid_n: Some(vec![20, 40]),
            grid_m: Some(vec![10, 20]),
            grid_m_transfer: Some(vec![4, 8]),
            threads: Some(1),
            ..RegressionConfig::default()
        }
        .validate()
        .unwrap();
        let mut rows = Vec::new();
        let mut push = |experiment, class: ClassScope, n, m, metric, values: Vec<f64>| {
            rows.push(ResultRow {
                experiment,
                class,
                n,
                m,
                metric,
                summary: MeanSe::of(&values),
                values,
            });
        };
        for (k, class) in config.classes.classes.iter().enumerate() {
            for &n in &config.grid_n {
                for &m in &config.grid_m {
                    let v = 0.3 + 0.1 * k as f64 + m as f64 / 1000.0 - n as f64 / 1000.0;
                    let scope = ClassScope::One(class.name.clone());
                    push(
                        Experiment::E1,
                        scope,
                        n,
                        m,
                        Metric::Scmtl,
                        vec![v, v + 0.02],
                    );
                }
            }
        }
        for &n in &config.grid_n {
            for &m in &config.grid_m {
                push(
                    Experiment::E2,
                    ClassScope::All,
                    n,
                    m,
                    Metric::Scmtl,
                    vec![0.4, 0.5],
                );
                if (n, m) != (40, 20) {
                    push(
                        Experiment::E2,
                        ClassScope::All,
                        n,
                        m,
                        Metric::Mcmtl,
                        vec![0.6, 0.7],
                    );
                }
            }
        }
        for &m in &config.grid_m_transfer {
            for metric in [Metric::Scmtl, Metric::Mcmtl] {
                push(
                    Experiment::E3,
                    ClassScope::All,
                    20,
                    m,
                    metric,
                    vec![0.2, 0.3],
                );
            }
        }
        RegressionReport {
            config,
            wall_seconds: 1.0,
            rows,
        }
    }

    #[test]
    fn every_regression_figure_renders_with_its_series() {
        let report = fixed_report();
        let figures = report.figures();
        let stems: Vec<&str> = figures.iter().map(|(stem, _)| *stem).collect();
        assert_eq!(stems, ["fig3b", "fig3c", "fig4a", "fig4b", "fig4c"]);
        let classes = report.config.classes.classes.len();
        // Series (and references) per figure: 3b lowest and highest; 3c one line per M and
        // the paper's points on each class panel; 4a/4b one line per M and two levels; 4c
        // SCMTL and MCMTL.
        let expected = [2, classes * (2 + 1), 2 + 2, 2 + 2, 2];
        for ((stem, figure), count) in figures.iter().zip(expected) {
            assert_eq!(figure.legend_entries().len(), count, "{stem}");
            assert!(
                figure.subtitle.contains("2 runs · seed 2010 · model paper"),
                "{stem}"
            );
            assert_renders(figure);
        }
    }

    #[test]
    fn figure_values_are_percent_with_their_standard_error() {
        let report = fixed_report();
        let figure = report.fig4(Metric::Mcmtl, "4b", PAPER_E2_MCMTL);
        let Panel::Lines(chart) = &figure.panels[0] else {
            panic!("one line chart")
        };
        let m20 = &chart.series[1];
        assert_eq!(m20.name, "M = 20");
        // (40, 20) is missing: one point left, 65 ± 5 % (values 0.6 and 0.7).
        assert_eq!(m20.points.len(), 1);
        let p = m20.points[0];
        assert_eq!(p.x, 20.0);
        assert!(
            (p.y - 65.0).abs() < 1e-9 && (p.se - 5.0).abs() < 1e-9,
            "{p:?}"
        );
        let fig3b = report.fig3b();
        let Panel::Lines(chart) = &fig3b.panels[0] else {
            panic!("one line chart")
        };
        // Class c1 (k = 0): lowest cell (40, 10): 0.27, 0.29 → 28 %; highest (20, 20): 30 %.
        assert!((chart.series[0].points[0].y - 28.0).abs() < 1e-9);
        assert!((chart.series[1].points[0].y - 31.0).abs() < 1e-9);
    }

    #[test]
    fn only_the_experiments_run_have_figures() {
        let mut report = fixed_report();
        report.rows.retain(|r| r.experiment == Experiment::E3);
        let stems: Vec<&str> = report.figures().iter().map(|(s, _)| *s).collect();
        assert_eq!(stems, ["fig4c"]);
    }
}
