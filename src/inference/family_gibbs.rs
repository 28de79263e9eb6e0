//! Collapsed Gibbs sampling over task→class assignments for any [`ComponentFamily`]
//! (Neal 2000, Algorithm 3; docs/model.md §10): the sampler of the extension models, with
//! the split–merge moves of [`crate::inference::split_merge`].
//!
//! Simpler than the paper's optimised [`crate::inference::GibbsState`] (no stamps): a step
//! removes the task from its class, weighs every class by one predictive and puts the task
//! back. Each task's observations are prepared once by [`ComponentFamily::observe`] (the
//! tied family whitens them, docs/model.md §10.6). With the diagonal, isotropic and tied
//! families a predictive is O(d), so a step is O(K·d); with the full family it is O(K·d²).

use rand::Rng;

use crate::error::{Error, Result};
use crate::inference::gibbs::canonical_labels;
use crate::math::{ln_gamma, sample_ln_weights};
use crate::model::{ComponentFamily, TaskObs};

/// The sampler's state: the fixed observations of every task, the assignment and one
/// component (sums) per non-empty class.
#[derive(Debug, Clone)]
pub struct FamilyGibbs<'f, F: ComponentFamily> {
    pub(crate) family: &'f F,
    pub(crate) obs: Vec<F::Obs>,
    /// `ln p(obs_m | ψ0)`, the new-class predictive, fixed while the observations are.
    ln_new: Vec<f64>,
    /// Internal class label of each task.
    pub(crate) assignment: Vec<usize>,
    pub(crate) classes: Vec<F::Component>,
}

impl<'f, F: ComponentFamily> FamilyGibbs<'f, F> {
    /// Builds the state from observations and an initial assignment (any labels).
    pub fn new(family: &'f F, obs: Vec<TaskObs>, assignment: &[usize]) -> Result<Self> {
        if assignment.len() != obs.len() {
            return Err(Error::invalid(
                "assignment",
                format!("{} labels for {} tasks", assignment.len(), obs.len()),
            ));
        }
        let obs: Vec<F::Obs> = obs.iter().map(|o| family.observe(o)).collect();
        let empty = family.empty();
        let ln_new = obs
            .iter()
            .map(|o| family.ln_predictive(&empty, o))
            .collect();
        let labels = canonical_labels(assignment);
        let k = labels.iter().copied().max().map_or(0, |v| v + 1);
        let mut classes = vec![empty; k];
        for (o, &c) in obs.iter().zip(&labels) {
            family.add(&mut classes[c], o)?;
        }
        Ok(FamilyGibbs {
            family,
            obs,
            ln_new,
            assignment: labels,
            classes,
        })
    }

    /// K, the number of non-empty classes.
    pub fn num_classes(&self) -> usize {
        self.classes.len()
    }

    /// The current assignment, labelled by first appearance.
    pub fn assignment(&self) -> Vec<usize> {
        canonical_labels(&self.assignment)
    }

    /// Takes task `m` out of its class; an emptied class is dropped (the last class takes
    /// its label).
    fn remove(&mut self, m: usize) -> Result<()> {
        let c = self.assignment[m];
        if self.family.count(&self.classes[c]) == 1 {
            self.drop_class(c);
            return Ok(());
        }
        self.family.remove(&mut self.classes[c], &self.obs[m])
    }

    /// Removes the (empty or about to be forgotten) class `c`, relabelling the last class.
    pub(crate) fn drop_class(&mut self, c: usize) {
        self.classes.swap_remove(c);
        let moved = self.classes.len();
        for label in self.assignment.iter_mut() {
            if *label == moved {
                *label = c;
            }
        }
    }

    /// The unnormalised log-probabilities of the removed task `m` joining each class, then a
    /// new one: `ln M_c + ln p(obs_m | class c)`, `ln τ + ln p(obs_m | ψ0)` (docs/model.md §5).
    fn weights_removed(&self, m: usize, tau: f64) -> Vec<f64> {
        let mut w: Vec<f64> = self
            .classes
            .iter()
            .map(|c| {
                (self.family.count(c) as f64).ln() + self.family.ln_predictive(c, &self.obs[m])
            })
            .collect();
        w.push(tau.ln() + self.ln_new[m]);
        w
    }

