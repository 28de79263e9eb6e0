//! Sufficient statistics of one task — the one seam between data and inference (docs/model.md §1).
//!
//! Both the regression benchmark and the pendulum learner produce [`TaskStats`]; inference
//! consumes nothing else. No N×N matrix is ever formed.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::math::{min_norm_solve, pseudo_inverse_sym, symmetrize};

/// The noise-correlation model `P_m` of docs/model.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseModel {
    /// `P = I`.
    White,
    /// `P⁻¹ = Φ̃ᵀ (Φ̃ Φ̃ᵀ)⁺ Φ̃`, with the Moore–Penrose pseudo-inverse when `Φ̃Φ̃ᵀ` is singular.
    Lstd,
}

/// Per-task sufficient statistics.
///
/// # Formula
///
/// `G = Ψᵀ P⁻¹ Ψ` (d×d), `g = Ψᵀ P⁻¹ R` (d), `ρ = Rᵀ P⁻¹ R`, `n = N` (docs/model.md §1).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskStats {
    /// `G = Ψᵀ P⁻¹ Ψ`, d×d, symmetric positive semi-definite.
    pub gram: DMatrix<f64>,
    /// `g = Ψᵀ P⁻¹ R`, length d.
    pub cross: DVector<f64>,
    /// `ρ = Rᵀ P⁻¹ R`.
    pub energy: f64,
    /// `n`, the number of samples.
    pub n: usize,
}

/// Transition samples of one task, one row per sample.
#[derive(Debug, Clone)]
pub struct Transitions {
    /// `φ(x_n)`, N×d.
    pub features: DMatrix<f64>,
    /// `φ(x'_n)`, N×d; ignored on absorbing rows.
    pub next_features: DMatrix<f64>,
    /// Whether `x'_n` is absorbing (no bootstrap term), length N.
    pub absorbing: Vec<bool>,
    /// Rewards `r_n`, length N.
    pub rewards: DVector<f64>,
}

impl TaskStats {
    /// The maximum-likelihood weights: the minimum-norm minimiser of the residual
    /// `q(w) = ρ − 2gᵀw + wᵀGw` (docs/model.md §10.15).
    ///
    /// # Formula
    ///
    /// `ŵ = G⁺ g` ([`min_norm_solve`]). Under `white` noise it is least squares on the
    /// samples; under `lstd` noise, with `A` and `C` invertible, it solves `A w = b`, the
    /// LSTD(-Q) solution `lspi` computes.
    pub fn ml_weights(&self) -> Result<DVector<f64>> {
        min_norm_solve(&self.gram, &self.cross, "maximum-likelihood weights")
    }

    /// Empty statistics of dimension `d` (the identity of [`TaskStats::merge`]).
    pub fn zeros(d: usize) -> Self {
        TaskStats {
            gram: DMatrix::zeros(d, d),
            cross: DVector::zeros(d),
            energy: 0.0,
            n: 0,
        }
    }

    /// The feature dimension d.
    pub fn dim(&self) -> usize {
        self.cross.len()
    }

    /// Adds one sample `(ψ, r)` under white noise: `G += ψψᵀ, g += ψ r, ρ += r², n += 1`.
    pub fn push_white(&mut self, psi: &DVector<f64>, reward: f64) {
        self.gram.ger(1.0, psi, psi, 1.0);
        self.cross.axpy(reward, psi, 1.0);
        self.energy += reward * reward;
        self.n += 1;
    }

    /// Statistics of the union of two disjoint white-noise sample sets.
    pub fn merge(&self, other: &TaskStats) -> TaskStats {
        TaskStats {
            gram: &self.gram + &other.gram,
            cross: &self.cross + &other.cross,
            energy: self.energy + other.energy,
            n: self.n + other.n,
        }
    }

