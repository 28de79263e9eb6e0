//! The check of a pendulum `results.json` read back by `reproduce merge`: its configuration
//! within the ranges [`super::PendulumConfig::validate`] enforces, and every run and cell as
//! that configuration produces them, before anything is sized from it.

use crate::error::{Error, Result};
use crate::experiment::parallel::resolve_threads;
use crate::experiment::reproduce::pendulum::{
    PendulumReport, PendulumSettings, RunResult, check_samples_span, run_seed,
};
use crate::experiment::reproduce::{
    at_least_one, check_grid, check_wall_seconds, prefixed, runs_in_range,
};
use crate::rl::Method;

impl PendulumSettings {
    /// Checks every field against the ranges of [`super::PendulumConfig::validate`]; errors
    /// name `config.<field>`.
    pub fn check(&self) -> Result<()> {
        runs_in_range(self.runs, "config.runs")?;
        at_least_one(self.tasks, "config.tasks")?;
        at_least_one(self.iterations, "config.iterations")?;
        resolve_threads(Some(self.threads), "config.threads")?;
        check_grid(&self.samples, "config.samples")?;
        check_samples_span(self.figure, &self.samples, "config.samples")?;
        check_grid(&self.task_counts, "config.task_counts")?;
        at_least_one(self.evaluation.episodes, "config.evaluation.episodes")?;
        at_least_one(self.evaluation.max_steps, "config.evaluation.max_steps")?;
        self.classes.validate().map_err(|e| prefixed(e, "config"))?;
        self.model.validate().map_err(|e| prefixed(e, "config"))?;
        self.averaging
            .validate()
            .map_err(|e| prefixed(e, "config"))?;
        if let Some(shard) = self.shard {
            shard
                .validate(self.runs)
                .map_err(|e| prefixed(e, "config"))?;
        }
        Ok(())
    }
}

impl PendulumReport {
    /// Checks the configuration ([`PendulumSettings::check`]), the wall time, and that the
    /// report holds exactly the runs of its shard, each with its seed and the cells of
    /// [`PendulumSettings::cells`] in order, every balanced-steps value in
    /// `[0, evaluation.max_steps]`. Errors name the field (`runs[2].cells[1].samples`).
    pub fn check(&self) -> Result<()> {
        let c = &self.config;
        c.check()?;
        check_wall_seconds(self.wall_seconds, "wall_seconds")?;
        let expected = match c.shard {
            Some(shard) => shard.runs(c.runs),
            None => 0..c.runs,
        };
        if self.runs.len() != expected.len() {
            return Err(Error::invalid(
                "runs",
                format!(
                    "holds {} runs, the configuration {} (runs {}..{})",
                    self.runs.len(),
                    expected.len(),
                    expected.start,
                    expected.end
                ),
            ));
        }
        let cells = c.cells();
        let max_steps = c.evaluation.max_steps as f64;
        for (i, (run, index)) in self.runs.iter().zip(expected).enumerate() {
            if run.run != index {
                return Err(Error::invalid(
                    format!("runs[{i}].run"),
                    format!("{} should be {index}", run.run),
                ));
            }
            if run.seed != run_seed(c.seed, index) {
                return Err(Error::invalid(
                    format!("runs[{i}].seed"),
                    format!(
                        "{} is not the seed of run {index} under config.seed",
                        run.seed
                    ),
                ));
            }
            if run.cells.len() != cells.len() {
                return Err(Error::invalid(
                    format!("runs[{i}].cells"),
                    format!(
                        "holds {} cells, the configuration {} (M, N) pairs",
                        run.cells.len(),
                        cells.len()
                    ),
                ));
            }
            for (j, (cell, &(m, n))) in run.cells.iter().zip(&cells).enumerate() {
                let field = format!("runs[{i}].cells[{j}]");
                if (cell.tasks, cell.samples) != (m, n) {
                    return Err(Error::invalid(
                        field,
                        format!(
                            "is (M = {}, N = {}), the configuration's cell {j} is (M = {m}, N = {n})",
                            cell.tasks, cell.samples
                        ),
                    ));
                }
                for method in Method::ALL {
                    let steps = cell.balanced(method);
                    if !(0.0..=max_steps).contains(&steps) {
                        return Err(Error::invalid(
                            format!("{field}.balanced[{}]", method.index()),
                            format!("{steps} must be in [0, {max_steps}] (the evaluation cap)"),
                        ));
                    }
                }
            }
            check_transfer(c, run, i)?;
        }
        Ok(())
    }
}

/// Checks run `i`'s transfer part: present exactly for the transfer figure, one cell per
/// N_new in order, balanced steps within the cap and probabilities in [0, 1].
fn check_transfer(c: &PendulumSettings, run: &RunResult, i: usize) -> Result<()> {
    let field = format!("runs[{i}].transfer");
    let (settings, transfer) = match (&c.transfer, &run.transfer) {
        (None, None) => return Ok(()),
        (Some(s), Some(t)) => (s, t),
        (expected, _) => {
            let problem = match expected {
                Some(_) => "is missing; config.transfer asks for it",
                None => "is present without config.transfer",
            };
            return Err(Error::invalid(field, problem));
        }
    };
    at_least_one(settings.new_tasks, "config.transfer.new_tasks")?;
    check_grid(&settings.new_samples, "config.transfer.new_samples")?;
    let found: Vec<usize> = transfer.cells.iter().map(|x| x.new_samples).collect();
    if found != settings.new_samples {
        return Err(Error::invalid(
            format!("{field}.cells"),
            format!(
                "N_new {found:?} differ from config.transfer.new_samples {:?}",
                settings.new_samples
            ),
        ));
    }
    let max_steps = c.evaluation.max_steps as f64;
    for (j, cell) in transfer.cells.iter().enumerate() {
        if let Some(k) = cell
            .balanced
            .iter()
            .position(|v| !(0.0..=max_steps).contains(v))
        {
            return Err(Error::invalid(
                format!("{field}.cells[{j}].balanced[{k}]"),
                format!("must be in [0, {max_steps}] (the evaluation cap)"),
            ));
        }
        for (name, p) in [
            ("right_class", cell.right_class),
            ("new_class", cell.new_class),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(Error::invalid(
                    format!("{field}.cells[{j}].{name}"),
                    "must be in [0, 1]",
                ));
            }
        }
    }
    Ok(())
}
