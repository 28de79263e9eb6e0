//! `reproduce pendulum --figure transfer` (docs/model.md §10.14): per run, SCMTL and MCMTL
//! policy iteration on M training tasks, then new tasks of the same classes learn their
//! policies alone (STL, `lspi`) or under the prior transferred from the training tasks'
//! final classes (SCMTL-transfer, MCMTL-transfer), at each N_new; the new tasks' balanced
//! steps, paired differences and the probability MCMTL-transfer puts on the true class.

use std::fmt::Write as _;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::error::Result;
use crate::experiment::reproduce::pendulum::{PendulumReport, PendulumSettings};
use crate::experiment::reproduce::{csv_number, format_mean_se};
use crate::inference::{Method, NoObserver, Transfer, TransferFit};
use crate::rl::{
    Estimator, PendulumTask, PolicyIteration, PolicyIterationSettings, Purpose, mean_over_tasks,
    stream_rng,
};

/// The new tasks of the transfer figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TransferSettings {
    /// New tasks per run.
    pub new_tasks: usize,
    /// Samples per new task N_new, ascending.
    pub new_samples: Vec<usize>,
}

/// The learners of the new tasks, in column order: STL and `lspi` on the new task alone,
/// then policy iteration under SCMTL's and MCMTL's transferred prior.
pub const LEARNERS: [&str; 4] = ["stl", "lspi", "scmtl_transfer", "mcmtl_transfer"];

/// The learners' names in tables and figures, in [`LEARNERS`] order.
pub const LEARNER_NAMES: [&str; 4] = ["STL", "lspi", "SCMTL-transfer", "MCMTL-transfer"];

/// The paired differences reported, `MCMTL-transfer − X` for X in this order (indices into
/// [`LEARNERS`]).
const PAIRED_AGAINST: [usize; 3] = [0, 2, 1];

/// One N_new of one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TransferCell {
    /// Samples per new task.
    pub new_samples: usize,
    /// Balanced steps of the new tasks' final policies averaged over new tasks, in
    /// [`LEARNERS`] order.
    pub balanced: [f64; 4],
    /// MCMTL-transfer's probability on each new task's true class at the last step, averaged
    /// over new tasks (a class counts by the fraction of its training tasks of that class).
    pub right_class: f64,
    /// MCMTL-transfer's probability of a new class of the task's own at the last step,
    /// averaged over new tasks.
    pub new_class: f64,
}

/// The transfer part of one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TransferRun {
    /// The seed of the run's new tasks (docs/model.md §10.14).
    pub new_seed: u64,
    /// K found by MCMTL on the training tasks at their last step.
    pub mcmtl_classes: usize,
    /// One cell per N_new, ascending.
    pub cells: Vec<TransferCell>,
}

/// The transfer part of the run with seed `seed`: training tasks `0..M` at the largest N
/// (the tasks of Fig. 5b), new tasks from their own seed.
pub fn run_transfer(
    config: &PendulumSettings,
    transfer: &TransferSettings,
    settings: &PolicyIterationSettings,
    seed: u64,
) -> Result<TransferRun> {
    let n_train = config.samples[config.samples.len() - 1];
    let train: Vec<PendulumTask> = (0..config.tasks)
        .map(|m| PendulumTask::draw(&config.classes, seed, m as u64, n_train))
        .collect();
    let mut transfers = Vec::with_capacity(2);
    let mut mcmtl_classes = 0;
    for method in [Method::Scmtl, Method::Mcmtl] {
        let last = PolicyIteration::new(&train, method, seed)?.run(settings, &mut NoObserver)?;
        if method == Method::Mcmtl {
            mcmtl_classes = last.classes;
        }
        transfers.push(last.transfer(settings)?);
    }
    let new_seed: u64 = stream_rng(seed, 0, Purpose::NewTasks).random();
    let n_max = transfer.new_samples[transfer.new_samples.len() - 1];
    let all_new: Vec<PendulumTask> = (0..transfer.new_tasks)
        .map(|j| PendulumTask::draw(&config.classes, new_seed, j as u64, n_max))
        .collect();
    let train_classes: Vec<usize> = train.iter().map(|t| t.class).collect();
    let cells = transfer
        .new_samples
        .iter()
        .map(|&n| {
            let new: Vec<PendulumTask> = all_new.iter().map(|t| t.truncated(n)).collect();
            let learn = NewTasks {
                new: &new,
                samples: n,
                seed: new_seed,
                config,
                settings,
            };
            learn.cell(&transfers, &train_classes)
        })
        .collect::<Result<_>>()?;
    Ok(TransferRun {
        new_seed,
        mcmtl_classes,
        cells,
    })
}

/// The new tasks of one N_new and how they learn.
struct NewTasks<'a> {
    new: &'a [PendulumTask],
    samples: usize,
    seed: u64,
    config: &'a PendulumSettings,
    settings: &'a PolicyIterationSettings,
}

