//! Aggregation of the regression jobs into mean ± standard error per cell, and the outputs:
//! Markdown tables (stdout, `results.md`), `results.json` (full configuration, seed, every
//! run's value; read back by `reproduce merge`) and `results.csv` (one row per cell and
//! metric).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::benchmark::MeanSe;
use crate::experiment::reproduce::regression::{Experiment, JobOutput, RegressionSettings};
use crate::experiment::reproduce::{Report, csv_number, format_mean_se};
use crate::figures::Figure;

/// What one result row measures.
///
/// Declared in the alphabetical order of the names, which is the row order of the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Adjusted Rand index of MCMTL's assignment against the true classes (E2).
    Ari,
    /// Number of classes MCMTL found (E2).
    ClassesFound,
    /// Fraction of new tasks that joined a training class of their true class (E3).
    JoinedTrueClass,
    /// [`Metric::JoinedTrueClass`] for the paper's last-draw MCMTL (E3).
    JoinedTrueClassLastDraw,
    /// Relative MSE improvement of MCMTL over STL (its point partition; E3: its transfer).
    Mcmtl,
    /// Relative MSE improvement of the paper's MCMTL over STL: the last draw's partition
    /// (E3: and the last-draw transfer).
    McmtlLastDraw,
    /// MCMTL − the paper's last-draw MCMTL, paired per run.
    McmtlMinusLastDraw,
    /// MCMTL − SCMTL, paired per run.
    McmtlMinusScmtl,
    /// Relative MSE improvement of MCMTL given the true assignment over STL (E2).
    Oracle,
    /// Oracle − MCMTL, paired per run (E2).
    OracleMinusMcmtl,
    /// Relative MSE improvement of SCMTL over STL.
    Scmtl,
}

impl Metric {
    /// Every metric, in declaration order.
    pub const ALL: [Metric; 11] = [
        Metric::Ari,
        Metric::ClassesFound,
        Metric::JoinedTrueClass,
        Metric::JoinedTrueClassLastDraw,
        Metric::Mcmtl,
        Metric::McmtlLastDraw,
        Metric::McmtlMinusLastDraw,
        Metric::McmtlMinusScmtl,
        Metric::Oracle,
        Metric::OracleMinusMcmtl,
        Metric::Scmtl,
    ];

    /// The name in the outputs, e.g. `mcmtl_minus_scmtl`.
    pub fn name(self) -> &'static str {
        match self {
            Metric::Ari => "ari",
            Metric::ClassesFound => "classes_found",
            Metric::JoinedTrueClass => "joined_true_class",
            Metric::JoinedTrueClassLastDraw => "joined_true_class_last_draw",
            Metric::Mcmtl => "mcmtl",
            Metric::McmtlLastDraw => "mcmtl_last_draw",
            Metric::McmtlMinusLastDraw => "mcmtl_minus_last_draw",
            Metric::McmtlMinusScmtl => "mcmtl_minus_scmtl",
            Metric::Oracle => "oracle",
            Metric::OracleMinusMcmtl => "oracle_minus_mcmtl",
            Metric::Scmtl => "scmtl",
        }
    }

    /// A paired difference of two improvements, whose significance the tables mark.
    pub fn is_difference(self) -> bool {
        matches!(
            self,
            Metric::McmtlMinusScmtl | Metric::McmtlMinusLastDraw | Metric::OracleMinusMcmtl
        )
    }

    /// A fraction, shown in percent in the tables (counts and the ARI are shown as they are).
    pub fn is_fraction(self) -> bool {
        !matches!(self, Metric::ClassesFound | Metric::Ari)
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The tasks of a cell: all from one class (E1, by name) or drawn from all classes.
///
/// Serialised as the class name or `all` (a name no class may have).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ClassScope {
    /// E1: every task from the named class.
    One(String),
    /// E2/E3: tasks from all classes (`all` in the outputs).
    All,
}

impl std::fmt::Display for ClassScope {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ClassScope::One(name) => f.write_str(name),
            ClassScope::All => f.write_str("all"),
        }
    }
}

impl Serialize for ClassScope {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for ClassScope {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        Ok(if name == "all" {
            ClassScope::All
        } else {
            ClassScope::One(name)
        })
    }
}

