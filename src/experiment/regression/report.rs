//! Aggregation of the regression jobs into mean ± standard error per cell, and the outputs:
//! Markdown tables (stdout), `results.json` (full configuration, seed, every run's value)
//! and `results.csv` (one row per cell and metric).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::benchmark::MeanSe;
use crate::error::{Error, Result};
use crate::experiment::regression::RegressionConfig;
use crate::experiment::regression::jobs::{Job, JobOutput};

/// One metric of one cell, over all runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResultRow {
    /// `e1`, `e2` or `e3`.
    pub experiment: String,
    /// The class name for E1, `all` for E2/E3.
    pub class: String,
    /// Samples per task N.
    pub n: usize,
    /// Tasks M (training tasks for E3).
    pub m: usize,
    /// What is measured, e.g. `mcmtl` (relative improvement over STL) or `ari`.
    pub metric: String,
    /// Mean ± standard error over runs.
    pub summary: MeanSe,
    /// The value of every run, in run order.
    pub values: Vec<f64>,
}

/// The results of `reproduce regression`.
#[derive(Debug, Clone, Serialize)]
pub struct RegressionReport {
    /// The configuration, including the seed.
    pub config: RegressionConfig,
    /// Wall time of the computation in seconds (not part of the deterministic results).
    pub wall_time_seconds: f64,
    /// Every cell and metric.
    pub rows: Vec<ResultRow>,
}

type Key = (&'static str, String, usize, usize, &'static str);

fn push(groups: &mut BTreeMap<Key, Vec<f64>>, key: Key, value: f64) {
    groups.entry(key).or_default().push(value);
}

impl RegressionReport {
    /// Groups the job outputs (in canonical job order, so values are in run order).
    pub fn new(config: &RegressionConfig, outputs: &[(Job, JobOutput)], wall: f64) -> Self {
        let mut groups: BTreeMap<Key, Vec<f64>> = BTreeMap::new();
        let all = || "all".to_string();
        for (job, output) in outputs {
            match (job, output) {
                (Job::OneClass { class, n, .. }, JobOutput::OneClass(cells)) => {
                    let name = config.classes.classes[*class].name.clone();
                    for (&m, cell) in config.grid_m.iter().zip(cells) {
                        push(
                            &mut groups,
                            ("e1", name.clone(), *n, m, "scmtl"),
                            cell.scmtl,
                        );
                    }
                }
                (Job::FourClasses { n, .. }, JobOutput::FourClasses(cells)) => {
                    for (&m, c) in config.grid_m.iter().zip(cells) {
                        let key = |metric| ("e2", all(), *n, m, metric);
                        push(&mut groups, key("scmtl"), c.scmtl);
                        push(&mut groups, key("mcmtl"), c.mcmtl);
                        push(&mut groups, key("oracle"), c.oracle);
                        push(&mut groups, key("mcmtl_minus_scmtl"), c.mcmtl - c.scmtl);
                        push(&mut groups, key("oracle_minus_mcmtl"), c.oracle - c.mcmtl);
                        push(&mut groups, key("classes_found"), c.classes_found as f64);
                        push(&mut groups, key("ari"), c.ari);
                    }
                }
                (Job::Transfer { .. }, JobOutput::Transfer(cells)) => {
                    let n = config.transfer_samples;
                    for (&m, c) in config.grid_m_transfer.iter().zip(cells) {
                        let key = |metric| ("e3", all(), n, m, metric);
                        push(&mut groups, key("scmtl"), c.scmtl);
                        push(&mut groups, key("mcmtl"), c.mcmtl);
                        push(&mut groups, key("mcmtl_minus_scmtl"), c.mcmtl - c.scmtl);
                        push(&mut groups, key("joined_true_class"), c.joined_true_class);
                    }
                }
                _ => {}
            }
        }
        let rows = groups
            .into_iter()
            .map(|((experiment, class, n, m, metric), values)| ResultRow {
                experiment: experiment.to_string(),
                class,
                n,
                m,
                metric: metric.to_string(),
                summary: MeanSe::of(&values),
                values,
            })
            .collect();
        RegressionReport {
            config: config.clone(),
            wall_time_seconds: wall,
            rows,
        }
    }

    /// The row of one cell and metric, if present.
    pub fn find(
        &self,
        experiment: &str,
        class: &str,
        n: usize,
        m: usize,
        metric: &str,
    ) -> Option<&ResultRow> {
        self.rows.iter().find(|r| {
            r.experiment == experiment
                && r.class == class
                && r.n == n
                && r.m == m
                && r.metric == metric
        })
    }

