//! Transfer to new tasks by posterior averaging over MCMTL's kept draws, under any model
//! (docs/model.md §10.5, §10.12): a mixture over the draws' classes and a new class, each
//! weighed by the Laplace evidence of the new task's data under the model's own component
//! family. `reproduce regression` (E3) and `fit --new` run it.
//!
//! One path for every family: the class weight needs `ln p(w, R_new | class)`, which is the
//! family's [`crate::model::ComponentFamily::ln_predictive`] of the observations
//! `(w, n_new, q_new(w))` plus, under task noise, the new task's own noise factor
//! ([`ModelPrior::ln_task_noise_evidence`]); the family is chosen once by the same dispatch
//! the sampler uses ([`Families::run_obs`]), so a new family needs nothing here.

use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::inference::em::{ClassFit, EmSettings, fit_class};
use crate::inference::empirical::ResolvedPrior;
use crate::inference::mcmtl::{Families, FamilyTask, McmtlFit, McmtlSettings, shared_family};
use crate::inference::transfer::{TransferClass, TransferFit, new_task_posterior};
use crate::math::{SpdFactor, ln_sum_exp, symmetrize};
use crate::model::{
    ComponentFamily, Hyperprior, KnownCovFamily, ModelPrior, PreparedClass, TaskObs, TaskPosterior,
    TaskStats,
};

/// One class of the mixture: its training tasks, what the model's family sees of them
/// (`(ŵ_m, n_m, q̂_m)` with ŵ from EM of the run's model, mapped by
/// [`ModelPrior::class_obs`]), θ_S of the run's model (the new task's posterior behind the
/// class weight) and θ_S of the estimation model when it differs (`paper_weights`: the new
/// task's transferred weights).
#[derive(Debug, Clone)]
struct MixtureClass {
    members: Vec<usize>,
    obs: Vec<TaskObs>,
    evidence: PreparedClass,
    weights: Option<PreparedClass>,
}

/// Classes weighed under one component family: every class of an untied model, or the
/// classes of one draw of a tied model with `known`, the family of that draw's shared Σ.
#[derive(Debug, Clone)]
struct FamilyGroup {
    known: Option<KnownCovFamily>,
    classes: Vec<usize>,
}

/// One distinct kept draw: its fraction of the kept draws, its classes (indices into the
/// mixture's classes) and the group that weighs them.
#[derive(Debug, Clone)]
struct Draw {
    weight: f64,
    classes: Vec<usize>,
    group: usize,
}

/// Transfer by posterior averaging (docs/model.md §10.5, §10.12), prepared once from a fit
/// and its training tasks, then applied to any number of new tasks. Under an untied model
/// every distinct member set of the kept draws is fitted once; under a tied one every
/// distinct draw is (its classes share the draw's Σ).
#[derive(Debug, Clone)]
pub struct AveragedTransfer {
    run: ResolvedPrior,
    /// The estimation model's prior when it is not the run's (`paper_weights`).
    estimation: Option<ModelPrior>,
    em: EmSettings,
    tau: f64,
    classes: Vec<MixtureClass>,
    groups: Vec<FamilyGroup>,
    draws: Vec<Draw>,
}

impl AveragedTransfer {
    /// Prepares the mixture from `fit`'s kept draws (its own partition if it kept none),
    /// with τ the fit's final τ, under `settings.model` resolved over the training tasks.
    pub fn new(
        fit: &McmtlFit,
        train: &[TaskStats],
        prior: &Hyperprior,
        settings: &McmtlSettings,
    ) -> Result<Self> {
        let partitions: Vec<(&[usize], f64)> = if fit.kept.is_empty() {
            vec![(fit.assignment.as_slice(), 1.0)]
        } else {
            fit.kept.distinct().collect()
        };
        Self::build(fit, &partitions, train, prior, settings)
    }

    /// The mixture over `fit`'s own partition only (one draw of weight 1): the last-draw
    /// transfer of a model other than the paper's (docs/model.md §10.12).
    pub fn of_partition(
        fit: &McmtlFit,
        train: &[TaskStats],
        prior: &Hyperprior,
        settings: &McmtlSettings,
    ) -> Result<Self> {
        Self::build(
            fit,
            &[(fit.assignment.as_slice(), 1.0)],
            train,
            prior,
            settings,
        )
    }