/// Which cell and metric a row holds; rows are sorted by it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CellKey {
    /// The experiment.
    pub experiment: Experiment,
    /// The tasks' class(es).
    pub class: ClassScope,
    /// Samples per task N.
    pub n: usize,
    /// Tasks M (training tasks for E3).
    pub m: usize,
    /// What is measured.
    pub metric: Metric,
}

/// One metric of one cell, over all runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    /// The experiment.
    pub experiment: Experiment,
    /// The class name for E1, `all` for E2/E3.
    pub class: ClassScope,
    /// Samples per task N.
    pub n: usize,
    /// Tasks M (training tasks for E3).
    pub m: usize,
    /// What is measured.
    pub metric: Metric,
    /// Mean ± standard error over runs.
    pub summary: MeanSe,
    /// The value of every run, in run order (an undefined value is `null` in JSON).
    #[serde(deserialize_with = "nan_if_null")]
    pub values: Vec<f64>,
}

impl ResultRow {
    /// The row's key.
    pub fn key(&self) -> CellKey {
        CellKey {
            experiment: self.experiment,
            class: self.class.clone(),
            n: self.n,
            m: self.m,
            metric: self.metric,
        }
    }
}

/// The results of `reproduce regression`, as written to and read from `results.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegressionReport {
    /// The configuration, including the seed.
    pub config: RegressionSettings,
    /// Wall time of the computation in seconds (not part of the deterministic results).
    pub wall_seconds: f64,
    /// Every cell and metric.
    pub rows: Vec<ResultRow>,
}

impl RegressionReport {
    /// Groups the job outputs (in canonical job order, so values are in run order).
    pub fn new(config: &RegressionSettings, outputs: &[JobOutput], wall_seconds: f64) -> Self {
        let mut groups: BTreeMap<CellKey, Vec<f64>> = BTreeMap::new();
        let mut push = |experiment, class: &ClassScope, n, m, metric, value| {
            let key = CellKey {
                experiment,
                class: class.clone(),
                n,
                m,
                metric,
            };
            groups.entry(key).or_default().push(value);
        };
        for output in outputs {
            match output {
                JobOutput::OneClass { class, n, cells } => {
                    let class = ClassScope::One(config.classes.classes[*class].name.clone());
                    for (&m, c) in config.grid_m.iter().zip(cells) {
                        push(Experiment::E1, &class, *n, m, Metric::Scmtl, c.scmtl);
                    }
                }
                JobOutput::FourClasses { n, cells } => {
                    for (&m, c) in config.grid_m.iter().zip(cells) {
                        for (metric, value) in [
                            (Metric::Scmtl, c.scmtl),
                            (Metric::Mcmtl, c.mcmtl),
                            (Metric::McmtlLastDraw, c.mcmtl_last_draw),
                            (Metric::McmtlMinusLastDraw, c.mcmtl - c.mcmtl_last_draw),
                            (Metric::Oracle, c.oracle),
                            (Metric::McmtlMinusScmtl, c.mcmtl - c.scmtl),
                            (Metric::OracleMinusMcmtl, c.oracle - c.mcmtl),
                            (Metric::ClassesFound, c.classes_found as f64),
                            (Metric::Ari, c.ari),
                        ] {
                            push(Experiment::E2, &ClassScope::All, *n, m, metric, value);
                        }
                    }
                }
                JobOutput::Transfer(cells) => {
                    let n = config.transfer_samples;
                    for (&m, c) in config.grid_m_transfer.iter().zip(cells) {
                        for (metric, value) in [
                            (Metric::Scmtl, c.scmtl),
                            (Metric::Mcmtl, c.mcmtl),
                            (Metric::McmtlLastDraw, c.mcmtl_last_draw),
                            (Metric::McmtlMinusScmtl, c.mcmtl - c.scmtl),
                            (Metric::McmtlMinusLastDraw, c.mcmtl - c.mcmtl_last_draw),
                            (Metric::JoinedTrueClass, c.joined_true_class),
                            (
                                Metric::JoinedTrueClassLastDraw,
                                c.joined_true_class_last_draw,
                            ),
                        ] {
                            push(Experiment::E3, &ClassScope::All, n, m, metric, value);
                        }
                    }
                }
            }
        }
        let rows = groups
            .into_iter()
            .map(|(key, values)| ResultRow {
                experiment: key.experiment,
                class: key.class,
                n: key.n,
                m: key.m,
                metric: key.metric,
                summary: MeanSe::of(&values),
                values,
            })
            .collect();
        RegressionReport {
            config: config.clone(),
            wall_seconds,
            rows,
        }
    }

