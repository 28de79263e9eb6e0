//! The results of `reproduce pendulum`: every run's cells, the Fig. 5b and Fig. 5c
//! summaries (mean ± standard error over runs), the Markdown tables and the CSV files
//! `fig5b.csv`, `fig5c.csv` and `cells.csv`.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::experiment::reproduce::pendulum::{CellResult, PendulumSettings, RunResult};
use crate::experiment::reproduce::{Report, csv_number, format_mean_se};
use crate::figures::Figure;
use crate::rl::Method;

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

/// The methods compared with STL in Fig. 5c.
pub(super) const MULTI_TASK: [Method; 2] = [Method::Scmtl, Method::Mcmtl];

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

    /// Fig. 5b rows: (N, balanced steps of [`Method::ALL`] in order).
    pub fn fig5b(&self) -> Vec<(usize, [MeanSe; 3])> {
        let m = self.config.tasks;
        self.config
            .samples
            .iter()
            .map(|&n| {
                let row = Method::ALL
                    .map(|method| MeanSe::of(&self.cell_values(m, n, |c| c.balanced(method))));
                (n, row)
            })
            .collect()
    }

    /// Fig. 5c rows: (M, area ratio `(A_X − A_STL)/A_STL` of SCMTL and MCMTL) over the runs
    /// where STL's area is positive (the `n` of each summary).
    pub fn fig5c(&self) -> Vec<(usize, [MeanSe; 2])> {
        self.fig5c_runs()
            .into_iter()
            .map(|(m, row)| (m, row.map(|per_run| MeanSe::of(&per_run))))
            .collect()
    }

    /// Fig. 5c per run: (M, each run's area ratio of SCMTL and MCMTL).
    pub fn fig5c_runs(&self) -> Vec<(usize, [Vec<f64>; 2])> {
        let ns = &self.config.samples;
        self.config
            .task_counts
            .iter()
            .map(|&m| {
                let area_of = |run: &RunResult, method: Method| {
                    let curve: Vec<f64> = ns
                        .iter()
                        .map(|&n| Self::cell(run, m, n).map_or(f64::NAN, |c| c.balanced(method)))
                        .collect();
                    area(ns, &curve)
                };
                let row = MULTI_TASK.map(|method| {
                    // Undefined where STL never balances (A_STL = 0): those runs are left
                    // out, and `n` of the row tells how many remain.
                    self.runs
                        .iter()
                        .map(|r| (area_of(r, Method::Stl), area_of(r, method)))
                        .filter(|&(stl, _)| stl > 0.0)
                        .map(|(stl, x)| (x - stl) / stl)
                        .collect()
                });
                (m, row)
            })
            .collect()
    }

    /// The note on runs left out of Fig. 5c's `rows` because STL's area is 0 there, `None`
    /// when every run counts.
    pub(super) fn fig5c_excluded(&self, rows: &[(usize, [MeanSe; 2])]) -> Option<String> {
        let runs = self.runs.len();
        let left_out: Vec<String> = rows
            .iter()
            .filter(|(_, row)| row[0].n < runs)
            .map(|(m, row)| format!("M = {m}: {} of {runs}", runs - row[0].n))
            .collect();
        (!left_out.is_empty()).then(|| {
            format!(
                "Area ratio undefined where STL never balances (A_STL = 0); runs left out: {}.",
                left_out.join(", ")
            )
        })
    }

    /// `cells.csv`: every cell of every run.
    fn cells_csv(&self, header: &str) -> String {
        let mut cells = format!(
            "{header}run,run_seed,tasks,samples,stl,scmtl,mcmtl,mcmtl_classes,mcmtl_ari,true_classes,ln_joint_one,ln_joint_true,ln_joint_singletons,sum_q_one,ln_joint_one_rank_n,ln_joint_true_rank_n\n"
        );
        for r in &self.runs {
            for x in &r.cells {
                let _ = writeln!(
                    cells,
                    "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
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
                    x.log_joint.true_classes_rank_n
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
            let _ = writeln!(
                s,
                "## Fig. 5b — balanced steps (mean ± s.e. over runs), M = {}\n\n| N | STL | SCMTL | MCMTL |\n|---|---|---|---|",
                c.tasks
            );
            for (n, row) in self.fig5b() {
                let [stl, scmtl, mcmtl] = row.map(|x| format_mean_se(&x, 1, 1.0));
                let _ = writeln!(s, "| {n} | {stl} | {scmtl} | {mcmtl} |");
            }
            s.push('\n');
        }
        if c.figure.has_5c() {
            let _ = writeln!(
                s,
                "## Fig. 5c — area ratio (A_X − A_STL)/A_STL over N ∈ [{}, {}]\n\n| M | SCMTL | MCMTL |\n|---|---|---|",
                c.samples[0],
                c.samples[c.samples.len() - 1]
            );
            let rows = self.fig5c();
            for (m, row) in &rows {
                let [scmtl, mcmtl] = row.map(|x| match x.n {
                    0 => "—".to_string(),
                    _ => format_mean_se(&x, 3, 1.0),
                });
                let _ = writeln!(s, "| {m} | {scmtl} | {mcmtl} |");
            }
            if let Some(note) = self.fig5c_excluded(&rows) {
                let _ = writeln!(s, "\n{note}");
            }
            s.push('\n');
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
        s
    }

    /// `fig5b.csv` and `fig5c.csv` (the figures computed; `se` empty when undefined) and
    /// `cells.csv`, each headed by `# seed=… runs=…`.
    /// See [`PendulumReport::figures`].
    fn figures(&self) -> Vec<(&'static str, Figure)> {
        PendulumReport::figures(self)
    }

    fn csv_files(&self) -> Vec<(&'static str, String)> {
        let header = format!("# seed={} runs={}\n", self.config.seed, self.config.runs);
        let mut files = Vec::new();
        if self.config.figure.has_5b() {
            let mut b = format!("{header}samples,method,mean,se\n");
            for (n, row) in self.fig5b() {
                for (method, x) in Method::ALL.iter().zip(row) {
                    let _ = writeln!(b, "{n},{method},{},{}", x.mean, csv_number(x.se));
                }
            }
            files.push(("fig5b.csv", b));
        }
        if self.config.figure.has_5c() {
            let rows = self.fig5c();
            let note = self
                .fig5c_excluded(&rows)
                .map_or(String::new(), |n| format!("# {n}\n"));
            let mut c = format!("{header}{note}tasks,method,area_ratio_mean,area_ratio_se\n");
            for (m, row) in rows {
                for (method, x) in MULTI_TASK.iter().zip(row) {
                    let (mean, se) = (csv_number(x.mean), csv_number(x.se));
                    let _ = writeln!(c, "{m},{method},{mean},{se}");
                }
            }
            files.push(("fig5c.csv", c));
        }
        files.push(("cells.csv", self.cells_csv(&header)));
        files
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_is_the_trapezoid_rule() {
        assert_eq!(area(&[100, 200, 400], &[1.0, 3.0, 3.0]), 200.0 + 600.0);
    }
}
