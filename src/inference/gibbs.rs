//! Collapsed Gibbs sampling over task→class assignments under a Dirichlet process
//! (Neal 2000, Algorithm 3; docs/model.md §5).
//!
//! Each class keeps running sums and its conjugate posterior ψ_c with a Cholesky factor of
//! Σ', so removing or inserting a task is a rank-one update, O(d²), and one predictive is a
//! triangular solve, O(d²): a sweep costs O(M·K·d²).
//!
//! A task is not taken out of its class to weigh its options: the predictive under its own
//! class without it follows from the class's current factor by the matrix-determinant lemma,
//! so a step that keeps the class (the common case once classes settle) changes nothing.
//!
//! Every class state carries a stamp, renewed whenever it changes, and every task caches its
//! weights per class stamp and the distribution drawn from: once the classes settle, a step
//! recomputes nothing and costs one uniform draw. The cache only skips recomputing values
//! that would come out bit-identical, so results do not depend on it. It holds K + 1 entries
//! per task only while K ≤ [`CACHED_CLASSES_MAX`]; above that (the singleton start of a large
//! M) each step computes its weights into one shared buffer, so memory stays O(M + K·d²)
//! there and O(M · min(K, [`CACHED_CLASSES_MAX`])) overall, never O(M²).

use nalgebra::DVector;
use rand::Rng;

use crate::error::{Error, Result};
use crate::math::{Categorical, ln_gamma};
use crate::model::{ClassSums, Hyperprior, PredictiveTerms};

/// Rank-one up/downdates of a class posterior between rebuilds from its sums: bounds the
/// round-off drift of repeated updates at an amortised O(d³/32) per move.
const REFRESH_AFTER_UPDATES: usize = 32;

/// The most classes for which every task keeps its weights cached; with more, a step
/// recomputes them (as it must anyway while the classes still move). 64 entries per task keep
/// the caches of M = 20 000 tasks near 30 MB.
const CACHED_CLASSES_MAX: usize = 64;

/// A stamp no class state carries: marks a cache entry as never computed.
const NO_STAMP: u64 = u64::MAX;

/// One class in the sampler: its tasks' running sums, its conjugate posterior ψ_c, and the
/// cached task-independent parts of the two predictives a step needs (see
/// [`GibbsState::ln_weights`]), with one-entry caches keyed by the task's n.
#[derive(Debug, Clone)]
struct ClassState {
    sums: ClassSums,
    posterior: Hyperprior,
    /// For a task outside the class: ψ_c's predictive terms and `ln M_c`.
    terms: PredictiveTerms,
    ln_count: f64,
    /// `ln Γ(α + n/2)` for the last n seen.
    memo_join: (f64, f64),
    /// For a task inside the class: `ln(M_c − 1)` plus the ψ_c-only terms of
    /// `ln p(ŵ, R | ψ_{c,−m})` (see [`GibbsState::ln_weights`]).
    own_base: f64,
    /// `ln Γ(α' − n/2)` for the last n seen.
    memo_own: (f64, f64),
    /// Unique per state of the class: renewed on every change.
    stamp: u64,
    /// Up/downdates since the posterior was last rebuilt from the sums.
    updates: usize,
    /// The class's terms of the log joint: `ln Γ(M_c)` and `ln p(data_c | ψ0)`.
    ln_gamma_count: f64,
    ln_evidence: f64,
}

impl ClassState {
    fn new(sums: ClassSums, posterior: Hyperprior, stamp: u64, prior: &Hyperprior) -> Self {
        let mut state = ClassState {
            terms: PredictiveTerms::new(&posterior),
            sums,
            posterior,
            ln_count: f64::NAN,
            memo_join: (f64::NAN, f64::NAN),
            own_base: f64::NAN,
            memo_own: (f64::NAN, f64::NAN),
            stamp,
            updates: 0,
            ln_gamma_count: f64::NAN,
            ln_evidence: f64::NAN,
        };
        state.recache(stamp, prior);
        state
    }

