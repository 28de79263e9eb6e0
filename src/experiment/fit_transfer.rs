//! `bmtl-tui fit --new`: transfer from the fitted training tasks to new tasks
//! (docs/model.md §6, §10.12). Each new task gets its STL estimate, its class probabilities
//! and its transferred weights by [`Transfer`]: MCMTL's mixture (the call E3 makes), SCMTL's
//! posterior under the shared class.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::experiment::fit::rows;
use crate::inference::{McmtlFit, McmtlSettings, Method, ResolvedPrior, Transfer, fit_class};
use crate::model::{Hyperprior, TaskStats};

/// The new tasks of `fit --new`, validated against the training tasks' d.
#[derive(Debug, Clone)]
pub struct NewTasks {
    /// Their names, in input order.
    pub names: Vec<String>,
    /// Their statistics.
    pub stats: Vec<TaskStats>,
}

/// A weight vector's posterior: mean and (optionally) covariance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsOutput {
    /// The mean (d).
    pub mean: Vec<f64>,
    /// The covariance, row by row; omitted when the covariances are not written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cov: Option<Vec<Vec<f64>>>,
}

/// A class a new task may join, with its probability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewClassOutput {
    /// Its training tasks (indices into the training file's `tasks`); empty for a new
    /// class of the new task's own.
    pub members: Vec<usize>,
    /// Index into the output's `classes` when the member set is one of the returned
    /// classes; absent otherwise (a class of another kept draw, or a new class).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<usize>,
    /// The probability that the new task joins it.
    pub probability: f64,
}

/// One new task of the output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NewTaskOutput {
    /// The input name.
    pub name: String,
    /// Its STL estimate (the task alone under the fit's prior).
    pub stl: WeightsOutput,
    /// Its transferred weights (the mixture's mean and covariance under MCMTL).
    pub transferred: WeightsOutput,
    /// The classes it may join, a new class last (MCMTL); SCMTL's one class.
    pub classes: Vec<NewClassOutput>,
}

/// Transfers `fit` (by `method`, on `train` under ψ0 = `prior`) to each new task.
pub fn transfer_new(
    fit: &McmtlFit,
    train: &[TaskStats],
    prior: &Hyperprior,
    method: Method,
    settings: &McmtlSettings,
    new: &NewTasks,
    covariances: bool,
) -> Result<Vec<NewTaskOutput>> {
    let estimation =
        ResolvedPrior::resolve(train, prior, &settings.model.estimation(), &settings.em)?;
    let weights = |mean: &DVector<f64>, cov: &DMatrix<f64>| WeightsOutput {
        mean: mean.iter().copied().collect(),
        cov: covariances.then(|| rows(cov)),
    };
    let transferred: Vec<(WeightsOutput, Vec<NewClassOutput>)> =
        Transfer::new(method, fit, train, prior, settings)?
            .transfer_all(&new.stats)?
            .into_iter()
            .map(|t| {
                let classes = t
                    .classes
                    .into_iter()
                    .map(|c| NewClassOutput {
                        class: fit.classes.iter().position(|k| k.members == c.members),
                        members: c.members,
                        probability: c.probability,
                    })
                    .collect();
                (weights(&t.mean, &t.cov), classes)
            })
            .collect();
    new.names
        .iter()
        .zip(&new.stats)
        .zip(transferred)
        .map(|((name, s), (transferred, classes))| {
            let stl = fit_class(&[s], &estimation.prior, &settings.em)?
                .tasks
                .swap_remove(0);
            Ok(NewTaskOutput {
                name: name.clone(),
                stl: weights(&stl.mean, &stl.cov),
                transferred,
                classes,
            })
        })
        .collect()
}
