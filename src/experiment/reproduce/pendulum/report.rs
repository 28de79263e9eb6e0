//! The results of `reproduce pendulum`: every run's cells, the Fig. 5b and Fig. 5c
//! summaries (mean ± standard error over runs) with `lspi` beside the paper's learners and
//! each Bayesian method paired against it, the Markdown tables and the CSV files
//! `fig5b.csv`, `fig5c.csv`, `fig5b_minus_lspi.csv`, `fig5c_over_lspi.csv` and `cells.csv`.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::experiment::reproduce::pendulum::{CellResult, PendulumSettings, RunResult};
use crate::experiment::reproduce::{Report, csv_number, format_mean_se};
use crate::figures::Figure;
use crate::rl::{Estimator, Method};

/// Everything a reproduction produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumReport {
    /// The configuration, seed included.
    pub config: PendulumSettings,
    /// Wall time in seconds.
    pub wall_seconds: f64,
    /// Every run.
    pub runs: Vec<RunResult>,
}

/// The estimators compared with STL in Fig. 5c: the paper's two, then `lspi`.
pub(super) const OVER_STL: [Estimator; 3] = [
    Estimator::Bayesian(Method::Scmtl),
    Estimator::Bayesian(Method::Mcmtl),
    Estimator::Lspi,
];

/// Area under a piecewise-linear curve (trapezoid rule).
fn area(xs: &[usize], ys: &[f64]) -> f64 {
    xs.windows(2)
        .zip(ys.windows(2))
        .map(|(x, y)| (x[1] - x[0]) as f64 * (y[0] + y[1]) / 2.0)
        .sum()
}

impl PendulumReport {
    fn cell(run: &RunResult, m: usize, n: usize) -> Option<&CellResult> {
        run.cells.iter().find(|c| c.tasks == m && c.samples == n)
    }

