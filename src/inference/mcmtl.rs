//! MCMTL (docs/model.md §5, paper Fig. 2): a Dirichlet-process mixture of classes, fitted by EM per
//! class alternated with collapsed Gibbs sampling over the task→class assignments, under the
//! paper's model or an extension of docs/model.md §10 ([`McmtlSettings::model`]).
//!
//! One sampler, [`Gibbs`], runs every model: the model picks its component family (full,
//! diagonal or isotropic, or the tied family of the fit's shared Σ); under task noise the
//! classes see `n = q = 0`, which removes exactly the class IG factor.

use nalgebra::DVector;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::inference::averaging::{AveragingSettings, KeptDraws};
use crate::inference::em::{ClassFit, EmSettings};
use crate::inference::empirical::ResolvedPrior;
use crate::inference::families::{Families, FamilyTask};
use crate::inference::gibbs::Gibbs;
use crate::inference::partition::PartitionFits;
use crate::inference::pooling::PooledMeans;
use crate::model::{
    ComponentFamily, Hyperprior, KnownCovFamily, ModelPrior, ModelSettings, TaskObs, TaskPosterior,
    TaskStats, Tau,
};

/// Where the first EM step starts (docs/model.md §5 step 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitialAssignment {
    /// Every task in its own class (the default).
    #[default]
    Singletons,
    /// All tasks in one class.
    One,
    /// EM from singletons, then the first sweep seats the tasks one by one, each from its
    /// Gibbs conditional given those seated before (docs/model.md §10.11): O(M·K) where a
    /// start from singletons costs O(M²).
    Sequential,
}

/// Settings of MCMTL.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct McmtlSettings {
    /// τ, the DP concentration, in [`Tau::RANGE`].
    pub tau: f64,
    /// n_outer ≥ 1, EM/Gibbs alternations.
    pub n_outer: usize,
    /// Gibbs sweeps per outer iteration = `gibbs_per_task × M` (unless
    /// `model.gibbs_sweeps` sets a number independent of M).
    pub gibbs_per_task: usize,
    /// The initial assignment.
    pub init: InitialAssignment,
    /// EM settings for each class.
    pub em: EmSettings,
    /// The model (paper or extension); also the model of STL and SCMTL in a comparison.
    pub model: ModelSettings,
    /// Kept draws of the last outer iteration and the returned partition (docs/model.md
    /// §10.5).
    pub averaging: AveragingSettings,
}

impl McmtlSettings {
    /// The paper's regression settings (Table 1): τ = 3, n_outer = 10, gibbs_per_task = 100.
    pub fn regression() -> Self {
        McmtlSettings {
            tau: 3.0,
            n_outer: 10,
            gibbs_per_task: 100,
            init: InitialAssignment::Singletons,
            em: EmSettings::default(),
            model: ModelSettings::paper(),
            averaging: AveragingSettings::default(),
        }
    }

    /// The paper's pendulum settings (Table 2): τ = 2, n_outer = 10, gibbs_per_task = 20.
    pub fn pendulum() -> Self {
        McmtlSettings {
            tau: 2.0,
            gibbs_per_task: 20,
            ..Self::regression()
        }
    }

    /// Gibbs sweeps per outer iteration for M tasks: `model.gibbs_sweeps` if set, else the
    /// paper's `gibbs_per_task × M`.
    pub fn sweeps_per_outer(&self, tasks: usize) -> usize {
        self.model
            .gibbs_sweeps
            .unwrap_or(self.gibbs_per_task * tasks)
    }

    /// Checks every field; errors name it and the allowed range.
    pub fn validate(&self) -> Result<()> {
        Tau::new(self.tau)?;
        if self.n_outer == 0 {
            return Err(Error::invalid("n_outer", "must be ≥ 1"));
        }
        if self.gibbs_per_task == 0 {
            return Err(Error::invalid("gibbs_per_task", "must be ≥ 1"));
        }
        self.em.validate()?;
        self.averaging.validate()?;
        self.model.validate()
    }
}