    /// Recomputes the cached terms after `posterior` changed, under a new stamp.
    fn recache(&mut self, stamp: u64, prior: &Hyperprior) {
        self.stamp = stamp;
        self.ln_gamma_count = ln_gamma(self.sums.count as f64);
        self.ln_evidence = prior.ln_evidence(
            self.sums.count,
            self.posterior.scale_factor().ln_det(),
            self.posterior.shape(),
            self.posterior.rate(),
        );
        let post = &self.posterior;
        self.terms = PredictiveTerms::new(post);
        let count = self.sums.count as f64;
        self.ln_count = count.ln();
        let d = post.dim() as f64;
        let (k, nu, ln_det) = (post.strength(), post.dof(), self.terms.ln_det);
        self.own_base = (count - 1.0).ln() - d / 2.0 * std::f64::consts::PI.ln()
            + d / 2.0 * ((k - 1.0) / k).ln()
            - 0.5 * ln_det
            + ln_gamma(nu / 2.0)
            - ln_gamma((nu - d) / 2.0)
            + ln_gamma(post.shape())
            - post.shape() * post.rate().ln();
        self.memo_join = (f64::NAN, f64::NAN);
        self.memo_own = (f64::NAN, f64::NAN);
    }

    fn ln_gamma_join(&mut self, n: f64) -> f64 {
        if self.memo_join.0 != n {
            self.memo_join = (n, self.terms.ln_gamma_shape_plus(n));
        }
        self.memo_join.1
    }

    /// The weight `ln M_{−m,c} + ln p(ŵ_m, R_m | ψ_{c,−m})` of a task with observations
    /// `(w, n, q)`, inside the class if `own` (see [`GibbsState::ln_weights`]); `None` if the
    /// in-place downdate is non-positive through round-off.
    fn weight(&mut self, own: bool, w: &[f64], n: f64, q: f64, scratch: &mut [f64]) -> Option<f64> {
        let post = &self.posterior;
        let s = post
            .scale_factor()
            .mahalanobis_sq(w, post.mean().as_slice(), scratch);
        if !own {
            let lg = self.ln_gamma_join(n);
            return Some(self.ln_count + self.terms.ln_predictive(s, n, q, lg));
        }
        if self.sums.count == 1 {
            return Some(f64::NEG_INFINITY);
        }
        let k_full = post.strength();
        let ratio = 1.0 - k_full / (k_full - 1.0) * s;
        if ratio.is_nan() || ratio <= 0.0 {
            return None;
        }
        let shape = post.shape() - n / 2.0;
        let rate = post.rate() - q / 2.0;
        let dof = post.dof() - 1.0;
        Some(self.own_base + dof / 2.0 * ratio.ln() - self.ln_gamma_own(n) + shape * rate.ln())
    }

    fn ln_gamma_own(&mut self, n: f64) -> f64 {
        if self.memo_own.0 != n {
            self.memo_own = (n, ln_gamma(self.posterior.shape() - n / 2.0));
        }
        self.memo_own.1
    }
}

/// The sampler's state: the fixed observations `(ŵ_m, n_m, q_m)` of every task, the
/// current assignment and the per-class states.
#[derive(Debug, Clone)]
pub struct GibbsState<'a> {
    prior: &'a Hyperprior,
    weights: Vec<DVector<f64>>,
    samples: Vec<f64>,
    residuals: Vec<f64>,
    /// `ln p(ŵ_m, R_m | ψ0)`, fixed while the observations are: cached per task.
    ln_new: Vec<f64>,
    assignment: Vec<Option<usize>>,
    classes: Vec<ClassState>,
    scratch: Vec<f64>,
    caches: Vec<TaskCache>,
    /// The weights of the task being stepped while K > [`CACHED_CLASSES_MAX`].
    uncached: TaskCache,
    next_stamp: u64,
}

/// One task's cached weights: `weights[c]` is valid while class c carries `stamps[c]`;
/// the last entry is the new-class weight under `tau`; `dist` is drawn from when valid.
#[derive(Debug, Clone, Default)]
struct TaskCache {
    stamps: Vec<u64>,
    weights: Vec<f64>,
    tau: f64,
    dist: Categorical,
    dist_valid: bool,
}