    /// The row of one cell and metric, if present.
    pub fn find(&self, key: &CellKey) -> Option<&ResultRow> {
        self.rows.iter().find(|r| r.key() == *key)
    }

    /// The mean ± s.e. of one cell and metric, if present.
    pub(super) fn summary(
        &self,
        experiment: Experiment,
        class: &ClassScope,
        n: usize,
        m: usize,
        metric: Metric,
    ) -> Option<&MeanSe> {
        let key = CellKey {
            experiment,
            class: class.clone(),
            n,
            m,
            metric,
        };
        self.find(&key).map(|r| &r.summary)
    }

    fn cell(
        &self,
        experiment: Experiment,
        class: &ClassScope,
        n: usize,
        m: usize,
        metric: Metric,
    ) -> String {
        self.summary(experiment, class, n, m, metric)
            .map_or("—".to_string(), |s| format_cell(s, metric))
    }

    fn has(&self, experiment: Experiment) -> bool {
        self.rows.iter().any(|r| r.experiment == experiment)
    }

    fn grid_table(
        &self,
        out: &mut String,
        experiment: Experiment,
        class: &ClassScope,
        metric: Metric,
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
                let _ = write!(out, " {} |", self.cell(experiment, class, n, m, metric));
            }
            let _ = writeln!(out);
        }
        let _ = writeln!(out);
    }

    /// The E1 cells of `scope` with the lowest and the highest mean, if it has any.
    pub(super) fn e1_extremes(&self, scope: &ClassScope) -> Option<(&ResultRow, &ResultRow)> {
        let rows = || {
            self.rows
                .iter()
                .filter(move |r| r.experiment == Experiment::E1 && r.class == *scope)
        };
        let by_mean = |a: &&ResultRow, b: &&ResultRow| a.summary.mean.total_cmp(&b.summary.mean);
        Some((rows().min_by(by_mean)?, rows().max_by(by_mean)?))
    }

    fn e1_markdown(&self, out: &mut String) {
        let _ = writeln!(out, "## E1 — all tasks from one class: SCMTL vs STL\n");
        let mut extremes = Vec::new();
        for class in &self.config.classes.classes {
            let _ = writeln!(out, "### Class {}\n", class.name);
            let scope = ClassScope::One(class.name.clone());
            self.grid_table(out, Experiment::E1, &scope, Metric::Scmtl);
            if let Some((lo, hi)) = self.e1_extremes(&scope) {
                extremes.push((class.name.clone(), lo, hi));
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
                format_cell(&lo.summary, Metric::Scmtl),
                lo.n,
                lo.m,
                format_cell(&hi.summary, Metric::Scmtl),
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
                Metric::Scmtl,
                "Paper (Fig. 4a): 30.15 ± 4.8 % to 54.05 ± 1.2 %.",
            ),
            (
                "MCMTL vs STL",
                Metric::Mcmtl,
                "Paper (Fig. 4b): 45.64 ± 5.6 % to 77.65 ± 0.8 %.",
            ),
            (
                "MCMTL with the last draw's partition (the paper's) vs STL",
                Metric::McmtlLastDraw,
                "",
            ),
            (
                "MCMTL − last draw, paired per run (percentage points; * = more than 2 s.e. from 0)",
                Metric::McmtlMinusLastDraw,
                "",
            ),
            (
                "Oracle MCMTL (true assignment) vs STL",
                Metric::Oracle,
                "Paper: differs from MCMTL significantly only at N = 20 (Fig. 4b).",
            ),
            (
                "MCMTL − SCMTL, paired per run (percentage points; * = more than 2 s.e. from 0)",
                Metric::McmtlMinusScmtl,
                "Paper: MCMTL significantly better than SCMTL.",
            ),
            (
                "Oracle − MCMTL, paired per run (percentage points; * = more than 2 s.e. from 0)",
                Metric::OracleMinusMcmtl,
                "Paper: significant only at N = 20.",
            ),
            (
                "MCMTL: number of classes found (true: 4)",
                Metric::ClassesFound,
                "",
            ),
            (
                "MCMTL: adjusted Rand index vs the true classes",
                Metric::Ari,
                "",
            ),
        ];
        for (title, metric, paper) in tables {
            let _ = writeln!(out, "### {title}\n");
            self.grid_table(out, Experiment::E2, &ClassScope::All, metric);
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
            "MCMTL: {} transfer; last draw: the paper's (last-draw partition and transfer). \
             Joined: the probability that a new task joins a class whose majority is its true class.\n",
            c.mcmtl.transfer
        );
        let _ = writeln!(
            out,
            "| M | SCMTL vs STL | MCMTL vs STL | last draw vs STL | MCMTL − SCMTL | MCMTL − last draw | joined (MCMTL) | joined (last draw) |\n|---|---|---|---|---|---|---|---|"
        );
        let n = c.transfer_samples;
        for &m in &c.grid_m_transfer {
            let cell = |metric| self.cell(Experiment::E3, &ClassScope::All, n, m, metric);
            let _ = writeln!(
                out,
                "| {m} | {} | {} | {} | {} | {} | {} | {} |",
                cell(Metric::Scmtl),
                cell(Metric::Mcmtl),
                cell(Metric::McmtlLastDraw),
                cell(Metric::McmtlMinusScmtl),
                cell(Metric::McmtlMinusLastDraw),
                cell(Metric::JoinedTrueClass),
                cell(Metric::JoinedTrueClassLastDraw)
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
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{}",
                r.experiment,
                r.class,
                r.n,
                r.m,
                r.metric,
                r.summary.mean,
                csv_number(r.summary.se),
                r.summary.n
            );
        }
        out
    }
}