/// One row of the Gibbs trace, recorded after every sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GibbsTraceEntry {
    /// Sweep number, counted from 1 over the whole run.
    pub sweep: usize,
    /// The outer (EM/Gibbs) iteration it belongs to, from 1.
    pub outer: usize,
    /// K after the sweep.
    pub classes: usize,
    /// `ln p({c}) + Σ_c ln p(data_c | ψ0)` after the sweep.
    pub log_joint: f64,
}

/// Progress after one sweep, shown to the observer.
#[derive(Debug, Clone, Copy)]
pub struct SweepInfo<'a> {
    /// Outer iteration, from 1.
    pub outer: usize,
    /// Sweep number over the run, from 1.
    pub sweep: usize,
    /// Total sweeps of the run (`n_outer × gibbs_per_task × M`).
    pub sweeps_total: usize,
    /// K after the sweep.
    pub classes: usize,
    /// The log joint after the sweep.
    pub log_joint: f64,
    /// The assignment after the sweep (canonical labels).
    pub assignment: &'a [usize],
    /// τ used for the sweep.
    pub tau: f64,
    /// The EM step that opened this outer iteration.
    pub em: EmSummary,
}

/// The per-class EM step of one outer iteration, summed up over its classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmSummary {
    /// Number of classes EM was run on.
    pub classes: usize,
    /// The most EM iterations any class took.
    pub iterations: usize,
    /// Whether every class met the stop rule before the iteration cap.
    pub converged: bool,
}

impl EmSummary {
    fn of(fit: &McmtlFit) -> Self {
        EmSummary {
            classes: fit.classes.len(),
            iterations: fit
                .classes
                .iter()
                .map(|c| c.fit.report.iterations)
                .max()
                .unwrap_or(0),
            converged: fit.classes.iter().all(|c| c.fit.report.converged),
        }
    }
}

/// What the observer asks for at a sweep boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Directive {
    /// Go on.
    Continue,
    /// Use this τ from the next sweep on.
    SetTau(Tau),
    /// Stop: [`mcmtl`] returns [`Error::Cancelled`].
    Cancel,
}

/// Watches MCMTL between sweeps; may pause (by blocking), change τ or cancel.
pub trait McmtlObserver {
    /// Called after every Gibbs sweep.
    fn on_sweep(&mut self, info: &SweepInfo<'_>) -> Directive;
}

/// An observer that always continues.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl McmtlObserver for NoObserver {
    fn on_sweep(&mut self, _info: &SweepInfo<'_>) -> Directive {
        Directive::Continue
    }
}

/// One class of an MCMTL fit.
#[derive(Debug, Clone, PartialEq)]
pub struct McmtlClass {
    /// Its tasks, ascending.
    pub members: Vec<usize>,
    /// EM on its tasks; `fit.tasks[i]` is the posterior of `members[i]`.
    pub fit: ClassFit,
}

/// The result of MCMTL: assignment, classes, and the Gibbs trace.
#[derive(Debug, Clone, PartialEq)]
pub struct McmtlFit {
    /// Class of each task (the returned partition), labelled by first appearance.
    pub assignment: Vec<usize>,
    /// The classes, in label order; their parameters match `assignment`.
    pub classes: Vec<McmtlClass>,
    /// K and the log joint after every sweep.
    pub trace: Vec<GibbsTraceEntry>,
    /// The final τ (an observer may change it); `None` for a fixed assignment.
    pub tau: Option<f64>,
    /// The empirical-Bayes hyper-prior scale s used, `None` when fixed.
    pub prior_scale: Option<f64>,
    /// The kept draws of the last outer iteration (docs/model.md §10.5); empty for a fixed
    /// assignment.
    pub kept: KeptDraws,
    /// The shared mean and pooling strength of the returned classes under
    /// `class_means = pooled | scmtl` (docs/model.md §10.13, §10.16); `None` otherwise.
    pub pooling: Option<PooledMeans>,
}

