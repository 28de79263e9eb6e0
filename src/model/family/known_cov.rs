//! The tied class model (docs/model.md §10.6): a Gaussian class mean under a covariance Σ
//! known to the sampler and shared by all classes (the tied EM's estimate), times the class
//! noise factor. Computed in whitened coordinates, so a predictive is O(d).

use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

use crate::error::{Error, Result};
use crate::math::{squared_distance, squared_distance_to};
use crate::model::Hyperprior;
use crate::model::family::{ComponentFamily, TaskObs, ln_noise_evidence};

/// The Gaussian family of a class mean under a known covariance Σ shared by all classes
/// (`tied`, docs/model.md §10.6): `ŵ_m ~ N(μ_c, Σ)`, `μ_c ~ N(μ0, Σ/k0)`, times the class
/// noise factor `IG(σ²; α0, β0)`. Computed in whitened coordinates `z = L⁻¹ŵ` (`Σ = LLᵀ`),
/// where Σ becomes the identity.
#[derive(Debug, Clone)]
pub struct KnownCovFamily {
    /// `LLᵀ`, the shared Σ as its factor gives it back (the weight predictive's scale).
    cov: DMatrix<f64>,
    factor: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    ln_det: f64,
    /// `sizes[K]`: the terms of a class of K tasks, for K below [`COUNTS_TABULATED`]; the
    /// values [`KnownCovFamily::size_terms`] evaluates.
    sizes: Vec<SizeTerms>,
    mean0: DVector<f64>,
    /// `k0 μ0` (whitened), the prior's share of every posterior mean.
    prior_sum: DVector<f64>,
    strength: f64,
    noise_shape: f64,
    noise_rate: f64,
}

/// Class sizes whose terms are tabulated at construction: the split–merge scans and Gibbs
/// steps of a settled chain then evaluate no logarithm but the data's.
const COUNTS_TABULATED: usize = 1024;

/// What the predictive of a class of K tasks needs of K alone: `ln K`, `k' = k0 + K`, the
/// spread `2(1 + 1/k')` of the distance term and the normaliser
/// `−(d/2) ln(2π(1 + 1/k')) − ½ ln|Σ|`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SizeTerms {
    ln_count: f64,
    strength: f64,
    spread: f64,
    ln_norm: f64,
}

/// A task's observations for a [`KnownCovFamily`]: `z = L⁻¹ŵ`, `‖z‖²`, n and q.
#[derive(Debug, Clone, PartialEq)]
pub struct WhitenedObs {
    z: DVector<f64>,
    z2: f64,
    n: f64,
    q: f64,
}

/// Running sums of one class of a [`KnownCovFamily`]: K, `Σz`, `Σ‖z‖²`, `Σn`, `Σq`, and
/// what its predictive needs of them, refreshed on every change: the whitened posterior
/// mean `μ'` and the terms of its size.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownCovSums {
    count: usize,
    sum_z: DVector<f64>,
    sum_z2: f64,
    sum_n: f64,
    sum_q: f64,
    mean: DVector<f64>,
    size: SizeTerms,
}

impl KnownCovFamily {
    /// The family of the shared covariance `cov` under ψ0's `μ0, k0, α0, β0`.
    pub fn new(prior: &Hyperprior, cov: &DMatrix<f64>) -> Result<Self> {
        let factor = nalgebra::Cholesky::new(cov.clone())
            .ok_or_else(|| Error::not_spd("shared class covariance Σ"))?;
        let ln_det = 2.0 * factor.l().diagonal().iter().map(|v| v.ln()).sum::<f64>();
        let mean0 = factor
            .l()
            .solve_lower_triangular(prior.mean())
            .ok_or_else(|| Error::non_finite("whitened μ0"))?;
        let strength = prior.strength();
        let l = factor.l();
        let mut family = KnownCovFamily {
            cov: &l * l.transpose(),
            factor,
            ln_det,
            sizes: Vec::new(),
            prior_sum: mean0.map(|v| v * strength),
            mean0,
            strength,
            noise_shape: prior.shape(),
            noise_rate: prior.rate(),
        };
        family.sizes = (0..COUNTS_TABULATED)
            .map(|count| family.size_terms(count))
            .collect();
        Ok(family)
    }