    /// Supervised regression, noise `white`, `Ψ = features` (γ = 0).
    ///
    /// `features` is N×d, one row per sample; `targets` has length N.
    pub fn from_regression(features: &DMatrix<f64>, targets: &DVector<f64>) -> Result<Self> {
        check_finite(features.iter(), "features")?;
        check_finite(targets.iter(), "targets")?;
        if features.nrows() != targets.len() {
            return Err(Error::invalid(
                "targets",
                format!(
                    "length {} differs from the {} feature rows",
                    targets.len(),
                    features.nrows()
                ),
            ));
        }
        let gram = symmetrize(features.transpose() * features);
        let cross = features.transpose() * targets;
        Ok(TaskStats {
            gram,
            cross,
            energy: targets.norm_squared(),
            n: targets.len(),
        })
    }

    /// Temporal-difference samples: `ψ_n = φ(x_n) − γ φ(x'_n)` (`φ(x_n)` when absorbing),
    /// with the given noise model.
    pub fn from_transitions(t: &Transitions, gamma: f64, noise: NoiseModel) -> Result<Self> {
        let (n, d) = t.features.shape();
        if t.next_features.shape() != (n, d) {
            return Err(Error::invalid(
                "next_features",
                format!(
                    "shape {:?} differs from features {:?}",
                    t.next_features.shape(),
                    (n, d)
                ),
            ));
        }
        if t.absorbing.len() != n || t.rewards.len() != n {
            return Err(Error::invalid(
                "absorbing/targets",
                format!(
                    "lengths {} and {} must equal the {n} feature rows",
                    t.absorbing.len(),
                    t.rewards.len()
                ),
            ));
        }
        check_finite(t.features.iter(), "features")?;
        check_finite(t.next_features.iter(), "next_features")?;
        check_finite(t.rewards.iter(), "targets")?;
        let mut psi = t.features.clone();
        for (row, &absorbing) in t.absorbing.iter().enumerate() {
            if !absorbing {
                let next = t.next_features.row(row) * gamma;
                let mut r = psi.row_mut(row);
                r -= next;
            }
        }
        match noise {
            NoiseModel::White => Self::from_regression(&psi, &t.rewards),
            NoiseModel::Lstd => {
                let mut m = LstdMoments::zeros(d);
                for row in 0..n {
                    let phi = t.features.row(row).transpose();
                    let psi_row = psi.row(row).transpose();
                    m.push(&phi, &psi_row, t.rewards[row]);
                }
                m.stats()
            }
        }
    }

    /// The residuals `q_m(ŵ_m)` of every task at its own weights (the Gibbs observations'
    /// `q`, docs/model.md §5), in task order.
    pub fn residuals(stats: &[TaskStats], weights: &[DVector<f64>]) -> Vec<f64> {
        stats
            .iter()
            .zip(weights)
            .map(|(s, w)| s.residual(w))
            .collect()
    }

    /// The residual `q(w) = (R − Ψw)ᵀ P⁻¹ (R − Ψw) = ρ − 2 gᵀw + wᵀ G w`, clamped at 0
    /// (it is a squared norm; round-off can push it slightly below).
    pub fn residual(&self, w: &DVector<f64>) -> f64 {
        let gw = &self.gram * w;
        (self.energy - 2.0 * self.cross.dot(w) + w.dot(&gw)).max(0.0)
    }

    /// Checks that every entry is finite and the shapes agree.
    pub fn validate(&self, what: &str) -> Result<()> {
        let d = self.dim();
        if self.gram.shape() != (d, d) {
            return Err(Error::invalid(
                what,
                format!("G is {:?}, expected ({d}, {d})", self.gram.shape()),
            ));
        }
        check_finite(self.gram.iter().chain(self.cross.iter()), what)?;
        check_finite(std::iter::once(&self.energy), what)
    }
}

