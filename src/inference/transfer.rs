//! Transfer to a new task — asymmetric learning: SCMTL's (docs/model.md §6.1), MCMTL's by the
//! last Gibbs draw as in the paper (§6.2), and MCMTL's by posterior averaging over the kept
//! draws (§10.5). `reproduce regression` (E3) runs them.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::inference::em::{ClassFit, EmSettings, fit_class};
use crate::inference::mcmtl::{McmtlFit, McmtlSettings};
use crate::math::{SpdFactor, ln_sum_exp, sample_ln_weights, symmetrize};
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

/// Transfer is derived for the paper's model only (docs/model.md §6, §10.5).
fn check_paper_model(settings: &McmtlSettings) -> Result<()> {
    let model = &settings.model;
    if model.class_cov != ClassCov::Full
        || model.noise_scope != NoiseScope::Class
        || model.hyperprior_scale != HyperpriorScale::Fixed
        || !model.class_means.is_independent()
    {
        return Err(Error::invalid(
            "model",
            "MCMTL transfer supports the paper's model only (full covariance, class noise, fixed hyper-prior, independent class means)",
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

/// One member set of the kept draws: its size, ψ_S (the posterior of ψ0 given its tasks'
/// `(ŵ_m, n_m, q̂_m)`, with ŵ from EM on S) and θ_S (EM on S).
#[derive(Debug, Clone)]
struct DrawClass {
    members: Vec<usize>,
    psi: Hyperprior,
    theta: PreparedClass,
}

/// Transfer by posterior averaging (docs/model.md §10.5), prepared once from a fit and its
/// training tasks, then applied to any number of new tasks. Every class of every kept draw
/// is fitted once per distinct member set.
#[derive(Debug, Clone)]
pub struct AveragedTransfer {
    prior: Hyperprior,
    em: EmSettings,
    tau: f64,
    classes: Vec<DrawClass>,
    /// Each distinct kept draw: its fraction of the kept draws and its classes (indices into
    /// `classes`).
    draws: Vec<(f64, Vec<usize>)>,
}

impl AveragedTransfer {
    /// Prepares the mixture from `fit`'s kept draws (its own partition if it kept none),
    /// with τ the fit's final τ.
    pub fn new(
        fit: &McmtlFit,
        train: &[TaskStats],
        prior: &Hyperprior,
        settings: &McmtlSettings,
    ) -> Result<Self> {
        settings.validate()?;
        check_paper_model(settings)?;
        if fit.assignment.len() != train.len() {
            return Err(Error::invalid(
                "train",
                format!(
                    "{} training tasks for a fit of {}",
                    train.len(),
                    fit.assignment.len()
                ),
            ));
        }
        let partitions: Vec<(&[usize], f64)> = if fit.kept.is_empty() {
            vec![(fit.assignment.as_slice(), 1.0)]
        } else {
            fit.kept.distinct().collect()
        };
        let mut index: HashMap<Vec<usize>, usize> = HashMap::new();
        let mut classes = Vec::new();
        let mut draws = Vec::with_capacity(partitions.len());
        for (labels, weight) in partitions {
            let k = labels.iter().copied().max().map_or(0, |v| v + 1);
            let mut ids = Vec::with_capacity(k);
            for c in 0..k {
                let members: Vec<usize> = (0..labels.len()).filter(|&t| labels[t] == c).collect();
                let id = match index.get(&members) {
                    Some(&id) => id,
                    None => {
                        classes.push(draw_class(&members, train, prior, settings)?);
                        index.insert(members, classes.len() - 1);
                        classes.len() - 1
                    }
                };
                ids.push(id);
            }
            draws.push((weight, ids));
        }
        Ok(AveragedTransfer {
            prior: prior.clone(),
            em: settings.em,
            tau: fit.tau.unwrap_or(settings.tau),
            classes,
            draws,
        })
    }

    /// The transferred weights of a new task.
    ///
    /// # Formula
    ///
    /// ```text
    /// ŵ_new = STL estimate,  q̂_new = q_new(ŵ_new)
    /// per kept draw l:  ω_k ∝ M_k exp ℓ(new | ψ_{S_k}),  ω_new ∝ τ exp ℓ(new | ψ0),  Σ ω = 1
    /// w̃ = Σ_l (1/L) [Σ_k ω_k m_k + ω_new m_new]          (m_k: §3 under θ_{S_k}; m_new: STL)
    /// Ṽ = Σ_l (1/L) [Σ_k ω_k (V_k + m_k m_kᵀ) + ω_new (V_new + m_new m_newᵀ)] − w̃ w̃ᵀ
    /// ```
    pub fn transfer(&self, stats: &TaskStats) -> Result<TransferFit> {
        let stl = paper_em(&[stats], &self.prior, &self.em)?.tasks.remove(0);
        let posts: Vec<TaskPosterior> = self
            .classes
            .iter()
            .map(|c| c.theta.posterior(stats))
            .collect::<Result<_>>()?;
        let ln_evidence: Vec<f64> = self
            .classes
            .iter()
            .zip(&posts)
            .map(|(c, post)| {
                Ok((c.members.len() as f64).ln() + ln_laplace_evidence(&c.psi, post, stats)?)
            })
            .collect::<Result<_>>()?;
        let ln_new = self.tau.ln() + ln_laplace_evidence(&self.prior, &stl, stats)?;
        let mut probability = vec![0.0; self.classes.len()];
        let mut p_new = 0.0;
        let mut ln_weights = Vec::new();
        for (weight, ids) in &self.draws {
            ln_weights.clear();
            ln_weights.extend(ids.iter().map(|&id| ln_evidence[id]));
            ln_weights.push(ln_new);
            let total = ln_sum_exp(&ln_weights);
            for (&id, w) in ids.iter().zip(&ln_weights) {
                probability[id] += weight * (w - total).exp();
            }
            p_new += weight * (ln_new - total).exp();
        }
        let mut mean = &stl.mean * p_new;
        let mut second = (&stl.cov + &stl.mean * stl.mean.transpose()) * p_new;
        let mut classes = Vec::new();
        for ((class, &p), post) in self.classes.iter().zip(&probability).zip(&posts) {
            if p > 0.0 {
                mean += &post.mean * p;
                second += (&post.cov + &post.mean * post.mean.transpose()) * p;
            }
            classes.push(TransferClass {
                members: class.members.clone(),
                probability: p,
            });
        }
        classes.push(TransferClass {
            members: Vec::new(),
            probability: p_new,
        });
        let cov = symmetrize(second - &mean * mean.transpose());
        Ok(TransferFit { mean, cov, classes })
    }
}

/// `ln p(R_new | ψ)` up to a constant common to every option, by Laplace's method about the
/// class's posterior of the new task's weights (docs/model.md §10.5):
///
/// # Formula
///
/// ```text
/// ln p(R_new | ψ) = ln ∫ p(w, R_new | ψ) dw ≈ ℓ(m | ψ) + ½ ln|V| + (d/2) ln 2π
/// ```
///
/// with `ℓ(w | ψ) = ln p(w, R_new | ψ)` the §5.5 predictive at `(w, n_new, q_new(w))` and
/// `(m, V)` the posterior mean and covariance of the new task's weights under the class; the
/// `(d/2) ln 2π` is common and dropped.
pub fn ln_laplace_evidence(
    psi: &Hyperprior,
    post: &TaskPosterior,
    stats: &TaskStats,
) -> Result<f64> {
    let volume = SpdFactor::new(post.cov.clone(), "transfer posterior covariance V")?.ln_det();
    let fit = psi.ln_predictive(&post.mean, stats.n as f64, stats.residual(&post.mean));
    Ok(fit + 0.5 * volume)
}

/// EM on a member set, and ψ0's posterior given its tasks at the EM estimates.
fn draw_class(
    members: &[usize],
    train: &[TaskStats],
    prior: &Hyperprior,
    settings: &McmtlSettings,
) -> Result<DrawClass> {
    let refs: Vec<&TaskStats> = members.iter().map(|&t| &train[t]).collect();
    let fit = paper_em(&refs, prior, &settings.em)?;
    let mut sums = ClassSums::empty(prior.dim());
    for (s, post) in refs.iter().zip(&fit.tasks) {
        sums.add(&post.mean, s.n as f64, s.residual(&post.mean));
    }
    Ok(DrawClass {
        members: members.to_vec(),
        psi: prior.posterior(&sums)?,
        theta: fit.params.prepare()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::{EmSettings, InitialAssignment, NoObserver, mcmtl};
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
}
