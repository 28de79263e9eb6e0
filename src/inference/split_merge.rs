//! Split–merge moves for the Gibbs sampler (Jain & Neal 2004, "A Split-Merge Markov Chain
//! Monte Carlo Procedure for the Dirichlet Process Mixture Model", J. Comp. Graph. Stat.
//! 13(1); the conjugate version with restricted Gibbs scans; docs/model.md §10.4).
//!
//! Written against [`ComponentFamily`] only (evidence and predictive), so every family gets
//! them. Interleaved with Gibbs sweeps they let the chain leave a merged state in one move.

use rand::Rng;

use crate::error::{Error, Result};
use crate::inference::gibbs::Gibbs;
use crate::math::{TwoWay, ln_gamma};
use crate::model::ComponentFamily;

/// Restricted Gibbs scans that build the launch state from its random start (Jain & Neal
/// 2004, §3, use a handful; 5 is the value of their experiments).
pub const LAUNCH_SCANS: usize = 5;

/// The two components of a launch state: the one holding task i and the one holding j,
/// and the side of each other task of `members` (`true` = with i), with each member's
/// choice as last weighed.
struct Launch<C> {
    with_i: C,
    with_j: C,
    members: Vec<usize>,
    side_i: Vec<bool>,
    /// Names the state of the two components; renewed whenever a member changes sides.
    state: u64,
    /// `weighed[idx]`: member idx's choice between the sides and the state it was weighed
    /// in. A choice depends on the two components only, so while `state` is unchanged it
    /// is reused, bit-identical to weighing again.
    weighed: Vec<Option<(u64, TwoWay)>>,
    /// The work buffer lent to the family's weights.
    scratch: Vec<f64>,
}

/// What one restricted scan is for.
#[derive(Clone, Copy)]
enum Scan<'a> {
    /// An intermediate scan towards the launch state: sides drawn, their probability unused.
    Launch,
    /// The split proposal: sides drawn, the log probability of those taken returned.
    Propose,
    /// The reverse of a merge: sides forced to the present split, its log probability
    /// returned.
    Reverse(&'a [bool]),
}