impl<'a> GibbsState<'a> {
    /// Builds the state from observations and an initial assignment (any labels; they are
    /// compacted). `weights[m]` is ŵ_m, `samples[m]` is n_m, `residuals[m]` is q_m(ŵ_m).
    pub fn new(
        prior: &'a Hyperprior,
        weights: Vec<DVector<f64>>,
        samples: Vec<f64>,
        residuals: Vec<f64>,
        assignment: &[usize],
    ) -> Result<Self> {
        let m = weights.len();
        if samples.len() != m || residuals.len() != m || assignment.len() != m {
            return Err(Error::invalid(
                "assignment",
                format!("{} labels for {m} tasks", assignment.len()),
            ));
        }
        let d = prior.dim();
        let mut scratch = vec![0.0; d];
        let ln_new = (0..m)
            .map(|t| {
                prior.ln_predictive_with(
                    weights[t].as_slice(),
                    samples[t],
                    residuals[t],
                    &mut scratch,
                )
            })
            .collect();
        let mut state = GibbsState {
            prior,
            weights,
            samples,
            residuals,
            ln_new,
            assignment: vec![None; m],
            classes: Vec::new(),
            scratch,
            caches: vec![TaskCache::default(); m],
            uncached: TaskCache::default(),
            next_stamp: 0,
        };
        let labels = canonical_labels(assignment);
        let k = labels.iter().copied().max().map_or(0, |v| v + 1);
        let mut sums = vec![ClassSums::empty(d); k];
        for (t, &c) in labels.iter().enumerate() {
            sums[c].add(&state.weights[t], state.samples[t], state.residuals[t]);
            state.assignment[t] = Some(c);
        }
        for s in sums {
            let posterior = prior.posterior(&s)?;
            let stamp = state.stamp();
            state
                .classes
                .push(ClassState::new(s, posterior, stamp, prior));
        }
        Ok(state)
    }

    /// A fresh stamp.
    fn stamp(&mut self) -> u64 {
        self.next_stamp += 1;
        self.next_stamp
    }

    /// After an up/downdate of class `c`: rebuild from the sums if the update failed or
    /// enough updates accumulated, then renew the cached terms and the stamp.
    fn after_update(&mut self, c: usize, updated: bool) -> Result<()> {
        let stamp = self.stamp();
        let class = &mut self.classes[c];
        class.updates += 1;
        if !updated || class.updates >= REFRESH_AFTER_UPDATES {
            class.posterior = self.prior.posterior(&class.sums)?;
            class.updates = 0;
        }
        class.recache(stamp, self.prior);
        Ok(())
    }

    /// K, the number of non-empty classes.
    pub fn num_classes(&self) -> usize {
        self.classes.len()
    }

    /// The current assignment, labelled by first appearance (task 0 is in class 0).
    pub fn assignment(&self) -> Vec<usize> {
        let raw: Vec<usize> = self
            .assignment
            .iter()
            .map(|c| c.unwrap_or(usize::MAX))
            .collect();
        canonical_labels(&raw)
    }

    /// The running sums of class `c` (internal label).
    pub fn class_sums(&self, c: usize) -> &ClassSums {
        &self.classes[c].sums
    }

    /// The cached posterior ψ_c of class `c` (internal label).
    pub fn class_posterior(&self, c: usize) -> &Hyperprior {
        &self.classes[c].posterior
    }

    /// The internal class label of task `m`, `None` while it is removed.
    pub fn class_of(&self, m: usize) -> Option<usize> {
        self.assignment[m]
    }

    /// Takes task `m` out of its class (O(d²)); an emptied class is dropped.
    pub fn remove(&mut self, m: usize) -> Result<()> {
        let Some(c) = self.assignment[m].take() else {
            return Ok(());
        };
        if self.classes[c].sums.count == 1 {
            self.classes.swap_remove(c);
            let moved = self.classes.len();
            for label in self.assignment.iter_mut().flatten() {
                if *label == moved {
                    *label = c;
                }
            }
            return Ok(());
        }
        let (w, n, q) = (&self.weights[m], self.samples[m], self.residuals[m]);
        let class = &mut self.classes[c];
        class.sums.remove(w, n, q);
        let updated = class.posterior.remove_task(w, n, q).is_ok();
        self.after_update(c, updated)
    }