    /// The terms of a class of `count` tasks.
    fn size_terms(&self, count: usize) -> SizeTerms {
        if let Some(&terms) = self.sizes.get(count) {
            return terms;
        }
        let df = self.mean0.len() as f64;
        let strength = self.strength + count as f64;
        let inflate = 1.0 + 1.0 / strength;
        SizeTerms {
            ln_count: (count as f64).ln(),
            strength,
            spread: 2.0 * inflate,
            ln_norm: -0.5 * df * (2.0 * PI * inflate).ln() - 0.5 * self.ln_det,
        }
    }

    fn whiten(&self, w: &DVector<f64>) -> DVector<f64> {
        self.factor
            .l()
            .solve_lower_triangular(w)
            .unwrap_or_else(|| DVector::from_element(w.len(), f64::NAN))
    }

    /// Recomputes the class's posterior mean (whitened) and size terms from its sums.
    fn refresh(&self, class: &mut KnownCovSums) {
        class.size = self.size_terms(class.count);
        let k = class.size.strength;
        let (prior, sum) = (self.prior_sum.as_slice(), class.sum_z.as_slice());
        for ((mean, &prior), &sum) in class.mean.as_mut_slice().iter_mut().zip(prior).zip(sum) {
            *mean = (prior + sum) / k;
        }
    }
}

/// Adds a task to the class's sums (the derived quantities wait for a refresh).
fn accumulate(class: &mut KnownCovSums, obs: &WhitenedObs) {
    class.count += 1;
    class.sum_z2 += obs.z2;
    class.sum_z += &obs.z;
    class.sum_n += obs.n;
    class.sum_q += obs.q;
}

impl ComponentFamily for KnownCovFamily {
    type Component = KnownCovSums;
    type Obs = WhitenedObs;

    fn observe(&self, obs: &TaskObs) -> WhitenedObs {
        let z = self.whiten(&obs.w);
        WhitenedObs {
            z2: z.norm_squared(),
            z,
            n: obs.n,
            q: obs.q,
        }
    }

    fn empty(&self) -> KnownCovSums {
        let mut class = KnownCovSums {
            count: 0,
            sum_z: DVector::zeros(self.mean0.len()),
            sum_z2: 0.0,
            sum_n: 0.0,
            sum_q: 0.0,
            mean: DVector::zeros(self.mean0.len()),
            size: self.size_terms(0),
        };
        self.refresh(&mut class);
        class
    }

    fn add(&self, class: &mut KnownCovSums, obs: &WhitenedObs) -> Result<()> {
        accumulate(class, obs);
        self.refresh(class);
        Ok(())
    }

    /// The sums of every task, then one refresh: what refreshing after each add would leave,
    /// since the refresh reads the sums alone.
    fn extend(&self, class: &mut KnownCovSums, members: &[&WhitenedObs]) -> Result<()> {
        for obs in members {
            accumulate(class, obs);
        }
        self.refresh(class);
        Ok(())
    }

    fn remove(&self, class: &mut KnownCovSums, obs: &WhitenedObs) -> Result<()> {
        if class.count == 0 {
            return Err(Error::invalid(
                "class",
                "removing a task from an empty class",
            ));
        }
        class.count -= 1;
        if class.count == 0 {
            *class = self.empty();
            return Ok(());
        }
        class.sum_z2 -= obs.z2;
        class.sum_z -= &obs.z;
        class.sum_n -= obs.n;
        class.sum_q -= obs.q;
        self.refresh(class);
        Ok(())
    }

    fn count(&self, class: &KnownCovSums) -> usize {
        class.count
    }

    /// # Formula
    ///
    /// `N(ŵ; μ'_c, Σ(1 + 1/k'))` with `μ'_c = (k0 μ0 + Σŵ)/k'`, `k' = k0 + K`, plus the noise
    /// part `ln Γ(α' + n/2) − ln Γ(α') + α' ln β' − (α' + n/2) ln(β' + q/2)`.
    fn ln_predictive(&self, class: &KnownCovSums, obs: &WhitenedObs) -> f64 {
        let dist = squared_distance(obs.z.as_slice(), class.mean.as_slice());
        let alpha = self.noise_shape + class.sum_n / 2.0;
        let beta = self.noise_rate + class.sum_q / 2.0;
        class.size.ln_norm - dist / class.size.spread + ln_noise_evidence(alpha, beta, obs.n, obs.q)
    }

