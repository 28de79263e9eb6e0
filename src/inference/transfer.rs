//! Transfer to a new task — asymmetric learning: SCMTL's (docs/model.md §6.1), the new task's
//! posterior under a class of any model (§10.12), and MCMTL's by the last Gibbs draw as in the
//! paper (§6.2). Posterior averaging over the kept draws is in
//! [`crate::inference::AveragedTransfer`]. `reproduce regression` (E3) runs them.

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::inference::em::{ClassFit, EmSettings, fit_class};
use crate::inference::mcmtl::{McmtlFit, McmtlSettings};
use crate::math::sample_ln_weights;
use crate::model::{
    ClassCov, ClassParams, ClassSums, Hyperprior, HyperpriorScale, ModelPrior, ModelSettings,
    NoiseScope, PreparedClass, TaskPosterior, TaskStats,
};

/// How MCMTL transfers to a new task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TransferMode {
    /// The mixture over the kept draws' classes (docs/model.md §10.5; the default).
    #[default]
    Averaged,
    /// The paper's: the class of the last of `n_outer` draws (docs/model.md §6.2).
    LastDraw,
}

impl std::fmt::Display for TransferMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TransferMode::Averaged => "averaged",
            TransferMode::LastDraw => "last-draw",
        })
    }
}

/// SCMTL transfer: the learned θ is the new task's prior; its posterior is docs/model.md §3 under θ.
pub fn transfer_scmtl(params: &ClassParams, stats: &TaskStats) -> Result<TaskPosterior> {
    params.prepare()?.posterior(stats)
}

/// The posterior of a new task's weights under a class θ = (μ, Σ, σ²) of a model with prior
/// `prior` (docs/model.md §10.12): §3 under θ with class noise; under task noise §3 with the
/// task's own σ²_new, found by EM with (μ, Σ) fixed. Only the noise scope and `(α0, β0)` of
/// `prior` are used.
///
/// # Formula
///
/// ```text
/// task noise:  σ²_0 = β0/(α0 + 1);   repeat  (m, V) = §3 under (μ, Σ, σ²_t),
///              σ²_{t+1} = [β0 + ½ (q(m) + tr(G V))] / (α0 + 1 + n/2)
///              until |L_t − L_{t−1}| ≤ ε_EM |L_{t−1}|,   L = ln p(R | μ, Σ, σ²) + ln IG(σ²; α0, β0)
/// ```
pub fn new_task_posterior(
    class: &PreparedClass,
    stats: &TaskStats,
    prior: &ModelPrior,
    em: &EmSettings,
) -> Result<TaskPosterior> {
    match prior.settings().noise_scope {
        NoiseScope::Class => class.posterior(stats),
        NoiseScope::Task => own_noise_posterior(class, stats, prior, em),
    }
}

/// §3 under a class's `(μ, Σ)` with the task's own σ² ~ IG(α0, β0) of `prior`, found by EM
/// with (μ, Σ) fixed ([`new_task_posterior`]'s task-noise case, whatever the noise scope):
/// a new class's noise is the new task's own under either scope (docs/model.md §10.12).
pub fn own_noise_posterior(
    class: &PreparedClass,
    stats: &TaskStats,
    prior: &ModelPrior,
    em: &EmSettings,
) -> Result<TaskPosterior> {
    let (alpha, beta) = (prior.niw().shape(), prior.niw().rate());
    let n = stats.n as f64;
    let mut noise = beta / (alpha + 1.0);
    let mut post = class.posterior_with_noise(stats, noise)?;
    let mut objective = post.ln_marginal + prior.ln_density_noise(noise);
    for _ in 0..em.max_iterations {
        let expected = stats.residual(&post.mean) + stats.gram.component_mul(&post.cov).sum();
        noise = (beta + 0.5 * expected) / (alpha + 1.0 + n / 2.0);
        post = class.posterior_with_noise(stats, noise)?;
        let next = post.ln_marginal + prior.ln_density_noise(noise);
        if !next.is_finite() {
            return Err(Error::non_finite("new task's noise EM objective"));
        }
        let done = (next - objective).abs() <= em.tolerance * objective.abs();
        objective = next;
        if done {
            break;
        }
    }
    Ok(post)
}