impl NewTasks<'_> {
    /// The cell of this N_new: STL and `lspi` alone, then under each transfer (SCMTL's,
    /// MCMTL's), with MCMTL-transfer's probabilities of the true class and of a new one.
    fn cell(&self, transfers: &[Transfer], train_classes: &[usize]) -> Result<TransferCell> {
        let mut balanced = [0.0; 4];
        for (k, estimator) in [Estimator::Bayesian(Method::Stl), Estimator::Lspi]
            .into_iter()
            .enumerate()
        {
            let mut run = PolicyIteration::new(self.new, estimator, self.seed)?;
            run.run(self.settings, &mut NoObserver)?;
            balanced[k] = run.mean_balanced_steps(&self.config.evaluation);
        }
        let (mut right_class, mut new_class) = (0.0, 0.0);
        for (k, prior) in transfers.iter().enumerate() {
            let mut run = PolicyIteration::transferred(self.new, prior, self.seed)?;
            let fits = run
                .run(self.settings, &mut NoObserver)?
                .transfer
                .unwrap_or_default();
            balanced[2 + k] = run.mean_balanced_steps(&self.config.evaluation);
            if prior.method() == Method::Mcmtl {
                let right: Vec<f64> = fits
                    .iter()
                    .zip(self.new)
                    .map(|(fit, task)| fit.label_probability(train_classes, task.class))
                    .collect();
                right_class = mean_over_tasks(&right);
                let fresh: Vec<f64> = fits
                    .iter()
                    .map(TransferFit::new_class_probability)
                    .collect();
                new_class = mean_over_tasks(&fresh);
            }
        }
        Ok(TransferCell {
            new_samples: self.samples,
            balanced,
            right_class,
            new_class,
        })
    }
}

/// One N_new of the summary: the learners' balanced steps, the paired differences
/// `MCMTL-transfer − X` (X = STL, SCMTL-transfer, lspi) and the probability on the true class.
#[derive(Debug, Clone, Copy)]
pub struct TransferRow {
    /// N_new.
    pub new_samples: usize,
    /// Balanced steps in [`LEARNERS`] order.
    pub balanced: [MeanSe; 4],
    /// MCMTL-transfer − STL, − SCMTL-transfer, − lspi, paired per run.
    pub paired: [MeanSe; 3],
    /// MCMTL-transfer's mean probability on the true class.
    pub right_class: MeanSe,
    /// MCMTL-transfer's mean probability of a new class.
    pub new_class: MeanSe,
}

impl PendulumReport {
    /// The transfer summary over runs, one row per N_new (empty for the other figures).
    pub fn transfer_rows(&self) -> Vec<TransferRow> {
        let Some(transfer) = &self.config.transfer else {
            return Vec::new();
        };
        transfer
            .new_samples
            .iter()
            .enumerate()
            .map(|(i, &n)| {
                let cells: Vec<&TransferCell> = self
                    .runs
                    .iter()
                    .filter_map(|r| r.transfer.as_ref().and_then(|t| t.cells.get(i)))
                    .collect();
                let over = |f: &dyn Fn(&TransferCell) -> f64| {
                    MeanSe::of(&cells.iter().map(|c| f(c)).collect::<Vec<_>>())
                };
                TransferRow {
                    new_samples: n,
                    balanced: std::array::from_fn(|k| over(&|c| c.balanced[k])),
                    paired: PAIRED_AGAINST.map(|k| over(&|c| c.balanced[3] - c.balanced[k])),
                    right_class: over(&|c| c.right_class),
                    new_class: over(&|c| c.new_class),
                }
            })
            .collect()
    }

    /// The transfer section of `results.md`.
    pub(super) fn transfer_markdown(&self, s: &mut String) {
        let Some(transfer) = &self.config.transfer else {
            return;
        };
        let c = &self.config;
        let classes: Vec<f64> = self
            .runs
            .iter()
            .filter_map(|r| r.transfer.as_ref().map(|t| t.mcmtl_classes as f64))
            .collect();
        let _ = writeln!(
            s,
            "## Transfer to new control tasks (docs/model.md §10.14) — balanced steps of the new tasks' final policies (mean ± s.e. over runs)\n\nM = {} training tasks at N = {}, {} new tasks per run; MCMTL's K on the training tasks (last step): {:.2} on average.\n\n| N_new | STL | lspi | SCMTL-transfer | MCMTL-transfer | MC-tr − STL | MC-tr − SC-tr | MC-tr − lspi | P(true class) | P(new class) |\n|---|---|---|---|---|---|---|---|---|---|",
            c.tasks,
            c.samples[c.samples.len() - 1],
            transfer.new_tasks,
            MeanSe::of(&classes).mean,
        );
        for row in self.transfer_rows() {
            let [a, b, c, d] = row.balanced.map(|x| format_mean_se(&x, 1, 1.0));
            let [e, f, g] = row.paired.map(|x| format_mean_se(&x, 1, 1.0));
            let p = format_mean_se(&row.right_class, 3, 1.0);
            let q = format_mean_se(&row.new_class, 3, 1.0);
            let _ = writeln!(
                s,
                "| {} | {a} | {b} | {c} | {d} | {e} | {f} | {g} | {p} | {q} |",
                row.new_samples
            );
        }
        s.push('\n');
    }

    /// `transfer.csv`: per N_new the learners' balanced steps, the paired differences and
    /// the probability on the true class, one `new_samples,quantity,mean,se` line each.
    pub(super) fn transfer_csv(&self, header: &str) -> String {
        let mut out = format!("{header}new_samples,quantity,mean,se\n");
        let paired = PAIRED_AGAINST.map(|k| format!("mcmtl_transfer_minus_{}", LEARNERS[k]));
        for row in self.transfer_rows() {
            let quantities = LEARNERS
                .iter()
                .map(|l| l.to_string())
                .zip(row.balanced)
                .chain(paired.iter().cloned().zip(row.paired))
                .chain([
                    ("right_class_probability".to_string(), row.right_class),
                    ("new_class_probability".to_string(), row.new_class),
                ]);
            for (name, x) in quantities {
                let (mean, se) = (csv_number(x.mean), csv_number(x.se));
                let _ = writeln!(out, "{},{name},{mean},{se}", row.new_samples);
            }
        }
        out
    }
}
