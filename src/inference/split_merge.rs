//! Split–merge moves for the generic sampler (Jain & Neal 2004, "A Split-Merge Markov Chain
//! Monte Carlo Procedure for the Dirichlet Process Mixture Model", J. Comp. Graph. Stat.
//! 13(1); the conjugate version with restricted Gibbs scans; docs/model.md §10.4).
//!
//! Written against [`ComponentFamily`] only (evidence and predictive), so every family gets
//! them. Interleaved with Gibbs sweeps they let the chain leave a merged state in one move.

use rand::Rng;

use crate::error::{Error, Result};
use crate::inference::family_gibbs::FamilyGibbs;
use crate::math::ln_gamma;
use crate::model::ComponentFamily;

/// Restricted Gibbs scans that build the launch state from its random start (Jain & Neal
/// 2004, §3, use a handful; 5 is the value of their experiments).
pub const LAUNCH_SCANS: usize = 5;

/// The two components of a launch state: the one holding task i and the one holding j,
/// and the side of each other task of `members` (`true` = with i).
struct Launch<C> {
    with_i: C,
    with_j: C,
    members: Vec<usize>,
    side_i: Vec<bool>,
}

impl<F: ComponentFamily> FamilyGibbs<'_, F> {
    /// One split–merge attempt (Jain & Neal 2004): picks tasks i ≠ j uniformly; proposes
    /// splitting their class if shared, merging their classes otherwise; accepts by the
    /// Metropolis–Hastings ratio. Returns whether the proposal was accepted.
    ///
    /// # Formula
    ///
    /// Split of class C into A ∋ i, B ∋ j (the last of `LAUNCH_SCANS + 1` restricted
    /// scans, with proposal probability `q(split)` = product of its restricted Gibbs
    /// choices):
    /// `ln a = −ln q(split) + ln τ + ln Γ(|A|) + ln Γ(|B|) − ln Γ(|C|) + ln p(A) + ln p(B) − ln p(C)`.
    /// Merge of A ∋ i and B ∋ j into C: `ln a = ln q(A, B | launch) − [same CRP and evidence
    /// terms]`, where `q(A, B | launch)` is the probability of one restricted scan from the
    /// launch state reproducing the current A, B (docs/model.md §10.4).
    pub fn split_merge(&mut self, tau: f64, rng: &mut impl Rng) -> Result<bool> {
        let m = self.obs.len();
        if m < 2 {
            return Ok(false);
        }
        let i = rng.random_range(0..m);
        let mut j = rng.random_range(0..m - 1);
        if j >= i {
            j += 1;
        }
        let (ci, cj) = (self.assignment[i], self.assignment[j]);
        let members: Vec<usize> = (0..m)
            .filter(|&k| k != i && k != j && (self.assignment[k] == ci || self.assignment[k] == cj))
            .collect();
        let mut launch = self.launch(i, j, members, rng)?;
        for _ in 0..LAUNCH_SCANS {
            self.restricted_scan(&mut launch, None, rng)?;
        }
        let family = self.family;
        if ci == cj {
            let ln_q = self.restricted_scan(&mut launch, None, rng)?;
            let (na, nb) = (
                family.count(&launch.with_i) as f64,
                family.count(&launch.with_j) as f64,
            );
            let ln_accept = -ln_q + tau.ln() + ln_gamma(na) + ln_gamma(nb) - ln_gamma(na + nb)
                + family.ln_evidence(&launch.with_i)
                + family.ln_evidence(&launch.with_j)
                - family.ln_evidence(&self.classes[ci]);
            if !accept(ln_accept, rng) {
                return Ok(false);
            }
            let new = self.classes.len();
            for (&k, &side_i) in launch.members.iter().zip(&launch.side_i) {
                if !side_i {
                    self.assignment[k] = new;
                }
            }
            self.assignment[j] = new;
            self.classes[ci] = launch.with_i;
            self.classes.push(launch.with_j);
            Ok(true)
        } else {
            let current: Vec<bool> = launch
                .members
                .iter()
                .map(|&k| self.assignment[k] == ci)
                .collect();
            let ln_q = self.restricted_scan(&mut launch, Some(&current), rng)?;
            let mut merged = self.classes[ci].clone();
            let mut moved = vec![j];
            moved.extend(launch.members.iter().filter(|&&k| self.assignment[k] == cj));
            for &k in &moved {
                family.add(&mut merged, &self.obs[k])?;
            }
            let (na, nb) = (
                family.count(&self.classes[ci]) as f64,
                family.count(&self.classes[cj]) as f64,
            );
            let ln_accept = ln_q - tau.ln() - ln_gamma(na) - ln_gamma(nb)
                + ln_gamma(na + nb)
                + family.ln_evidence(&merged)
                - family.ln_evidence(&self.classes[ci])
                - family.ln_evidence(&self.classes[cj]);
            if !accept(ln_accept, rng) {
                return Ok(false);
            }
            for &k in &moved {
                self.assignment[k] = ci;
            }
            self.classes[ci] = merged;
            self.drop_class(cj);
            Ok(true)
        }
    }

    /// The random start of the launch state: i and j apart, every other member of their
    /// classes on either side with probability ½.
    fn launch(
        &self,
        i: usize,
        j: usize,
        members: Vec<usize>,
        rng: &mut impl Rng,
    ) -> Result<Launch<F::Component>> {
        let family = self.family;
        let (mut with_i, mut with_j) = (family.empty(), family.empty());
        family.add(&mut with_i, &self.obs[i])?;
        family.add(&mut with_j, &self.obs[j])?;
        let mut side_i = Vec::with_capacity(members.len());
        for &k in &members {
            let side = rng.random::<bool>();
            family.add(if side { &mut with_i } else { &mut with_j }, &self.obs[k])?;
            side_i.push(side);
        }
        Ok(Launch {
            with_i,
            with_j,
            members,
            side_i,
        })
    }

    /// One restricted Gibbs scan over the launch state's members (each to i's or j's side,
    /// `∝ |side_{−k}| · p(obs_k | side_{−k})`), drawing the sides, or forcing them to
    /// `forced` (to evaluate a reverse proposal). Returns the log probability of the
    /// sides taken.
    fn restricted_scan(
        &self,
        launch: &mut Launch<F::Component>,
        forced: Option<&[bool]>,
        rng: &mut impl Rng,
    ) -> Result<f64> {
        let family = self.family;
        let mut ln_q = 0.0;
        for (idx, &k) in launch.members.iter().enumerate() {
            let obs = &self.obs[k];
            let was_i = launch.side_i[idx];
            family.remove(
                if was_i {
                    &mut launch.with_i
                } else {
                    &mut launch.with_j
                },
                obs,
            )?;
            let wi = (family.count(&launch.with_i) as f64).ln()
                + family.ln_predictive(&launch.with_i, obs);
            let wj = (family.count(&launch.with_j) as f64).ln()
                + family.ln_predictive(&launch.with_j, obs);
            if (wi - wj).is_nan() {
                return Err(Error::non_finite(format!(
                    "split–merge weights of task {k}"
                )));
            }
            let (ln_pi, ln_pj) = (ln_sigmoid(wi - wj), ln_sigmoid(wj - wi));
            let to_i = match forced {
                Some(sides) => sides[idx],
                None => rng.random::<f64>() < ln_pi.exp(),
            };
            ln_q += if to_i { ln_pi } else { ln_pj };
            family.add(
                if to_i {
                    &mut launch.with_i
                } else {
                    &mut launch.with_j
                },
                obs,
            )?;
            launch.side_i[idx] = to_i;
        }
        Ok(ln_q)
    }
}

/// `ln(1/(1 + e^{−x}))`, stable for large |x|.
fn ln_sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        -(-x).exp().ln_1p()
    } else {
        x - x.exp().ln_1p()
    }
}

/// Metropolis–Hastings: accept with probability `min(1, e^{ln_accept})`.
fn accept(ln_accept: f64, rng: &mut impl Rng) -> bool {
    ln_accept >= 0.0 || rng.random::<f64>().ln() < ln_accept
}
