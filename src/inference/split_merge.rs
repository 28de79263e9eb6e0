//! Split–merge moves for the Gibbs sampler (Jain & Neal 2004, "A Split-Merge Markov Chain
//! Monte Carlo Procedure for the Dirichlet Process Mixture Model", J. Comp. Graph. Stat.
//! 13(1); the conjugate version with restricted Gibbs scans; docs/model.md §10.4).
//!
//! Written against [`ComponentFamily`] only (evidence and predictive), so every family gets
//! them. Interleaved with Gibbs sweeps they let the chain leave a merged state in one move.

use rand::Rng;

use crate::error::{Error, Result};
use crate::inference::gibbs::Gibbs;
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
        let members: Vec<usize> = (0..m)
            .filter(|&k| {
                k != i
                    && k != j
                    && (self.assignment[k] == Some(ci) || self.assignment[k] == Some(cj))
            })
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
            self.set_class(ci, launch.with_i);
            let new = Some(self.push_class(launch.with_j));
            for (&k, &side_i) in launch.members.iter().zip(&launch.side_i) {
                if !side_i {
                    self.assignment[k] = new;
                }
            }
            self.assignment[j] = new;
            Ok(true)
        } else {
            let current: Vec<bool> = launch
                .members
                .iter()
                .map(|&k| self.assignment[k] == Some(ci))
                .collect();
            let ln_q = self.restricted_scan(&mut launch, Some(&current), rng)?;
            let mut merged = self.classes[ci].clone();
            let mut moved = vec![j];
            moved.extend(
                launch
                    .members
                    .iter()
                    .filter(|&&k| self.assignment[k] == Some(cj)),
            );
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
                self.assignment[k] = Some(ci);
            }
            self.set_class(ci, merged);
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
    /// sides taken. A member's own side is weighed in place
    /// ([`ComponentFamily::ln_weight_own`]), so only a member that changes sides touches
    /// the components.
    fn restricted_scan(
        &self,
        launch: &mut Launch<F::Component>,
        forced: Option<&[bool]>,
        rng: &mut impl Rng,
    ) -> Result<f64> {
        let family = self.family;
        let mut scratch = Vec::new();
        let mut ln_q = 0.0;
        for (idx, &k) in launch.members.iter().enumerate() {
            let obs = &self.obs[k];
            let was_i = launch.side_i[idx];
            let (wi, wj) = self.side_weights(launch, was_i, obs, &mut scratch)?;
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
            if to_i != was_i {
                let (from, to) = if was_i {
                    (&mut launch.with_i, &mut launch.with_j)
                } else {
                    (&mut launch.with_j, &mut launch.with_i)
                };
                family.remove(from, obs)?;
                family.add(to, obs)?;
                launch.side_i[idx] = to_i;
            }
        }
        Ok(ln_q)
    }

    /// The restricted-scan weights `(w_i, w_j)` of a member on i's side (`was_i`) or j's,
    /// its own side weighed as if it were removed; if the family cannot weigh it in place,
    /// it is removed from a copy.
    fn side_weights(
        &self,
        launch: &Launch<F::Component>,
        was_i: bool,
        obs: &F::Obs,
        scratch: &mut Vec<f64>,
    ) -> Result<(f64, f64)> {
        let family = self.family;
        let (own, other) = if was_i {
            (&launch.with_i, &launch.with_j)
        } else {
            (&launch.with_j, &launch.with_i)
        };
        let w_own = match family.ln_weight_own(own, obs, scratch) {
            Some(w) => w,
            None => {
                let mut without = own.clone();
                family.remove(&mut without, obs)?;
                family.ln_weight_join(&without, obs, scratch)
            }
        };
        let w_other = family.ln_weight_join(other, obs, scratch);
        Ok(if was_i {
            (w_own, w_other)
        } else {
            (w_other, w_own)
        })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ClassCov, FullFamily, Hyperprior, KnownCovFamily, TaskObs};
    use crate::testing::{all_partitions, variance_prior};
    use nalgebra::{DMatrix, DVector};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use std::collections::HashMap;

    /// Four tasks in two loose pairs (as the paper sampler's enumeration test).
    fn four_tasks() -> Vec<TaskObs> {
        let w = [[0.0, 0.2], [0.4, 0.0], [1.6, 1.2], [1.9, 1.7]];
        let n = [6.0, 8.0, 6.0, 10.0];
        let q = [5.0, 9.0, 4.0, 12.0];
        (0..4)
            .map(|t| TaskObs {
                w: DVector::from_row_slice(&w[t]),
                n: n[t],
                q: q[t],
            })
            .collect()
    }

    /// Total variation between the chain's visits and the exact posterior over the 15
    /// partitions; `sweeps` Gibbs sweeps per draw (0 = split–merge only), `moves`
    /// split–merge attempts per draw.
    fn tv_to_exact<F: ComponentFamily>(family: &F, sweeps: usize, moves: usize, seed: u64) -> f64 {
        let obs = four_tasks();
        let tau = 1.3;
        let partitions = all_partitions(4);
        assert_eq!(partitions.len(), 15);
        let ln_joint: Vec<f64> = partitions
            .iter()
            .map(|a| Gibbs::new(family, &obs, a).unwrap().log_joint(tau))
            .collect();
        let z = crate::math::ln_sum_exp(&ln_joint);
        let exact: Vec<f64> = ln_joint.iter().map(|l| (l - z).exp()).collect();
        assert!(
            exact.iter().cloned().fold(0.0, f64::max) < 0.6,
            "posterior too peaked to test: {exact:?}"
        );
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = Gibbs::new(family, &obs, &[0, 0, 0, 0]).unwrap();
        let (burn_in, draws) = (500, 40_000);
        let mut counts: HashMap<Vec<usize>, usize> = HashMap::new();
        for s in 0..burn_in + draws {
            for _ in 0..sweeps {
                g.sweep(tau, &mut rng).unwrap();
            }
            for _ in 0..moves {
                g.split_merge(tau, &mut rng).unwrap();
            }
            if s >= burn_in {
                *counts.entry(g.assignment()).or_default() += 1;
            }
        }
        partitions
            .iter()
            .zip(&exact)
            .map(|(a, pr)| (counts.get(a).copied().unwrap_or(0) as f64 / draws as f64 - pr).abs())
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn every_family_matches_exact_posterior_by_enumeration() {
        // For every family: Gibbs sweeps alone, Gibbs with split–merge, and split–merge
        // alone (which checks the Metropolis–Hastings ratio itself: a wrong proposal
        // probability biases it). 40 000 draws; the Monte Carlo TV over 15 states is ≈ 0.01
        // for independent draws, and 0.03 leaves room for the chains' autocorrelation.
        let p = Hyperprior::isotropic(2, 1.0, 3.0, 1.0, 2.0, 1.0).unwrap();
        let cov = DMatrix::from_row_slice(2, 2, &[0.6, 0.1, 0.1, 0.4]);
        let known = KnownCovFamily::new(&p, &cov).unwrap();
        let diag = variance_prior(&p, ClassCov::Diag).variance_family();
        let iso = variance_prior(&p, ClassCov::Iso).variance_family();
        let full = FullFamily::new(&p);
        for (i, (sweeps, moves)) in [(1, 0), (1, 1), (0, 3)].into_iter().enumerate() {
            let seed = 100 + 10 * i as u64;
            let tvs = [
                ("full", tv_to_exact(&full, sweeps, moves, seed)),
                ("diag", tv_to_exact(&diag, sweeps, moves, seed + 1)),
                ("iso", tv_to_exact(&iso, sweeps, moves, seed + 2)),
                ("tied", tv_to_exact(&known, sweeps, moves, seed + 3)),
            ];
            for (family, tv) in tvs {
                assert!(
                    tv < 0.03,
                    "{family}, {sweeps} sweeps + {moves} split–merge: total variation {tv}"
                );
            }
        }
    }

    /// Twelve tasks in three tight, well-separated clusters of weights (d = 3).
    fn three_clusters() -> Vec<TaskObs> {
        let centres = [[4.0, 0.0, -4.0], [-4.0, 4.0, 0.0], [0.0, -4.0, 4.0]];
        (0..12)
            .map(|t| TaskObs {
                w: DVector::from_fn(3, |i, _| {
                    centres[t % 3][i] + 0.05 * ((t * 7 + i * 3) % 5) as f64
                }),
                n: 0.0,
                q: 0.0,
            })
            .collect()
    }

    /// Sweeps until K = 3 from the one-class state (`None` if not within `limit`).
    fn sweeps_to_three<F: ComponentFamily>(
        family: &F,
        moves: usize,
        seed: u64,
        limit: usize,
    ) -> Option<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = Gibbs::new(family, &three_clusters(), &[0; 12]).unwrap();
        for sweep in 1..=limit {
            g.sweep(1.0, &mut rng).unwrap();
            for _ in 0..moves {
                g.split_merge(1.0, &mut rng).unwrap();
            }
            if g.num_classes() == 3 {
                return Some(sweep);
            }
        }
        None
    }

    #[test]
    fn split_merge_leaves_the_one_class_state() {
        // Σ0 = 0.1·I, k0 = 1e-6: tight classes with free means, so the three clusters are
        // overwhelmingly more probable than one class (checked below). Plain Gibbs must move
        // tasks one by one into a new class, whose predictive under ψ0 (class mean spread
        // ≈ 1e5) is tiny next to the merged class's; split–merge proposes the split directly.
        // Measured (seeds 0..5, diag and full): with 5 attempts per sweep K = 3 after 1–2
        // sweeps; plain Gibbs stays at K = 1 for all 200 sweeps.
        let p = Hyperprior::isotropic(3, 1e-6, 4.0, 0.1, 2.0, 1.0).unwrap();
        let truth: Vec<usize> = (0..12).map(|t| t % 3).collect();
        let diag = variance_prior(&p, ClassCov::Diag).variance_family();
        let full = FullFamily::new(&p);
        for (one, three) in [
            (
                Gibbs::new(&diag, &three_clusters(), &[0; 12])
                    .unwrap()
                    .log_joint(1.0),
                Gibbs::new(&diag, &three_clusters(), &truth)
                    .unwrap()
                    .log_joint(1.0),
            ),
            (
                Gibbs::new(&full, &three_clusters(), &[0; 12])
                    .unwrap()
                    .log_joint(1.0),
                Gibbs::new(&full, &three_clusters(), &truth)
                    .unwrap()
                    .log_joint(1.0),
            ),
        ] {
            assert!(three > one + 20.0, "{three} vs {one}");
        }
        for family_kind in 0..2 {
            for seed in 0..5 {
                let (with, without) = if family_kind == 0 {
                    let f = variance_prior(&p, ClassCov::Diag).variance_family();
                    (
                        sweeps_to_three(&f, 5, seed, 30),
                        sweeps_to_three(&f, 0, seed, 200),
                    )
                } else {
                    let f = FullFamily::new(&p);
                    (
                        sweeps_to_three(&f, 5, seed, 30),
                        sweeps_to_three(&f, 0, seed, 200),
                    )
                };
                println!(
                    "family {family_kind} seed {seed}: split–merge {with:?}, Gibbs {without:?}"
                );
                assert!(with.is_some_and(|s| s <= 5), "split–merge: {with:?}");
                assert!(without.is_none(), "plain Gibbs: {without:?}");
            }
        }
    }
}
