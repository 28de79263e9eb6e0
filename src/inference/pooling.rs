//! MCMTL's classes pooled: their means towards a shared mean (docs/model.md §10.13), or
//! their whole prior towards SCMTL's class by pseudo-tasks (§10.16); the strength chosen by
//! type-II maximum likelihood on a partition, and the prior it gives every class.
//!
//! Used by [`crate::inference::mcmtl`] for the returned weights of its partition; the sampler
//! keeps independent classes, and STL and SCMTL never pool.

use nalgebra::DVector;

use crate::error::{Error, Result};
use crate::inference::em::{EmSettings, fit_class};
use crate::inference::empirical::{LN_SCALE_RANGE, ResolvedPrior, golden_section_max};
use crate::inference::families::Families;
use crate::inference::mcmtl::{LogJoint, McmtlFit, shared_family};
use crate::model::{ClassMeans, ClassParams, KnownCovFamily, ModelPrior, TaskStats};

/// The search interval of `ln κ`: that of the empirical scale, `[ln 1e-6, ln 1e6]`.
pub const LN_STRENGTH_RANGE: (f64, f64) = LN_SCALE_RANGE;

/// Golden-section refinement stops when the bracket of `ln κ` is narrower than this.
pub const LN_STRENGTH_TOLERANCE: f64 = 1e-4;

/// Points of the coarse scan of `ln κ` that brackets the maximum before golden-section
/// search (one per unit of `ln κ` over [`LN_STRENGTH_RANGE`]), since the evidence of
/// several classes need not be unimodal in κ.
pub const STRENGTH_SCAN_POINTS: usize = 29;

/// SCMTL's class and the size of a pseudo-task: what one class shrinks towards under
/// `class_means = scmtl`.
#[derive(Debug, Clone, PartialEq)]
pub struct PseudoTasks {
    /// θ_S = (μ_S, Σ_S, σ²_S), SCMTL's MAP class on the tasks outside the class.
    pub class: ClassParams,
    /// n̄, the mean number of samples of those tasks.
    pub samples: f64,
}

/// What MCMTL's classes are pooled towards, and how strongly.
#[derive(Debug, Clone, PartialEq)]
pub struct PooledMeans {
    /// m, the mean of the tasks' weights under independent classes; length d.
    pub shared: DVector<f64>,
    /// κ (`pooled`) or γ (`scmtl`), ≥ 0; 0 (independent classes) at one class.
    pub strength: f64,
    /// Under `scmtl`, for each class in label order, SCMTL's class on the other classes'
    /// tasks; empty under `pooled`.
    pub pseudo_tasks: Vec<PseudoTasks>,
}

impl PooledMeans {
    /// No pooling (strength 0) of the tasks with estimates `obs`; m is still their mean.
    fn none(obs: &Estimates) -> Result<Self> {
        Ok(PooledMeans {
            shared: obs.mean()?,
            strength: 0.0,
            pseudo_tasks: Vec::new(),
        })
    }

    /// The prior with every class mean pooled towards m ([`ModelPrior::with_pooled_means`]).
    pub fn apply(&self, resolved: &ResolvedPrior) -> Result<ResolvedPrior> {
        Ok(ResolvedPrior {
            prior: resolved
                .prior
                .with_pooled_means(&self.shared, self.strength)?,
            scale: resolved.scale,
        })
    }

    /// The prior of class `c` under `scmtl` at strength `strength`: `prior` updated by γ
    /// pseudo-tasks of SCMTL's class on the other tasks ([`ModelPrior::with_pseudo_tasks`]).
    pub fn class_prior(&self, prior: &ModelPrior, c: usize, strength: f64) -> Result<ModelPrior> {
        let pseudo = self.pseudo_tasks.get(c).ok_or_else(|| {
            Error::invalid("class", format!("{c} has no SCMTL class to shrink towards"))
        })?;
        prior.with_pseudo_tasks(&pseudo.class, pseudo.samples, strength)
    }

