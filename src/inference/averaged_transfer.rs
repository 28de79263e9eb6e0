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

use std::cell::OnceCell;
use std::collections::HashMap;

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};
use crate::inference::em::{ClassFit, EmSettings, fit_class};
use crate::inference::empirical::ResolvedPrior;
use crate::inference::families::{Families, FamilyTask};
use crate::inference::mcmtl::{McmtlFit, McmtlSettings, shared_family};
use crate::inference::transfer::{
    TransferClass, TransferFit, new_task_posterior, own_noise_posterior,
};
use crate::math::{SpdFactor, ln_sum_exp, symmetrize};
use crate::model::{
    ClassParams, ComponentFamily, Hyperprior, KnownCovFamily, ModelPrior, PreparedClass, TaskObs,
    TaskPosterior, TaskStats,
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
        check_inputs(fit, train, settings)?;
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
        let mut groups = Vec::new();
        let draws = partitions
            .iter()
            .map(|&(labels, weight)| builder.draw(labels, weight, &mut groups))
            .collect::<Result<Vec<_>>>()?;
        let classes = builder.classes;
        if !model.tied {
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
        let run = RunPosteriors::new(self, new);
        let LnWeights {
            class: ln_class,
            fresh: ln_new,
        } = self.ln_evidences(new, &run)?;
        let (stl_w, posts_w) = match &self.estimation {
            None => run.into_all()?,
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
    fn ln_evidences(&self, new: &[TaskStats], run: &RunPosteriors) -> Result<LnWeights> {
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
            let noise: Vec<f64> = group
                .classes
                .iter()
                .map(|&c| self.classes[c].evidence.params().noise_var)
                .collect();
            let task = LaplaceEvidence {
                prior: &self.run.prior,
                em: &self.em,
                new,
                ranges: &ranges,
                classes: &group.classes,
                noise: &noise,
                run,
            };
            let (rows, fresh) = families.run_obs(group.known.as_ref(), &obs, task)?;
            for (&c, row) in group.classes.iter().zip(rows) {
                let count = (self.classes[c].members.len() as f64).ln();
                ln_class[c] = row.iter().map(|ln_e| count + ln_e).collect();
            }
            let tau = self.tau.ln();
            ln_new.push(fresh.iter().map(|ln_e| tau + ln_e).collect());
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

/// The new tasks' posteriors under the run's prior, each computed on first use: under
/// θ_S of every class, and STL (a new class). The evidence needs them only for a family
/// without a Gaussian predictive, the returned weights only without an estimation model.
struct RunPosteriors<'a> {
    transfer: &'a AveragedTransfer,
    new: &'a [TaskStats],
    classes: Vec<OnceCell<Vec<TaskPosterior>>>,
    stl: OnceCell<Vec<TaskPosterior>>,
}

impl<'a> RunPosteriors<'a> {
    fn new(transfer: &'a AveragedTransfer, new: &'a [TaskStats]) -> Self {
        RunPosteriors {
            transfer,
            new,
            classes: vec![OnceCell::new(); transfer.classes.len()],
            stl: OnceCell::new(),
        }
    }

    /// Under θ_S of class `c`.
    fn class(&self, c: usize) -> Result<&[TaskPosterior]> {
        let t = self.transfer;
        first_use(&self.classes[c], || {
            t.posteriors(&t.classes[c].evidence, &t.run.prior, self.new)
        })
        .map(Vec::as_slice)
    }

    /// STL under the run's prior.
    fn stl(&self) -> Result<&[TaskPosterior]> {
        let t = self.transfer;
        first_use(&self.stl, || stl_posteriors(self.new, &t.run.prior, &t.em)).map(Vec::as_slice)
    }

    /// STL's and every class's, for the returned weights.
    fn into_all(self) -> Result<(Vec<TaskPosterior>, Vec<Vec<TaskPosterior>>)> {
        for c in 0..self.classes.len() {
            self.class(c)?;
        }
        self.stl()?;
        let classes = self
            .classes
            .into_iter()
            .map(|c| c.into_inner().unwrap_or_default());
        Ok((self.stl.into_inner().unwrap_or_default(), classes.collect()))
    }
}

/// The value of `cell`, computed by `compute` if it has none yet.
fn first_use<T>(cell: &OnceCell<T>, compute: impl FnOnce() -> Result<T>) -> Result<&T> {
    if let Some(value) = cell.get() {
        return Ok(value);
    }
    let value = compute()?;
    Ok(cell.get_or_init(|| value))
}

/// The log weights of every new task: `class[c][j]` = `ln M_c + ln e_c` of class c,
/// `fresh[g][j]` = `ln τ + ln e_0` under group g's family.
struct LnWeights {
    class: Vec<Vec<f64>>,
    fresh: Vec<Vec<f64>>,
}

/// A fit and training tasks the mixture can be built from: independent classes (pooled ones
/// have no transfer prior, §10.13, §10.16) and one label per training task.
fn check_inputs(fit: &McmtlFit, train: &[TaskStats], settings: &McmtlSettings) -> Result<()> {
    settings.validate()?;
    if !settings.model.class_means.is_independent() {
        return Err(Error::invalid(
            "model.class_means",
            "transfer is derived for independent classes; pooled classes (docs/model.md §10.13, §10.16) shape MCMTL's returned weights only",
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
    Ok(())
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
    /// One kept draw: under a tied model its EM over all training tasks (its classes and
    /// the family of its shared Σ, a group of its own in `groups`); otherwise each of its
    /// member sets, fitted on first use (group 0, pushed once by the caller).
    fn draw(
        &mut self,
        labels: &[usize],
        weight: f64,
        groups: &mut Vec<FamilyGroup>,
    ) -> Result<Draw> {
        if !self.run.prior.settings().tied {
            let classes = members_of(labels)
                .into_iter()
                .map(|members| self.class(members))
                .collect::<Result<Vec<_>>>()?;
            return Ok(Draw {
                weight,
                classes,
                group: 0,
            });
        }
        let fit = self.run.fit_partition(self.train, labels, self.em)?;
        let known = shared_family(&self.run.prior, &fit)?;
        let classes = fit
            .classes
            .into_iter()
            .map(|class| self.push(class.members, class.fit))
            .collect::<Result<Vec<_>>>()?;
        groups.push(FamilyGroup {
            known,
            classes: classes.clone(),
        });
        Ok(Draw {
            weight,
            classes,
            group: groups.len() - 1,
        })
    }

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

/// Laplace's evidence `ln e = f(m) + ½ ln|V|` of each new task under each class of a group
/// and under a new class (docs/model.md §10.12), written once for every family: about the
/// posterior under the family's predictive of w when that is Gaussian, else about the run
/// prior's posteriors (under θ_S of each class, STL for a new class).
struct LaplaceEvidence<'a> {
    prior: &'a ModelPrior,
    em: &'a EmSettings,
    new: &'a [TaskStats],
    /// The observations of each class of the group, and the class's index.
    ranges: &'a [std::ops::Range<usize>],
    classes: &'a [usize],
    /// σ² of each class's θ_S: the noise of its Gaussian posterior under class noise.
    noise: &'a [f64],
    run: &'a RunPosteriors<'a>,
}

impl LaplaceEvidence<'_> {
    /// `ln e` of every new task under `class`: about the posterior under the family's
    /// Gaussian predictive `N(μ', Σ')` when it has one, else about `points()`. The
    /// posterior's σ² is `Some(noise)` (a class's, under class noise), or the new task's own
    /// by EM (`None`: a new class, or task noise).
    fn ln_evidence<'p, F: ComponentFamily>(
        &self,
        family: &F,
        class: &F::Component,
        points: impl FnOnce() -> Result<&'p [TaskPosterior]>,
        noise: Option<f64>,
    ) -> Result<Vec<f64>> {
        let own = match family.gaussian_predictive(class) {
            Some((mean, cov)) => {
                let niw = self.prior.niw();
                let theta = ClassParams {
                    mean,
                    cov,
                    noise_var: noise.unwrap_or(niw.rate() / (niw.shape() + 1.0)),
                }
                .prepare()?;
                let posterior = |s| match noise {
                    Some(_) => new_task_posterior(&theta, s, self.prior, self.em),
                    None => own_noise_posterior(&theta, s, self.prior, self.em),
                };
                Some(self.new.iter().map(posterior).collect::<Result<Vec<_>>>()?)
            }
            None => None,
        };
        let points = match &own {
            Some(own) => own.as_slice(),
            None => points()?,
        };
        self.new
            .iter()
            .zip(points)
            .map(|(s, p)| Ok(self.joint(family, class, s, &p.mean) + 0.5 * ln_det(&p.cov)?))
            .collect()
    }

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

impl FamilyTask for LaplaceEvidence<'_> {
    type Output = (Vec<Vec<f64>>, Vec<f64>);

    fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<Self::Output> {
        let mut rows = Vec::with_capacity(self.ranges.len());
        for ((range, &c), &noise) in self.ranges.iter().zip(self.classes).zip(self.noise) {
            let prepared: Vec<F::Obs> = obs[range.clone()]
                .iter()
                .map(|o| family.observe(o))
                .collect();
            let members: Vec<&F::Obs> = prepared.iter().collect();
            let class = family.collect(&members)?;
            rows.push(self.ln_evidence(family, &class, || self.run.class(c), Some(noise))?);
        }
        let fresh = self.ln_evidence(family, &family.empty(), || self.run.stl(), None)?;
        Ok((rows, fresh))
    }
}

#[cfg(test)]
mod tests;
