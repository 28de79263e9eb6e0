//! The paper's class model (docs/model.md §5): a Normal-inverse-Wishart prior on the class
//! mean and covariance times an inverse-Gamma prior on the class noise, ψ0.
//!
//! A class keeps its running sums and its conjugate posterior ψ_c with a Cholesky factor of
//! Σ', so adding or removing a task is a rank-one update, O(d²), and one predictive is a
//! triangular solve, O(d²). The task-independent parts of the two Gibbs weights (a task
//! outside the class, a task inside it) are cached on every change, and the weight of a
//! task inside its own class follows from the class's current factor by the
//! matrix-determinant lemma, so the sampler never removes a task to weigh its options.

use std::cell::Cell;

use crate::error::Result;
use crate::math::ln_gamma;
use crate::model::family::{ComponentFamily, TaskObs};
use crate::model::{ClassSums, Hyperprior, PredictiveTerms};

/// Rank-one up/downdates of a class posterior between rebuilds from its sums: bounds the
/// round-off drift of repeated updates at an amortised O(d³/32) per move.
pub const REFRESH_AFTER_UPDATES: usize = 32;

/// The paper's NIW × IG family of ψ0.
#[derive(Debug, Clone, Copy)]
pub struct FullFamily<'a> {
    prior: &'a Hyperprior,
}

impl<'a> FullFamily<'a> {
    /// The family of ψ0.
    pub fn new(prior: &'a Hyperprior) -> Self {
        FullFamily { prior }
    }
}

/// One class of the full family: its sums, its conjugate posterior ψ_c (the Cholesky factor
/// of Σ' kept by rank-one updates and rebuilt from the sums every [`REFRESH_AFTER_UPDATES`]
/// updates or when a downdate fails), and the cached task-independent terms of the Gibbs
/// weights, with one-entry memos keyed by the task's n.
#[derive(Debug, Clone)]
pub struct FullComponent {
    sums: ClassSums,
    posterior: Hyperprior,
    /// Up/downdates since the posterior was last rebuilt from the sums.
    updates: usize,
    /// For a task outside the class: ψ_c's predictive terms and `ln M_c`.
    terms: PredictiveTerms,
    ln_count: f64,
    /// For a task inside the class: `ln(M_c − 1)` plus the ψ_c-only terms of
    /// `ln p(ŵ, R | ψ_{c,−m})` (see [`FullFamily::ln_weight_own`]).
    own_base: f64,
    /// `(n, ln Γ(α' + n/2))` for the last n seen.
    memo_join: Cell<(f64, f64)>,
    /// `(n, ln Γ(α' − n/2))` for the last n seen.
    memo_own: Cell<(f64, f64)>,
}

impl FullComponent {
    /// The component of `sums` with posterior `posterior`, its weight terms computed.
    fn new(sums: ClassSums, posterior: Hyperprior) -> Self {
        let mut class = FullComponent {
            terms: PredictiveTerms::new(&posterior),
            sums,
            posterior,
            updates: 0,
            ln_count: f64::NAN,
            own_base: f64::NAN,
            memo_join: Cell::new((f64::NAN, f64::NAN)),
            memo_own: Cell::new((f64::NAN, f64::NAN)),
        };
        class.recache();
        class
    }

    /// The running sums of the class.
    pub fn sums(&self) -> &ClassSums {
        &self.sums
    }

    /// The conjugate posterior ψ_c.
    pub fn posterior(&self) -> &Hyperprior {
        &self.posterior
    }

    /// Recomputes the cached weight terms after `posterior` changed.
    fn recache(&mut self) {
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
        self.memo_join.set((f64::NAN, f64::NAN));
        self.memo_own.set((f64::NAN, f64::NAN));
    }

    fn ln_gamma_join(&self, n: f64) -> f64 {
        memo(&self.memo_join, n, || self.terms.ln_gamma_shape_plus(n))
    }

    fn ln_gamma_own(&self, n: f64) -> f64 {
        memo(&self.memo_own, n, || {
            ln_gamma(self.posterior.shape() - n / 2.0)
        })
    }

    /// `(ŵ − μ')ᵀ Σ'⁻¹ (ŵ − μ')`.
    fn mahalanobis_sq(&self, w: &[f64], scratch: &mut Vec<f64>) -> f64 {
        let post = &self.posterior;
        scratch.resize(post.dim(), 0.0);
        post.scale_factor()
            .mahalanobis_sq(w, post.mean().as_slice(), scratch)
    }
}

/// The value of `f` at `n`, from `cell` if it holds `n`'s.
fn memo(cell: &Cell<(f64, f64)>, n: f64, f: impl FnOnce() -> f64) -> f64 {
    let (seen, value) = cell.get();
    if seen == n {
        return value;
    }
    let value = f();
    cell.set((n, value));
    value
}

