//! The three learners compared throughout bmtl — STL, SCMTL and MCMTL — as one [`Learner`]:
//! a hyper-prior and one [`McmtlSettings`] (STL and SCMTL use its `em` and `model`), whose
//! [`Learner::fit`] returns the same [`McmtlFit`] (a partition and EM per class) for each.
//! Policy iteration, the experiments, the benchmarks and the dashboard fit through it.

use std::fmt;

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::inference::averaging::KeptDraws;
use crate::inference::em::{EmSettings, fit_class};
use crate::inference::empirical::ResolvedPrior;
use crate::inference::mcmtl::{McmtlClass, McmtlFit, McmtlObserver, McmtlSettings, mcmtl};
use crate::model::{Hyperprior, TaskStats};

/// A learner: STL, SCMTL or MCMTL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Single-task learning: EM on each task alone (docs/model.md §4).
    Stl,
    /// One shared class: EM for its MAP parameters (docs/model.md §4).
    Scmtl,
    /// Dirichlet-process classes: EM per class alternated with Gibbs (docs/model.md §5).
    Mcmtl,
}

impl Method {
    /// The three methods in table order.
    pub const ALL: [Method; 3] = [Method::Stl, Method::Scmtl, Method::Mcmtl];

    /// The method's position in [`Method::ALL`] (for per-method arrays).
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Method::Stl => "STL",
            Method::Scmtl => "SCMTL",
            Method::Mcmtl => "MCMTL",
        })
    }
}

/// The learners of one comparison: ψ0 and the settings every method shares.
#[derive(Debug, Clone, Copy)]
pub struct Learner<'a> {
    prior: &'a Hyperprior,
    settings: &'a McmtlSettings,
}

impl<'a> Learner<'a> {
    /// The learners under ψ0 = `prior` and `settings`.
    pub fn new(prior: &'a Hyperprior, settings: &'a McmtlSettings) -> Self {
        Learner { prior, settings }
    }

    /// Fits `method` to the tasks: STL ([`Learner::stl`]), SCMTL ([`Learner::scmtl`]) or
    /// MCMTL ([`Learner::mcmtl`], which alone draws from `rng` and reports to `observer`).
    pub fn fit(
        &self,
        method: Method,
        stats: &[TaskStats],
        rng: &mut impl Rng,
        observer: &mut impl McmtlObserver,
    ) -> Result<McmtlFit> {
        match method {
            Method::Stl => self.stl(stats),
            Method::Scmtl => self.scmtl(stats),
            Method::Mcmtl => self.mcmtl(stats, rng, observer),
        }
    }

    /// STL: every task its own class, EM on each alone, under the estimation model
    /// ([`crate::model::ModelSettings::estimation`]) resolved once over all tasks (as for
    /// SCMTL and MCMTL, so the three methods share one prior).
    pub fn stl(&self, stats: &[TaskStats]) -> Result<McmtlFit> {
        self.estimation_prior(stats)?.stl(stats, &self.settings.em)
    }

    /// SCMTL: all tasks in one class (docs/model.md §4), under the estimation model.
    pub fn scmtl(&self, stats: &[TaskStats]) -> Result<McmtlFit> {
        self.estimation_prior(stats)?
            .scmtl(stats, &self.settings.em)
    }

    /// MCMTL ([`mcmtl`], docs/model.md §5).
    pub fn mcmtl(
        &self,
        stats: &[TaskStats],
        rng: &mut impl Rng,
        observer: &mut impl McmtlObserver,
    ) -> Result<McmtlFit> {
        mcmtl(stats, self.prior, self.settings, rng, observer)
    }

    fn estimation_prior(&self, stats: &[TaskStats]) -> Result<ResolvedPrior> {
        let model = self.settings.model.estimation();
        ResolvedPrior::resolve(stats, self.prior, &model, &self.settings.em)
    }
}