    /// # Formula
    ///
    /// `N(L μ'_c, Σ(1 + 1/k'))`, `Σ = LLᵀ`: [`ComponentFamily::ln_predictive`]'s weight part
    /// in the original coordinates.
    fn gaussian_predictive(&self, class: &KnownCovSums) -> Option<(DVector<f64>, DMatrix<f64>)> {
        let mean = self.factor.l() * &class.mean;
        Some((mean, &self.cov * (1.0 + 1.0 / class.size.strength)))
    }

    fn ln_weight_join(&self, class: &KnownCovSums, obs: &WhitenedObs, _: &mut Vec<f64>) -> f64 {
        class.size.ln_count + self.ln_predictive(class, obs)
    }

    /// The class's sums less the task's, its mean recomputed element by element inside the
    /// distance: the arithmetic of [`ComponentFamily::remove`] then
    /// [`ComponentFamily::ln_weight_join`], so the same bits, without copying the class.
    fn ln_weight_own(
        &self,
        class: &KnownCovSums,
        obs: &WhitenedObs,
        _: &mut Vec<f64>,
    ) -> Option<f64> {
        let count = class.count.checked_sub(1).filter(|&c| c > 0)?;
        let size = self.size_terms(count);
        let (prior, sum_z, z) = (
            self.prior_sum.as_slice(),
            class.sum_z.as_slice(),
            obs.z.as_slice(),
        );
        // The class mean without the task, μ'_j = (k0 z0_j + Σz_j − z_j) / k', on the fly.
        let dist = squared_distance_to(z, |j| (prior[j] + (sum_z[j] - z[j])) / size.strength);
        let alpha = self.noise_shape + (class.sum_n - obs.n) / 2.0;
        let beta = self.noise_rate + (class.sum_q - obs.q) / 2.0;
        let ln_predictive =
            size.ln_norm - dist / size.spread + ln_noise_evidence(alpha, beta, obs.n, obs.q);
        Some(size.ln_count + ln_predictive)
    }

    /// # Formula
    ///
    /// `−(Kd/2) ln 2π − (K/2) ln|Σ| + (d/2) ln(k0/k') − ½ (Σ‖z‖² + k0‖z0‖² − k'‖μ'‖²)` in
    /// whitened coordinates (`z0 = L⁻¹μ0`), plus the noise part
    /// `ln Γ(α0 + ½Σn) − ln Γ(α0) + α0 ln β0 − α' ln β'`.
    fn ln_evidence(&self, class: &KnownCovSums) -> f64 {
        if class.count == 0 {
            return 0.0;
        }
        let df = self.mean0.len() as f64;
        let count = class.count as f64;
        let (mu, k) = (&class.mean, class.size.strength);
        let scatter =
            class.sum_z2 + self.strength * self.mean0.norm_squared() - k * mu.norm_squared();
        -count * df / 2.0 * (2.0 * PI).ln() - count / 2.0 * self.ln_det
            + df / 2.0 * (self.strength / k).ln()
            - 0.5 * scatter
            + ln_noise_evidence(self.noise_shape, self.noise_rate, class.sum_n, class.sum_q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::family::{
        set_evidence,
        testing::{check_predictive_is_ratio, prior},
    };

    #[test]
    fn predictive_is_ratio_of_set_evidences() {
        let d = 3;
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 + i as f64 } else { 0.3 });
        check_predictive_is_ratio(&KnownCovFamily::new(&prior(d), &cov).unwrap(), d, 3);
    }