    /// Puts the removed task `m` into class `c`, or into a new class for `None` (O(d²)).
    pub fn insert(&mut self, m: usize, class: Option<usize>) -> Result<()> {
        let c = match class {
            Some(c) => c,
            None => {
                let empty = ClassSums::empty(self.prior.dim());
                let stamp = self.stamp();
                self.classes.push(ClassState::new(
                    empty,
                    self.prior.clone(),
                    stamp,
                    self.prior,
                ));
                self.classes.len() - 1
            }
        };
        let (w, n, q) = (&self.weights[m], self.samples[m], self.residuals[m]);
        let state = &mut self.classes[c];
        state.sums.add(w, n, q);
        let updated = state.posterior.add_task(w, n, q).is_ok();
        self.assignment[m] = Some(c);
        self.after_update(c, updated)
    }

    /// The unnormalised log-probabilities of task `m` joining each class (current labels),
    /// then a new one (length K + 1), all with task `m` itself left out.
    ///
    /// # Formula
    ///
    /// `ln P(c_m = c) = ln M_{−m,c} + ln p(ŵ_m, R_m | ψ_{c,−m})`, `ln P(new) = ln τ + ln p(ŵ_m, R_m | ψ0)`.
    ///
    /// If `m` is in class c (current ψ' = (μ', k', ν', Σ', α', β')), ψ_{c,−m} has
    /// `k = k'−1, ν = ν'−1, α = α' − n/2, β = β' − q/2`, its `Σ⁺` is `Σ'`, and
    /// `ln|Σ| = ln|Σ'| + ln r`, `r = 1 − (k'/k) s'`, `s' = (ŵ−μ')ᵀΣ'⁻¹(ŵ−μ')` (downdate by
    /// the determinant lemma, since `ŵ − μ = (k'/k)(ŵ − μ')`). The predictive of docs/model.md §5 is then
    /// `[−(d/2) ln π + (d/2) ln(k/k') − ½ ln|Σ'| + ln Γ(ν'/2) − ln Γ((ν'−d)/2) + ln Γ(α') − α' ln β']`
    /// `+ (ν/2) ln r − ln Γ(α) + α ln β`, the bracket cached per class.
    /// A class holding only `m` gets `−∞`: leaving it empty is the "new" option. Returns
    /// `None` if round-off makes `r` non-positive (the caller then removes `m` explicitly).
    pub fn ln_weights(&mut self, m: usize, tau: f64) -> Option<&[f64]> {
        self.update_weights(m, tau)?;
        Some(&self.cache(m).weights)
    }

    /// Task `m`'s weights: its own cache while K ≤ [`CACHED_CLASSES_MAX`], else the shared
    /// buffer.
    fn cache(&mut self, m: usize) -> &mut TaskCache {
        if self.classes.len() <= CACHED_CLASSES_MAX {
            &mut self.caches[m]
        } else {
            &mut self.uncached
        }
    }

    /// Brings task `m`'s cached weights up to date; `Some(true)` if any entry changed.
    fn update_weights(&mut self, m: usize, tau: f64) -> Option<bool> {
        let k = self.classes.len();
        let own = self.assignment[m];
        let (w, n, q) = (
            self.weights[m].as_slice(),
            self.samples[m],
            self.residuals[m],
        );
        let cache = if k <= CACHED_CLASSES_MAX {
            &mut self.caches[m]
        } else {
            // Free a cache kept from when K was small, and forget the last task's weights.
            self.caches[m] = TaskCache::default();
            self.uncached.stamps.clear();
            &mut self.uncached
        };
        let mut changed = cache.stamps.len() != k || cache.tau != tau;
        cache.stamps.resize(k, NO_STAMP);
        cache.weights.resize(k + 1, f64::NAN);
        for (c, class) in self.classes.iter_mut().enumerate() {
            if cache.stamps[c] != class.stamp {
                cache.stamps[c] = NO_STAMP;
                cache.weights[c] = class.weight(own == Some(c), w, n, q, &mut self.scratch)?;
                cache.stamps[c] = class.stamp;
                changed = true;
            }
        }
        cache.weights[k] = tau.ln() + self.ln_new[m];
        cache.tau = tau;
        if changed {
            cache.dist_valid = false;
        }
        Some(changed)
    }