    fn has(&self, experiment: &str) -> bool {
        self.rows.iter().any(|r| r.experiment == experiment)
    }

    /// Markdown tables of every experiment run, with the paper's figures (SPEC §7) beside.
    pub fn markdown(&self) -> String {
        let c = &self.config;
        let mut out = String::new();
        let _ = writeln!(out, "# Regression benchmark (paper §6.1, SPEC §7)\n");
        let _ = writeln!(
            out,
            "runs = {}, seed = {}, threads = {}, quick = {}, classes = {}, gibbs_per_task = {}, wall time = {:.1} s\n",
            c.runs,
            c.seed,
            c.threads,
            c.quick,
            c.classes_source,
            c.mcmtl.gibbs_per_task,
            self.wall_time_seconds
        );
        let _ = writeln!(
            out,
            "Cells: relative MSE improvement over STL, (MSE_STL − MSE_X)/MSE_STL in %, mean ± standard error over runs.\n"
        );
        if self.has("e1") {
            self.e1_markdown(&mut out);
        }
        if self.has("e2") {
            self.e2_markdown(&mut out);
        }
        if self.has("e3") {
            self.e3_markdown(&mut out);
        }
        out
    }

    fn grid_table(
        &self,
        out: &mut String,
        experiment: &str,
        class: &str,
        metric: &str,
        percent: bool,
    ) {
        let c = &self.config;
        let _ = write!(out, "| N \\ M |");
        for m in &c.grid_m {
            let _ = write!(out, " {m} |");
        }
        let _ = writeln!(out);
        let _ = writeln!(out, "|---|{}", "---|".repeat(c.grid_m.len()));
        for &n in &c.grid_n {
            let _ = write!(out, "| {n} |");
            for &m in &c.grid_m {
                let cell = self
                    .find(experiment, class, n, m, metric)
                    .map_or("—".to_string(), |r| {
                        format_cell(&r.summary, percent, metric.contains("minus"))
                    });
                let _ = write!(out, " {cell} |");
            }
            let _ = writeln!(out);
        }
        let _ = writeln!(out);
    }

    fn e1_markdown(&self, out: &mut String) {
        let _ = writeln!(out, "## E1 — all tasks from one class: SCMTL vs STL\n");
        let mut extremes = Vec::new();
        for class in &self.config.classes.classes {
            let _ = writeln!(out, "### Class {}\n", class.name);
            self.grid_table(out, "e1", &class.name, "scmtl", true);
            let rows: Vec<&ResultRow> = self
                .rows
                .iter()
                .filter(|r| r.experiment == "e1" && r.class == class.name)
                .collect();
            let by_mean =
                |a: &&&ResultRow, b: &&&ResultRow| a.summary.mean.total_cmp(&b.summary.mean);
            if let (Some(lo), Some(hi)) = (rows.iter().min_by(by_mean), rows.iter().max_by(by_mean))
            {
                extremes.push((class.name.clone(), *lo, *hi));
            }
        }
        let _ = writeln!(
            out,
            "### Per class: minimum and maximum improvement of SCMTL over STL\n"
        );
        let _ = writeln!(
            out,
            "| class | min | at (N, M) | max | at (N, M) |\n|---|---|---|---|---|"
        );
        for (name, lo, hi) in extremes {
            let _ = writeln!(
                out,
                "| {name} | {} | ({}, {}) | {} | ({}, {}) |",
                format_cell(&lo.summary, true, false),
                lo.n,
                lo.m,
                format_cell(&hi.summary, true, false),
                hi.n,
                hi.m
            );
        }
        let _ = writeln!(
            out,
            "\nPaper (Fig. 3c, one class): from 29.86 ± 0.9 % (N = 100, M = 20) to 67.64 ± 0.8 % (N = 20, M = 100), falling as N grows; every class's min at (100, 20), max at (20, 100) (Fig. 3b).\n"
        );
    }

