//! The model's component family, chosen once per resolved prior (docs/model.md §10): the
//! full NIW family, the per-dimension variance family, or the tied family of a draw's
//! shared Σ. Work written once against [`crate::model::ComponentFamily`] (a [`FamilyTask`]:
//! a Gibbs phase, a log joint, a transfer's evidence) runs with whichever the model has.

use nalgebra::DVector;

use crate::error::Result;
use crate::model::{
    ClassCov, ComponentFamily, FullFamily, KnownCovFamily, ModelPrior, TaskObs, VarianceFamily,
};

/// The component families of a resolved prior, built once so that samplers (and the
/// transfer of [`crate::inference::AveragedTransfer`]) can borrow them.
pub(crate) struct Families<'p> {
    prior: &'p ModelPrior,
    full: FullFamily<'p>,
    variance: VarianceFamily,
}

/// Work written once for every family, run by [`Families::run`] with the model's family
/// and the tasks' observations.
pub(crate) trait FamilyTask {
    type Output;
    fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<Self::Output>;
}

impl<'p> Families<'p> {
    pub(crate) fn new(prior: &'p ModelPrior) -> Self {
        Families {
            prior,
            full: FullFamily::new(prior.niw()),
            variance: prior.variance_family(),
        }
    }

    /// Runs `task` with the model's family (the tied family of the fit's shared Σ when
    /// `known`) over the observations `(ŵ_m, n_m, q_m)` (the class sees `n = q = 0` under
    /// task noise).
    pub(crate) fn run<T: FamilyTask>(
        &self,
        known: Option<&KnownCovFamily>,
        weights: Vec<DVector<f64>>,
        samples: &[f64],
        residuals: &[f64],
        task: T,
    ) -> Result<T::Output> {
        let obs: Vec<TaskObs> = weights
            .into_iter()
            .zip(samples.iter().zip(residuals))
            .map(|(w, (&n, &q))| self.prior.class_obs(w, n, q))
            .collect();
        self.run_obs(known, &obs, task)
    }

    /// [`Families::run`] over observations already mapped by [`ModelPrior::class_obs`].
    pub(crate) fn run_obs<T: FamilyTask>(
        &self,
        known: Option<&KnownCovFamily>,
        obs: &[TaskObs],
        task: T,
    ) -> Result<T::Output> {
        match (known, self.prior.settings().class_cov) {
            (Some(family), _) => task.run(family, obs),
            (None, ClassCov::Full) => task.run(&self.full, obs),
            (None, ClassCov::Diag | ClassCov::Iso) => task.run(&self.variance, obs),
        }
    }
}