    /// The Gibbs weights of task `m` with `m` left out, over the current labels then a new
    /// class (length K + 1); a class holding only `m` gets `−∞` (the same layout as
    /// [`crate::inference::GibbsState::ln_weights`]).
    pub fn ln_weights(&self, m: usize, tau: f64) -> Result<Vec<f64>> {
        let c = self.assignment[m];
        let mut without = self.classes[c].clone();
        let alone = self.family.count(&without) == 1;
        if !alone {
            self.family.remove(&mut without, &self.obs[m])?;
        }
        let mut w = Vec::with_capacity(self.classes.len() + 1);
        for (label, class) in self.classes.iter().enumerate() {
            let class = if label == c { &without } else { class };
            if label == c && alone {
                w.push(f64::NEG_INFINITY);
            } else {
                let count = self.family.count(class) as f64;
                w.push(count.ln() + self.family.ln_predictive(class, &self.obs[m]));
            }
        }
        w.push(tau.ln() + self.ln_new[m]);
        Ok(w)
    }

    /// One Gibbs update of `c_m`.
    pub fn step(&mut self, m: usize, tau: f64, rng: &mut impl Rng) -> Result<()> {
        self.remove(m)?;
        let weights = self.weights_removed(m, tau);
        if weights.iter().any(|v| v.is_nan()) {
            return Err(Error::non_finite(format!("Gibbs weights of task {m}")));
        }
        let choice = sample_ln_weights(&weights, rng);
        if choice == self.classes.len() {
            self.classes.push(self.family.empty());
        }
        self.family.add(&mut self.classes[choice], &self.obs[m])?;
        self.assignment[m] = choice;
        Ok(())
    }

    /// One sweep: every `c_m` updated once, in task order.
    pub fn sweep(&mut self, tau: f64, rng: &mut impl Rng) -> Result<()> {
        for m in 0..self.obs.len() {
            self.step(m, tau, rng)?;
        }
        Ok(())
    }

    /// The log joint `ln p({c}) + Σ_c ln p(data_c | ψ0)` (docs/model.md §5), with the CRP prior
    /// `K ln τ + ln Γ(τ) − ln Γ(τ+M) + Σ_c ln Γ(M_c)`.
    pub fn log_joint(&self, tau: f64) -> f64 {
        let m = self.obs.len() as f64;
        let k = self.classes.len() as f64;
        let crp = k * tau.ln() + ln_gamma(tau) - ln_gamma(tau + m)
            + self
                .classes
                .iter()
                .map(|c| ln_gamma(self.family.count(c) as f64))
                .sum::<f64>();
        crp + self
            .classes
            .iter()
            .map(|c| self.family.ln_evidence(c))
            .sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inference::GibbsState;
    use crate::model::{FullFamily, Hyperprior};
    use nalgebra::DVector;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn full_family_sampler_matches_the_optimised_sampler() {
        // Same weights and log joints as the paper's fast path, for three assignments.
        let mut rng = ChaCha8Rng::seed_from_u64(91);
        let (d, m) = (3, 7);
        let p = Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 1.0, 2.0, 1.0).unwrap();
        let w: Vec<DVector<f64>> = (0..m)
            .map(|t| {
                DVector::from_fn(d, |i, _| {
                    (t % 3) as f64 + 0.3 * rng.random::<f64>() + i as f64 * 0.1
                })
            })
            .collect();
        let n: Vec<f64> = (0..m).map(|_| rng.random_range(5..15) as f64).collect();
        let q: Vec<f64> = (0..m).map(|_| rng.random_range(1.0..8.0)).collect();
        let obs: Vec<TaskObs> = (0..m)
            .map(|t| TaskObs {
                w: w[t].clone(),
                n: n[t],
                q: q[t],
            })
            .collect();
        let family = FullFamily::new(&p);
        let tau = 1.4;
        for a in [
            vec![0, 1, 0, 2, 1, 0, 1],
            vec![0; 7],
            (0..7).collect::<Vec<_>>(),
        ] {
            let mut fast = GibbsState::new(&p, w.clone(), n.clone(), q.clone(), &a).unwrap();
            let generic = FamilyGibbs::new(&family, obs.clone(), &a).unwrap();
            assert!((fast.log_joint(tau) - generic.log_joint(tau)).abs() < 1e-9);
            for t in 0..m {
                let x = fast.ln_weights(t, tau).unwrap().to_vec();
                let y = generic.ln_weights(t, tau).unwrap();
                assert_eq!(x.len(), y.len());
                for (a, b) in x.iter().zip(&y) {
                    assert!(
                        (a - b).abs() < 1e-9 || (a.is_infinite() && b.is_infinite()),
                        "{x:?} vs {y:?}"
                    );
                }
            }
        }
    }
}
