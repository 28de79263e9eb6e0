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
    /// `(stamp, ln Γ(M_c), ln p(data_c | ψ0))` of the class last seen in slot c: the log
    /// joint's per-class terms, recomputed only for classes whose stamp changed.
    class_terms: Vec<(u64, f64, f64)>,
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
            class_terms: self.class_terms.clone(),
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
            class_terms: Vec::new(),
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
        // The new-class weight, last, moves with K and changes with τ only.
        let mut changed = cache.stamps.len() != k || cache.tau != tau;
        cache.stamps.resize(k, NO_STAMP);
        cache.weights.resize(k + 1, f64::NAN);
        if changed {
            cache.weights[k] = tau.ln() + self.ln_new[m];
            cache.tau = tau;
        }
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
    ///
    /// Cost: the evidence of each class whose stamp changed since the last call (one d×d
    /// factorisation for the full family), O(K) for the others.
    pub fn log_joint(&mut self, tau: f64) -> f64 {
        let m = self.obs.len() as f64;
        let k = self.classes.len();
        self.class_terms.resize(k, (NO_STAMP, 0.0, 0.0));
        for c in 0..k {
            self.joint_terms(c);
        }
        let crp = k as f64 * tau.ln() + ln_gamma(tau) - ln_gamma(tau + m)
            + self.class_terms.iter().map(|t| t.1).sum::<f64>();
        crp + self.class_terms.iter().map(|t| t.2).sum::<f64>()
    }

    /// The log joint's terms of class `c`, `(ln Γ(M_c), ln p(data_c | ψ0))`: kept per class
    /// slot with the stamp they were computed at, recomputed only when it changed.
    pub(crate) fn joint_terms(&mut self, c: usize) -> (f64, f64) {
        if self.class_terms.len() <= c {
            self.class_terms.resize(c + 1, (NO_STAMP, 0.0, 0.0));
        }
        let (class, stamp) = (&self.classes[c], self.stamps[c]);
        let terms = &mut self.class_terms[c];
        if terms.0 != stamp {
            *terms = (
                stamp,
                ln_gamma(self.family.count(class) as f64),
                self.family.ln_evidence(class),
            );
        }
        (terms.1, terms.2)
    }
}

/// Relabels an assignment by order of first appearance: `[5, 2, 5, 7] → [0, 1, 0, 2]`.
pub fn canonical_labels(assignment: &[usize]) -> Vec<usize> {
    let m = assignment.len();
    if assignment.iter().all(|&c| c < m) {
        // Labels below M, as the sampler's own: a table indexed by label, no hashing.
        let mut table = vec![usize::MAX; m];
        let mut next = 0;
        return assignment
            .iter()
            .map(|&c| {
                if table[c] == usize::MAX {
                    table[c] = next;
                    next += 1;
                }
                table[c]
            })
            .collect();
    }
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
mod tests;