    /// EM per class of `assignment` with pooled classes (docs/model.md §10.13, §10.16): the
    /// strength chosen on the weights of EM under `base` itself (strength 0), then EM under
    /// the pooled prior(s); the fit records them.
    pub(crate) fn fit_partition(
        stats: &[TaskStats],
        base: &ResolvedPrior,
        assignment: &[usize],
        em: &EmSettings,
        class_means: ClassMeans,
    ) -> Result<McmtlFit> {
        let independent = base.fit_partition(stats, assignment, em)?;
        let obs = Estimates::of(stats, &independent);
        let means = match class_means {
            ClassMeans::Scmtl => PooledMeans::towards_scmtl(stats, base, &independent, &obs, em)?,
            ClassMeans::Independent | ClassMeans::Pooled => {
                PooledMeans::choose(&base.prior, &independent, &obs)?
            }
        };
        let mut fit = if means.strength == 0.0 {
            independent
        } else if means.pseudo_tasks.is_empty() {
            means.apply(base)?.fit_partition(stats, assignment, em)?
        } else {
            means.fit_shrunk(stats, base, independent, em)?
        };
        fit.pooling = Some(means);
        Ok(fit)
    }

    /// m and κ for `fit`'s partition of the tasks with estimates `obs`, under `prior`'s
    /// family (the tied family of `fit`'s shared Σ under a tied covariance).
    ///
    /// # Formula
    ///
    /// `m = (1/M) Σ_m ŵ_m`; with fewer than two classes κ = 0 (m and the one class mean are
    /// the same quantity, so nothing is left to learn the spread between classes from);
    /// otherwise `κ = argmax_κ Σ_c E_F(S_c | μ0_κ, k0 + κ)` (docs/model.md §10.13), found by
    /// a scan of [`STRENGTH_SCAN_POINTS`] values of `ln κ` over [`LN_STRENGTH_RANGE`] and
    /// golden-section search between the best point's neighbours.
    pub(crate) fn choose(prior: &ModelPrior, fit: &McmtlFit, obs: &Estimates) -> Result<Self> {
        let mut means = PooledMeans::none(obs)?;
        if fit.classes.len() < 2 {
            return Ok(means);
        }
        let ln_strength = scan_then_refine(|ln_strength| {
            let pooled = prior.with_pooled_means(&means.shared, ln_strength.exp())?;
            let known = shared_family(&pooled, fit)?;
            obs.ln_evidence(&pooled, known.as_ref(), &fit.assignment, ln_strength)
        })?;
        means.strength = ln_strength.exp();
        Ok(means)
    }

    /// γ and the classes' centres under `scmtl` for `fit`'s partition (untied, full family:
    /// [`ModelSettings::validate`](crate::model::ModelSettings::validate)).
    ///
    /// # Formula
    ///
    /// Class c shrinks towards θ_S(−c), SCMTL under `base` on the tasks outside c; with fewer
    /// than two classes γ = 0 (SCMTL itself); otherwise
    /// `γ = argmax_γ Σ_c E_F(S_c | ψ0 + γ pseudo-tasks of θ_S(−c))` (docs/model.md §10.16),
    /// by the scan and golden-section search of [`PooledMeans::choose`].
    fn towards_scmtl(
        stats: &[TaskStats],
        base: &ResolvedPrior,
        fit: &McmtlFit,
        obs: &Estimates,
        em: &EmSettings,
    ) -> Result<Self> {
        let mut means = PooledMeans::none(obs)?;
        if fit.classes.len() < 2 {
            return Ok(means);
        }
        for class in &fit.classes {
            let others: Vec<&TaskStats> = (0..stats.len())
                .filter(|t| class.members.binary_search(t).is_err())
                .map(|t| &stats[t])
                .collect();
            let samples = others.iter().map(|s| s.n as f64).sum::<f64>() / others.len() as f64;
            means.pseudo_tasks.push(PseudoTasks {
                class: fit_class(&others, &base.prior, em)?.params,
                samples,
            });
        }
        let per_class: Vec<Estimates> = fit
            .classes
            .iter()
            .map(|class| obs.subset(&class.members))
            .collect();
        let ln_strength = scan_then_refine(|ln_strength| {
            let mut total = 0.0;
            for (c, class_obs) in per_class.iter().enumerate() {
                let prior = means.class_prior(&base.prior, c, ln_strength.exp())?;
                let one = vec![0; class_obs.weights.len()];
                total += class_obs.ln_evidence(&prior, None, &one, ln_strength)?;
            }
            Ok(total)
        })?;
        means.strength = ln_strength.exp();
        Ok(means)
    }