    fn e2_markdown(&self, out: &mut String) {
        let _ = writeln!(out, "## E2 — tasks from the four classes\n");
        let tables = [
            (
                "SCMTL vs STL",
                "scmtl",
                true,
                "Paper (Fig. 4a): 30.15 ± 4.8 % to 54.05 ± 1.2 %.",
            ),
            (
                "MCMTL vs STL",
                "mcmtl",
                true,
                "Paper (Fig. 4b): 45.64 ± 5.6 % to 77.65 ± 0.8 %.",
            ),
            (
                "Oracle MCMTL (true assignment) vs STL",
                "oracle",
                true,
                "Paper: differs from MCMTL significantly only at N = 20 (at most ~0.08 at M = 20; the OCR lost the digits).",
            ),
            (
                "MCMTL − SCMTL, paired per run (percentage points; * = more than 2 s.e. from 0)",
                "mcmtl_minus_scmtl",
                true,
                "Paper: MCMTL significantly better than SCMTL.",
            ),
            (
                "Oracle − MCMTL, paired per run (percentage points; * = more than 2 s.e. from 0)",
                "oracle_minus_mcmtl",
                true,
                "Paper: significant only at N = 20.",
            ),
            (
                "MCMTL: number of classes found (true: 4)",
                "classes_found",
                false,
                "",
            ),
            (
                "MCMTL: adjusted Rand index vs the true classes",
                "ari",
                false,
                "",
            ),
        ];
        for (title, metric, percent, paper) in tables {
            let _ = writeln!(out, "### {title}\n");
            self.grid_table(out, "e2", "all", metric, percent);
            if !paper.is_empty() {
                let _ = writeln!(out, "{paper}\n");
            }
        }
    }

    fn e3_markdown(&self, out: &mut String) {
        let c = &self.config;
        let _ = writeln!(
            out,
            "## E3 — transfer to {} new tasks (N = {}) from M training tasks\n",
            c.transfer_tasks, c.transfer_samples
        );
        let _ = writeln!(
            out,
            "| M | SCMTL vs STL | MCMTL vs STL | MCMTL − SCMTL (paired) | new task joins a class of its true class |\n|---|---|---|---|---|"
        );
        let n = c.transfer_samples;
        for &m in &c.grid_m_transfer {
            let cell = |metric: &str, percent: bool| {
                self.find("e3", "all", n, m, metric)
                    .map_or("—".to_string(), |r| {
                        format_cell(&r.summary, percent, metric.contains("minus"))
                    })
            };
            let _ = writeln!(
                out,
                "| {m} | {} | {} | {} | {} |",
                cell("scmtl", true),
                cell("mcmtl", true),
                cell("mcmtl_minus_scmtl", true),
                cell("joined_true_class", true)
            );
        }
        let _ = writeln!(
            out,
            "\nPaper (Fig. 4c): MCMTL pulls ahead of SCMTL as M grows.\n"
        );
    }

    /// CSV, one line per cell and metric: `experiment,class,n,m,metric,mean,se,runs`
    /// (improvements as fractions; `se` empty when undefined).
    pub fn csv(&self) -> String {
        let mut out = String::from("experiment,class,n,m,metric,mean,se,runs\n");
        for r in &self.rows {
            let se = if r.summary.se.is_finite() {
                r.summary.se.to_string()
            } else {
                String::new()
            };
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{}",
                r.experiment, r.class, r.n, r.m, r.metric, r.summary.mean, se, r.summary.n
            );
        }
        out
    }

    /// Writes `results.json`, `results.csv` and `results.md` into `dir` (created if missing).
    pub fn write_files(&self, dir: &Path) -> Result<()> {
        let io = |what: &Path, e: std::io::Error| {
            Error::invalid("--out", format!("cannot write {}: {e}", what.display()))
        };
        std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid("--out", format!("cannot serialise results: {e}")))?;
        for (name, text) in [
            ("results.json", json),
            ("results.csv", self.csv()),
            ("results.md", self.markdown()),
        ] {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|e| io(&path, e))?;
        }
        Ok(())
    }
}

/// `45.64 ± 5.60` (percent) or `3.95 ± 0.08`; a trailing `*` on differences more than two
/// standard errors from zero.
fn format_cell(s: &MeanSe, percent: bool, mark: bool) -> String {
    let scale = if percent { 100.0 } else { 1.0 };
    let star = if mark && s.differs_from_zero() {
        "*"
    } else {
        ""
    };
    if s.se.is_finite() {
        format!("{:.2} ± {:.2}{star}", s.mean * scale, s.se * scale)
    } else {
        format!("{:.2}", s.mean * scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_formatted_in_percent_with_significance_marks() {
        let s = MeanSe::of(&[0.5, 0.6, 0.7]);
        assert_eq!(format_cell(&s, true, false), "60.00 ± 5.77");
        assert_eq!(format_cell(&s, true, true), "60.00 ± 5.77*");
        assert_eq!(format_cell(&MeanSe::of(&[4.0]), false, true), "4.00");
        let noisy = MeanSe::of(&[-1.0, 1.0, 0.1]);
        assert!(!format_cell(&noisy, false, true).ends_with('*'));
    }
}
