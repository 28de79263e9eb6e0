//! The prior new tasks get from the training tasks' fit, by method (docs/model.md §6, §10.12,
//! §10.14): SCMTL's one class as the new task's prior, MCMTL's mixture over the kept draws'
//! classes ([`AveragedTransfer`]). The one transfer call behind `fit --new` and transfer in
//! policy iteration ([`crate::rl::PolicyIteration::transferred`]).

use crate::error::{Error, Result};
use crate::inference::averaged_transfer::AveragedTransfer;
use crate::inference::em::EmSettings;
use crate::inference::empirical::ResolvedPrior;
use crate::inference::learner::Method;
use crate::inference::mcmtl::{McmtlFit, McmtlSettings};
use crate::inference::transfer::{TransferClass, TransferFit, new_task_posterior};
use crate::model::{Hyperprior, ModelPrior, PreparedClass, TaskStats};

/// Transfer from a fit of the training tasks to any number of new tasks, prepared once.
#[derive(Debug, Clone)]
pub struct Transfer {
    kind: Kind,
}

#[derive(Debug, Clone)]
enum Kind {
    /// SCMTL: θ̂ of the one class, its members and the estimation model resolved over the
    /// training tasks (for the new task's own σ² under task noise).
    Scmtl {
        theta: PreparedClass,
        members: Vec<usize>,
        prior: ModelPrior,
        em: EmSettings,
    },
    /// MCMTL: the mixture over the kept draws' classes.
    Mcmtl(AveragedTransfer),
}

impl Transfer {
    /// Prepares the transfer of `method`'s `fit` on `train` (ψ0 = `prior`, `settings` the
    /// fit's). STL learns nothing to transfer and is refused (field `method`).
    pub fn new(
        method: Method,
        fit: &McmtlFit,
        train: &[TaskStats],
        prior: &Hyperprior,
        settings: &McmtlSettings,
    ) -> Result<Self> {
        let kind = match method {
            Method::Stl => {
                return Err(Error::invalid(
                    "method",
                    "stl learns nothing to transfer; choose scmtl or mcmtl",
                ));
            }
            Method::Scmtl => {
                let [class] = fit.classes.as_slice() else {
                    return Err(Error::invalid(
                        "fit",
                        format!("SCMTL's fit has one class, not {}", fit.classes.len()),
                    ));
                };
                let model = settings.model.estimation();
                let resolved = ResolvedPrior::resolve(train, prior, &model, &settings.em)?;
                Kind::Scmtl {
                    theta: class.fit.params.prepare()?,
                    members: class.members.clone(),
                    prior: resolved.prior,
                    em: settings.em,
                }
            }
            Method::Mcmtl => Kind::Mcmtl(AveragedTransfer::new(fit, train, prior, settings)?),
        };
        Ok(Transfer { kind })
    }

    /// The method whose fit is transferred.
    pub fn method(&self) -> Method {
        match self.kind {
            Kind::Scmtl { .. } => Method::Scmtl,
            Kind::Mcmtl(_) => Method::Mcmtl,
        }
    }

    /// The transferred posterior of each new task, in order: under SCMTL §3 under θ̂ (the
    /// new task's own σ² by EM under task noise, §10.12) with its one class of probability 1;
    /// under MCMTL the mixture of §10.5/§10.12.
    pub fn transfer_all(&self, new: &[TaskStats]) -> Result<Vec<TransferFit>> {
        match &self.kind {
            Kind::Scmtl {
                theta,
                members,
                prior,
                em,
            } => new
                .iter()
                .map(|s| {
                    let post = new_task_posterior(theta, s, prior, em)?;
                    Ok(TransferFit {
                        mean: post.mean,
                        cov: post.cov,
                        classes: vec![TransferClass {
                            members: members.clone(),
                            probability: 1.0,
                        }],
                    })
                })
                .collect(),
            Kind::Mcmtl(mixture) => mixture.transfer_all(new),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::ResolvedPrior;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn task(centre: &DVector<f64>, n: usize, rng: &mut ChaCha8Rng) -> TaskStats {
        let w = centre + DVector::from_fn(3, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal));
        let x = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
        let y = &x * &w + DVector::from_fn(n, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
        TaskStats::from_regression(&x, &y).unwrap()
    }

    #[test]
    fn two_far_apart_classes_each_new_task_gets_its_own() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let centres = [
            DVector::from_vec(vec![5.0, -5.0, 2.0]),
            DVector::from_vec(vec![-5.0, 5.0, -2.0]),
        ];
        let train: Vec<TaskStats> = (0..8)
            .map(|t| task(&centres[t % 2], 15, &mut rng))
            .collect();
        let prior = Hyperprior::isotropic(3, 0.1, 10.0, 0.5, 2.0, 1.0).unwrap();
        let settings = McmtlSettings::regression();
        let truth = [0, 1, 0, 1, 0, 1, 0, 1];
        let mut fit = ResolvedPrior::paper(&prior)
            .unwrap()
            .fit_partition(&train, &truth, &settings.em)
            .unwrap();
        fit.tau = Some(1.0);
        let transfer = Transfer::new(Method::Mcmtl, &fit, &train, &prior, &settings).unwrap();
        let new: Vec<TaskStats> = (0..4).map(|j| task(&centres[j % 2], 6, &mut rng)).collect();
        for (j, t) in transfer.transfer_all(&new).unwrap().iter().enumerate() {
            let right = &t.classes[j % 2];
            assert_eq!(right.members, fit.classes[j % 2].members);
            assert!(right.probability > 0.99, "task {j}: {:?}", t.classes);
            // Its mean is the right class's posterior, not the other's.
            let near = (&t.mean - &centres[j % 2]).norm();
            assert!(near < 1.0, "task {j}: {} far from its centre", t.mean);
        }
        let err = Transfer::new(Method::Stl, &fit, &train, &prior, &settings).unwrap_err();
        assert!(err.to_string().starts_with("method:"), "{err}");
        let err = Transfer::new(Method::Scmtl, &fit, &train, &prior, &settings).unwrap_err();
        assert!(err.to_string().starts_with("fit:"), "{err}");
    }
}
