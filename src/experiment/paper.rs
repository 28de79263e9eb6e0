//! The paper's settings, defined once: the hyper-priors and MCMTL settings of Table 1
//! (regression, docs/model.md §7) and Table 2 (pendulum, docs/model.md §8), the grids of
//! both experiments at paper scale and `--quick`, and the fixed counts of the protocol.
//!
//! Used by the `reproduce` runners ([`crate::experiment::reproduce`]); the MCMTL presets
//! themselves stay in [`McmtlSettings::regression`] and [`McmtlSettings::pendulum`], the
//! library's defaults, and are only exposed here.

use crate::error::Result;
use crate::inference::{EmSettings, McmtlSettings};
use crate::model::{Hyperprior, HyperpriorConfig};
use crate::rl::{DISCOUNT, PolicyIterationSettings};

/// The default seed of both `reproduce` runners: the paper's year.
pub const SEED: u64 = 2010;

/// An isotropic hyper-prior `μ0 = 0 ∈ R^d, k0, ν0, Σ0 = s·I, α0, β0` (docs/model.md §2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsotropicPrior {
    /// The feature dimension d.
    pub dim: usize,
    /// k0.
    pub k0: f64,
    /// ν0.
    pub nu0: f64,
    /// s in Σ0 = s·I.
    pub sigma0_scale: f64,
    /// α0.
    pub alpha0: f64,
    /// β0.
    pub beta0: f64,
}

impl IsotropicPrior {
    /// The validated hyper-prior ψ0.
    pub fn hyperprior(&self) -> Result<Hyperprior> {
        Hyperprior::isotropic(
            self.dim,
            self.k0,
            self.nu0,
            self.sigma0_scale,
            self.alpha0,
            self.beta0,
        )
    }

    /// The raw form of [`IsotropicPrior::hyperprior`], as recorded in outputs and configs.
    pub fn config(&self) -> HyperpriorConfig {
        let d = self.dim;
        HyperpriorConfig {
            mu0: vec![0.0; d],
            k0: self.k0,
            nu0: self.nu0,
            sigma0: (0..d)
                .map(|i| {
                    (0..d)
                        .map(|j| if i == j { self.sigma0_scale } else { 0.0 })
                        .collect()
                })
                .collect(),
            alpha0: self.alpha0,
            beta0: self.beta0,
        }
    }
}

/// Table 1 (regression): `μ0 = 0 ∈ R^6, k0 = 1, ν0 = 6, Σ0 = 10·I, α0 = 2, β0 = 1`.
pub const REGRESSION_PRIOR: IsotropicPrior = IsotropicPrior {
    dim: crate::benchmark::POLYNOMIAL_DIM,
    k0: 1.0,
    nu0: 6.0,
    sigma0_scale: 10.0,
    alpha0: 2.0,
    beta0: 1.0,
};

/// Table 2 (pendulum): `μ0 = 0 ∈ R^30, k0 = 1, ν0 = 30, Σ0 = 30·I, α0 = 1.1, β0 = 0.75`.
pub const PENDULUM_PRIOR: IsotropicPrior = IsotropicPrior {
    dim: crate::rl::FEATURE_DIM,
    k0: 1.0,
    nu0: 30.0,
    sigma0_scale: 30.0,
    alpha0: 1.1,
    beta0: 0.75,
};

/// Table 1's MCMTL settings: τ = 3, n_outer = 10, gibbs_per_task = 100, ε_EM = 1e-4.
pub fn regression_mcmtl() -> McmtlSettings {
    McmtlSettings::regression()
}

/// Table 2's MCMTL settings: τ = 2, n_outer = 10, gibbs_per_task = 20, ε_EM = 1e-4.
pub fn pendulum_mcmtl() -> McmtlSettings {
    McmtlSettings::pendulum()
}

/// Policy-iteration steps of the pendulum experiment (docs/model.md §8).
pub const POLICY_ITERATIONS: usize = 10;