/// A class the new task may join, with its probability.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferClass {
    /// Its training tasks, ascending; empty for a new class of the new task's own.
    pub members: Vec<usize>,
    /// The probability that the new task joins it.
    pub probability: f64,
}

/// The outcome of MCMTL transfer.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFit {
    /// The transferred weights: the posterior mean of the new task's weights (d).
    pub mean: DVector<f64>,
    /// Their posterior covariance (d×d; the mixture's under averaging).
    pub cov: DMatrix<f64>,
    /// The classes the new task may join, each member set once, a new class (empty members)
    /// last; probabilities sum to 1. The last-draw transfer has one, of probability 1.
    pub classes: Vec<TransferClass>,
}

impl TransferFit {
    /// The probability the transfer puts on the training tasks labelled `label` (true
    /// classes, or the shown labels of a found partition): each class it may join counts
    /// with the fraction of its training tasks of that label (a new class with none).
    ///
    /// # Formula
    ///
    /// `P_label = Σ_S P(S) · |{m ∈ S : c_m = label}| / |S|`, `c_m = labels[m]`
    pub fn label_probability(&self, labels: &[usize], label: usize) -> f64 {
        self.classes
            .iter()
            .filter(|c| !c.members.is_empty())
            .map(|c| {
                let right = c.members.iter().filter(|&&m| labels[m] == label).count();
                c.probability * right as f64 / c.members.len() as f64
            })
            .fold(0.0, |total, p| total + p)
    }

    /// The probability the transfer puts on a new class of the task's own (+0 without one:
    /// the sums start at +0, where `Iterator::sum` of no terms gives −0).
    pub fn new_class_probability(&self) -> f64 {
        self.classes
            .iter()
            .filter(|c| c.members.is_empty())
            .map(|c| c.probability)
            .fold(0.0, |total, p| total + p)
    }
}

/// Whether `model` is the paper's model for inference (split–merge and the sweep budget
/// aside, which change the chain only).
pub fn is_papers_model(model: &ModelSettings) -> bool {
    model.class_cov == ClassCov::Full
        && model.noise_scope == NoiseScope::Class
        && model.hyperprior_scale == HyperpriorScale::Fixed
        && !model.tied
        && !model.empirical_mean
        && model.class_means.is_independent()
}

/// The paper's last-draw transfer (docs/model.md §6.2) is the paper model's; other models
/// transfer by the mixture ([`crate::inference::AveragedTransfer::of_partition`], §10.12).
fn check_paper_model(settings: &McmtlSettings) -> Result<()> {
    if !is_papers_model(&settings.model) {
        return Err(Error::invalid(
            "model",
            "the last-draw transfer of docs/model.md §6.2 is the paper's model's (full covariance, class noise, fixed hyper-prior, untied); other models transfer by the mixture over the last draw",
        ));
    }
    Ok(())
}