impl<F: ComponentFamily> Gibbs<'_, F> {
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
        let (Some(ci), Some(cj)) = (self.assignment[i], self.assignment[j]) else {
            return Err(Error::invalid(
                "split–merge",
                "a task is outside every class",
            ));
        };
        let family = self.family;
        let size = family.count(&self.classes[ci])
            + if ci == cj {
                0
            } else {
                family.count(&self.classes[cj])
            };
        let mut members = Vec::with_capacity(size - 2);
        members.extend((0..m).filter(|&k| {
            k != i && k != j && (self.assignment[k] == Some(ci) || self.assignment[k] == Some(cj))
        }));
        let mut launch = self.launch(i, j, members, rng)?;
        for _ in 0..LAUNCH_SCANS {
            self.restricted_scan(&mut launch, Scan::Launch, rng)?;
        }
        if ci == cj {
            self.split(launch, ci, j, tau, rng)
        } else {
            self.merge(launch, (ci, cj), j, tau, rng)
        }
    }

    /// The split of class `c` (holding i and j) proposed by one more restricted scan from
    /// the launch state, accepted or not; the class's evidence is the log joint's, kept
    /// while the class is unchanged.
    fn split(
        &mut self,
        mut launch: Launch<F::Component>,
        c: usize,
        j: usize,
        tau: f64,
        rng: &mut impl Rng,
    ) -> Result<bool> {
        let family = self.family;
        let ln_q = self.restricted_scan(&mut launch, Scan::Propose, rng)?;
        let (na, nb) = (
            family.count(&launch.with_i) as f64,
            family.count(&launch.with_j) as f64,
        );
        let (ln_gamma_c, evidence_c) = self.joint_terms(c);
        let ln_accept = -ln_q + tau.ln() + ln_gamma(na) + ln_gamma(nb) - ln_gamma_c
            + family.ln_evidence(&launch.with_i)
            + family.ln_evidence(&launch.with_j)
            - evidence_c;
        if !accept(ln_accept, rng) {
            return Ok(false);
        }
        self.set_class(c, launch.with_i);
        let new = Some(self.push_class(launch.with_j));
        for (&k, &side_i) in launch.members.iter().zip(&launch.side_i) {
            if !side_i {
                self.assignment[k] = new;
            }
        }
        self.assignment[j] = new;
        Ok(true)
    }

    /// The merge of classes `ci ∋ i` and `cj ∋ j`, its reverse probability from a forced
    /// restricted scan from the launch state, accepted or not; the two classes' terms are
    /// the log joint's, kept while the classes are unchanged.
    fn merge(
        &mut self,
        mut launch: Launch<F::Component>,
        (ci, cj): (usize, usize),
        j: usize,
        tau: f64,
        rng: &mut impl Rng,
    ) -> Result<bool> {
        let family = self.family;
        let current: Vec<bool> = launch
            .members
            .iter()
            .map(|&k| self.assignment[k] == Some(ci))
            .collect();
        let ln_q = self.restricted_scan(&mut launch, Scan::Reverse(&current), rng)?;
        let mut moved = Vec::with_capacity(family.count(&self.classes[cj]));
        moved.push(j);
        moved.extend(
            launch
                .members
                .iter()
                .filter(|&&k| self.assignment[k] == Some(cj)),
        );
        let mut merged = self.classes[ci].clone();
        let tasks: Vec<&F::Obs> = moved.iter().map(|&k| &self.obs[k]).collect();
        family.extend(&mut merged, &tasks)?;
        let both = (family.count(&self.classes[ci]) + family.count(&self.classes[cj])) as f64;
        let ((ln_gamma_i, evidence_i), (ln_gamma_j, evidence_j)) =
            (self.joint_terms(ci), self.joint_terms(cj));
        let ln_accept = ln_q - tau.ln() - ln_gamma_i - ln_gamma_j
            + ln_gamma(both)
            + family.ln_evidence(&merged)
            - evidence_i
            - evidence_j;
        if !accept(ln_accept, rng) {
            return Ok(false);
        }
        for &k in &moved {
            self.assignment[k] = Some(ci);
        }
        self.set_class(ci, merged);
        self.drop_class(cj);
        Ok(true)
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
        let side_i: Vec<bool> = members.iter().map(|_| rng.random::<bool>()).collect();
        let mut tasks = Vec::with_capacity(members.len() + 1);
        let mut side = |first: usize, with_i: bool| -> Result<F::Component> {
            tasks.clear();
            tasks.push(&self.obs[first]);
            tasks.extend(
                members
                    .iter()
                    .zip(&side_i)
                    .filter(|&(_, &s)| s == with_i)
                    .map(|(&k, _)| &self.obs[k]),
            );
            let mut class = self.family.empty();
            self.family.extend(&mut class, &tasks)?;
            Ok(class)
        };
        Ok(Launch {
            with_i: side(i, true)?,
            with_j: side(j, false)?,
            weighed: vec![None; members.len()],
            members,
            side_i,
            state: 0,
            scratch: Vec::new(),
        })
    }

    /// One restricted Gibbs scan over the launch state's members (each to i's or j's side,
    /// `∝ |side_{−k}| · p(obs_k | side_{−k})`), drawing the sides or forcing them (`scan`).
    /// Returns the log probability of the sides taken (0 for [`Scan::Launch`], which does
    /// not need it). Only a member that changes sides touches the components.
    fn restricted_scan(
        &self,
        launch: &mut Launch<F::Component>,
        scan: Scan<'_>,
        rng: &mut impl Rng,
    ) -> Result<f64> {
        let family = self.family;
        let mut ln_q = 0.0;
        for idx in 0..launch.members.len() {
            let obs = &self.obs[launch.members[idx]];
            let was_i = launch.side_i[idx];
            let choice = self.choice(launch, idx)?;
            let to_i = match scan {
                Scan::Reverse(sides) => sides[idx],
                Scan::Launch | Scan::Propose => choice.draw_first(rng.random::<f64>()),
            };
            if !matches!(scan, Scan::Launch) {
                ln_q += choice.ln_p(to_i);
            }
            if to_i != was_i {
                let (from, to) = if was_i {
                    (&mut launch.with_i, &mut launch.with_j)
                } else {
                    (&mut launch.with_j, &mut launch.with_i)
                };
                family.remove(from, obs)?;
                family.add(to, obs)?;
                launch.side_i[idx] = to_i;
                launch.state += 1;
            }
        }
        Ok(ln_q)
    }

    /// Member idx's choice between i's side and j's in the current launch state: reused if
    /// weighed in this state, else weighed and kept.
    fn choice(&self, launch: &mut Launch<F::Component>, idx: usize) -> Result<TwoWay> {
        if let Some((state, choice)) = launch.weighed[idx]
            && state == launch.state
        {
            return Ok(choice);
        }
        let k = launch.members[idx];
        let (own, other) = if launch.side_i[idx] {
            (&launch.with_i, &launch.with_j)
        } else {
            (&launch.with_j, &launch.with_i)
        };
        let (w_own, w_other) = self.side_weights(own, other, &self.obs[k], &mut launch.scratch)?;
        let (wi, wj) = if launch.side_i[idx] {
            (w_own, w_other)
        } else {
            (w_other, w_own)
        };
        if (wi - wj).is_nan() {
            return Err(Error::non_finite(format!(
                "split–merge weights of task {k}"
            )));
        }
        let choice = TwoWay::new(wi, wj);
        launch.weighed[idx] = Some((launch.state, choice));
        Ok(choice)
    }

    /// The restricted-scan weights `(w_own, w_other)` of a member of side `own`: its own
    /// side weighed as if it were removed (if the family cannot weigh it in place, it is
    /// removed from a copy), and the other side.
    fn side_weights(
        &self,
        own: &F::Component,
        other: &F::Component,
        obs: &F::Obs,
        scratch: &mut Vec<f64>,
    ) -> Result<(f64, f64)> {
        let family = self.family;
        let w_own = match family.ln_weight_own(own, obs, scratch) {
            Some(w) => w,
            None => {
                let mut without = own.clone();
                family.remove(&mut without, obs)?;
                family.ln_weight_join(&without, obs, scratch)
            }
        };
        Ok((w_own, family.ln_weight_join(other, obs, scratch)))
    }
}

/// Metropolis–Hastings: accept with probability `min(1, e^{ln_accept})`.
fn accept(ln_accept: f64, rng: &mut impl Rng) -> bool {
    ln_accept >= 0.0 || rng.random::<f64>().ln() < ln_accept
}

#[cfg(test)]
mod tests;