    fn build(
        fit: &McmtlFit,
        partitions: &[(&[usize], f64)],
        train: &[TaskStats],
        prior: &Hyperprior,
        settings: &McmtlSettings,
    ) -> Result<Self> {
        settings.validate()?;
        if !settings.model.class_means.is_independent() {
            return Err(Error::invalid(
                "model.class_means",
                "transfer is derived for independent class means; pooled class means (docs/model.md §10.13) shape MCMTL's returned weights only",
            ));
        }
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
        let model = &settings.model;
        let run = ResolvedPrior::resolve(train, prior, model, &settings.em)?;
        let estimation = if model.estimation() == *model {
            None
        } else {
            Some(ModelPrior::new(prior, model.estimation())?)
        };
        let mut builder = Builder {
            train,
            run: &run,
            estimation: estimation.as_ref(),
            em: &settings.em,
            classes: Vec::new(),
            index: HashMap::new(),
            weights: HashMap::new(),
        };
        let tied = model.tied;
        let mut groups = Vec::new();
        let mut draws = Vec::with_capacity(partitions.len());
        for &(labels, weight) in partitions {
            if tied {
                let fit = run.fit_partition(train, labels, &settings.em)?;
                let known = shared_family(&run.prior, &fit)?;
                let classes = fit
                    .classes
                    .into_iter()
                    .map(|class| builder.push(class.members, class.fit))
                    .collect::<Result<Vec<_>>>()?;
                groups.push(FamilyGroup {
                    known,
                    classes: classes.clone(),
                });
                draws.push(Draw {
                    weight,
                    classes,
                    group: groups.len() - 1,
                });
            } else {
                let classes = members_of(labels)
                    .into_iter()
                    .map(|members| builder.class(members))
                    .collect::<Result<Vec<_>>>()?;
                draws.push(Draw {
                    weight,
                    classes,
                    group: 0,
                });
            }
        }
        let classes = builder.classes;
        if !tied {
            groups.push(FamilyGroup {
                known: None,
                classes: (0..classes.len()).collect(),
            });
        }
        Ok(AveragedTransfer {
            estimation,
            em: settings.em,
            tau: fit.tau.unwrap_or(settings.tau),
            classes,
            groups,
            draws,
            run,
        })
    }

    /// The transferred weights of one new task ([`AveragedTransfer::transfer_all`]).
    pub fn transfer(&self, stats: &TaskStats) -> Result<TransferFit> {
        let mut fits = self.transfer_all(std::slice::from_ref(stats))?;
        Ok(fits.remove(0))
    }

    /// The transferred weights of each new task, in order.
    ///
    /// # Formula
    ///
    /// ```text
    /// (m_S, V_S) = the new task's posterior under θ_S (§3; its own σ²_new by EM under task noise)
    /// (m_0, V_0) = STL under the run's prior
    /// ln e_S = ln p(m_S, R_new | S) + ½ ln|V_S|      (the family's predictive at (m_S, n, q(m_S)),
    ///                                                 plus ln p(R_new | m_S) under task noise)
    /// per kept draw l:  ω_k ∝ M_k e_{S_k},  ω_new ∝ τ e_0,  Σ ω = 1
    /// w̃ = Σ_l (1/L) [Σ_k ω_k m'_k + ω_new m'_0]       (m' from the estimation model; = m unless
    /// Ṽ = Σ_l (1/L) [Σ_k ω_k (V'_k + m'_k m'_kᵀ) + ω_new (V'_0 + m'_0 m'_0ᵀ)] − w̃ w̃ᵀ   paper_weights)
    /// ```
    pub fn transfer_all(&self, new: &[TaskStats]) -> Result<Vec<TransferFit>> {
        let stl = stl_posteriors(new, &self.run.prior, &self.em)?;
        let posts: Vec<Vec<TaskPosterior>> = self
            .classes
            .iter()
            .map(|c| self.posteriors(&c.evidence, &self.run.prior, new))
            .collect::<Result<_>>()?;
        let LnWeights {
            class: ln_class,
            fresh: ln_new,
        } = self.ln_evidences(new, &stl, &posts)?;
        let (stl_w, posts_w) = match &self.estimation {
            None => (stl, posts),
            Some(est) => {
                let posts_w = self
                    .classes
                    .iter()
                    .map(|c| {
                        let theta = c.weights.as_ref().unwrap_or(&c.evidence);
                        self.posteriors(theta, est, new)
                    })
                    .collect::<Result<_>>()?;
                (stl_posteriors(new, est, &self.em)?, posts_w)
            }
        };
        (0..new.len())
            .map(|j| {
                let column: Vec<f64> = ln_class.iter().map(|row| row[j]).collect();
                let new_by_group: Vec<f64> = ln_new.iter().map(|row| row[j]).collect();
                self.mix(&column, &new_by_group, &stl_w[j], |c| &posts_w[c][j])
            })
            .collect()
    }

    fn posteriors(
        &self,
        theta: &PreparedClass,
        prior: &ModelPrior,
        new: &[TaskStats],
    ) -> Result<Vec<TaskPosterior>> {
        new.iter()
            .map(|s| new_task_posterior(theta, s, prior, &self.em))
            .collect()
    }