    /// One Gibbs update of `c_m`.
    pub fn step(&mut self, m: usize, tau: f64, rng: &mut impl Rng) -> Result<()> {
        if self.update_weights(m, tau).is_none() {
            self.remove(m)?;
            if self.update_weights(m, tau).is_none() {
                return Err(Error::non_finite(format!("Gibbs weights of task {m}")));
            }
        }
        let own = self.assignment[m];
        let cache = self.cache(m);
        if !cache.dist_valid {
            if cache.weights.iter().any(|v| v.is_nan()) {
                return Err(Error::non_finite(format!("Gibbs weights of task {m}")));
            }
            cache.dist.fill(&cache.weights);
            cache.dist_valid = true;
        }
        let k = cache.weights.len() - 1;
        let choice = cache.dist.sample(rng);
        let singleton = own.is_some_and(|c| self.classes[c].sums.count == 1);
        let stays = own == Some(choice) || (choice == k && singleton);
        if stays {
            return Ok(());
        }
        let mut target = (choice < k).then_some(choice);
        if let Some(c) = own {
            // Dropping a singleton moves the last class into its slot.
            if singleton && target == Some(self.classes.len() - 1) {
                target = Some(c);
            }
            self.remove(m)?;
        }
        self.insert(m, target)
    }

    /// One sweep: every `c_m` updated once, in task order.
    pub fn sweep(&mut self, tau: f64, rng: &mut impl Rng) -> Result<()> {
        for m in 0..self.weights.len() {
            self.step(m, tau, rng)?;
        }
        Ok(())
    }

    /// The log joint `ln p({c}) + Σ_c ln p(data_c | ψ0)` of the current assignment (docs/model.md §5,
    /// Gibbs trace), with the CRP prior `K ln τ + ln Γ(τ) − ln Γ(τ+M) + Σ_c ln Γ(M_c)`.
    pub fn log_joint(&self, tau: f64) -> f64 {
        let m = self.weights.len() as f64;
        let k = self.classes.len() as f64;
        let crp = k * tau.ln() + ln_gamma(tau) - ln_gamma(tau + m)
            + self.classes.iter().map(|c| c.ln_gamma_count).sum::<f64>();
        crp + self.classes.iter().map(|c| c.ln_evidence).sum::<f64>()
    }
}

