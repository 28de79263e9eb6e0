//! The check of a regression `results.json` read back by `reproduce merge`: its
//! configuration within the ranges [`super::RegressionConfig::validate`] enforces, and its
//! rows exactly the cells and metrics that configuration produces, each with one value per
//! run of its shard, before anything is sized from it.

use crate::error::{Error, Result};
use crate::experiment::parallel::resolve_threads;
use crate::experiment::reproduce::regression::{
    ClassScope, Experiment, Metric, RegressionReport, RegressionSettings, ResultRow,
};
use crate::experiment::reproduce::{
    at_least_one, check_grid, check_wall_seconds, prefixed, runs_in_range,
};

impl Experiment {
    /// The metrics of its rows ([`RegressionReport::new`]), ascending.
    pub fn metrics(self) -> &'static [Metric] {
        match self {
            Experiment::E1 => &[Metric::Scmtl],
            Experiment::E2 => &[
                Metric::Ari,
                Metric::ClassesFound,
                Metric::Mcmtl,
                Metric::McmtlLastDraw,
                Metric::McmtlMinusLastDraw,
                Metric::McmtlMinusScmtl,
                Metric::Oracle,
                Metric::OracleMinusMcmtl,
                Metric::Scmtl,
            ],
            Experiment::E3 => &[
                Metric::JoinedTrueClass,
                Metric::JoinedTrueClassLastDraw,
                Metric::Mcmtl,
                Metric::McmtlLastDraw,
                Metric::McmtlMinusLastDraw,
                Metric::McmtlMinusScmtl,
                Metric::Scmtl,
            ],
        }
    }
}

impl RegressionSettings {
    /// Checks every field against the ranges of [`super::RegressionConfig::validate`];
    /// errors name `config.<field>`.
    pub fn check(&self) -> Result<()> {
        let mut experiments = self.experiments.clone();
        experiments.sort_unstable();
        experiments.dedup();
        if experiments.is_empty() || experiments != self.experiments {
            return Err(Error::invalid(
                "config.experiments",
                "must hold e1, e2, e3 or several of them, ascending, each once",
            ));
        }
        runs_in_range(self.runs, "config.runs")?;
        check_grid(&self.grid_n, "config.grid_n")?;
        check_grid(&self.grid_m, "config.grid_m")?;
        check_grid(&self.grid_m_transfer, "config.grid_m_transfer")?;
        at_least_one(self.transfer_tasks, "config.transfer_tasks")?;
        at_least_one(self.transfer_samples, "config.transfer_samples")?;
        at_least_one(self.test_points, "config.test_points")?;
        resolve_threads(Some(self.threads), "config.threads")?;
        if self.classes.classes.is_empty() {
            return Err(Error::invalid(
                "config.classes",
                "must hold at least one class",
            ));
        }
        self.prior().map_err(|e| prefixed(e, "config"))?;
        self.mcmtl_settings()
            .validate()
            .map_err(|e| prefixed(e, "config.mcmtl"))?;
        if let Some(shard) = self.shard {
            shard
                .validate(self.runs)
                .map_err(|e| prefixed(e, "config"))?;
        }
        Ok(())
    }

    /// The number of rows of a report of this configuration.
    fn row_count(&self) -> usize {
        let grid = self.grid_n.len() * self.grid_m.len();
        self.experiments
            .iter()
            .map(|&e| {
                let cells = match e {
                    Experiment::E1 => self.classes.len() * grid,
                    Experiment::E2 => grid,
                    Experiment::E3 => self.grid_m_transfer.len(),
                };
                cells * e.metrics().len()
            })
            .sum()
    }

    /// Why `row` is not a cell and metric of this configuration, if it is not.
    fn row_problem(&self, row: &ResultRow) -> Option<(&'static str, String)> {
        let e = row.experiment;
        if !self.experiments.contains(&e) {
            return Some(("experiment", format!("{e} is not in config.experiments")));
        }
        let class_ok = match (&row.class, e) {
            (ClassScope::One(name), Experiment::E1) => {
                self.classes.classes.iter().any(|c| &c.name == name)
            }
            (ClassScope::All, Experiment::E2 | Experiment::E3) => true,
            _ => false,
        };
        if !class_ok {
            return Some(("class", format!("{} is not a class of {e}", row.class)));
        }
        let (n_ok, ms) = match e {
            Experiment::E3 => (row.n == self.transfer_samples, &self.grid_m_transfer),
            _ => (self.grid_n.contains(&row.n), &self.grid_m),
        };
        if !n_ok {
            return Some(("n", format!("{} is not an N of {e} in config", row.n)));
        }
        if !ms.contains(&row.m) {
            return Some(("m", format!("{} is not an M of {e} in config", row.m)));
        }
        if !e.metrics().contains(&row.metric) {
            return Some(("metric", format!("{} is not a metric of {e}", row.metric)));
        }
        let runs = self.run_indices().len();
        if row.values.len() != runs {
            return Some((
                "values",
                format!(
                    "holds {} values, one per run of the report ({runs})",
                    row.values.len()
                ),
            ));
        }
        None
    }
}

impl RegressionReport {
    /// Checks the configuration ([`RegressionSettings::check`]), the wall time, and that the
    /// rows are exactly the configuration's cells and metrics, ascending, each once, with one
    /// value per run of the shard. Errors name the field (`rows[4].n`).
    pub fn check(&self) -> Result<()> {
        let c = &self.config;
        c.check()?;
        check_wall_seconds(self.wall_seconds, "wall_seconds")?;
        for (i, row) in self.rows.iter().enumerate() {
            if let Some((field, problem)) = c.row_problem(row) {
                return Err(Error::invalid(format!("rows[{i}].{field}"), problem));
            }
            if i > 0 && self.rows[i - 1].key() >= row.key() {
                return Err(Error::invalid(
                    format!("rows[{i}]"),
                    "repeats the cell and metric of a row before it, or is out of order",
                ));
            }
        }
        let expected = c.row_count();
        if self.rows.len() != expected {
            return Err(Error::invalid(
                "rows",
                format!(
                    "holds {} rows, the configuration {expected} (one per cell and metric)",
                    self.rows.len()
                ),
            ));
        }
        Ok(())
    }
}