    /// `ln M_k + ln e_k` of every class and `ln τ + ln e_0` per group, for every new task.
    fn ln_evidences(
        &self,
        new: &[TaskStats],
        stl: &[TaskPosterior],
        posts: &[Vec<TaskPosterior>],
    ) -> Result<LnWeights> {
        let families = Families::new(&self.run.prior);
        let mut ln_class = vec![Vec::new(); self.classes.len()];
        let mut ln_new = Vec::with_capacity(self.groups.len());
        for group in &self.groups {
            let mut obs = Vec::new();
            let mut ranges = Vec::with_capacity(group.classes.len());
            for &c in &group.classes {
                let start = obs.len();
                obs.extend(self.classes[c].obs.iter().cloned());
                ranges.push(start..obs.len());
            }
            let points: Vec<&[TaskPosterior]> =
                group.classes.iter().map(|&c| posts[c].as_slice()).collect();
            let task = JointAtPosterior {
                prior: &self.run.prior,
                new,
                ranges: &ranges,
                points: &points,
                stl,
            };
            let (rows, fresh) = families.run_obs(group.known.as_ref(), &obs, task)?;
            for ((&c, row), post) in group.classes.iter().zip(rows).zip(&points) {
                let count = (self.classes[c].members.len() as f64).ln();
                ln_class[c] = row
                    .iter()
                    .zip(post.iter())
                    .map(|(joint, p)| Ok(count + (joint + 0.5 * ln_det(&p.cov)?)))
                    .collect::<Result<_>>()?;
            }
            let tau = self.tau.ln();
            ln_new.push(
                fresh
                    .iter()
                    .zip(stl)
                    .map(|(joint, p)| Ok(tau + (joint + 0.5 * ln_det(&p.cov)?)))
                    .collect::<Result<_>>()?,
            );
        }
        Ok(LnWeights {
            class: ln_class,
            fresh: ln_new,
        })
    }

    /// The mixture of one new task from its log weights: `ln_class[c]` per class,
    /// `ln_new[g]` per group; `post(c)` is its posterior under class c, `stl` under a new one.
    fn mix<'a>(
        &self,
        ln_class: &[f64],
        ln_new: &[f64],
        stl: &TaskPosterior,
        post: impl Fn(usize) -> &'a TaskPosterior,
    ) -> Result<TransferFit> {
        let mut probability = vec![0.0; self.classes.len()];
        let mut p_new = 0.0;
        let mut ln_weights = Vec::new();
        for draw in &self.draws {
            let fresh = ln_new[draw.group];
            ln_weights.clear();
            ln_weights.extend(draw.classes.iter().map(|&id| ln_class[id]));
            ln_weights.push(fresh);
            let total = ln_sum_exp(&ln_weights);
            for (&id, w) in draw.classes.iter().zip(&ln_weights) {
                probability[id] += draw.weight * (w - total).exp();
            }
            p_new += draw.weight * (fresh - total).exp();
        }
        let mut mean = &stl.mean * p_new;
        let mut second = (&stl.cov + &stl.mean * stl.mean.transpose()) * p_new;
        let mut classes: Vec<TransferClass> = Vec::new();
        for (c, (class, &p)) in self.classes.iter().zip(&probability).enumerate() {
            if p > 0.0 {
                let post = post(c);
                mean += &post.mean * p;
                second += (&post.cov + &post.mean * post.mean.transpose()) * p;
            }
            match classes.iter_mut().find(|t| t.members == class.members) {
                Some(same) => same.probability += p,
                None => classes.push(TransferClass {
                    members: class.members.clone(),
                    probability: p,
                }),
            }
        }
        classes.push(TransferClass {
            members: Vec::new(),
            probability: p_new,
        });
        let cov = symmetrize(second - &mean * mean.transpose());
        Ok(TransferFit { mean, cov, classes })
    }
}

/// The log weights of every new task: `class[c][j]` = `ln M_c + ln e_c` of class c,
/// `fresh[g][j]` = `ln τ + ln e_0` under group g's family.
struct LnWeights {
    class: Vec<Vec<f64>>,
    fresh: Vec<Vec<f64>>,
}

/// `ln |V|` of a posterior covariance.
fn ln_det(cov: &DMatrix<f64>) -> Result<f64> {
    Ok(SpdFactor::new(cov.clone(), "transfer posterior covariance V")?.ln_det())
}

/// STL of each new task under `prior`.
fn stl_posteriors(
    new: &[TaskStats],
    prior: &ModelPrior,
    em: &EmSettings,
) -> Result<Vec<TaskPosterior>> {
    new.iter()
        .map(|s| fit_class(&[s], prior, em).map(|mut fit| fit.tasks.swap_remove(0)))
        .collect()
}

/// The members of each class of canonical `labels`, ascending.
fn members_of(labels: &[usize]) -> Vec<Vec<usize>> {
    let k = labels.iter().copied().max().map_or(0, |v| v + 1);
    let mut members = vec![Vec::new(); k];
    for (t, &c) in labels.iter().enumerate() {
        members[c].push(t);
    }
    members
}

/// Builds the mixture's classes: EM of the run's model per member set (untied: each set
/// once), the estimation model's θ_S per member set once.
struct Builder<'a> {
    train: &'a [TaskStats],
    run: &'a ResolvedPrior,
    estimation: Option<&'a ModelPrior>,
    em: &'a EmSettings,
    classes: Vec<MixtureClass>,
    index: HashMap<Vec<usize>, usize>,
    weights: HashMap<Vec<usize>, PreparedClass>,
}