    /// `independent`'s classes refitted, each by EM under its own shrunk prior.
    fn fit_shrunk(
        &self,
        stats: &[TaskStats],
        base: &ResolvedPrior,
        mut independent: McmtlFit,
        em: &EmSettings,
    ) -> Result<McmtlFit> {
        for (c, class) in independent.classes.iter_mut().enumerate() {
            let prior = self.class_prior(&base.prior, c, self.strength)?;
            let refs: Vec<&TaskStats> = class.members.iter().map(|&t| &stats[t]).collect();
            class.fit = fit_class(&refs, &prior, em)?;
            class.fit.prior_scale = base.scale;
        }
        Ok(independent)
    }
}

/// The tasks' estimates under a fit: the observations of the class evidence.
pub(crate) struct Estimates {
    weights: Vec<DVector<f64>>,
    samples: Vec<f64>,
    residuals: Vec<f64>,
}

impl Estimates {
    /// ŵ_m, n_m and the residuals at ŵ_m of every task under `fit`.
    pub(crate) fn of(stats: &[TaskStats], fit: &McmtlFit) -> Self {
        let weights = fit.weights();
        Estimates {
            samples: stats.iter().map(|s| s.n as f64).collect(),
            residuals: TaskStats::residuals(stats, &weights),
            weights,
        }
    }

    /// The estimates of tasks `members`, in that order.
    fn subset(&self, members: &[usize]) -> Self {
        Estimates {
            weights: members.iter().map(|&t| self.weights[t].clone()).collect(),
            samples: members.iter().map(|&t| self.samples[t]).collect(),
            residuals: members.iter().map(|&t| self.residuals[t]).collect(),
        }
    }

    /// `(1/M) Σ_m ŵ_m`.
    fn mean(&self) -> Result<DVector<f64>> {
        let Some(first) = self.weights.first() else {
            return Err(Error::invalid("tasks", "need at least one task"));
        };
        let sum = self
            .weights
            .iter()
            .skip(1)
            .fold(first.clone(), |acc, w| acc + w);
        Ok(sum / self.weights.len() as f64)
    }

    /// `Σ_c E_F(S_c)` of the partition `assignment` under `prior` (and the tied family
    /// `known`, if any), reported at `ln_strength` if not a number.
    fn ln_evidence(
        &self,
        prior: &ModelPrior,
        known: Option<&KnownCovFamily>,
        assignment: &[usize],
        ln_strength: f64,
    ) -> Result<f64> {
        // τ = 1: the partition's prior is the same for every strength and drops out.
        let joint = LogJoint {
            assignment,
            tau: 1.0,
        };
        let value = Families::new(prior).run(
            known,
            self.weights.clone(),
            &self.samples,
            &self.residuals,
            joint,
        )?;
        if value.is_nan() {
            return Err(Error::non_finite(format!(
                "class evidence at pooling strength {}",
                ln_strength.exp()
            )));
        }
        Ok(value)
    }
}