    fn cell_values(&self, m: usize, n: usize, f: impl Fn(&CellResult) -> f64) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| Self::cell(r, m, n))
            .map(f)
            .collect()
    }

    /// Fig. 5b rows: (N, balanced steps of [`Estimator::ALL`] in order).
    pub fn fig5b(&self) -> Vec<(usize, [MeanSe; 4])> {
        let m = self.config.tasks;
        self.config
            .samples
            .iter()
            .map(|&n| {
                let row = Estimator::ALL.map(|estimator| {
                    MeanSe::of(&self.cell_values(m, n, |c| c.balanced(estimator)))
                });
                (n, row)
            })
            .collect()
    }

    /// Fig. 5b paired against `lspi`: (N, `X − lspi` per run, for [`Method::ALL`] in order).
    pub fn fig5b_minus_lspi(&self) -> Vec<(usize, [MeanSe; 3])> {
        let m = self.config.tasks;
        self.config
            .samples
            .iter()
            .map(|&n| {
                let row =
                    Method::ALL.map(|method| {
                        MeanSe::of(&self.cell_values(m, n, |c| {
                            c.balanced(method) - c.balanced(Estimator::Lspi)
                        }))
                    });
                (n, row)
            })
            .collect()
    }

    /// Fig. 5c rows: (M, area ratio `(A_X − A_STL)/A_STL` of [`OVER_STL`] in order) over the
    /// runs where STL's area is positive (the `n` of each summary).
    pub fn fig5c(&self) -> Vec<(usize, [MeanSe; 3])> {
        summarise(self.fig5c_runs())
    }

    /// Fig. 5c per run: (M, each run's area ratio of [`OVER_STL`] in order).
    pub fn fig5c_runs(&self) -> Vec<(usize, [Vec<f64>; 3])> {
        self.area_ratio_runs(Method::Stl.into(), OVER_STL)
    }

    /// Fig. 5c over `lspi`: (M, area ratio `(A_X − A_lspi)/A_lspi` of [`Method::ALL`]) over
    /// the runs where lspi's area is positive.
    pub fn fig5c_over_lspi(&self) -> Vec<(usize, [MeanSe; 3])> {
        summarise(self.area_ratio_runs(Estimator::Lspi, Method::ALL.map(Estimator::from)))
    }

    /// Per M, each run's area ratio `(A_X − A_base)/A_base` of each estimator X (paired per
    /// run); the area is the trapezoid over the N grid.
    fn area_ratio_runs<const K: usize>(
        &self,
        base: Estimator,
        estimators: [Estimator; K],
    ) -> Vec<(usize, [Vec<f64>; K])> {
        let ns = &self.config.samples;
        self.config
            .task_counts
            .iter()
            .map(|&m| {
                let area_of = |run: &RunResult, estimator: Estimator| {
                    let curve: Vec<f64> = ns
                        .iter()
                        .map(|&n| Self::cell(run, m, n).map_or(f64::NAN, |c| c.balanced(estimator)))
                        .collect();
                    area(ns, &curve)
                };
                let row = estimators.map(|estimator| {
                    // Undefined where the base never balances (A_base = 0): those runs are
                    // left out, and `n` of the row tells how many remain.
                    self.runs
                        .iter()
                        .map(|r| (area_of(r, base), area_of(r, estimator)))
                        .filter(|&(base, _)| base > 0.0)
                        .map(|(base, x)| (x - base) / base)
                        .collect()
                });
                (m, row)
            })
            .collect()
    }

    /// The note on runs left out of area-ratio `rows` over `base` because `base`'s area is 0
    /// there, `None` when every run counts.
    pub(super) fn excluded_runs<const K: usize>(
        &self,
        base: Estimator,
        rows: &[(usize, [MeanSe; K])],
    ) -> Option<String> {
        let runs = self.runs.len();
        let left_out: Vec<String> = rows
            .iter()
            .filter(|(_, row)| row[0].n < runs)
            .map(|(m, row)| format!("M = {m}: {} of {runs}", runs - row[0].n))
            .collect();
        (!left_out.is_empty()).then(|| {
            format!(
                "Area ratio undefined where {base} never balances (A_{base} = 0); runs left out: {}.",
                left_out.join(", ")
            )
        })
    }

    /// Appends Fig. 5b and Fig. 5b paired against lspi to the Markdown summary `s`.
    fn fig5b_markdown(&self, s: &mut String) {
        let c = &self.config;
        let _ = writeln!(
            s,
            "## Fig. 5b — balanced steps (mean ± s.e. over runs), M = {}\n\nSTL is the paper's single-task learner; lspi is plain LSTD-Q policy iteration (docs/model.md §11).\n\n| N | STL | SCMTL | MCMTL | lspi |\n|---|---|---|---|---|",
            c.tasks
        );
        for (n, row) in self.fig5b() {
            let [stl, scmtl, mcmtl, lspi] = row.map(|x| format_mean_se(&x, 1, 1.0));
            let _ = writeln!(s, "| {n} | {stl} | {scmtl} | {mcmtl} | {lspi} |");
        }
        let _ = writeln!(
            s,
            "\n### Fig. 5b paired against lspi — X − lspi per run (mean ± s.e. over runs), M = {}\n\n| N | STL − lspi | SCMTL − lspi | MCMTL − lspi |\n|---|---|---|---|",
            c.tasks
        );
        for (n, row) in self.fig5b_minus_lspi() {
            let [stl, scmtl, mcmtl] = row.map(|x| format_mean_se(&x, 1, 1.0));
            let _ = writeln!(s, "| {n} | {stl} | {scmtl} | {mcmtl} |");
        }
        s.push('\n');
    }

    /// Appends Fig. 5c and Fig. 5c over lspi to the Markdown summary `s`.
    fn fig5c_markdown(&self, s: &mut String) {
        let c = &self.config;
        let (first, last) = (c.samples[0], c.samples[c.samples.len() - 1]);
        let _ = writeln!(
            s,
            "## Fig. 5c — area ratio (A_X − A_STL)/A_STL over N ∈ [{first}, {last}]\n\n| M | SCMTL | MCMTL | lspi |\n|---|---|---|---|"
        );
        let rows = self.fig5c();
        for (m, row) in &rows {
            let [scmtl, mcmtl, lspi] = row.map(ratio_cell);
            let _ = writeln!(s, "| {m} | {scmtl} | {mcmtl} | {lspi} |");
        }
        if let Some(note) = self.excluded_runs(Method::Stl.into(), &rows) {
            let _ = writeln!(s, "\n{note}");
        }
        let _ = writeln!(
            s,
            "\n### Fig. 5c over lspi — area ratio (A_X − A_lspi)/A_lspi per run over N ∈ [{first}, {last}]\n\n| M | STL | SCMTL | MCMTL |\n|---|---|---|---|"
        );
        let rows = self.fig5c_over_lspi();
        for (m, row) in &rows {
            let [stl, scmtl, mcmtl] = row.map(ratio_cell);
            let _ = writeln!(s, "| {m} | {stl} | {scmtl} | {mcmtl} |");
        }
        if let Some(note) = self.excluded_runs(Estimator::Lspi, &rows) {
            let _ = writeln!(s, "\n{note}");
        }
        s.push('\n');
    }

    /// Appends the MCMTL classes and log joints of fixed partitions, per cell, to the
    /// Markdown summary `s`; nothing when no run has cells.
    fn partitions_markdown(&self, s: &mut String) {
        if self.runs.iter().all(|r| r.cells.is_empty()) {
            return;
        }
        let _ = writeln!(
            s,
            "## MCMTL classes (last policy-iteration step) and log joint of fixed partitions (step 1)\n\nLast three columns: diagnostic with n = rank(C) instead of N (not what MCMTL uses); Σq is the one-class residual sum (β0 = 0.75).\n\n| M | N | true classes | K found | ARI | ln p(one class) | ln p(true) | ln p(singletons) | runs with true > one | Σq | ln p(one), n=rank | ln p(true), n=rank |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        let cells: BTreeSet<(usize, usize)> = self
            .runs
            .iter()
            .flat_map(|r| r.cells.iter().map(|c| (c.tasks, c.samples)))
            .collect();
        for &(m, n) in &cells {
            let f = |g: &dyn Fn(&CellResult) -> f64| MeanSe::of(&self.cell_values(m, n, g)).mean;
            let wins = self
                .cell_values(m, n, |c| {
                    (c.log_joint.true_classes > c.log_joint.one_class) as u8 as f64
                })
                .iter()
                .sum::<f64>();
            let _ = writeln!(
                s,
                "| {m} | {n} | {:.2} | {:.2} | {:.3} | {:.1} | {:.1} | {:.1} | {wins:.0}/{} | {:.3} | {:.1} | {:.1} |",
                f(&|c| c.true_classes as f64),
                f(&|c| c.mcmtl_classes as f64),
                f(&|c| c.mcmtl_ari),
                f(&|c| c.log_joint.one_class),
                f(&|c| c.log_joint.true_classes),
                f(&|c| c.log_joint.singletons),
                self.runs.len(),
                f(&|c| c.log_joint.residual_one_class),
                f(&|c| c.log_joint.one_class_rank_n),
                f(&|c| c.log_joint.true_classes_rank_n),
            );
        }
    }

    /// `cells.csv`: every cell of every run.
    fn cells_csv(&self, header: &str) -> String {
        let mut cells = format!(
            "{header}run,run_seed,tasks,samples,stl,scmtl,mcmtl,mcmtl_classes,mcmtl_ari,true_classes,ln_joint_one,ln_joint_true,ln_joint_singletons,sum_q_one,ln_joint_one_rank_n,ln_joint_true_rank_n,lspi\n"
        );
        for r in &self.runs {
            for x in &r.cells {
                let _ = writeln!(
                    cells,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                    r.run,
                    r.seed,
                    x.tasks,
                    x.samples,
                    x.balanced(Method::Stl),
                    x.balanced(Method::Scmtl),
                    x.balanced(Method::Mcmtl),
                    x.mcmtl_classes,
                    x.mcmtl_ari,
                    x.true_classes,
                    x.log_joint.one_class,
                    x.log_joint.true_classes,
                    x.log_joint.singletons,
                    x.log_joint.residual_one_class,
                    x.log_joint.one_class_rank_n,
                    x.log_joint.true_classes_rank_n,
                    x.balanced(Estimator::Lspi)
                );
            }
        }
        cells
    }
}