impl Builder<'_> {
    /// The class of an untied model with these members, fitted on first use.
    fn class(&mut self, members: Vec<usize>) -> Result<usize> {
        if let Some(&id) = self.index.get(&members) {
            return Ok(id);
        }
        let refs: Vec<&TaskStats> = members.iter().map(|&t| &self.train[t]).collect();
        let fit = fit_class(&refs, &self.run.prior, self.em)?;
        let id = self.push(members.clone(), fit)?;
        self.index.insert(members, id);
        Ok(id)
    }

    /// Adds a class fitted by the run's model.
    fn push(&mut self, members: Vec<usize>, fit: ClassFit) -> Result<usize> {
        let obs = members
            .iter()
            .zip(&fit.tasks)
            .map(|(&t, post)| {
                let s = &self.train[t];
                let q = s.residual(&post.mean);
                self.run.prior.class_obs(post.mean.clone(), s.n as f64, q)
            })
            .collect();
        let weights = match self.estimation {
            None => None,
            Some(est) => Some(match self.weights.get(&members) {
                Some(theta) => theta.clone(),
                None => {
                    let refs: Vec<&TaskStats> = members.iter().map(|&t| &self.train[t]).collect();
                    let theta = fit_class(&refs, est, self.em)?.params.prepare()?;
                    self.weights.insert(members.clone(), theta.clone());
                    theta
                }
            }),
        };
        self.classes.push(MixtureClass {
            members,
            obs,
            evidence: fit.params.prepare()?,
            weights,
        });
        Ok(self.classes.len() - 1)
    }
}

/// `ln p(w, R_new | class)` at each new task's posterior mean under each class of a group,
/// and under a new class at its STL mean (docs/model.md §10.12), written once for every
/// family.
struct JointAtPosterior<'a> {
    prior: &'a ModelPrior,
    new: &'a [TaskStats],
    ranges: &'a [std::ops::Range<usize>],
    points: &'a [&'a [TaskPosterior]],
    stl: &'a [TaskPosterior],
}

impl JointAtPosterior<'_> {
    /// The family's predictive of `(w, n, q(w))` plus the new task's own noise factor.
    fn joint<F: ComponentFamily>(
        &self,
        family: &F,
        class: &F::Component,
        stats: &TaskStats,
        w: &DVector<f64>,
    ) -> f64 {
        let (n, q) = (stats.n as f64, stats.residual(w));
        let obs = family.observe(&self.prior.class_obs(w.clone(), n, q));
        family.ln_predictive(class, &obs) + self.prior.ln_task_noise_evidence(n, q)
    }
}