impl McmtlFit {
    /// The posterior of task `m`'s weights.
    pub fn task_posterior(&self, m: usize) -> &TaskPosterior {
        let class = &self.classes[self.assignment[m]];
        let i = class.members.iter().position(|&t| t == m).unwrap_or(0);
        &class.fit.tasks[i]
    }

    /// ŵ_m = μ_wm for every task, in task order.
    pub fn weights(&self) -> Vec<DVector<f64>> {
        (0..self.assignment.len())
            .map(|m| self.task_posterior(m).mean.clone())
            .collect()
    }
}

/// MCMTL (docs/model.md §5): alternates EM per class and `gibbs_per_task × M` collapsed Gibbs sweeps,
/// `n_outer` times, keeping draws of the last outer iteration (docs/model.md §10.5), then EM
/// once more on the returned partition — the least-Binder kept draw, or the last draw as in
/// the paper (`settings.averaging.point`) — under the paper's model and the given ψ0 when
/// `model.paper_weights`. Keeping draws consumes no random numbers.
///
/// The observer sees every sweep and may change τ or cancel ([`Error::Cancelled`]).
pub fn mcmtl(
    stats: &[TaskStats],
    prior: &Hyperprior,
    settings: &McmtlSettings,
    rng: &mut impl Rng,
    observer: &mut impl McmtlObserver,
) -> Result<McmtlFit> {
    settings.validate()?;
    let m = stats.len();
    if m == 0 {
        return Err(Error::invalid("tasks", "need at least one task"));
    }
    let resolved = ResolvedPrior::resolve(stats, prior, &settings.model, &settings.em)?;
    let families = Families::new(&resolved.prior);
    let assignment: Vec<usize> = match settings.init {
        InitialAssignment::Singletons | InitialAssignment::Sequential => (0..m).collect(),
        InitialAssignment::One => vec![0; m],
    };
    let sweeps_per_outer = settings.sweeps_per_outer(m);
    let sweeps_total = sweeps_per_outer * settings.n_outer;
    let mut chain = Chain {
        tau: settings.tau,
        trace: Vec::with_capacity(sweeps_total),
        kept: KeptDraws::for_sweeps(&settings.averaging, sweeps_per_outer),
        assignment,
        sweeps_total,
    };
    let samples: Vec<f64> = stats.iter().map(|s| s.n as f64).collect();
    let mut fits = PartitionFits::default();
    for outer in 1..=settings.n_outer {
        let fit = fits.fit(stats, &resolved, &chain.assignment, &settings.em)?;
        let weights = fit.weights();
        let residuals = TaskStats::residuals(stats, &weights);
        let known = shared_family(&resolved.prior, &fit)?;
        let phase = Phase {
            outer,
            sweeps: sweeps_per_outer,
            keep: outer == settings.n_outer,
            seat: outer == 1 && settings.init == InitialAssignment::Sequential,
            split_merge: settings.model.split_merge,
            em: EmSummary::of(&fit),
            noise_factor: task_noise_factor(&resolved.prior, &samples, &residuals),
            chain: &mut chain,
            rng: &mut *rng,
            observer: &mut *observer,
        };
        families.run(known.as_ref(), weights, &samples, &residuals, phase)?;
    }
    let Chain {
        tau,
        trace,
        kept,
        assignment,
        ..
    } = chain;
    let point = kept.point(settings.averaging.point).unwrap_or(&assignment);
    let mut fit = final_fit(stats, prior, &resolved, point, settings, &mut fits)?;
    fit.trace = trace;
    fit.tau = Some(tau);
    fit.kept = kept;
    Ok(fit)
}

