//! Collapsed Gibbs sampling over task→class assignments under a Dirichlet process
//! (Neal 2000, Algorithm 3; docs/model.md §5), for any [`ComponentFamily`]: the one sampler
//! of every model, with the split–merge moves of [`crate::inference::split_merge`].
//!
//! Each task's observations are prepared once by [`ComponentFamily::observe`] (the tied
//! family whitens them). A step weighs every class by [`ComponentFamily::ln_weight_join`]
//! and the task's own class by [`ComponentFamily::ln_weight_own`] — the task stays in
//! place, so a step that keeps its class (the common case once classes settle) changes
//! nothing; the full family evaluates that weight by the matrix-determinant lemma.
//!
//! Every class carries a stamp, renewed whenever it changes, and every task caches its
//! weights per class stamp and the distribution drawn from: a task's weight under a class
//! depends only on the class's state, which the stamp names, so once the classes settle a
//! step recomputes nothing and costs one uniform draw. The cache only skips recomputing
//! values that would come out bit-identical, so results do not depend on it. It holds
//! K + 1 entries per task only while K ≤ [`CACHED_CLASSES_MAX`]; above that (the singleton
//! start of a large M) each step computes its weights into one shared buffer, so memory
//! stays O(M · min(K, [`CACHED_CLASSES_MAX`])), never O(M²).

use rand::Rng;

use crate::error::{Error, Result};
use crate::math::{Categorical, ln_gamma};
use crate::model::{ComponentFamily, TaskObs};

/// The most classes for which every task keeps its weights cached; with more, a step
/// recomputes them (as it must anyway while the classes still move). 64 entries per task keep
/// the caches of M = 20 000 tasks near 30 MB.
const CACHED_CLASSES_MAX: usize = 64;

/// A stamp no class state carries: marks a cache entry as never computed.
const NO_STAMP: u64 = u64::MAX;

/// The sampler's state: the fixed observations of every task, the current assignment, one
/// component per non-empty class with its stamp, and the tasks' weight caches.
#[derive(Debug)]
pub struct Gibbs<'f, F: ComponentFamily> {
    pub(crate) family: &'f F,
    pub(crate) obs: Vec<F::Obs>,
    /// `ln p(obs_m | ψ0)`, the new-class predictive, fixed while the observations are.
    ln_new: Vec<f64>,
    /// Internal class label of each task, `None` while it is removed.
    pub(crate) assignment: Vec<Option<usize>>,
    pub(crate) classes: Vec<F::Component>,
    /// `stamps[c]` names the current state of `classes[c]`.
    stamps: Vec<u64>,
    next_stamp: u64,
    scratch: Vec<f64>,
    caches: Vec<TaskCache>,
    /// The weights of the task being stepped while K > [`CACHED_CLASSES_MAX`].
    uncached: TaskCache,
}

// By hand: the derive would ask `F: Clone`, but the family is only borrowed.
impl<F: ComponentFamily> Clone for Gibbs<'_, F> {
    fn clone(&self) -> Self {
        Gibbs {
            family: self.family,
            obs: self.obs.clone(),
            ln_new: self.ln_new.clone(),
            assignment: self.assignment.clone(),
            classes: self.classes.clone(),
            stamps: self.stamps.clone(),
            next_stamp: self.next_stamp,
            scratch: self.scratch.clone(),
            caches: self.caches.clone(),
            uncached: self.uncached.clone(),
        }
    }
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

impl<'f, F: ComponentFamily> Gibbs<'f, F> {
    /// Builds the state from observations and an initial assignment (any labels; they are
    /// compacted by first appearance).
    pub fn new(family: &'f F, obs: &[TaskObs], assignment: &[usize]) -> Result<Self> {
        if assignment.len() != obs.len() {
            return Err(Error::invalid(
                "assignment",
                format!("{} labels for {} tasks", assignment.len(), obs.len()),
            ));
        }
        let mut state = Self::unseated(family, obs);
        let labels = canonical_labels(assignment);
        let k = labels.iter().copied().max().map_or(0, |v| v + 1);
        let mut members: Vec<Vec<&F::Obs>> = vec![Vec::new(); k];
        for (o, &c) in state.obs.iter().zip(&labels) {
            members[c].push(o);
        }
        state.classes = members
            .iter()
            .map(|m| family.collect(m))
            .collect::<Result<Vec<_>>>()?;
        state.assignment = labels.into_iter().map(Some).collect();
        state.stamps = (1..=k as u64).collect();
        state.next_stamp = k as u64;
        Ok(state)
    }