/// The pendulum's policy iteration at Table 2: [`POLICY_ITERATIONS`] steps, γ = 0.9,
/// [`PENDULUM_PRIOR`] for every method, [`pendulum_mcmtl`].
pub fn pendulum_policy_iteration() -> Result<PolicyIterationSettings> {
    Ok(PolicyIterationSettings {
        iterations: POLICY_ITERATIONS,
        gamma: DISCOUNT,
        prior: PENDULUM_PRIOR.hyperprior()?,
        em: EmSettings::default(),
        mcmtl: pendulum_mcmtl(),
    })
}

/// Test inputs per regression run for the MSE (docs/model.md §7).
pub const TEST_POINTS: usize = 1000;
/// New tasks per E3 run (docs/model.md §7).
pub const TRANSFER_TASKS: usize = 100;
/// Samples per task in E3, training and new tasks (docs/model.md §7).
pub const TRANSFER_SAMPLES: usize = 20;

/// The run count and grids of the regression experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RegressionScale {
    /// Independent runs per cell.
    pub runs: usize,
    /// Samples per task N of E1/E2.
    pub grid_n: &'static [usize],
    /// Tasks M of E1/E2.
    pub grid_m: &'static [usize],
    /// Training tasks M of E3.
    pub grid_m_transfer: &'static [usize],
}

/// The paper's regression grid (Fig. 3, Fig. 4).
pub const REGRESSION_FULL: RegressionScale = RegressionScale {
    runs: 100,
    grid_n: &[20, 30, 40, 60, 100],
    grid_m: &[20, 40, 60, 80, 100],
    grid_m_transfer: &[4, 8, 16, 24, 32],
};

/// `--quick`: the grid's corners, which still show every claim of the paper.
pub const REGRESSION_QUICK: RegressionScale = RegressionScale {
    runs: 10,
    grid_n: &[20, 100],
    grid_m: &[20, 40],
    grid_m_transfer: &[4, 16, 32],
};

/// Tasks M of Fig. 5b.
pub const PENDULUM_TASKS: usize = 10;

/// The run count and grids of the pendulum experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PendulumScale {
    /// Independent runs.
    pub runs: usize,
    /// Samples per task N (both figures).
    pub samples: &'static [usize],
    /// Task counts M of Fig. 5c.
    pub task_counts: &'static [usize],
}

/// The paper's pendulum grid (Fig. 5b/5c).
pub const PENDULUM_FULL: PendulumScale = PendulumScale {
    runs: 100,
    samples: &[100, 200, 300, 400, 500],
    task_counts: &[2, 4, 6, 8, 10, 12, 14, 16, 18, 20],
};

/// New tasks per run of `reproduce pendulum --figure transfer` (docs/model.md §10.14).
pub const PENDULUM_NEW_TASKS: usize = 100;

/// New tasks per run of the transfer figure under `--quick`.
pub const PENDULUM_NEW_TASKS_QUICK: usize = 10;

/// Samples per new task N_new of the transfer figure.
pub const PENDULUM_NEW_SAMPLES: &[usize] = &[25, 50, 100, 200];

/// `--quick`: a few minutes on 2 cores.
pub const PENDULUM_QUICK: PendulumScale = PendulumScale {
    runs: 4,
    samples: &[100, 300, 500],
    task_counts: &[2, 6, 10],
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_priors_are_the_validated_priors() {
        for prior in [REGRESSION_PRIOR, PENDULUM_PRIOR] {
            let built = prior.hyperprior().unwrap();
            assert_eq!(prior.config(), HyperpriorConfig::from(&built));
            assert_eq!(prior.config().validate().unwrap().dim(), prior.dim);
        }
    }

    #[test]
    fn the_pendulum_preset_is_table_2() {
        let s = pendulum_policy_iteration().unwrap();
        s.validate().unwrap();
        assert_eq!((s.iterations, s.gamma), (10, 0.9));
        assert_eq!((s.mcmtl.tau, s.mcmtl.gibbs_per_task), (2.0, 20));
        assert_eq!(HyperpriorConfig::from(&s.prior), PENDULUM_PRIOR.config());
    }
}