impl FamilyTask for JointAtPosterior<'_> {
    type Output = (Vec<Vec<f64>>, Vec<f64>);

    fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<Self::Output> {
        let mut rows = Vec::with_capacity(self.ranges.len());
        for (range, points) in self.ranges.iter().zip(self.points) {
            let prepared: Vec<F::Obs> = obs[range.clone()]
                .iter()
                .map(|o| family.observe(o))
                .collect();
            let members: Vec<&F::Obs> = prepared.iter().collect();
            let class = family.collect(&members)?;
            rows.push(
                self.new
                    .iter()
                    .zip(points.iter())
                    .map(|(s, p)| self.joint(family, &class, s, &p.mean))
                    .collect(),
            );
        }
        let empty = family.empty();
        let fresh = self
            .new
            .iter()
            .zip(self.stl)
            .map(|(s, p)| self.joint(family, &empty, s, &p.mean))
            .collect();
        Ok((rows, fresh))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::KeptDraws;
    use crate::model::family::ln_noise_evidence;
    use crate::model::{
        ClassCov, FullFamily, HyperpriorScale, ModelSettings, NoiseScope, TaskObs, set_evidence,
    };
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn task(centre: &DVector<f64>, n: usize, rng: &mut ChaCha8Rng) -> TaskStats {
        let d = centre.len();
        let w = centre + DVector::from_fn(d, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal));
        let x = DMatrix::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
        let y = &x * &w + DVector::from_fn(n, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
        TaskStats::from_regression(&x, &y).unwrap()
    }

    fn centres() -> [DVector<f64>; 2] {
        [
            DVector::from_vec(vec![1.0, -1.0, 0.5]),
            DVector::from_vec(vec![-1.0, 1.0, 0.0]),
        ]
    }

    /// Every option of docs/model.md §10 that changes the transfer, alone and together.
    fn models() -> Vec<ModelSettings> {
        let base = ModelSettings::paper();
        vec![
            base,
            ModelSettings {
                noise_scope: NoiseScope::Task,
                ..base
            },
            ModelSettings {
                class_cov: ClassCov::Diag,
                ..base
            },
            ModelSettings {
                class_cov: ClassCov::Iso,
                noise_scope: NoiseScope::Task,
                ..base
            },
            ModelSettings {
                class_cov: ClassCov::Iso,
                tied: true,
                ..base
            },
            ModelSettings {
                tied: true,
                empirical_mean: true,
                hyperprior_scale: HyperpriorScale::Empirical,
                noise_scope: NoiseScope::Task,
                ..base
            },
            ModelSettings::extended(),
        ]
    }

    /// §3 by explicit inverses: `V = (G/σ² + Σ⁻¹)⁻¹`, `m = V (g/σ² + Σ⁻¹μ)`.
    fn dense(theta: &ClassFit, s: &TaskStats, noise: f64) -> (DVector<f64>, DMatrix<f64>) {
        let p = &theta.params;
        let cov_inv = p.cov.clone().try_inverse().unwrap();
        let v = (&s.gram / noise + &cov_inv).try_inverse().unwrap();
        let m = &v * (&s.cross / noise + &cov_inv * &p.mean);
        (m, v)
    }

    /// The new task's posterior under a class: §3 by explicit inverses under class noise;
    /// under task noise `new_task_posterior`'s (its σ² EM is tested on its own).
    fn posterior_under(
        theta: &ClassFit,
        s: &TaskStats,
        prior: &ModelPrior,
        em: &EmSettings,
    ) -> (DVector<f64>, DMatrix<f64>) {
        if prior.settings().noise_scope == NoiseScope::Class {
            return dense(theta, s, theta.params.noise_var);
        }
        let post = new_task_posterior(&theta.params.prepare().unwrap(), s, prior, em).unwrap();
        (post.mean, post.cov)
    }

    /// `w ↦ ln p(w, R | S)` by the ratio of evidences `E(S ∪ {w}) − E(S)` from the class's
    /// sums (not the predictive's closed form), plus, under task noise, the task's IG factor
    /// by its formula.
    type Joint<'a> = Box<dyn Fn(&TaskStats, &DVector<f64>) -> f64 + 'a>;

    fn ratio<'a, F: ComponentFamily + 'a>(
        family: F,
        prior: &'a ModelPrior,
        members: &[TaskObs],
    ) -> Joint<'a> {
        let mut class = family.empty();
        for o in members {
            family.add(&mut class, &family.observe(o)).unwrap();
        }
        let before = family.ln_evidence(&class);
        Box::new(move |s: &TaskStats, w: &DVector<f64>| {
            let (n, q) = (s.n as f64, s.residual(w));
            let mut with = class.clone();
            let obs = family.observe(&prior.class_obs(w.clone(), n, q));
            family.add(&mut with, &obs).unwrap();
            let own = match prior.settings().noise_scope {
                NoiseScope::Class => 0.0,
                NoiseScope::Task => {
                    ln_noise_evidence(prior.niw().shape(), prior.niw().rate(), n, q)
                }
            };
            family.ln_evidence(&with) - before + own
        })
    }

    fn joint<'a>(
        prior: &'a ModelPrior,
        known: Option<&KnownCovFamily>,
        members: &[TaskObs],
    ) -> Joint<'a> {
        match (known, prior.settings().class_cov) {
            (Some(f), _) => ratio(f.clone(), prior, members),
            (None, ClassCov::Full) => ratio(FullFamily::new(prior.niw()), prior, members),
            (None, _) => ratio(prior.variance_family(), prior, members),
        }
    }

    #[test]
    fn averaged_transfer_is_the_closed_form_mixture_under_every_model() {
        let mut rng = ChaCha8Rng::seed_from_u64(82);
        let c = centres();
        let train: Vec<TaskStats> = (0..6).map(|t| task(&c[t % 2], 10, &mut rng)).collect();
        let new = task(&c[1], 5, &mut rng);
        let p = Hyperprior::isotropic(3, 0.1, 4.0, 0.5, 2.0, 1.0).unwrap();
        let truth = [0, 1, 0, 1, 0, 1];
        let draws: [&[usize]; 4] = [&truth, &truth, &[0; 6], &[0, 1, 0, 1, 0, 2]];
        for model in models() {
            let settings = McmtlSettings {
                model,
                ..McmtlSettings::regression()
            };
            let em = settings.em;
            let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
            let mut fit = run.fit_partition(&train, &truth, &em).unwrap();
            fit.tau = Some(2.0);
            fit.kept = KeptDraws::new();
            for d in draws {
                fit.kept.push(d);
            }
            let got = AveragedTransfer::new(&fit, &train, &p, &settings)
                .unwrap()
                .transfer(&new)
                .unwrap();

            let paper = ResolvedPrior::paper(&p).unwrap();
            let weights_of = |members: &[usize], run_fit: &ClassFit| {
                if model.paper_weights {
                    let refs: Vec<&TaskStats> = members.iter().map(|&t| &train[t]).collect();
                    let paper_fit = fit_class(&refs, &paper.prior, &em).unwrap();
                    posterior_under(&paper_fit, &new, &paper.prior, &em)
                } else {
                    posterior_under(run_fit, &new, &run.prior, &em)
                }
            };
            let stl_run = fit_class(&[&new], &run.prior, &em).unwrap();
            let stl_w = if model.paper_weights {
                fit_class(&[&new], &paper.prior, &em).unwrap()
            } else {
                stl_run.clone()
            };
            let (mut mean, mut second) = (DVector::zeros(3), DMatrix::zeros(3, 3));
            let mut probs: Vec<(Vec<usize>, f64)> = Vec::new();
            let mut add =
                |members: Vec<usize>, p: f64| match probs.iter_mut().find(|x| x.0 == members) {
                    Some(x) => x.1 += p,
                    None => probs.push((members, p)),
                };
            for (labels, weight) in [
                (&truth[..], 0.5),
                (&[0; 6][..], 0.25),
                (&[0, 1, 0, 1, 0, 2][..], 0.25),
            ] {
                let part = run.fit_partition(&train, labels, &em).unwrap();
                let known = model.tied.then(|| {
                    KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
                });
                let mut options = Vec::new();
                for class in &part.classes {
                    let obs: Vec<TaskObs> = class
                        .members
                        .iter()
                        .zip(&class.fit.tasks)
                        .map(|(&t, post)| {
                            run.prior.class_obs(
                                post.mean.clone(),
                                train[t].n as f64,
                                train[t].residual(&post.mean),
                            )
                        })
                        .collect();
                    let (m, v) = posterior_under(&class.fit, &new, &run.prior, &em);
                    let ln_e = (class.members.len() as f64).ln()
                        + joint(&run.prior, known.as_ref(), &obs)(&new, &m)
                        + 0.5 * v.determinant().ln();
                    let (mw, vw) = weights_of(&class.members, &class.fit);
                    options.push((class.members.clone(), ln_e, mw, vw));
                }
                let s0 = &stl_run.tasks[0];
                let ln_new = 2.0f64.ln()
                    + joint(&run.prior, known.as_ref(), &[])(&new, &s0.mean)
                    + 0.5 * s0.cov.determinant().ln();
                let w0 = &stl_w.tasks[0];
                options.push((Vec::new(), ln_new, w0.mean.clone(), w0.cov.clone()));
                let top = options
                    .iter()
                    .map(|o| o.1)
                    .fold(f64::NEG_INFINITY, f64::max);
                let total: f64 = options.iter().map(|o| (o.1 - top).exp()).sum();
                for (members, ln_w, m, v) in options {
                    let omega = weight * (ln_w - top).exp() / total;
                    mean += &m * omega;
                    second += (&v + &m * m.transpose()) * omega;
                    add(members, omega);
                }
            }
            let cov = second - &mean * mean.transpose();
            let label = model.label();
            assert!(
                (&got.mean - &mean).norm() < 1e-6 * mean.norm(),
                "{label}: {} {}",
                got.mean,
                mean
            );
            assert!((&got.cov - &cov).norm() < 1e-6 * cov.norm(), "{label}");
            for (members, p) in &probs {
                let found = got.classes.iter().find(|c| &c.members == members).unwrap();
                assert!(
                    (found.probability - p).abs() < 1e-6,
                    "{label} {members:?}: {} {p}",
                    found.probability
                );
            }
            let total: f64 = got.classes.iter().map(|c| c.probability).sum();
            assert!((total - 1.0).abs() < 1e-12, "{label}");
            // The new task comes from the odd tasks' class: every model puts most of its
            // probability on classes of odd tasks only.
            let odd: f64 = got
                .classes
                .iter()
                .filter(|c| !c.members.is_empty() && c.members.iter().all(|t| t % 2 == 1))
                .map(|c| c.probability)
                .sum();
            assert!(odd > 0.5, "{label}: {:?}", got.classes);
        }
    }

    /// `ln ∫ exp f(w) dw` at d = 1 by the trapezoid rule, 4 001 points over `centre ± half`.
    fn ln_integral(f: impl Fn(f64) -> f64, centre: f64, half: f64) -> f64 {
        let points = 4_001;
        let h = 2.0 * half / (points - 1) as f64;
        let values: Vec<f64> = (0..points)
            .map(|i| f(centre - half + h * i as f64))
            .collect();
        let top = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let inner: f64 = values.iter().map(|v| (v - top).exp()).sum::<f64>()
            - 0.5 * ((values[0] - top).exp() + (values[points - 1] - top).exp());
        top + (inner * h).ln()
    }

    /// One class of K tasks at d = 1 with class weight `ln e_S − ln K` against the integral
    /// `ln ∫ exp f_S(w) dw − ½ ln 2π` by the trapezoid rule (4 001 points over ±12
    /// posterior s.d., where the integrand is below e⁻⁷⁰ of its peak).
    fn laplace_error(model: ModelSettings, tasks: usize, samples: usize, seed: u64) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let centre = DVector::from_vec(vec![1.5]);
        let train: Vec<TaskStats> = (0..tasks)
            .map(|_| task(&centre, samples, &mut rng))
            .collect();
        let new = task(&centre, 8, &mut rng);
        let p = Hyperprior::isotropic(1, 0.5, 3.0, 0.5, 2.0, 1.0).unwrap();
        let settings = McmtlSettings {
            model,
            ..McmtlSettings::regression()
        };
        let em = EmSettings {
            tolerance: 1e-12,
            max_iterations: 10_000,
        };
        let settings = McmtlSettings { em, ..settings };
        let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
        let fit = run.fit_partition(&train, &vec![0; tasks], &em).unwrap();
        let mixture = AveragedTransfer::new(&fit, &train, &p, &settings).unwrap();
        let stl = stl_posteriors(std::slice::from_ref(&new), &run.prior, &em).unwrap();
        let posts: Vec<Vec<TaskPosterior>> = mixture
            .classes
            .iter()
            .map(|c| mixture.posteriors(&c.evidence, &run.prior, std::slice::from_ref(&new)))
            .collect::<Result<_>>()
            .unwrap();
        let weights = mixture
            .ln_evidences(std::slice::from_ref(&new), &stl, &posts)
            .unwrap();
        let laplace = weights.class[0][0] - (tasks as f64).ln();
        let class = &fit.classes[0];
        let obs: Vec<TaskObs> = class
            .members
            .iter()
            .zip(&class.fit.tasks)
            .map(|(&t, post)| {
                let q = train[t].residual(&post.mean);
                run.prior.class_obs(post.mean.clone(), train[t].n as f64, q)
            })
            .collect();
        let known = model
            .tied
            .then(|| KnownCovFamily::new(run.prior.niw(), &class.fit.params.cov).unwrap());
        let (m, sd) = (posts[0][0].mean[0], posts[0][0].cov[(0, 0)].sqrt());
        let f = joint(&run.prior, known.as_ref(), &obs);
        let quadrature = ln_integral(|w| f(&new, &DVector::from_vec(vec![w])), m, 12.0 * sd)
            - 0.5 * (2.0 * std::f64::consts::PI).ln();
        laplace - quadrature
    }

    #[test]
    fn laplace_evidence_approaches_the_integral_as_the_class_grows() {
        // docs/model.md §10.12: exact in the limit of a known class (many tasks, each known
        // precisely), up to the new task's own noise under task noise (its σ²_new is
        // integrated over 8 samples whatever the class). With imprecise training tasks the
        // untied families keep a gap: θ_S's Σ counts the tasks' Σ_wm, the predictive only
        // the scatter of their ŵ; the tied family's Σ is the family's own.
        let base = ModelSettings::paper();
        for (model, untied) in [
            (base, true),
            (
                ModelSettings {
                    noise_scope: NoiseScope::Task,
                    ..base
                },
                true,
            ),
            (
                ModelSettings {
                    class_cov: ClassCov::Diag,
                    ..base
                },
                true,
            ),
            (
                ModelSettings {
                    class_cov: ClassCov::Iso,
                    tied: true,
                    ..base
                },
                false,
            ),
        ] {
            let label = model.label();
            let few = laplace_error(model, 3, 30, 7);
            let many = laplace_error(model, 300, 30, 7);
            let known = laplace_error(model, 300, 3000, 7);
            assert!(few.is_finite() && many.is_finite(), "{label}");
            let own_noise = if model.noise_scope == NoiseScope::Task {
                0.02
            } else {
                0.002
            };
            assert!(known.abs() < own_noise, "{label}: {known}");
            if untied {
                assert!(known.abs() < many.abs() / 10.0, "{label}: {many} {known}");
            } else {
                assert!(
                    many.abs() < 0.002 && many.abs() < few.abs(),
                    "{label}: {few} {many}"
                );
            }
        }
    }

    /// The kept draws of the enumeration test: every partition of the training tasks, each
    /// `round(1000 π_l)` times, π_l ∝ CRP(l; τ) · Π_S exp E_F(S) (its joint under the draw's
    /// family at the tasks' EM estimates).
    fn enumerated_draws(
        run: &ResolvedPrior,
        train: &[TaskStats],
        em: &EmSettings,
        tau: f64,
    ) -> Vec<(Vec<usize>, usize)> {
        let partitions = crate::testing::all_partitions(train.len());
        let ln_joint: Vec<f64> = partitions
            .iter()
            .map(|labels| {
                let part = run.fit_partition(train, labels, em).unwrap();
                let known = run.prior.settings().tied.then(|| {
                    KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
                });
                part.classes
                    .iter()
                    .map(|class| {
                        let obs = class_obs(run, train, class);
                        let size = class.members.len();
                        let ln_factorial: f64 = (1..size).map(|i| (i as f64).ln()).sum();
                        tau.ln() + ln_factorial + set_ln_evidence(&run.prior, known.as_ref(), &obs)
                    })
                    .sum()
            })
            .collect();
        let total = ln_sum_exp(&ln_joint);
        partitions
            .into_iter()
            .zip(&ln_joint)
            .map(|(labels, lj)| (labels, (1000.0 * (lj - total).exp()).round() as usize))
            .filter(|(_, count)| *count > 0)
            .collect()
    }

    /// `(ŵ_m, n_m, q̂_m)` of a fitted class's tasks, mapped for the family.
    fn class_obs(
        run: &ResolvedPrior,
        train: &[TaskStats],
        class: &crate::inference::mcmtl::McmtlClass,
    ) -> Vec<TaskObs> {
        class
            .members
            .iter()
            .zip(&class.fit.tasks)
            .map(|(&t, post)| {
                let q = train[t].residual(&post.mean);
                run.prior.class_obs(post.mean.clone(), train[t].n as f64, q)
            })
            .collect()
    }

    /// The family's evidence of a set of observations (the draw's known Σ under `tied`).
    fn set_ln_evidence(prior: &ModelPrior, known: Option<&KnownCovFamily>, obs: &[TaskObs]) -> f64 {
        match (known, prior.settings().class_cov) {
            (Some(f), _) => set_evidence(f, obs),
            (None, ClassCov::Full) => set_evidence(&FullFamily::new(prior.niw()), obs),
            (None, _) => set_evidence(&prior.variance_family(), obs),
        }
        .unwrap()
    }

    #[test]
    fn class_probabilities_match_enumeration_with_exact_evidences_on_a_tiny_case() {
        // docs/model.md §10.12 end to end, every model: three training tasks at d = 1 (two
        // near 1.5, one near −1), kept draws = all five partitions weighed by their joint;
        // the reference weighs each class S of each draw by M_S ∫ p(w, R_new | S) dw, the
        // integral by quadrature of the family's evidence ratio (τ ∫ p(w, R_new | ∅) dw for a
        // new class), without Laplace's method or θ_S. What remains is Laplace's error: the
        // Gaussian about (m_S, V_S) misses the Student-t tails of a small untied class (the
        // singleton {2}, far from the new task: 0.0003 against 0.008), a few hundredths
        // at most, where a wrong count, τ, volume or noise factor moves a probability by
        // tenths.
        let centres = [1.5, 1.5, -1.0];
        let p = Hyperprior::isotropic(1, 0.5, 3.0, 0.5, 2.0, 1.0).unwrap();
        let tau = 1.0;
        let mut worst = 0.0f64;
        for model in models() {
            let mut rng = ChaCha8Rng::seed_from_u64(91);
            let train: Vec<TaskStats> = centres
                .iter()
                .map(|&c| task(&DVector::from_vec(vec![c]), 200, &mut rng))
                .collect();
            let new = task(&DVector::from_vec(vec![1.5]), 6, &mut rng);
            let settings = McmtlSettings {
                model,
                ..McmtlSettings::regression()
            };
            let em = EmSettings {
                tolerance: 1e-12,
                max_iterations: 10_000,
            };
            let settings = McmtlSettings { em, ..settings };
            let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
            let draws = enumerated_draws(&run, &train, &em, tau);
            let mut fit = run.fit_partition(&train, &[0, 0, 1], &em).unwrap();
            fit.tau = Some(tau);
            fit.kept = KeptDraws::new();
            for (labels, count) in &draws {
                for _ in 0..*count {
                    fit.kept.push(labels);
                }
            }
            let got = AveragedTransfer::new(&fit, &train, &p, &settings)
                .unwrap()
                .transfer(&new)
                .unwrap();

            let stl = fit_class(&[&new], &run.prior, &em).unwrap().tasks.remove(0);
            let kept: usize = draws.iter().map(|d| d.1).sum();
            let mut expected: Vec<(Vec<usize>, f64)> = Vec::new();
            for (labels, count) in &draws {
                let part = run.fit_partition(&train, labels, &em).unwrap();
                let known = model.tied.then(|| {
                    KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
                });
                let integral = |obs: &[TaskObs], centre: f64| {
                    let f = joint(&run.prior, known.as_ref(), obs);
                    ln_integral(|w| f(&new, &DVector::from_vec(vec![w])), centre, 15.0)
                };
                let mut options: Vec<(Vec<usize>, f64)> = part
                    .classes
                    .iter()
                    .map(|class| {
                        let centre = class.fit.params.mean[0];
                        let size = (class.members.len() as f64).ln();
                        let ln_e = size + integral(&class_obs(&run, &train, class), centre);
                        (class.members.clone(), ln_e)
                    })
                    .collect();
                options.push((Vec::new(), tau.ln() + integral(&[], stl.mean[0])));
                let total = ln_sum_exp(&options.iter().map(|o| o.1).collect::<Vec<_>>());
                for (members, ln_e) in options {
                    let omega = *count as f64 / kept as f64 * (ln_e - total).exp();
                    match expected.iter_mut().find(|e| e.0 == members) {
                        Some(e) => e.1 += omega,
                        None => expected.push((members, omega)),
                    }
                }
            }
            let label = model.label();
            assert_eq!(got.classes.len(), expected.len(), "{label}");
            for (members, p) in &expected {
                let found = got.classes.iter().find(|c| &c.members == members).unwrap();
                let error = (found.probability - p).abs();
                worst = worst.max(error);
            }
            // Not a degenerate case: the draws disagree on the new task's class.
            let held = expected.iter().filter(|e| e.1 > 0.1).count();
            assert!(held >= 2, "{label}: {expected:?}");
        }
        // Measured: 0.025 (task noise, class {0, 1}: 0.649 against 0.625).
        assert!(worst < 0.03, "{worst}");
    }
}