    /// Builds the state with every task removed (no class yet): a sweep then seats the
    /// tasks in order, each drawn from its Gibbs conditional given the tasks seated before
    /// it (docs/model.md §10.11) — O(M·K) weights, where a start from singletons weighs
    /// O(M²).
    pub fn unseated(family: &'f F, obs: &[TaskObs]) -> Self {
        let obs: Vec<F::Obs> = obs.iter().map(|o| family.observe(o)).collect();
        let empty = family.empty();
        let ln_new = obs
            .iter()
            .map(|o| family.ln_predictive(&empty, o))
            .collect();
        let m = obs.len();
        Gibbs {
            family,
            obs,
            ln_new,
            assignment: vec![None; m],
            classes: Vec::new(),
            stamps: Vec::new(),
            next_stamp: 0,
            scratch: Vec::new(),
            caches: vec![TaskCache::default(); m],
            uncached: TaskCache::default(),
        }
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

    /// The component of class `c` (internal label).
    pub fn class(&self, c: usize) -> &F::Component {
        &self.classes[c]
    }

    /// The internal class label of task `m`, `None` while it is removed.
    pub fn class_of(&self, m: usize) -> Option<usize> {
        self.assignment[m]
    }

    /// A fresh stamp.
    fn stamp(&mut self) -> u64 {
        self.next_stamp += 1;
        self.next_stamp
    }

    /// Replaces class `c`'s component (a new state, so a new stamp).
    pub(crate) fn set_class(&mut self, c: usize, class: F::Component) {
        self.classes[c] = class;
        self.stamps[c] = self.stamp();
    }

    /// Appends a class; returns its label.
    pub(crate) fn push_class(&mut self, class: F::Component) -> usize {
        let stamp = self.stamp();
        self.classes.push(class);
        self.stamps.push(stamp);
        self.classes.len() - 1
    }

    /// Removes the (empty or about to be forgotten) class `c`; the last class takes its
    /// label, with its stamp.
    pub(crate) fn drop_class(&mut self, c: usize) {
        self.classes.swap_remove(c);
        self.stamps.swap_remove(c);
        let moved = self.classes.len();
        for label in self.assignment.iter_mut().flatten() {
            if *label == moved {
                *label = c;
            }
        }
    }

    /// Takes task `m` out of its class; an emptied class is dropped.
    pub fn remove(&mut self, m: usize) -> Result<()> {
        let Some(c) = self.assignment[m].take() else {
            return Ok(());
        };
        if self.family.count(&self.classes[c]) == 1 {
            self.drop_class(c);
            return Ok(());
        }
        self.family.remove(&mut self.classes[c], &self.obs[m])?;
        self.stamps[c] = self.stamp();
        Ok(())
    }

    /// Puts the removed task `m` into class `c`, or into a new class for `None`.
    pub fn insert(&mut self, m: usize, class: Option<usize>) -> Result<()> {
        let c = match class {
            Some(c) => c,
            None => self.push_class(self.family.empty()),
        };
        self.family.add(&mut self.classes[c], &self.obs[m])?;
        self.stamps[c] = self.stamp();
        self.assignment[m] = Some(c);
        Ok(())
    }

    /// The unnormalised log-probabilities of task `m` joining each class (current labels),
    /// then a new one (length K + 1), all with task `m` itself left out.
    ///
    /// # Formula
    ///
    /// `ln P(c_m = c) = ln M_{−m,c} + ln p(obs_m | class c without m)`,
    /// `ln P(new) = ln τ + ln p(obs_m | ψ0)` (docs/model.md §5). A class holding only `m`
    /// gets `−∞`: leaving it empty is the "new" option. Returns `None` if the family cannot
    /// weigh `m` inside its own class in place (the caller then removes `m` explicitly).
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
        let obs = &self.obs[m];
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
        for (c, class) in self.classes.iter().enumerate() {
            if cache.stamps[c] == self.stamps[c] {
                continue;
            }
            cache.stamps[c] = NO_STAMP;
            cache.weights[c] = if own != Some(c) {
                self.family.ln_weight_join(class, obs, &mut self.scratch)
            } else if self.family.count(class) == 1 {
                f64::NEG_INFINITY
            } else {
                self.family.ln_weight_own(class, obs, &mut self.scratch)?
            };
            cache.stamps[c] = self.stamps[c];
            changed = true;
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
        let singleton = own.is_some_and(|c| self.family.count(&self.classes[c]) == 1);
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
        for m in 0..self.obs.len() {
            self.step(m, tau, rng)?;
        }
        Ok(())
    }

    /// The log joint `ln p({c}) + Σ_c ln p(data_c | ψ0)` of the current assignment
    /// (docs/model.md §5, Gibbs trace), with the CRP prior
    /// `K ln τ + ln Γ(τ) − ln Γ(τ+M) + Σ_c ln Γ(M_c)`.
    pub fn log_joint(&self, tau: f64) -> f64 {
        let m = self.obs.len() as f64;
        let k = self.classes.len() as f64;
        let family = self.family;
        let crp = k * tau.ln() + ln_gamma(tau) - ln_gamma(tau + m)
            + self
                .classes
                .iter()
                .map(|c| ln_gamma(family.count(c) as f64))
                .sum::<f64>();
        crp + self
            .classes
            .iter()
            .map(|c| family.ln_evidence(c))
            .sum::<f64>()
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
    use crate::model::{
        ClassCov, ClassSums, FullFamily, Hyperprior, KnownCovFamily, ModelPrior, ModelSettings,
        NoiseScope,
    };
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn prior(d: usize) -> Hyperprior {
        Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 1.0, 2.0, 1.0).unwrap()
    }

    fn observations(m: usize, d: usize, rng: &mut ChaCha8Rng) -> Vec<TaskObs> {
        (0..m)
            .map(|t| TaskObs {
                w: DVector::from_fn(d, |i, _| {
                    (t % 3) as f64 * 1.5 + 0.2 * rng.random::<f64>() + i as f64 * 0.1
                }),
                n: rng.random_range(5..15) as f64,
                q: rng.random_range(1.0..8.0),
            })
            .collect()
    }

    fn variance_prior(p: &Hyperprior, class_cov: ClassCov) -> ModelPrior {
        let settings = ModelSettings {
            class_cov,
            noise_scope: NoiseScope::Class,
            ..ModelSettings::paper()
        };
        ModelPrior::new(p, settings).unwrap()
    }

    #[test]
    fn running_sums_equal_batch_sums_after_random_moves() {
        let mut rng = ChaCha8Rng::seed_from_u64(61);
        let (d, m) = (4, 12);
        let p = prior(d);
        let obs = observations(m, d, &mut rng);
        let family = FullFamily::new(&p);
        let mut g = Gibbs::new(&family, &obs, &vec![0; m]).unwrap();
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
                batch.add(&obs[t].w, obs[t].n, obs[t].q);
            }
            let run = g.class(c).sums();
            assert_eq!(run.count, batch.count);
            assert!((&run.sum_w - &batch.sum_w).norm() < 1e-10);
            assert!((&run.sum_wwt - &batch.sum_wwt).norm() < 1e-9);
            assert!(
                (run.sum_n - batch.sum_n).abs() < 1e-9 && (run.sum_q - batch.sum_q).abs() < 1e-9
            );
            let exact = p.posterior(&batch).unwrap();
            let cached = g.class(c).posterior();
            assert!((cached.scale_factor().matrix() - exact.scale()).norm() < 1e-8);
            assert!((cached.mean() - exact.mean()).norm() < 1e-10);
        }
    }

    /// The in-place weights of a few tasks equal those computed from classes rebuilt
    /// without the task, by the family's own `collect` and `ln_predictive`.
    fn check_in_place_weights<F: ComponentFamily>(family: &F, obs: &[TaskObs]) {
        let a = [0, 1, 0, 2, 1, 0, 1];
        let tau = 1.7;
        let mut g = Gibbs::new(family, obs, &a).unwrap();
        let prepared: Vec<F::Obs> = obs.iter().map(|o| family.observe(o)).collect();
        for t in [0, 3, 4] {
            let in_place = g.ln_weights(t, tau).unwrap().to_vec();
            let mut expected: Vec<f64> = (0..g.num_classes())
                .map(|c| {
                    let members: Vec<&F::Obs> = (0..obs.len())
                        .filter(|&u| u != t && g.class_of(u) == Some(c))
                        .map(|u| &prepared[u])
                        .collect();
                    if members.is_empty() {
                        return f64::NEG_INFINITY;
                    }
                    let class = family.collect(&members).unwrap();
                    (members.len() as f64).ln() + family.ln_predictive(&class, &prepared[t])
                })
                .collect();
            let empty = family.empty();
            expected.push(tau.ln() + family.ln_predictive(&empty, &prepared[t]));
            assert_eq!(in_place.len(), expected.len());
            for (a, b) in in_place.iter().zip(&expected) {
                assert!(
                    (a - b).abs() < 1e-9 || (a.is_infinite() && b.is_infinite()),
                    "{in_place:?} vs {expected:?}"
                );
            }
        }
    }

    #[test]
    fn in_place_weights_equal_weights_after_explicit_removal_for_every_family() {
        let mut rng = ChaCha8Rng::seed_from_u64(64);
        let d = 3;
        let p = prior(d);
        let obs = observations(7, d, &mut rng);
        check_in_place_weights(&FullFamily::new(&p), &obs);
        for cov in [ClassCov::Diag, ClassCov::Iso] {
            check_in_place_weights(&variance_prior(&p, cov).variance_family(), &obs);
        }
        let cov = DMatrix::from_fn(d, d, |i, j| if i == j { 1.0 } else { 0.2 });
        check_in_place_weights(&KnownCovFamily::new(&p, &cov).unwrap(), &obs);
    }

    #[test]
    fn log_joint_matches_chain_of_predictives() {
        let mut rng = ChaCha8Rng::seed_from_u64(63);
        let (d, m) = (3, 5);
        let p = prior(d);
        let obs = observations(m, d, &mut rng);
        let a = [0, 1, 0, 1, 1];
        let family = FullFamily::new(&p);
        let g = Gibbs::new(&family, &obs, &a).unwrap();
        // Sequential CRP × predictive chain, task by task, from the hyper-prior's own formulas.
        let tau: f64 = 0.8;
        let mut chain = 0.0;
        let mut posts: Vec<Hyperprior> = Vec::new();
        let mut counts: Vec<usize> = Vec::new();
        for (t, o) in obs.iter().enumerate() {
            let c = a[t];
            if c == posts.len() {
                chain += tau.ln() - (t as f64 + tau).ln() + p.ln_predictive(&o.w, o.n, o.q);
                let mut post = p.clone();
                post.add_task(&o.w, o.n, o.q).unwrap();
                posts.push(post);
                counts.push(1);
            } else {
                chain += (counts[c] as f64).ln() - (t as f64 + tau).ln()
                    + posts[c].ln_predictive(&o.w, o.n, o.q);
                posts[c].add_task(&o.w, o.n, o.q).unwrap();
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
    fn a_seating_sweep_draws_the_sequential_allocation() {
        // P(c) = Π_m P(c_m | c_<m), each factor the Gibbs conditional of task m given the
        // tasks before it, computed here from log joints of the prefixes (themselves checked
        // against the predictive chain above); 4 tasks, all 15 partitions, 40 000 seatings.
        let mut rng = ChaCha8Rng::seed_from_u64(64);
        let (d, m, tau) = (2, 4, 1.3);
        let p = prior(d);
        let obs = observations(m, d, &mut rng);
        let family = FullFamily::new(&p);
        let ln_joint = |labels: &[usize]| {
            Gibbs::new(&family, &obs[..labels.len()], labels)
                .unwrap()
                .log_joint(tau)
        };
        let exact = |c: &[usize]| -> f64 {
            (1..m).fold(1.0, |prob, t| {
                let k = c[..t].iter().max().map_or(0, |v| v + 1);
                let ln_w: Vec<f64> = (0..=k)
                    .map(|choice| ln_joint(&[&c[..t], &[choice]].concat()))
                    .collect();
                let total: f64 = ln_w.iter().map(|v| (v - ln_w[0]).exp()).sum();
                prob * (ln_w[c[t]] - ln_w[0]).exp() / total
            })
        };
        let draws = 40_000;
        let mut counts = std::collections::HashMap::new();
        for _ in 0..draws {
            let mut g = Gibbs::unseated(&family, &obs);
            g.sweep(tau, &mut rng).unwrap();
            *counts.entry(g.assignment()).or_insert(0usize) += 1;
        }
        let partitions = crate::testing::all_partitions(m);
        let total: f64 = partitions.iter().map(|c| exact(c)).sum();
        assert!((total - 1.0).abs() < 1e-12, "probabilities sum to {total}");
        let tv: f64 = partitions
            .iter()
            .map(|c| (exact(c) - *counts.get(c).unwrap_or(&0) as f64 / draws as f64).abs())
            .sum::<f64>()
            / 2.0;
        // 15 cells at 40 000 draws: the expected TV of sampling noise is ≈ 0.01.
        assert!(tv < 0.03, "total variation {tv}");
    }

    #[test]
    fn caches_stay_bounded_under_a_large_singleton_start() {
        // M = 300 singletons: every task caching K + 1 weights would hold ≈ 300² entries.
        let mut rng = ChaCha8Rng::seed_from_u64(65);
        let (d, m) = (2, 300);
        let p = prior(d);
        let obs = observations(m, d, &mut rng);
        let family = FullFamily::new(&p);
        let start: Vec<usize> = (0..m).collect();
        let mut g = Gibbs::new(&family, &obs, &start).unwrap();
        let entries = |g: &Gibbs<FullFamily>| -> usize {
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
        let obs = observations(m, d, &mut rng);
        let family = FullFamily::new(&p);
        let start: Vec<usize> = (0..m).map(|t| t / 2 * 2 % (m - 2)).collect();
        let mut g = Gibbs::new(&family, &obs, &start).unwrap();
        assert!(g.num_classes() <= CACHED_CLASSES_MAX);
        let cached: Vec<Vec<f64>> = (0..m)
            .map(|t| g.ln_weights(t, 1.5).unwrap().to_vec())
            .collect();
        let c = g.class_of(0).unwrap();
        let mut big = g.clone();
        for _ in 0..(CACHED_CLASSES_MAX + 1 - g.num_classes()) {
            big.push_class(big.classes[c].clone());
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