impl FullFamily<'_> {
    /// After an up/downdate: rebuild from the sums if the update failed or enough updates
    /// accumulated, then renew the cached terms.
    fn after_update(&self, class: &mut FullComponent, updated: bool) -> Result<()> {
        class.updates += 1;
        if !updated || class.updates >= REFRESH_AFTER_UPDATES {
            class.posterior = self.prior.posterior(&class.sums)?;
            class.updates = 0;
        }
        class.recache();
        Ok(())
    }
}

impl ComponentFamily for FullFamily<'_> {
    type Component = FullComponent;
    type Obs = TaskObs;

    fn observe(&self, obs: &TaskObs) -> TaskObs {
        obs.clone()
    }

    fn empty(&self) -> FullComponent {
        FullComponent::new(ClassSums::empty(self.prior.dim()), self.prior.clone())
    }

    /// The batch sums, then the posterior from them (no rank-one updates).
    fn collect(&self, members: &[&TaskObs]) -> Result<FullComponent> {
        let mut sums = ClassSums::empty(self.prior.dim());
        for obs in members {
            sums.add(&obs.w, obs.n, obs.q);
        }
        let posterior = self.prior.posterior(&sums)?;
        Ok(FullComponent::new(sums, posterior))
    }

    fn add(&self, class: &mut FullComponent, obs: &TaskObs) -> Result<()> {
        class.sums.add(&obs.w, obs.n, obs.q);
        let updated = class.posterior.add_task(&obs.w, obs.n, obs.q).is_ok();
        self.after_update(class, updated)
    }

    fn remove(&self, class: &mut FullComponent, obs: &TaskObs) -> Result<()> {
        class.sums.remove(&obs.w, obs.n, obs.q);
        if class.sums.count == 0 {
            *class = self.empty();
            return Ok(());
        }
        let updated = class.posterior.remove_task(&obs.w, obs.n, obs.q).is_ok();
        self.after_update(class, updated)
    }

    fn count(&self, class: &FullComponent) -> usize {
        class.sums.count
    }

    fn ln_predictive(&self, class: &FullComponent, obs: &TaskObs) -> f64 {
        let s = class.mahalanobis_sq(obs.w.as_slice(), &mut Vec::new());
        class
            .terms
            .ln_predictive(s, obs.n, obs.q, class.ln_gamma_join(obs.n))
    }

    fn ln_evidence(&self, class: &FullComponent) -> f64 {
        let post = &class.posterior;
        self.prior.ln_evidence(
            class.sums.count,
            post.scale_factor().ln_det(),
            post.shape(),
            post.rate(),
        )
    }

    fn ln_weight_join(&self, class: &FullComponent, obs: &TaskObs, scratch: &mut Vec<f64>) -> f64 {
        let s = class.mahalanobis_sq(obs.w.as_slice(), scratch);
        let lg = class.ln_gamma_join(obs.n);
        class.ln_count + class.terms.ln_predictive(s, obs.n, obs.q, lg)
    }

    /// # Formula
    ///
    /// With the class's current ψ' = (μ', k', ν', Σ', α', β') holding the task, ψ_{c,−m} has
    /// `k = k'−1, ν = ν'−1, α = α' − n/2, β = β' − q/2`, its `Σ⁺` is `Σ'`, and
    /// `ln|Σ| = ln|Σ'| + ln r`, `r = 1 − (k'/k) s'`, `s' = (ŵ−μ')ᵀΣ'⁻¹(ŵ−μ')` (downdate by
    /// the determinant lemma, since `ŵ − μ = (k'/k)(ŵ − μ')`). The predictive of
    /// docs/model.md §5 is then
    /// `[ln(M_c − 1) − (d/2) ln π + (d/2) ln(k/k') − ½ ln|Σ'| + ln Γ(ν'/2) − ln Γ((ν'−d)/2)
    /// + ln Γ(α') − α' ln β'] + (ν/2) ln r − ln Γ(α) + α ln β`, the bracket cached per
    /// class. `None` if round-off makes `r` non-positive.
    fn ln_weight_own(
        &self,
        class: &FullComponent,
        obs: &TaskObs,
        scratch: &mut Vec<f64>,
    ) -> Option<f64> {
        let post = &class.posterior;
        let s = class.mahalanobis_sq(obs.w.as_slice(), scratch);
        let k_full = post.strength();
        let ratio = 1.0 - k_full / (k_full - 1.0) * s;
        if ratio.is_nan() || ratio <= 0.0 {
            return None;
        }
        let (n, q) = (obs.n, obs.q);
        let shape = post.shape() - n / 2.0;
        let rate = post.rate() - q / 2.0;
        let dof = post.dof() - 1.0;
        Some(class.own_base + dof / 2.0 * ratio.ln() - class.ln_gamma_own(n) + shape * rate.ln())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::family::testing::{check_predictive_is_ratio, prior};

    #[test]
    fn predictive_is_ratio_of_set_evidences() {
        check_predictive_is_ratio(&FullFamily::new(&prior(3)), 3, 1);
    }
}
