//! Transfer to a new task — asymmetric learning (docs/model.md §6).

use rand::Rng;

use crate::error::{Error, Result};
use crate::inference::em::fit_class;
use crate::inference::mcmtl::{McmtlFit, McmtlSettings};
use crate::math::sample_ln_weights;
use crate::model::{
    ClassCov, ClassParams, ClassSums, Hyperprior, HyperpriorScale, NoiseScope, TaskPosterior,
    TaskStats,
};

/// SCMTL transfer: the learned θ is the new task's prior; its posterior is docs/model.md §3 under θ.
pub fn transfer_scmtl(params: &ClassParams, stats: &TaskStats) -> Result<TaskPosterior> {
    params.prepare()?.posterior(stats)
}

/// The outcome of MCMTL transfer.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFit {
    /// The training class the new task ends in, `None` for a new class of its own.
    pub class: Option<usize>,
    /// The posterior of the new task's weights.
    pub posterior: TaskPosterior,
}

/// MCMTL transfer (docs/model.md §6): the training tasks' classes and ŵ stay fixed; alternate,
/// `settings.n_outer` times, (a) a Gibbs draw of the new task's class given its current ŵ,
/// and (b) its weights — EM for the new task alone under ψ_c, the posterior of ψ0 given
/// class c's tasks, or STL under ψ0 if it opens a new class. Starts from STL.
pub fn transfer_mcmtl(
    fit: &McmtlFit,
    train: &[TaskStats],
    prior: &Hyperprior,
    stats: &TaskStats,
    settings: &McmtlSettings,
    rng: &mut impl Rng,
) -> Result<TransferFit> {
    settings.validate()?;
    let model = &settings.model;
    if model.class_cov != ClassCov::Full
        || model.noise_scope != NoiseScope::Class
        || model.hyperprior_scale != HyperpriorScale::Fixed
    {
        return Err(Error::invalid(
            "model",
            "MCMTL transfer supports the paper's model only (full covariance, class noise, fixed hyper-prior)",
        ));
    }
    let weights = fit.weights();
    let class_priors = fit
        .classes
        .iter()
        .map(|class| {
            let mut sums = ClassSums::empty(prior.dim());
            for &t in &class.members {
                sums.add(
                    &weights[t],
                    train[t].n as f64,
                    train[t].residual(&weights[t]),
                );
            }
            prior
                .posterior(&sums)
                .map(|post| (class.members.len(), post))
        })
        .collect::<Result<Vec<_>>>()?;
    let tau = fit.tau.unwrap_or(settings.tau);
    let n = stats.n as f64;
    let mut class = None;
    let mut posterior = fit_class(&[stats], prior, &settings.em)?.tasks.remove(0);
    for _ in 0..settings.n_outer {
        let q = stats.residual(&posterior.mean);
        let mut ln_weights: Vec<f64> = class_priors
            .iter()
            .map(|(count, post)| (*count as f64).ln() + post.ln_predictive(&posterior.mean, n, q))
            .collect();
        ln_weights.push(tau.ln() + prior.ln_predictive(&posterior.mean, n, q));
        let choice = sample_ln_weights(&ln_weights, rng);
        class = (choice < class_priors.len()).then_some(choice);
        let hyper = class.map_or(prior, |c| &class_priors[c].1);
        posterior = fit_class(&[stats], hyper, &settings.em)?.tasks.remove(0);
    }
    Ok(TransferFit { class, posterior })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::{EmSettings, InitialAssignment, NoObserver, mcmtl, scmtl};
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn task(
        centre: &DVector<f64>,
        n: usize,
        noise: f64,
        rng: &mut ChaCha8Rng,
    ) -> (DVector<f64>, TaskStats) {
        let w = centre + DVector::from_fn(3, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal));
        let x = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
        let y = &x * &w + DVector::from_fn(n, |_, _| noise * rng.sample::<f64, _>(StandardNormal));
        (w, TaskStats::from_regression(&x, &y).unwrap())
    }

    #[test]
    fn new_task_joins_its_class_and_beats_stl() {
        let mut rng = ChaCha8Rng::seed_from_u64(81);
        let centres = [
            DVector::from_vec(vec![4.0, -2.0, 1.0]),
            DVector::from_vec(vec![-4.0, 2.0, 0.0]),
        ];
        let train: Vec<TaskStats> = (0..12)
            .map(|t| task(&centres[t % 2], 20, 1.0, &mut rng).1)
            .collect();
        let p = Hyperprior::isotropic(3, 0.01, 3.0, 0.1, 2.0, 1.0).unwrap();
        let settings = McmtlSettings {
            tau: 1.0,
            n_outer: 3,
            gibbs_per_task: 5,
            init: InitialAssignment::Singletons,
            em: EmSettings::default(),
            model: crate::model::ModelSettings::paper(),
        };
        let fit = mcmtl(&train, &p, &settings, &mut rng, &mut NoObserver).unwrap();
        let (mut err_mc, mut err_stl, mut err_sc) = (0.0, 0.0, 0.0);
        let shared = scmtl(&train, &p, &settings.em).unwrap();
        for i in 0..10 {
            let (w, s) = task(&centres[1], 6, 0.3, &mut rng);
            let t = transfer_mcmtl(&fit, &train, &p, &s, &settings, &mut rng).unwrap();
            if i == 0 {
                assert_eq!(t.class, Some(fit.assignment[1]));
            }
            err_mc += (&t.posterior.mean - &w).norm_squared();
            err_stl +=
                (&fit_class(&[&s], &p, &settings.em).unwrap().tasks[0].mean - &w).norm_squared();
            err_sc += (&transfer_scmtl(&shared.params, &s).unwrap().mean - &w).norm_squared();
        }
        assert!(
            err_mc < err_stl && err_mc < err_sc,
            "{err_mc} {err_stl} {err_sc}"
        );
    }
}