    #[test]
    fn extend_equals_adding_one_task_at_a_time_to_the_bit() {
        use rand::SeedableRng;
        let d = 5;
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 1.5 + i as f64 } else { 0.1 });
        let family = KnownCovFamily::new(&prior(d), &cov).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(6);
        let obs: Vec<WhitenedObs> = (0..7)
            .map(|_| family.observe(&crate::model::family::testing::random_obs(d, &mut rng)))
            .collect();
        let mut one_by_one = family.empty();
        family.add(&mut one_by_one, &obs[0]).unwrap();
        let mut batch = one_by_one.clone();
        for o in &obs[1..] {
            family.add(&mut one_by_one, o).unwrap();
        }
        let rest: Vec<&WhitenedObs> = obs[1..].iter().collect();
        family.extend(&mut batch, &rest).unwrap();
        assert_eq!(format!("{batch:?}"), format!("{one_by_one:?}"));
        let all: Vec<&WhitenedObs> = obs.iter().collect();
        let collected = family.collect(&all).unwrap();
        assert_eq!(format!("{collected:?}"), format!("{one_by_one:?}"));
    }

    #[test]
    fn own_weight_is_the_weight_after_removal_to_the_bit() {
        // Independent of the in-place arithmetic: remove from a copy, then weigh.
        use rand::SeedableRng;
        let d = 3;
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 2.0 + i as f64 } else { 0.2 });
        let family = KnownCovFamily::new(&prior(d), &cov).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let obs: Vec<WhitenedObs> = (0..4)
            .map(|_| family.observe(&crate::model::family::testing::random_obs(d, &mut rng)))
            .collect();
        let mut class = family.empty();
        for o in &obs {
            family.add(&mut class, o).unwrap();
        }
        let mut scratch = Vec::new();
        for o in &obs {
            let mut without = class.clone();
            family.remove(&mut without, o).unwrap();
            let removed = family.ln_weight_join(&without, o, &mut scratch);
            let own = family.ln_weight_own(&class, o, &mut scratch).unwrap();
            assert_eq!(own.to_bits(), removed.to_bits(), "{own} vs {removed}");
        }
    }

    #[test]
    fn gaussian_predictive_is_the_predictive_of_the_weights() {
        // Its density by explicit inverse against ln_predictive at n = q = 0 (no noise
        // part), for an empty class and one of three tasks.
        use rand::SeedableRng;
        let d = 3;
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 + i as f64 } else { 0.3 });
        let family = KnownCovFamily::new(&prior(d), &cov).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut class = family.empty();
        for added in 0..4 {
            let w = crate::model::family::testing::random_obs(d, &mut rng).w;
            let (mean, var) = family.gaussian_predictive(&class).unwrap();
            let x = &w - &mean;
            let dense = -0.5 * d as f64 * (2.0 * PI).ln()
                - 0.5 * var.determinant().ln()
                - 0.5 * x.dot(&(var.clone().try_inverse().unwrap() * &x));
            let obs = family.observe(&TaskObs { w, n: 0.0, q: 0.0 });
            let closed = family.ln_predictive(&class, &obs);
            assert!(
                (dense - closed).abs() < 1e-10,
                "K = {added}: {dense} {closed}"
            );
            family.add(&mut class, &obs).unwrap();
        }
    }

    #[test]
    fn known_cov_evidence_is_the_joint_gaussian_of_the_tasks() {
        // Independent dense check: with μ_c ~ N(μ0, Σ/k0) integrated out, (ŵ_1, …, ŵ_K) is
        // jointly Gaussian with mean 1⊗μ0 and covariance (I + 11ᵀ/k0) ⊗ Σ; noise factor
        // excluded by n = q = 0.
        let (d, k) = (2, 3);
        let p = prior(d);
        let cov = DMatrix::from_row_slice(2, 2, &[1.5, 0.4, 0.4, 0.8]);
        let family = KnownCovFamily::new(&p, &cov).unwrap();
        let ws = [[0.3, -0.2], [1.1, 0.7], [-0.5, 0.9]];
        let obs: Vec<TaskObs> = ws
            .iter()
            .map(|w| TaskObs {
                w: DVector::from_row_slice(w),
                n: 0.0,
                q: 0.0,
            })
            .collect();
        let k0 = p.strength();
        let big = DMatrix::from_fn(k * d, k * d, |r, c| {
            let between = if r / d == c / d { 1.0 } else { 0.0 } + 1.0 / k0;
            between * cov[(r % d, c % d)]
        });
        let x = DVector::from_fn(k * d, |r, _| ws[r / d][r % d] - p.mean()[r % d]);
        let inv = big.clone().try_inverse().unwrap();
        let dense = -0.5 * (k * d) as f64 * (2.0 * PI).ln()
            - 0.5 * big.determinant().ln()
            - 0.5 * x.dot(&(&inv * &x));
        let evidence = set_evidence(&family, &obs).unwrap();
        assert!((evidence - dense).abs() < 1e-10, "{evidence} vs {dense}");
    }
}