/// Step 4 of docs/model.md §5.2 for a chosen partition: EM per class under the run's model,
/// or under the paper's model and ψ0 when `model.paper_weights`; no trace, τ or kept draws.
/// Under `class_means = pooled | scmtl` (docs/model.md §10.13, §10.16) every class is pooled
/// towards the shared mean or SCMTL's class, the strength chosen in whichever of the two
/// models gives the weights.
/// Applied by [`mcmtl`] to its point partition; [`refit_partition`] applies it to another
/// (e.g. the last draw, to compare with the point partition). Under the run's model without
/// pooling it reuses the classes of `fits` whose members are unchanged.
fn final_fit(
    stats: &[TaskStats],
    prior: &Hyperprior,
    resolved: &ResolvedPrior,
    assignment: &[usize],
    settings: &McmtlSettings,
    fits: &mut PartitionFits,
) -> Result<McmtlFit> {
    let class_means = settings.model.class_means;
    if !class_means.is_independent() {
        let base = if settings.model.paper_weights {
            ResolvedPrior::paper(prior)?
        } else {
            resolved.clone()
        };
        let mut fit =
            PooledMeans::fit_partition(stats, &base, assignment, &settings.em, class_means)?;
        fit.prior_scale = resolved.scale;
        return Ok(fit);
    }
    if settings.model.paper_weights {
        let mut fit =
            ResolvedPrior::paper(prior)?.fit_partition(stats, assignment, &settings.em)?;
        fit.prior_scale = resolved.scale;
        Ok(fit)
    } else {
        fits.fit(stats, resolved, assignment, &settings.em)
    }
}

/// The fit [`mcmtl`] would return had it chosen `assignment` as its partition: its final
/// EM step (docs/model.md §5.2 step 4) on `assignment`, with `fit`'s trace, τ and kept draws.
pub fn refit_partition(
    stats: &[TaskStats],
    prior: &Hyperprior,
    settings: &McmtlSettings,
    fit: &McmtlFit,
    assignment: &[usize],
) -> Result<McmtlFit> {
    let resolved = ResolvedPrior::resolve(stats, prior, &settings.model, &settings.em)?;
    let mut refit = final_fit(
        stats,
        prior,
        &resolved,
        assignment,
        settings,
        &mut PartitionFits::default(),
    )?;
    refit.trace = fit.trace.clone();
    refit.tau = fit.tau;
    refit.kept = fit.kept.clone();
    Ok(refit)
}

/// The sum over tasks of their own noise factor in the log joint (0 under class noise;
/// docs/model.md §10.1): the same for every partition, so the sampler leaves it out.
fn task_noise_factor(prior: &ModelPrior, samples: &[f64], residuals: &[f64]) -> f64 {
    samples
        .iter()
        .zip(residuals)
        .map(|(&n, &q)| prior.ln_task_noise_evidence(n, q))
        .sum()
}

/// Under a tied covariance, the known-covariance family of the fit's shared Σ.
pub(crate) fn shared_family(prior: &ModelPrior, fit: &McmtlFit) -> Result<Option<KnownCovFamily>> {
    if !prior.settings().tied {
        return Ok(None);
    }
    KnownCovFamily::new(prior.niw(), &fit.classes[0].fit.params.cov).map(Some)
}

/// The state MCMTL carries across outer iterations: τ (an observer may change it), the
/// trace, the kept draws and the current assignment.
struct Chain {
    tau: f64,
    trace: Vec<GibbsTraceEntry>,
    kept: KeptDraws,
    assignment: Vec<usize>,
    sweeps_total: usize,
}

impl Chain {
    /// Records a sweep of outer iteration `outer` in the trace and shows it to the observer.
    fn record(
        &mut self,
        outer: usize,
        classes: usize,
        log_joint: f64,
        em: EmSummary,
        observer: &mut impl McmtlObserver,
    ) -> Result<()> {
        let sweep = self.trace.len() + 1;
        if !log_joint.is_finite() {
            return Err(Error::non_finite(format!(
                "Gibbs log joint at sweep {sweep}"
            )));
        }
        self.trace.push(GibbsTraceEntry {
            sweep,
            outer,
            classes,
            log_joint,
        });
        let info = SweepInfo {
            outer,
            sweep,
            sweeps_total: self.sweeps_total,
            classes,
            log_joint,
            assignment: &self.assignment,
            tau: self.tau,
            em,
        };
        match observer.on_sweep(&info) {
            Directive::Continue => {}
            Directive::SetTau(new_tau) => self.tau = new_tau.get(),
            Directive::Cancel => return Err(Error::Cancelled),
        }
        Ok(())
    }
}