/// The maximiser of `f` over [`LN_STRENGTH_RANGE`]: the best of [`STRENGTH_SCAN_POINTS`]
/// evenly spaced points, refined by golden-section search between its neighbours.
fn scan_then_refine(mut f: impl FnMut(f64) -> Result<f64>) -> Result<f64> {
    let (lo, hi) = LN_STRENGTH_RANGE;
    let step = (hi - lo) / (STRENGTH_SCAN_POINTS - 1) as f64;
    let mut best = (0, f64::NEG_INFINITY);
    for i in 0..STRENGTH_SCAN_POINTS {
        let value = f(lo + step * i as f64)?;
        if value > best.1 {
            best = (i, value);
        }
    }
    let at = |i: usize| lo + step * i as f64;
    let bracket = (
        at(best.0.saturating_sub(1)),
        at((best.0 + 1).min(STRENGTH_SCAN_POINTS - 1)),
    );
    golden_section_max(f, bracket, LN_STRENGTH_TOLERANCE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::averaging::AveragingSettings;
    use crate::inference::em::{fit_class, fit_classes};
    use crate::inference::families::FamilyTask;
    use crate::inference::gibbs::Gibbs;
    use crate::inference::mcmtl::{
        InitialAssignment, McmtlSettings, log_joint_given_weights, mcmtl,
    };
    use crate::inference::{Learner, NoObserver};
    use crate::model::{ClassMeans, Hyperprior, ModelSettings};
    use crate::model::{ComponentFamily, TaskObs};
    use nalgebra::DMatrix;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    /// Regression tasks (d = 3, n samples) around `centres[t % centres.len()]`, spread
    /// `spread`, noise 0.5.
    fn tasks(
        centres: &[DVector<f64>],
        m: usize,
        n: usize,
        spread: f64,
        seed: u64,
    ) -> Vec<TaskStats> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..m)
            .map(|t| {
                let w = &centres[t % centres.len()]
                    + DVector::from_fn(3, |_, _| spread * rng.sample::<f64, _>(StandardNormal));
                let x = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
                let y = &x * &w
                    + DVector::from_fn(n, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
                TaskStats::from_regression(&x, &y).unwrap()
            })
            .collect()
    }

    fn two_centres(gap: f64) -> [DVector<f64>; 2] {
        [
            DVector::from_vec(vec![2.0 + gap, -1.0, 1.0]),
            DVector::from_vec(vec![2.0 - gap, -1.0 + gap, 1.0]),
        ]
    }

    fn pooled(model: ModelSettings) -> ModelSettings {
        ModelSettings {
            class_means: ClassMeans::Pooled,
            ..model
        }
    }

    fn settings(model: ModelSettings) -> McmtlSettings {
        McmtlSettings {
            tau: 1.0,
            n_outer: 3,
            gibbs_per_task: 5,
            init: InitialAssignment::Singletons,
            em: EmSettings::default(),
            model,
            averaging: AveragingSettings::default(),
        }
    }

    fn prior() -> Hyperprior {
        Hyperprior::isotropic(3, 1.0, 4.0, 0.3, 2.0, 1.0).unwrap()
    }

    /// m and κ for a partition, under the resolved `model` with the weights of its EM fit.
    fn choose(stats: &[TaskStats], model: ModelSettings, assignment: &[usize]) -> PooledMeans {
        let em = EmSettings::default();
        let resolved = ResolvedPrior::resolve(stats, &prior(), &model, &em).unwrap();
        let fit = resolved.fit_partition(stats, assignment, &em).unwrap();
        PooledMeans::choose(&resolved.prior, &fit, &Estimates::of(stats, &fit)).unwrap()
    }

    #[test]
    fn at_one_class_pooled_mcmtl_is_scmtl() {
        // One class of close tasks and a tiny τ: the sampler keeps one class, the strength
        // is 0, and the returned class is SCMTL's, bit for bit (paper weights and not, means
        // pooled or the classes shrunk towards SCMTL's).
        let stats = tasks(&two_centres(0.0), 6, 20, 0.05, 3);
        let models = [ModelSettings::extended(), ModelSettings::paper()];
        for (model, class_means) in models
            .into_iter()
            .flat_map(|m| [(m, ClassMeans::Pooled), (m, ClassMeans::Scmtl)])
        {
            let s = McmtlSettings {
                tau: 1e-6,
                init: InitialAssignment::One,
                ..settings(ModelSettings {
                    class_means,
                    ..model
                })
            };
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let fit = mcmtl(&stats, &prior(), &s, &mut rng, &mut NoObserver).unwrap();
            assert_eq!(fit.classes.len(), 1, "{}", model.label());
            assert_eq!(fit.pooling.as_ref().map(|p| p.strength), Some(0.0));
            let scmtl = Learner::new(&prior(), &s).scmtl(&stats).unwrap();
            assert_eq!(
                fit.classes[0].fit,
                scmtl.classes[0].fit,
                "{}",
                model.label()
            );
        }
    }

    #[test]
    fn strength_limits_are_independent_classes_and_one_shared_mean() {
        let stats = tasks(&two_centres(1.0), 8, 15, 0.2, 11);
        let truth: Vec<usize> = (0..8).map(|t| t % 2).collect();
        let em = EmSettings::default();
        let base = ResolvedPrior::paper(&prior()).unwrap();
        let independent = base.fit_partition(&stats, &truth, &em).unwrap();
        let shared = DVector::from_vec(vec![2.0, -0.5, 1.0]);
        let at = |strength: f64| {
            PooledMeans {
                shared: shared.clone(),
                strength,
                pseudo_tasks: Vec::new(),
            }
            .apply(&base)
            .unwrap()
            .fit_partition(&stats, &truth, &em)
            .unwrap()
        };
        // κ = 0 is the independent classes exactly; a vanishing κ (a between-class scale
        // Σ_c/(k0 + κ) → Σ_c/k0) approaches them continuously.
        assert_eq!(at(0.0), independent);
        let near = at(1e-9);
        for (a, b) in near.weights().iter().zip(independent.weights()) {
            assert!((a - &b).norm() < 1e-6, "{a} vs {b}");
        }
        // κ → ∞ (the between-class scale → 0): every class mean is the shared mean.
        let far = at(1e9);
        for class in &far.classes {
            assert!((&class.fit.params.mean - &shared).norm() < 1e-6);
        }
    }

    /// The `scmtl` shrinkage of `truth`'s classes under the paper's model: γ, the centres
    /// and the independent fit it starts from.
    fn shrinkage(stats: &[TaskStats], truth: &[usize], em: &EmSettings) -> (PooledMeans, McmtlFit) {
        let base = ResolvedPrior::paper(&prior()).unwrap();
        let independent = base.fit_partition(stats, truth, em).unwrap();
        let obs = Estimates::of(stats, &independent);
        let means = PooledMeans::towards_scmtl(stats, &base, &independent, &obs, em).unwrap();
        (means, independent)
    }

    #[test]
    fn shrinkage_limits_are_independent_classes_and_the_other_tasks_scmtl() {
        let stats = tasks(&two_centres(1.0), 8, 15, 0.2, 11);
        let truth: Vec<usize> = (0..8).map(|t| t % 2).collect();
        let em = EmSettings {
            tolerance: 1e-12,
            max_iterations: 500,
        };
        let base = ResolvedPrior::paper(&prior()).unwrap();
        let (means, independent) = shrinkage(&stats, &truth, &em);
        assert_eq!(means.pseudo_tasks.len(), 2);
        let at = |strength: f64| {
            PooledMeans {
                strength,
                ..means.clone()
            }
            .fit_shrunk(&stats, &base, independent.clone(), &em)
            .unwrap()
        };
        // γ = 0 is the independent classes exactly, and a vanishing γ approaches them.
        assert_eq!(at(0.0), independent);
        for (a, b) in at(1e-9).weights().iter().zip(independent.weights()) {
            assert!((a - &b).norm() < 1e-6, "{a} vs {b}");
        }
        // γ → ∞: class c is SCMTL's class on the other class's tasks, and its tasks'
        // weights are their posteriors under that class.
        let far = at(1e9);
        for (c, class) in far.classes.iter().enumerate() {
            let (p, centre) = (&class.fit.params, &means.pseudo_tasks[c].class);
            let other: Vec<TaskStats> = (0..8)
                .filter(|t| truth[*t] != c)
                .map(|t| stats[t].clone())
                .collect();
            let scmtl = base.fit_partition(&other, &[0; 4], &em).unwrap();
            assert_eq!(centre, &scmtl.classes[0].fit.params);
            assert!((&p.mean - &centre.mean).norm() < 1e-6 * centre.mean.norm());
            assert!((&p.cov - &centre.cov).norm() < 1e-6 * centre.cov.norm());
            assert!((p.noise_var - centre.noise_var).abs() < 1e-6 * centre.noise_var);
            let prepared = centre.prepare().unwrap();
            for (&t, post) in class.members.iter().zip(&class.fit.tasks) {
                let expected = prepared.posterior(&stats[t]).unwrap().mean;
                assert!((&post.mean - &expected).norm() < 1e-6 * expected.norm());
            }
        }
    }

    #[test]
    fn shrinkage_strength_maximises_the_class_evidence_and_falls_with_the_gap() {
        let truth: Vec<usize> = (0..10).map(|t| t % 2).collect();
        let em = EmSettings::default();
        let base = ResolvedPrior::paper(&prior()).unwrap();
        let near = tasks(&two_centres(0.05), 10, 30, 0.2, 23);
        let far = tasks(&two_centres(2.0), 10, 30, 0.2, 23);
        let (at_far, fit) = shrinkage(&far, &truth, &em);
        let (at_near, _) = shrinkage(&near, &truth, &em);
        assert!(
            at_near.strength > 10.0 * at_far.strength,
            "γ {} (close classes) vs {} (far)",
            at_near.strength,
            at_far.strength
        );
        let obs = Estimates::of(&far, &fit);
        let evidence = |strength: f64| -> f64 {
            fit.classes
                .iter()
                .enumerate()
                .map(|(c, class)| {
                    let prior = at_far.class_prior(&base.prior, c, strength).unwrap();
                    let members = obs.subset(&class.members);
                    let one = vec![0; class.members.len()];
                    members
                        .ln_evidence(&prior, None, &one, strength.ln())
                        .unwrap()
                })
                .sum()
        };
        let (g, best) = (at_far.strength, evidence(at_far.strength));
        assert!(best >= evidence(g * 1.1), "γ = {g}");
        let lower = LN_STRENGTH_RANGE.0.exp();
        assert!(g < 1.2 * lower || best >= evidence(g / 1.1), "γ = {g}");
        // One class: nothing to shrink towards, γ = 0.
        let (one, _) = shrinkage(&far, &[0; 10], &em);
        assert_eq!((one.strength, one.pseudo_tasks.len()), (0.0, 0));
    }

    #[test]
    fn em_objective_never_decreases_under_pooled_means() {
        let stats = tasks(&two_centres(1.0), 8, 10, 0.3, 17);
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let labels: Vec<usize> = (0..8).map(|t| t % 2).collect();
        let em = EmSettings {
            tolerance: 1e-12,
            max_iterations: 60,
        };
        for model in [ModelSettings::paper(), ModelSettings::extended()] {
            let resolved = ResolvedPrior::resolve(&stats, &prior(), &model, &em).unwrap();
            let means = PooledMeans {
                shared: DVector::from_vec(vec![1.0, 0.0, -1.0]),
                strength: 2.5,
                pseudo_tasks: Vec::new(),
            };
            let prior = means.apply(&resolved).unwrap().prior;
            // Both the per-class EM (untied) and the joint EM of a tied covariance.
            let fits = if prior.settings().tied {
                fit_classes(&refs, &labels, &prior, &em).unwrap()
            } else {
                let members: Vec<&TaskStats> = refs.iter().step_by(2).copied().collect();
                vec![fit_class(&members, &prior, &em).unwrap()]
            };
            for fit in fits {
                let trace = &fit.report.objective_trace;
                assert!(trace.len() > 3, "{}", model.label());
                for pair in trace.windows(2) {
                    assert!(
                        pair[1] >= pair[0] - 1e-9 * pair[0].abs(),
                        "{}: {} < {}",
                        model.label(),
                        pair[1],
                        pair[0]
                    );
                }
            }
        }
    }

    #[test]
    fn em_objective_never_decreases_under_the_pseudo_task_prior() {
        let stats = tasks(&two_centres(1.0), 8, 10, 0.3, 17);
        let truth: Vec<usize> = (0..8).map(|t| t % 2).collect();
        let em = EmSettings {
            tolerance: 1e-12,
            max_iterations: 60,
        };
        let (means, fit) = shrinkage(&stats, &truth, &em);
        let base = ResolvedPrior::paper(&prior()).unwrap();
        for (c, class) in fit.classes.iter().enumerate() {
            let prior = means.class_prior(&base.prior, c, 3.5).unwrap();
            let refs: Vec<&TaskStats> = class.members.iter().map(|&t| &stats[t]).collect();
            let trace = fit_class(&refs, &prior, &em)
                .unwrap()
                .report
                .objective_trace;
            assert!(trace.len() > 3);
            for pair in trace.windows(2) {
                assert!(pair[1] >= pair[0] - 1e-9 * pair[0].abs(), "{pair:?}");
            }
        }
    }

    #[test]
    fn strength_maximises_the_class_evidence_and_falls_with_the_gap() {
        let truth: Vec<usize> = (0..10).map(|t| t % 2).collect();
        // Untied, so that the evidence below is exactly the one maximised (the tied family's
        // Σ comes from the κ = 0 fit in `choose`, and a refit would change it).
        for model in [ModelSettings::paper(), ModelSettings::extended()] {
            let model = ModelSettings {
                tied: false,
                ..pooled(model)
            };
            let near = tasks(&two_centres(0.05), 10, 30, 0.2, 23);
            let far = tasks(&two_centres(2.0), 10, 30, 0.2, 23);
            let chosen = choose(&far, model, &truth);
            let k_near = choose(&near, model, &truth).strength;
            assert!(
                k_near > 10.0 * chosen.strength,
                "{}: κ {k_near} (close classes) vs {} (far)",
                model.label(),
                chosen.strength
            );
            // A local maximum, checked ±10 % around it.
            let em = EmSettings::default();
            let resolved = ResolvedPrior::resolve(&far, &prior(), &model, &em).unwrap();
            let weights = resolved.fit_partition(&far, &truth, &em).unwrap().weights();
            let evidence = |strength: f64| {
                let p = PooledMeans {
                    shared: chosen.shared.clone(),
                    strength,
                    pseudo_tasks: Vec::new(),
                }
                .apply(&resolved)
                .unwrap();
                log_joint_given_weights(&far, &p, weights.clone(), &truth, 1.0).unwrap()
            };
            let (k, best) = (chosen.strength, evidence(chosen.strength));
            assert!(best >= evidence(k * 1.1), "{}: κ = {k}", model.label());
            // Far classes may put the maximum at the interval's lower end.
            let lower = LN_STRENGTH_RANGE.0.exp();
            assert!(
                k < 1.2 * lower || best >= evidence(k / 1.1),
                "{}: κ = {k}",
                model.label()
            );
            assert_eq!(choose(&far, model, &[0; 10]).strength, 0.0);
        }
    }

    /// Gibbs sweeps from singletons; the co-clustering frequencies of the sweeps after the
    /// first `burn_in`.
    struct CoClustering<'a> {
        rng: &'a mut ChaCha8Rng,
        sweeps: usize,
        burn_in: usize,
        tau: f64,
    }

    impl FamilyTask for CoClustering<'_> {
        type Output = DMatrix<f64>;

        fn run<F: ComponentFamily>(self, family: &F, obs: &[TaskObs]) -> Result<DMatrix<f64>> {
            let m = obs.len();
            let mut gibbs = Gibbs::new(family, obs, &(0..m).collect::<Vec<_>>())?;
            let mut counts = DMatrix::<f64>::zeros(m, m);
            for sweep in 0..self.sweeps {
                gibbs.sweep(self.tau, self.rng)?;
                if sweep >= self.burn_in {
                    let c = gibbs.assignment();
                    counts += DMatrix::from_fn(m, m, |i, j| f64::from(u8::from(c[i] == c[j])));
                }
            }
            Ok(counts / (self.sweeps - self.burn_in) as f64)
        }
    }

    #[test]
    fn gibbs_under_pooled_means_matches_the_exact_posterior_by_enumeration() {
        // The pooled prior's evidence is what κ maximises; Gibbs under it must sample the
        // partition posterior it defines, which enumeration over the Bell(5) = 52
        // partitions gives (weights fixed at the STL estimates).
        let centres = [
            DVector::from_vec(vec![0.6, -0.4, 0.2]),
            DVector::from_vec(vec![-0.6, 0.4, 0.0]),
        ];
        let stats = tasks(&centres, 5, 6, 0.2, 91);
        let p = Hyperprior::isotropic(3, 0.5, 4.0, 0.3, 2.0, 1.0).unwrap();
        let em = EmSettings::default();
        let resolved = ResolvedPrior::paper(&p).unwrap();
        let singletons: Vec<usize> = (0..5).collect();
        let stl = resolved.fit_partition(&stats, &singletons, &em).unwrap();
        let weights = stl.weights();
        let samples: Vec<f64> = stats.iter().map(|t| t.n as f64).collect();
        let residuals = TaskStats::residuals(&stats, &weights);
        let means =
            PooledMeans::choose(&resolved.prior, &stl, &Estimates::of(&stats, &stl)).unwrap();
        assert!(means.strength > 1e-3, "κ = {}", means.strength);
        let sampling = means.apply(&resolved).unwrap();
        let tau = 1.0;
        let partitions = crate::testing::all_partitions(5);
        let ln_joint: Vec<f64> = partitions
            .iter()
            .map(|c| log_joint_given_weights(&stats, &sampling, weights.clone(), c, tau).unwrap())
            .collect();
        let total = crate::math::ln_sum_exp(&ln_joint);
        let mut exact = DMatrix::<f64>::zeros(5, 5);
        for (c, lj) in partitions.iter().zip(&ln_joint) {
            let prob = (lj - total).exp();
            exact += DMatrix::from_fn(5, 5, |i, j| if c[i] == c[j] { prob } else { 0.0 });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(91);
        let task = CoClustering {
            rng: &mut rng,
            sweeps: 20_000,
            burn_in: 1_000,
            tau,
        };
        let sampled = Families::new(&sampling.prior)
            .run(None, weights, &samples, &residuals, task)
            .unwrap();
        let error = (&sampled - &exact).abs().max();
        assert!(exact.iter().any(|&v| (0.2..0.8).contains(&v)), "{exact}");
        // 19 000 kept sweeps of a chain over 52 states: Monte Carlo error ≈ 0.01.
        assert!(
            error < 0.03,
            "max |P − P_exact| = {error}\n{sampled}\n{exact}"
        );
    }

    #[test]
    fn scan_then_refine_finds_the_global_maximum_of_a_bimodal_function() {
        // Two peaks, the higher at ln κ = 5.3, the other at −6.
        let f = |u: f64| Ok((-(u + 6.0).powi(2)).exp() + 2.0 * (-(u - 5.3).powi(2)).exp());
        let u = scan_then_refine(f).unwrap();
        assert!((u - 5.3).abs() < 1e-3, "{u}");
    }
}