impl ResolvedPrior {
    /// STL under this prior: one class per task, in task order.
    pub fn stl(&self, stats: &[TaskStats], em: &EmSettings) -> Result<McmtlFit> {
        let classes = stats
            .iter()
            .enumerate()
            .map(|(m, s)| {
                let mut fit = fit_class(&[s], &self.prior, em)?;
                fit.prior_scale = self.scale;
                Ok(McmtlClass {
                    members: vec![m],
                    fit,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(self.fixed_partition((0..stats.len()).collect(), classes))
    }

    /// SCMTL under this prior: all tasks in one class.
    pub fn scmtl(&self, stats: &[TaskStats], em: &EmSettings) -> Result<McmtlFit> {
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let mut fit = fit_class(&refs, &self.prior, em)?;
        fit.prior_scale = self.scale;
        let class = McmtlClass {
            members: (0..stats.len()).collect(),
            fit,
        };
        Ok(self.fixed_partition(vec![0; stats.len()], vec![class]))
    }

    /// A fit of a given partition: no trace, τ or kept draws.
    pub(crate) fn fixed_partition(
        &self,
        assignment: Vec<usize>,
        classes: Vec<McmtlClass>,
    ) -> McmtlFit {
        McmtlFit {
            assignment,
            classes,
            trace: Vec::new(),
            tau: None,
            prior_scale: self.scale,
            kept: KeptDraws::new(),
            pooling: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::NoObserver;
    use crate::model::{HyperpriorScale, ModelSettings};
    use crate::testing::regression_tasks as tasks;
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn prior(d: usize) -> Hyperprior {
        Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 2.0, 2.0, 1.0).unwrap()
    }

    fn settings(model: ModelSettings, em: EmSettings) -> McmtlSettings {
        McmtlSettings {
            model,
            em,
            ..McmtlSettings::regression()
        }
    }

    #[test]
    fn index_matches_the_table_order() {
        for (i, m) in Method::ALL.iter().enumerate() {
            assert_eq!(m.index(), i);
        }
        assert_eq!(Method::Mcmtl.to_string(), "MCMTL");
        assert_eq!(serde_json::to_string(&Method::Scmtl).unwrap(), "\"scmtl\"");
    }

    #[test]
    fn fit_returns_each_methods_partition() {
        let stats = tasks(5, 9, 3, 53);
        let (p, s) = (
            prior(3),
            settings(ModelSettings::paper(), EmSettings::default()),
        );
        let learner = Learner::new(&p, &s);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut fit = |m| learner.fit(m, &stats, &mut rng, &mut NoObserver).unwrap();
        let (stl, scmtl) = (fit(Method::Stl), fit(Method::Scmtl));
        assert_eq!(stl.assignment, vec![0, 1, 2, 3, 4]);
        assert_eq!(scmtl.assignment, vec![0; 5]);
        assert_eq!(scmtl.classes[0].members, vec![0, 1, 2, 3, 4]);
        assert!(stl.trace.is_empty() && stl.tau.is_none() && stl.kept.is_empty());
        let mcmtl = fit(Method::Mcmtl);
        let direct = crate::inference::mcmtl(
            &stats,
            &p,
            &s,
            &mut ChaCha8Rng::seed_from_u64(1),
            &mut NoObserver,
        )
        .unwrap();
        assert_eq!(mcmtl, direct);
    }

    #[test]
    fn empirical_scale_is_recorded_by_stl_and_scmtl() {
        let stats = tasks(6, 9, 3, 37);
        let model = ModelSettings {
            hyperprior_scale: HyperpriorScale::Empirical,
            paper_weights: false,
            ..ModelSettings::extended()
        };
        let (p, s) = (prior(3), settings(model, EmSettings::default()));
        let learner = Learner::new(&p, &s);
        let (sc, st) = (learner.scmtl(&stats).unwrap(), learner.stl(&stats).unwrap());
        let scale = sc.prior_scale.unwrap();
        assert!(scale > 0.0 && st.prior_scale == Some(scale));
        assert!(st.classes.iter().all(|c| c.fit.prior_scale == Some(scale)));
    }

    #[test]
    fn stl_equals_scmtl_on_one_task() {
        let stats = tasks(3, 9, 3, 50);
        let (p, s) = (
            prior(3),
            settings(ModelSettings::paper(), EmSettings::default()),
        );
        let learner = Learner::new(&p, &s);
        let single = learner.stl(&stats).unwrap();
        for (m, class) in single.classes.iter().enumerate() {
            let one = learner.scmtl(&stats[m..=m]).unwrap();
            assert_eq!(class.fit, one.classes[0].fit);
        }
    }

    #[test]
    fn iteration_cap_is_reported() {
        let stats = tasks(4, 8, 3, 51);
        let em = EmSettings {
            tolerance: 1e-15,
            max_iterations: 2,
        };
        let (p, s) = (prior(3), settings(ModelSettings::paper(), em));
        let fit = Learner::new(&p, &s).scmtl(&stats).unwrap();
        let report = &fit.classes[0].fit.report;
        assert!(!report.converged);
        assert_eq!(report.iterations, 2);
    }

    #[test]
    fn pooling_pulls_weights_toward_the_shared_mean() {
        // Few samples per task: SCMTL's weights lie closer to the true common centre than STL's.
        let stats = tasks(20, 4, 3, 52);
        let (p, s) = (
            prior(3),
            settings(ModelSettings::paper(), EmSettings::default()),
        );
        let learner = Learner::new(&p, &s);
        let centre = DVector::from_fn(3, |i, _| i as f64 - 1.0);
        let spread = |fit: McmtlFit| {
            fit.weights()
                .iter()
                .map(|w| (w - &centre).norm_squared())
                .sum::<f64>()
        };
        let joint = spread(learner.scmtl(&stats).unwrap());
        let alone = spread(learner.stl(&stats).unwrap());
        assert!(joint < alone, "{joint} ≥ {alone}");
    }
}