impl Report for PendulumReport {
    /// The Markdown summary: Fig. 5b, Fig. 5c and the partition diagnostic.
    fn markdown(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Inverted pendulum (docs/model.md §8)\n\nruns = {}, seed = {}, policy-iteration steps = {}, threads = {}, wall time = {:.1} s\n",
            c.runs, c.seed, c.iterations, c.threads, self.wall_seconds
        );
        if c.figure.has_5b() {
            self.fig5b_markdown(&mut s);
        }
        if c.figure.has_5c() {
            self.fig5c_markdown(&mut s);
        }
        self.transfer_markdown(&mut s);
        self.partitions_markdown(&mut s);
        s
    }

    /// `fig5b.csv`, `fig5b_minus_lspi.csv`, `fig5c.csv` and `fig5c_over_lspi.csv` (the
    /// figures computed; `se` empty when undefined) and `cells.csv`, each headed by
    /// `# seed=… runs=…`.
    /// See [`PendulumReport::figures`].
    fn figures(&self) -> Vec<(&'static str, Figure)> {
        PendulumReport::figures(self)
    }

    fn csv_files(&self) -> Vec<(&'static str, String)> {
        let header = format!("# seed={} runs={}\n", self.config.seed, self.config.runs);
        let mut files = Vec::new();
        if self.config.figure.has_5b() {
            let b = summary_csv(
                &header,
                None,
                "samples,method,mean,se",
                &self.fig5b(),
                Estimator::ALL,
            );
            files.push(("fig5b.csv", b));
            let methods = Method::ALL.map(Estimator::from);
            let paired = summary_csv(
                &header,
                None,
                "samples,method,minus_lspi_mean,minus_lspi_se",
                &self.fig5b_minus_lspi(),
                methods,
            );
            files.push(("fig5b_minus_lspi.csv", paired));
        }
        if self.config.figure.has_5c() {
            let columns = "tasks,method,area_ratio_mean,area_ratio_se";
            let rows = self.fig5c();
            let note = self.excluded_runs(Method::Stl.into(), &rows);
            let c = summary_csv(&header, note, columns, &rows, OVER_STL);
            files.push(("fig5c.csv", c));
            let methods = Method::ALL.map(Estimator::from);
            let rows = self.fig5c_over_lspi();
            let note = self.excluded_runs(Estimator::Lspi, &rows);
            let over = summary_csv(&header, note, columns, &rows, methods);
            files.push(("fig5c_over_lspi.csv", over));
        }
        if self.config.transfer.is_some() {
            files.push(("transfer.csv", self.transfer_csv(&header)));
        }
        if self.runs.iter().any(|r| !r.cells.is_empty()) {
            files.push(("cells.csv", self.cells_csv(&header)));
        }
        files
    }
}