/// The Gibbs sweeps (each followed by `split_merge` split–merge attempts) of one outer
/// iteration, from the chain's assignment.
struct Phase<'a, R, O> {
    outer: usize,
    sweeps: usize,
    /// Offer the draws to the kept draws (the last outer iteration).
    keep: bool,
    /// Start with every task unseated, so that the first sweep seats them in order.
    seat: bool,
    split_merge: usize,
    em: EmSummary,
    /// The tasks' own noise factors, added to the sampler's log joint.
    noise_factor: f64,
    chain: &'a mut Chain,
    rng: &'a mut R,
    observer: &'a mut O,
}

impl<R: Rng, O: McmtlObserver> FamilyTask for Phase<'_, R, O> {
    type Output = ();

    fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<()> {
        let chain = self.chain;
        let mut gibbs = if self.seat {
            Gibbs::unseated(family, obs)
        } else {
            Gibbs::new(family, obs, &chain.assignment)?
        };
        for sweep in 1..=self.sweeps {
            gibbs.sweep(chain.tau, self.rng)?;
            for _ in 0..self.split_merge {
                gibbs.split_merge(chain.tau, self.rng)?;
            }
            chain.assignment = gibbs.assignment();
            if self.keep {
                chain.kept.offer(sweep, &chain.assignment);
            }
            let log_joint = gibbs.log_joint(chain.tau) + self.noise_factor;
            chain.record(
                self.outer,
                gibbs.num_classes(),
                log_joint,
                self.em,
                self.observer,
            )?;
        }
        Ok(())
    }
}

/// The log joint of a fixed assignment under τ.
pub(crate) struct LogJoint<'a> {
    pub(crate) assignment: &'a [usize],
    pub(crate) tau: f64,
}

impl FamilyTask for LogJoint<'_> {
    type Output = f64;

    fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<f64> {
        Ok(Gibbs::new(family, obs, self.assignment)?.log_joint(self.tau))
    }
}

/// The log joint `ln p({c}) + Σ_c ln p(data_c | ψ0)` (plus the tasks' own noise factors under
/// task noise) of a fixed partition, with ŵ from EM per class of that partition: the quantity
/// the sampler follows, for comparing partitions (e.g. one class vs the true classes).
pub fn partition_log_joint(
    stats: &[TaskStats],
    resolved: &ResolvedPrior,
    assignment: &[usize],
    em: &EmSettings,
    tau: f64,
) -> Result<f64> {
    let fit = resolved.fit_partition(stats, assignment, em)?;
    log_joint_given_weights(stats, resolved, fit.weights(), &fit.assignment, tau)
}

/// The log joint of a partition (as [`partition_log_joint`]) with the observations' weights
/// `ŵ_m` given, e.g. the STL estimates the first Gibbs phase from singletons sees.
pub fn log_joint_given_weights(
    stats: &[TaskStats],
    resolved: &ResolvedPrior,
    weights: Vec<DVector<f64>>,
    assignment: &[usize],
    tau: f64,
) -> Result<f64> {
    if weights.len() != stats.len() {
        return Err(Error::invalid(
            "weights",
            format!("{} weight vectors for {} tasks", weights.len(), stats.len()),
        ));
    }
    let samples: Vec<f64> = stats.iter().map(|s| s.n as f64).collect();
    let residuals = TaskStats::residuals(stats, &weights);
    let noise_factor = task_noise_factor(&resolved.prior, &samples, &residuals);
    let families = Families::new(&resolved.prior);
    let known = if resolved.prior.settings().tied {
        let fit = resolved.fit_partition(stats, assignment, &EmSettings::default())?;
        shared_family(&resolved.prior, &fit)?
    } else {
        None
    };
    let log_joint = LogJoint { assignment, tau };
    Ok(families.run(known.as_ref(), weights, &samples, &residuals, log_joint)? + noise_factor)
}

#[cfg(test)]
mod tests;