/// Relabels an assignment by order of first appearance: `[5, 2, 5, 7] → [0, 1, 0, 2]`.
pub fn canonical_labels(assignment: &[usize]) -> Vec<usize> {
    // A map, not a scan of the labels seen: O(M), not O(M·K) (K ~ M from singletons).
    let mut seen: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
    assignment
        .iter()
        .map(|&c| {
            let next = seen.len();
            *seen.entry(c).or_insert(next)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::all_partitions;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    fn prior(d: usize) -> Hyperprior {
        Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 1.0, 2.0, 1.0).unwrap()
    }

    fn observations(
        m: usize,
        d: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<DVector<f64>>, Vec<f64>, Vec<f64>) {
        let w = (0..m)
            .map(|t| {
                DVector::from_fn(d, |i, _| {
                    (t % 3) as f64 * 1.5 + 0.2 * rng.random::<f64>() + i as f64 * 0.1
                })
            })
            .collect();
        let n = (0..m).map(|_| rng.random_range(5..15) as f64).collect();
        let q = (0..m).map(|_| rng.random_range(1.0..8.0)).collect();
        (w, n, q)
    }

    #[test]
    fn running_sums_equal_batch_sums_after_random_moves() {
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        let (d, m) = (4, 12);
        let p = prior(d);
        let (w, n, q) = observations(m, d, &mut rng);
        let mut g = GibbsState::new(&p, w.clone(), n.clone(), q.clone(), &vec![0; m]).unwrap();
        for _ in 0..300 {
            let t = rng.random_range(0..m);
            g.remove(t).unwrap();
            let k = g.num_classes();
            let target = rng.random_range(0..=k);
            g.insert(t, (target < k).then_some(target)).unwrap();
        }
        for c in 0..g.num_classes() {
            let mut batch = ClassSums::empty(d);
            for t in (0..m).filter(|&t| g.class_of(t) == Some(c)) {
                batch.add(&w[t], n[t], q[t]);
            }
            let run = g.class_sums(c);
            assert_eq!(run.count, batch.count);
            assert!((&run.sum_w - &batch.sum_w).norm() < 1e-10);
            assert!((&run.sum_wwt - &batch.sum_wwt).norm() < 1e-9);
            assert!(
                (run.sum_n - batch.sum_n).abs() < 1e-9 && (run.sum_q - batch.sum_q).abs() < 1e-9
            );
            let exact = p.posterior(&batch).unwrap();
            let cached = g.class_posterior(c);
            assert!((cached.scale_factor().matrix() - exact.scale()).norm() < 1e-8);
            assert!((cached.mean() - exact.mean()).norm() < 1e-10);
        }
    }

    #[test]
    fn gibbs_matches_exact_posterior_by_enumeration() {
        // M = 4 tasks, d = 2: two pairs of nearby weights, so several partitions carry mass.
        let p = Hyperprior::isotropic(2, 1.0, 3.0, 1.0, 2.0, 1.0).unwrap();
        let w = vec![
            DVector::from_vec(vec![0.0, 0.2]),
            DVector::from_vec(vec![0.4, 0.0]),
            DVector::from_vec(vec![1.6, 1.2]),
            DVector::from_vec(vec![1.9, 1.7]),
        ];
        let n = vec![6.0, 8.0, 6.0, 10.0];
        let q = vec![5.0, 9.0, 4.0, 12.0];
        let tau = 1.3;
        let partitions = all_partitions(4);
        assert_eq!(partitions.len(), 15);
        let ln_joint: Vec<f64> = partitions
            .iter()
            .map(|a| {
                GibbsState::new(&p, w.clone(), n.clone(), q.clone(), a)
                    .unwrap()
                    .log_joint(tau)
            })
            .collect();
        let z = crate::math::ln_sum_exp(&ln_joint);
        let exact: Vec<f64> = ln_joint.iter().map(|l| (l - z).exp()).collect();
        assert!(
            exact.iter().cloned().fold(0.0, f64::max) < 0.6,
            "posterior too peaked to test: {exact:?}"
        );

        let mut rng = ChaCha8Rng::seed_from_u64(62);
        let mut g = GibbsState::new(&p, w, n, q, &[0, 1, 2, 3]).unwrap();
        let (burn_in, draws) = (500, 60_000);
        let mut counts: HashMap<Vec<usize>, usize> = HashMap::new();
        for s in 0..burn_in + draws {
            g.sweep(tau, &mut rng).unwrap();
            if s >= burn_in {
                *counts.entry(g.assignment()).or_default() += 1;
            }
        }
        let tv: f64 = partitions
            .iter()
            .zip(&exact)
            .map(|(a, pr)| (counts.get(a).copied().unwrap_or(0) as f64 / draws as f64 - pr).abs())
            .sum::<f64>()
            / 2.0;
        assert!(tv < 0.03, "total variation {tv}");
    }

    #[test]
    fn in_place_weights_equal_weights_after_explicit_removal() {
        let mut rng = ChaCha8Rng::seed_from_u64(64);
        let (d, m) = (3, 7);
        let p = prior(d);
        let (w, n, q) = observations(m, d, &mut rng);
        let a = [0, 1, 0, 2, 1, 0, 1];
        let tau = 1.7;
        let mut g = GibbsState::new(&p, w.clone(), n.clone(), q.clone(), &a).unwrap();
        for t in [0, 3, 4] {
            let in_place = g.ln_weights(t, tau).unwrap().to_vec();
            let mut removed = g.clone();
            removed.remove(t).unwrap();
            let mut expected: Vec<f64> = (0..g.num_classes())
                .map(|c| {
                    let members = (0..m)
                        .filter(|&u| u != t && g.class_of(u) == Some(c))
                        .count();
                    if members == 0 {
                        return f64::NEG_INFINITY;
                    }
                    let mut sums = ClassSums::empty(d);
                    (0..m)
                        .filter(|&u| u != t && g.class_of(u) == Some(c))
                        .for_each(|u| sums.add(&w[u], n[u], q[u]));
                    (members as f64).ln()
                        + p.posterior(&sums).unwrap().ln_predictive(&w[t], n[t], q[t])
                })
                .collect();
            expected.push(tau.ln() + p.ln_predictive(&w[t], n[t], q[t]));
            for (a, b) in in_place.iter().zip(&expected) {
                assert!(
                    (a - b).abs() < 1e-9 || (a.is_infinite() && b.is_infinite()),
                    "{in_place:?} vs {expected:?}"
                );
            }
            assert_eq!(in_place.len(), expected.len());
        }
    }

    #[test]
    fn log_joint_matches_chain_of_predictives() {
        let mut rng = ChaCha8Rng::seed_from_u64(63);
        let (d, m) = (3, 5);
        let p = prior(d);
        let (w, n, q) = observations(m, d, &mut rng);
        let a = [0, 1, 0, 1, 1];
        let g = GibbsState::new(&p, w.clone(), n.clone(), q.clone(), &a).unwrap();
        // Sequential CRP × predictive chain, task by task.
        let tau: f64 = 0.8;
        let mut chain = 0.0;
        let mut posts: Vec<Hyperprior> = Vec::new();
        let mut counts: Vec<usize> = Vec::new();
        for t in 0..m {
            let c = a[t];
            if c == posts.len() {
                chain += tau.ln() - (t as f64 + tau).ln() + p.ln_predictive(&w[t], n[t], q[t]);
                let mut post = p.clone();
                post.add_task(&w[t], n[t], q[t]).unwrap();
                posts.push(post);
                counts.push(1);
            } else {
                chain += (counts[c] as f64).ln() - (t as f64 + tau).ln()
                    + posts[c].ln_predictive(&w[t], n[t], q[t]);
                posts[c].add_task(&w[t], n[t], q[t]).unwrap();
                counts[c] += 1;
            }
        }
        assert!(
            (g.log_joint(tau) - chain).abs() < 1e-9,
            "{} vs {chain}",
            g.log_joint(tau)
        );
    }

    #[test]
    fn caches_stay_bounded_under_a_large_singleton_start() {
        // M = 300 singletons: every task caching K + 1 weights would hold ≈ 300² entries.
        let mut rng = ChaCha8Rng::seed_from_u64(65);
        let (d, m) = (2, 300);
        let p = prior(d);
        let (w, n, q) = observations(m, d, &mut rng);
        let start: Vec<usize> = (0..m).collect();
        let mut g = GibbsState::new(&p, w, n, q, &start).unwrap();
        let entries = |g: &GibbsState| -> usize {
            g.caches
                .iter()
                .map(|c| c.stamps.capacity() + c.weights.capacity())
                .sum()
        };
        let mut largest = 0;
        for _ in 0..20 {
            for t in 0..m {
                g.step(t, 1.0, &mut rng).unwrap();
                largest = largest.max(entries(&g));
            }
        }
        assert!(
            g.num_classes() < CACHED_CLASSES_MAX,
            "K {}",
            g.num_classes()
        );
        let bound = m * 2 * 2 * (CACHED_CLASSES_MAX + 1);
        assert!(largest <= bound, "{largest} cache entries > {bound}");
    }

    #[test]
    fn uncached_weights_equal_cached_weights() {
        // Above the cache's class limit the weights are recomputed: they must be the same
        // numbers the cache would hold, so results do not depend on K.
        let mut rng = ChaCha8Rng::seed_from_u64(66);
        let (d, m) = (2, CACHED_CLASSES_MAX + 6);
        let p = prior(d);
        let (w, n, q) = observations(m, d, &mut rng);
        let start: Vec<usize> = (0..m).map(|t| t / 2 * 2 % (m - 2)).collect();
        let mut g = GibbsState::new(&p, w, n, q, &start).unwrap();
        assert!(g.num_classes() <= CACHED_CLASSES_MAX);
        let cached: Vec<Vec<f64>> = (0..m)
            .map(|t| g.ln_weights(t, 1.5).unwrap().to_vec())
            .collect();
        let c = g.class_of(0).unwrap();
        let mut big = g.clone();
        for _ in 0..(CACHED_CLASSES_MAX + 1 - g.num_classes()) {
            big.classes.push(big.classes[c].clone());
            big.classes.last_mut().unwrap().sums.count = 2;
        }
        assert!(big.num_classes() > CACHED_CLASSES_MAX);
        let k = g.num_classes();
        for (t, cached) in cached.iter().enumerate().skip(1) {
            let uncached = big.ln_weights(t, 1.5).unwrap().to_vec();
            assert_eq!(&uncached[..k], &cached[..k], "task {t}");
            assert_eq!(uncached.last(), cached.last(), "task {t}");
            assert!(big.caches[t].weights.is_empty());
        }
    }

    #[test]
    fn canonical_labels_relabel_by_first_appearance() {
        assert_eq!(canonical_labels(&[5, 2, 5, 7]), vec![0, 1, 0, 2]);
    }
}