/// Per-run values summarised over runs, row by row.
fn summarise<const K: usize>(rows: Vec<(usize, [Vec<f64>; K])>) -> Vec<(usize, [MeanSe; K])> {
    rows.into_iter()
        .map(|(m, row)| (m, row.map(|per_run| MeanSe::of(&per_run))))
        .collect()
}

/// An area-ratio cell of a Markdown table: `mean ± s.e.`, or `—` when no run counts.
fn ratio_cell(x: MeanSe) -> String {
    match x.n {
        0 => "—".to_string(),
        _ => format_mean_se(&x, 3, 1.0),
    }
}

/// A summary CSV: `header`, the `note` as a `#` line if any, the column line, then one line
/// `x,estimator,mean,se` per row and estimator (`mean`, `se` empty when undefined).
fn summary_csv<const K: usize>(
    header: &str,
    note: Option<String>,
    columns: &str,
    rows: &[(usize, [MeanSe; K])],
    estimators: [Estimator; K],
) -> String {
    let note = note.map_or(String::new(), |n| format!("# {n}\n"));
    let mut out = format!("{header}{note}{columns}\n");
    for (x, row) in rows {
        for (estimator, s) in estimators.iter().zip(row) {
            let (mean, se) = (csv_number(s.mean), csv_number(s.se));
            let _ = writeln!(out, "{x},{estimator},{mean},{se}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_is_the_trapezoid_rule() {
        assert_eq!(area(&[100, 200, 400], &[1.0, 3.0, 3.0]), 200.0 + 600.0);
    }

    /// In the fixture every learner is a multiple of STL in every run and cell, so each
    /// paired difference and area ratio is known by hand.
    #[test]
    fn lspi_has_its_column_and_every_method_is_paired_against_it() {
        let report = super::super::figures::tests::fixed_report();
        let markdown = report.markdown();
        assert!(
            markdown.contains("| N | STL | SCMTL | MCMTL | lspi |"),
            "{markdown}"
        );
        // N = 100: lspi = 4·STL over runs 100 and 110, so 420 ± 20; STL − lspi = −3·STL.
        assert!(
            markdown.contains("| 100 | 105.0 ± 5.0 | 210.0 ± 10.0 | 315.0 ± 15.0 | 420.0 ± 20.0 |"),
            "{markdown}"
        );
        assert!(
            markdown.contains("| 100 | -315.0 ± 15.0 | -210.0 ± 10.0 | -105.0 ± 5.0 |"),
            "{markdown}"
        );
        // Area ratios over STL: 1, 2, 3; over lspi: (k − 4)/4 for STL, SCMTL, MCMTL = k.
        assert!(
            markdown.contains("| 2 | 1.000 ± 0.000 | 2.000 ± 0.000 | 3.000 ± 0.000 |"),
            "{markdown}"
        );
        assert!(
            markdown.contains("| 2 | -0.750 ± 0.000 | -0.500 ± 0.000 | -0.250 ± 0.000 |"),
            "{markdown}"
        );
        let files = report.csv_files();
        let file = |name: &str| &files.iter().find(|(n, _)| *n == name).unwrap().1;
        assert!(file("fig5b.csv").contains("\n100,lspi,420,20\n"));
        assert!(file("fig5b_minus_lspi.csv").contains("\n200,MCMTL,-205,5\n"));
        assert!(file("fig5c.csv").contains("\n4,lspi,3,0\n"));
        assert!(file("fig5c_over_lspi.csv").contains("\n4,STL,-0.75,0\n"));
        let cells = file("cells.csv");
        assert!(cells.lines().nth(1).unwrap().ends_with(",lspi"));
        assert!(cells.lines().nth(2).unwrap().ends_with(",400"), "{cells}");
    }
}