/// EM under the paper's model with hyper-prior `prior`: transfer is derived for that model.
fn paper_em(stats: &[&TaskStats], prior: &Hyperprior, em: &EmSettings) -> Result<ClassFit> {
    fit_class(stats, &ModelPrior::new(prior, ModelSettings::paper())?, em)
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
    check_paper_model(settings)?;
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
    let mut posterior = paper_em(&[stats], prior, &settings.em)?.tasks.remove(0);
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
        posterior = paper_em(&[stats], hyper, &settings.em)?.tasks.remove(0);
    }
    let members = class.map_or_else(Vec::new, |c| fit.classes[c].members.clone());
    Ok(TransferFit {
        mean: posterior.mean,
        cov: posterior.cov,
        classes: vec![TransferClass {
            members,
            probability: 1.0,
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::{AveragedTransfer, EmSettings, InitialAssignment, NoObserver, mcmtl};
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

    /// §3 by explicit inverses: `V = (G/σ² + Σ⁻¹)⁻¹`, `m = V (g/σ² + Σ⁻¹μ)`.
    fn dense_posterior(theta: &ClassParams, s: &TaskStats) -> (DVector<f64>, DMatrix<f64>) {
        let cov_inv = theta.cov.clone().try_inverse().unwrap();
        let v = (&s.gram / theta.noise_var + &cov_inv)
            .try_inverse()
            .unwrap();
        let m = &v * (&s.cross / theta.noise_var + &cov_inv * &theta.mean);
        (m, v)
    }

    #[test]
    fn averaged_transfer_is_the_closed_form_mixture_over_kept_draws() {
        let mut rng = ChaCha8Rng::seed_from_u64(82);
        let centres = [
            DVector::from_vec(vec![1.0, -1.0, 0.5]),
            DVector::from_vec(vec![-1.0, 1.0, 0.0]),
        ];
        let train: Vec<TaskStats> = (0..6)
            .map(|t| task(&centres[t % 2], 10, 0.5, &mut rng).1)
            .collect();
        let p = Hyperprior::isotropic(3, 0.1, 4.0, 0.5, 2.0, 1.0).unwrap();
        let settings = McmtlSettings::regression();
        let truth = [0, 1, 0, 1, 0, 1];
        let mut fit = crate::inference::ResolvedPrior::paper(&p)
            .unwrap()
            .fit_partition(&train, &truth, &settings.em)
            .unwrap();
        fit.tau = Some(2.0);
        for draw in [&truth[..], &truth, &[0; 6], &truth] {
            fit.kept.push(draw);
        }
        let (_, new) = task(&centres[1], 5, 0.5, &mut rng);
        let got = AveragedTransfer::new(&fit, &train, &p, &settings)
            .unwrap()
            .transfer(&new)
            .unwrap();

        let n = new.n as f64;
        let evidence = |psi: &Hyperprior, m: &DVector<f64>, v: &DMatrix<f64>| {
            psi.ln_predictive(m, n, new.residual(m)) + 0.5 * v.determinant().ln()
        };
        let stl = paper_em(&[&new], &p, &settings.em).unwrap().tasks.remove(0);
        let new_class = (
            2.0f64.ln() + evidence(&p, &stl.mean, &stl.cov),
            stl.mean.clone(),
            stl.cov.clone(),
        );
        let class_of = |members: &[usize]| {
            let refs: Vec<&TaskStats> = members.iter().map(|&t| &train[t]).collect();
            let em = paper_em(&refs, &p, &settings.em).unwrap();
            let mut sums = ClassSums::empty(3);
            for (s, post) in refs.iter().zip(&em.tasks) {
                sums.add(&post.mean, s.n as f64, s.residual(&post.mean));
            }
            let psi = p.posterior(&sums).unwrap();
            let (m, v) = dense_posterior(&em.params, &new);
            ((members.len() as f64).ln() + evidence(&psi, &m, &v), m, v)
        };
        let draws = [
            (
                0.75,
                vec![
                    class_of(&[0, 2, 4]),
                    class_of(&[1, 3, 5]),
                    new_class.clone(),
                ],
            ),
            (0.25, vec![class_of(&[0, 1, 2, 3, 4, 5]), new_class]),
        ];
        let mut mean = DVector::zeros(3);
        let mut second = DMatrix::zeros(3, 3);
        let mut probs = Vec::new();
        for (weight, options) in &draws {
            let total: f64 = options.iter().map(|o| o.0.exp()).sum();
            for (ln_w, m, v) in options {
                let omega = weight * ln_w.exp() / total;
                mean += m * omega;
                second += (v + m * m.transpose()) * omega;
                probs.push(omega);
            }
        }
        let cov = second - &mean * mean.transpose();
        assert!(
            (&got.mean - &mean).norm() < 1e-9 * mean.norm(),
            "{} {}",
            got.mean,
            mean
        );
        assert!((&got.cov - &cov).norm() < 1e-9 * cov.norm());
        // Classes by member set, a new class last: evens, odds, all, new.
        let members: Vec<&[usize]> = got.classes.iter().map(|c| c.members.as_slice()).collect();
        assert_eq!(
            members,
            [&[0, 2, 4][..], &[1, 3, 5], &[0, 1, 2, 3, 4, 5], &[]]
        );
        let expected = [probs[0], probs[1], probs[3], probs[2] + probs[4]];
        for (c, e) in got.classes.iter().zip(expected) {
            assert!((c.probability - e).abs() < 1e-12, "{} {e}", c.probability);
        }
        // The new task comes from the odd tasks' class, and the mixture says so.
        assert!(got.classes[1].probability > 0.5, "{:?}", got.classes);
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
            averaging: crate::inference::AveragingSettings::default(),
        };
        let fit = mcmtl(&train, &p, &settings, &mut rng, &mut NoObserver).unwrap();
        let (mut err_mc, mut err_stl, mut err_sc) = (0.0, 0.0, 0.0);
        let shared = paper_em(&train.iter().collect::<Vec<_>>(), &p, &settings.em).unwrap();
        for i in 0..10 {
            let (w, s) = task(&centres[1], 6, 0.3, &mut rng);
            let t = transfer_mcmtl(&fit, &train, &p, &s, &settings, &mut rng).unwrap();
            if i == 0 {
                assert_eq!(t.classes[0].members, fit.classes[fit.assignment[1]].members);
            }
            err_mc += (&t.mean - &w).norm_squared();
            err_stl +=
                (&paper_em(&[&s], &p, &settings.em).unwrap().tasks[0].mean - &w).norm_squared();
            err_sc += (&transfer_scmtl(&shared.params, &s).unwrap().mean - &w).norm_squared();
        }
        assert!(
            err_mc < err_stl && err_mc < err_sc,
            "{err_mc} {err_stl} {err_sc}"
        );
    }

    #[test]
    fn new_task_noise_is_the_map_of_its_own_sigma2() {
        let mut rng = ChaCha8Rng::seed_from_u64(83);
        let (_, s) = task(&DVector::from_vec(vec![1.0, -0.5, 0.2]), 12, 0.7, &mut rng);
        let theta = ClassParams {
            mean: DVector::from_vec(vec![0.8, -0.4, 0.0]),
            cov: DMatrix::identity(3, 3) * 0.2,
            noise_var: 9.0,
        }
        .prepare()
        .unwrap();
        let p = Hyperprior::isotropic(3, 1.0, 5.0, 1.0, 2.0, 1.5).unwrap();
        let em = EmSettings {
            tolerance: 1e-14,
            max_iterations: 10_000,
        };
        let class = ModelPrior::new(&p, ModelSettings::paper()).unwrap();
        assert_eq!(
            new_task_posterior(&theta, &s, &class, &em).unwrap(),
            theta.posterior(&s).unwrap()
        );
        let task_noise = ModelPrior::new(
            &p,
            ModelSettings {
                noise_scope: NoiseScope::Task,
                ..ModelSettings::paper()
            },
        )
        .unwrap();
        let got = new_task_posterior(&theta, &s, &task_noise, &em).unwrap();
        // Independent: golden-section search of L(σ²) = ln p(R | μ, Σ, σ²) + ln IG(σ²) on ln σ².
        let objective = |ln_s2: f64| {
            let s2 = ln_s2.exp();
            theta.posterior_with_noise(&s, s2).unwrap().ln_marginal
                + task_noise.ln_density_noise(s2)
        };
        let ratio = (5f64.sqrt() - 1.0) / 2.0;
        let (mut lo, mut hi) = (-10.0f64, 10.0f64);
        while hi - lo > 1e-10 {
            let (x1, x2) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
            if objective(x1) >= objective(x2) {
                hi = x2;
            } else {
                lo = x1;
            }
        }
        let best = theta
            .posterior_with_noise(&s, ((lo + hi) / 2.0).exp())
            .unwrap();
        assert!(
            (&got.mean - &best.mean).norm() < 1e-7,
            "{} {}",
            got.mean,
            best.mean
        );
        assert!((&got.cov - &best.cov).norm() < 1e-7);
        // Not the class's σ² (9.0): the task's own data set it.
        assert!((&got.mean - &theta.posterior(&s).unwrap().mean).norm() > 1e-3);
    }
}