/// The LSTD moments of one task, from which the `lstd` statistics follow (docs/model.md §1).
///
/// # Formula
///
/// `C = Σ φ_n φ_nᵀ`, `A = Σ φ_n ψ_nᵀ`, `b = Σ φ_n r_n`; then
/// `G = Aᵀ C⁺ A`, `g = Aᵀ C⁺ b`, `ρ = bᵀ C⁺ b`.
///
/// `C⁺` is the Moore–Penrose pseudo-inverse. With it, `P⁻¹ = Φ̃ᵀ (Φ̃Φ̃ᵀ)⁺ Φ̃` is exactly the
/// orthogonal projector onto the span of the feature rows, for any rank of `C` (an action
/// never sampled, N < d), so the statistics stay finite and equal the explicit N×N formula.
/// The moments are additive over samples, so sample sets can be merged.
#[derive(Debug, Clone, PartialEq)]
pub struct LstdMoments {
    /// `C = Σ φ φᵀ`, d×d.
    pub c: DMatrix<f64>,
    /// `A = Σ φ ψᵀ`, d×d.
    pub a: DMatrix<f64>,
    /// `b = Σ φ r`, length d.
    pub b: DVector<f64>,
    /// Number of samples.
    pub n: usize,
}

impl LstdMoments {
    /// Empty moments of dimension `d`.
    pub fn zeros(d: usize) -> Self {
        LstdMoments {
            c: DMatrix::zeros(d, d),
            a: DMatrix::zeros(d, d),
            b: DVector::zeros(d),
            n: 0,
        }
    }

    /// Adds one sample `(φ, ψ, r)`.
    pub fn push(&mut self, phi: &DVector<f64>, psi: &DVector<f64>, reward: f64) {
        self.c.ger(1.0, phi, phi, 1.0);
        self.a.ger(1.0, phi, psi, 1.0);
        self.b.axpy(reward, phi, 1.0);
        self.n += 1;
    }

    /// Moments of the union of two disjoint sample sets.
    pub fn merge(&self, other: &LstdMoments) -> LstdMoments {
        LstdMoments {
            c: &self.c + &other.c,
            a: &self.a + &other.a,
            b: &self.b + &other.b,
            n: self.n + other.n,
        }
    }

    /// The `lstd` sufficient statistics `G = Aᵀ C⁺ A, g = Aᵀ C⁺ b, ρ = bᵀ C⁺ b`.
    pub fn stats(&self) -> Result<TaskStats> {
        check_finite(
            self.c.iter().chain(self.a.iter()).chain(self.b.iter()),
            "LSTD moments",
        )?;
        let c_pinv = pseudo_inverse_sym(&self.c);
        let at_cp = self.a.transpose() * &c_pinv;
        let stats = TaskStats {
            gram: symmetrize(&at_cp * &self.a),
            cross: &at_cp * &self.b,
            energy: self.b.dot(&(&c_pinv * &self.b)).max(0.0),
            n: self.n,
        };
        stats.validate("lstd statistics")?;
        Ok(stats)
    }
}