impl Report for RegressionReport {
    /// Markdown tables of every experiment run, with the paper's figures (docs/model.md §7)
    /// beside.
    fn markdown(&self) -> String {
        let c = &self.config;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# Regression benchmark (paper §6.1, docs/model.md §7)\n"
        );
        let _ = writeln!(
            out,
            "runs = {}, seed = {}, threads = {}, quick = {}, classes = {}, gibbs_per_task = {}, partition = {}, burn_in = {}, thin = {}, wall time = {:.1} s\n",
            c.runs,
            c.seed,
            c.threads,
            c.quick,
            c.classes_source,
            c.mcmtl.gibbs_per_task,
            c.mcmtl.partition,
            c.mcmtl.burn_in,
            c.mcmtl.thin,
            self.wall_seconds
        );
        let _ = writeln!(
            out,
            "Cells: relative MSE improvement over STL, (MSE_STL − MSE_X)/MSE_STL in %, mean ± standard error over runs.\n"
        );
        if self.has(Experiment::E1) {
            self.e1_markdown(&mut out);
        }
        if self.has(Experiment::E2) {
            self.e2_markdown(&mut out);
        }
        if self.has(Experiment::E3) {
            self.e3_markdown(&mut out);
        }
        out
    }

    /// `results.csv`, see [`RegressionReport::csv`].
    /// See [`RegressionReport::figures`].
    fn figures(&self) -> Vec<(&'static str, Figure)> {
        RegressionReport::figures(self)
    }

    fn csv_files(&self) -> Vec<(&'static str, String)> {
        vec![("results.csv", self.csv())]
    }
}

/// Reads numbers written by serde_json, which writes NaN as `null`.
fn nan_if_null<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<f64>, D::Error> {
    let values = Vec::<Option<f64>>::deserialize(deserializer)?;
    Ok(values.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// `45.64 ± 5.60` (fractions in percent) or `3.95 ± 0.08`; a trailing `*` on differences
/// more than two standard errors from zero.
fn format_cell(s: &MeanSe, metric: Metric) -> String {
    let scale = if metric.is_fraction() { 100.0 } else { 1.0 };
    let star = if metric.is_difference() && s.differs_from_zero() {
        "*"
    } else {
        ""
    };
    format!("{}{star}", format_mean_se(s, 2, scale))
}

#[cfg(test)]
mod tests;