fn check_finite<'a>(mut values: impl Iterator<Item = &'a f64>, what: &str) -> Result<()> {
    if values.all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::non_finite(what))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_matrix(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
    }

    fn random_transitions(n: usize, d: usize, rng: &mut ChaCha8Rng) -> Transitions {
        Transitions {
            features: random_matrix(n, d, rng),
            next_features: random_matrix(n, d, rng),
            absorbing: (0..n).map(|i| i % 4 == 3).collect(),
            rewards: DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0)),
        }
    }

    /// `G, g, ρ` from the explicit N×N `P⁻¹ = Φ̃ᵀ (Φ̃Φ̃ᵀ)⁺ Φ̃`.
    fn explicit_lstd(t: &Transitions, gamma: f64) -> TaskStats {
        let mut psi = t.features.clone();
        for row in 0..psi.nrows() {
            if !t.absorbing[row] {
                let next = t.next_features.row(row) * gamma;
                let mut r = psi.row_mut(row);
                r -= next;
            }
        }
        let phi_t = t.features.transpose(); // d×N
        let p_inv = t.features.clone() * pseudo_inverse_sym(&(&phi_t * &t.features)) * &phi_t;
        TaskStats {
            gram: psi.transpose() * &p_inv * &psi,
            cross: psi.transpose() * &p_inv * &t.rewards,
            energy: t.rewards.dot(&(&p_inv * &t.rewards)),
            n: psi.nrows(),
        }
    }

    fn assert_stats_close(a: &TaskStats, b: &TaskStats, tol: f64) {
        assert!((&a.gram - &b.gram).norm() < tol, "G differs");
        assert!((&a.cross - &b.cross).norm() < tol, "g differs");
        assert!((a.energy - b.energy).abs() < tol, "ρ differs");
        assert_eq!(a.n, b.n);
    }

    #[test]
    fn lstd_equals_explicit_formula() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t = random_transitions(12, 4, &mut rng);
        let fast = TaskStats::from_transitions(&t, 0.9, NoiseModel::Lstd).unwrap();
        assert_stats_close(&fast, &explicit_lstd(&t, 0.9), 1e-9);
    }

    #[test]
    fn lstd_with_singular_features_stays_finite_and_exact() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        // N < d, and feature 5 never active (an action never sampled).
        let mut t = random_transitions(3, 6, &mut rng);
        t.features.column_mut(5).fill(0.0);
        let fast = TaskStats::from_transitions(&t, 0.9, NoiseModel::Lstd).unwrap();
        fast.validate("stats").unwrap();
        assert_stats_close(&fast, &explicit_lstd(&t, 0.9), 1e-9);
    }

    #[test]
    fn white_equals_explicit_and_merge_equals_batch() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let t = random_transitions(10, 3, &mut rng);
        let batch = TaskStats::from_transitions(&t, 0.5, NoiseModel::White).unwrap();
        let mut first = TaskStats::zeros(3);
        let mut second = TaskStats::zeros(3);
        for row in 0..10 {
            let mut psi = t.features.row(row).transpose();
            if !t.absorbing[row] {
                psi -= t.next_features.row(row).transpose() * 0.5;
            }
            let target = if row < 4 { &mut first } else { &mut second };
            target.push_white(&psi, t.rewards[row]);
        }
        assert_stats_close(&first.merge(&second), &batch, 1e-12);
    }

    #[test]
    fn merged_lstd_moments_equal_batch_moments() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let d = 3;
        let (mut all, mut left, mut right) = (
            LstdMoments::zeros(d),
            LstdMoments::zeros(d),
            LstdMoments::zeros(d),
        );
        for i in 0..9 {
            let phi = DVector::from_fn(d, |_, _| rng.random_range(-1.0..1.0));
            let psi = DVector::from_fn(d, |_, _| rng.random_range(-1.0..1.0));
            let r = rng.random_range(-1.0..1.0);
            all.push(&phi, &psi, r);
            if i % 2 == 0 {
                left.push(&phi, &psi, r)
            } else {
                right.push(&phi, &psi, r)
            }
        }
        let merged = left.merge(&right);
        assert!((merged.c - &all.c).norm() < 1e-12 && (merged.a - &all.a).norm() < 1e-12);
        assert!((merged.b - &all.b).norm() < 1e-12 && merged.n == all.n);
    }

    #[test]
    fn residual_matches_direct_norm() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x = random_matrix(8, 3, &mut rng);
        let y = DVector::from_fn(8, |_, _| rng.random_range(-2.0..2.0));
        let s = TaskStats::from_regression(&x, &y).unwrap();
        let w = DVector::from_vec(vec![0.3, -1.0, 2.0]);
        assert!((s.residual(&w) - (&y - &x * &w).norm_squared()).abs() < 1e-10);
    }

    #[test]
    fn bad_inputs_are_rejected() {
        let x = DMatrix::from_element(2, 2, 1.0);
        let y = DVector::from_vec(vec![1.0, f64::NAN]);
        assert!(TaskStats::from_regression(&x, &y).is_err());
        let y3 = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        let err = TaskStats::from_regression(&x, &y3).unwrap_err();
        assert!(err.to_string().starts_with("targets"));
    }
}
