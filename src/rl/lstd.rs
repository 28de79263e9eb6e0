//! LSTD statistics of a task's samples under the policy being evaluated (docs/model.md §1, §8),
//! for any block feature map, and the plain LSTD-Q solution of `lspi` (§11).
//!
//! φ(s, a) has only one active block of B entries, so each sample touches a B×B block of `C`
//! and at most two B×B blocks of `A`; the feature blocks come precomputed
//! ([`FeaturedSamples`]).

use nalgebra::{DMatrix, DVector};
use rand::Rng;

use crate::error::{Error, Result};
use crate::math::min_norm_solve;
use crate::model::LstdMoments;
use crate::rl::policy::Policy;
use crate::rl::transitions::FeaturedSamples;

/// The discount γ = 0.9 of the pendulum experiment (docs/model.md §8).
pub const DISCOUNT: f64 = 0.9;

/// `a'_n = π(s'_n)` for every sample. A random policy draws one action per sample,
/// absorbing or not, so the draws stay aligned with the samples (prefix-stable).
pub fn next_actions(samples: &FeaturedSamples, policy: &Policy, rng: &mut impl Rng) -> Vec<usize> {
    (0..samples.len())
        .map(|i| policy.action(samples.next_block(i), samples.actions(), rng))
        .collect()
}

/// The LSTD moments of the samples with next actions `next`.
///
/// # Formula
///
/// `ψ_n = φ(s_n, a_n) − γ φ(s'_n, a'_n)`, or `φ(s_n, a_n)` when `s'_n` is absorbing
/// (docs/model.md §1); `C = Σ φ_n φ_nᵀ`, `A = Σ φ_n ψ_nᵀ`, `b = Σ φ_n r_n`.
pub fn lstd_moments(samples: &FeaturedSamples, next: &[usize], gamma: f64) -> Result<LstdMoments> {
    if next.len() != samples.len() {
        return Err(Error::invalid(
            "next_actions",
            format!("{} actions for {} samples", next.len(), samples.len()),
        ));
    }
    let (d, block_len) = (samples.dim(), samples.block_len());
    // Row-major d×d accumulators: entry (i, j) at i·d + j.
    let mut c = vec![0.0; d * d];
    let mut a = vec![0.0; d * d];
    let mut b = vec![0.0; d];
    for (n, &next_action) in next.iter().enumerate() {
        let phi = samples.block(n);
        let row0 = block_len * samples.action(n);
        let reward = samples.reward(n);
        for (i, &p) in phi.iter().enumerate() {
            b[row0 + i] += p * reward;
            let at = (row0 + i) * d + row0;
            let (c_row, a_row) = (&mut c[at..at + block_len], &mut a[at..at + block_len]);
            for ((c, a), &q) in c_row.iter_mut().zip(a_row.iter_mut()).zip(phi) {
                *c += p * q;
                *a += p * q;
            }
        }
        if !samples.is_absorbing(n) {
            let next_phi = samples.next_block(n);
            let col0 = block_len * next_action;
            for (i, &p) in phi.iter().enumerate() {
                let at = (row0 + i) * d + col0;
                for (entry, &f) in a[at..at + block_len].iter_mut().zip(next_phi) {
                    *entry -= gamma * p * f;
                }
            }
        }
    }
    Ok(LstdMoments {
        c: DMatrix::from_row_slice(d, d, &c),
        a: DMatrix::from_row_slice(d, d, &a),
        b: DVector::from_vec(b),
        n: samples.len(),
    })
}

/// Plain LSTD-Q weights (Lagoudakis & Parr 2003; docs/model.md §11): the evaluation step of
/// `lspi`, and the MSE reference of §8.9.
///
/// # Formula
///
/// `w = A⁺ b`, the minimum-norm least-squares solution of `A w = b` with `A = Σ φ_n ψ_nᵀ`,
/// `b = Σ φ_n r_n`: by SVD, singular values below 10⁻¹⁰ of the largest dropped, no ridge.
/// With tabular features and exact transition frequencies it is `Q^π` itself.
pub fn lstd_weights(moments: &LstdMoments) -> Result<DVector<f64>> {
    min_norm_solve(&moments.a, &moments.b, "LSTD weights")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::PendulumParams;
    use crate::model::{NoiseModel, TaskStats, Transitions};
    use crate::rl::features::{FEATURE_DIM, feature_vector};
    use crate::rl::rbf::RbfFeatures;
    use crate::rl::samples::{Transition, collect_samples};
    use crate::rl::transitions::TaskTransitions;
    use crate::rl::{Purpose, stream_rng};

    fn pendulum(n: usize) -> Vec<Transition> {
        collect_samples(
            &PendulumParams::NOMINAL,
            n,
            &mut stream_rng(3, 0, Purpose::Samples),
        )
    }

    fn featured(s: &[Transition]) -> FeaturedSamples {
        FeaturedSamples::new(
            &TaskTransitions::from_pendulum(s),
            &RbfFeatures::lagoudakis_parr(),
        )
        .unwrap()
    }

    /// The sparse accumulation equals the dense statistics of the model layer.
    #[test]
    fn sparse_moments_equal_dense_transitions() {
        let s = pendulum(60);
        let next = next_actions(
            &featured(&s),
            &Policy::Random,
            &mut stream_rng(3, 0, Purpose::RandomNextActions),
        );
        let sparse = lstd_moments(&featured(&s), &next, DISCOUNT)
            .unwrap()
            .stats()
            .unwrap();
        let rows = |f: &dyn Fn(usize) -> DVector<f64>| {
            DMatrix::from_fn(s.len(), FEATURE_DIM, |r, c| f(r)[c])
        };
        let t = Transitions {
            features: rows(&|r| feature_vector(s[r].state, s[r].action)),
            next_features: rows(&|r| feature_vector(s[r].next_state, next[r])),
            absorbing: s.iter().map(|t| t.absorbing).collect(),
            rewards: DVector::from_iterator(s.len(), s.iter().map(|t| t.reward)),
        };
        let dense = TaskStats::from_transitions(&t, DISCOUNT, NoiseModel::Lstd).unwrap();
        assert!((&sparse.gram - &dense.gram).norm() < 1e-9 * dense.gram.norm());
        assert!((&sparse.cross - &dense.cross).norm() < 1e-9 * (1.0 + dense.cross.norm()));
        assert!((sparse.energy - dense.energy).abs() < 1e-9 * (1.0 + dense.energy));
    }

    /// Under the `lstd` noise model the maximum-likelihood weights of a task's statistics,
    /// `G⁺ g`, are its LSTD-Q weights (docs/model.md §10.15): N = 400 samples make `A` and
    /// `C` invertible.
    #[test]
    fn maximum_likelihood_weights_of_the_stats_are_the_lstd_weights() {
        let s = pendulum(400);
        let next = next_actions(
            &featured(&s),
            &Policy::Random,
            &mut stream_rng(3, 0, Purpose::RandomNextActions),
        );
        let moments = lstd_moments(&featured(&s), &next, DISCOUNT).unwrap();
        let lstd = lstd_weights(&moments).unwrap();
        let ml = moments.stats().unwrap().ml_weights().unwrap();
        assert!(lstd.amax() > 1.0, "a non-trivial solution: {}", lstd.amax());
        assert!(
            (&ml - &lstd).norm() < 1e-6 * lstd.norm(),
            "ML {ml} vs LSTD {lstd}"
        );
    }

    /// A two-state, two-action MDP with one-hot features φ(s, a) = e_{2s+a}: action 0
    /// stays, action 1 switches; rewards r(0,·) = (0, 1), r(1,·) = (2, 0); staying in state 1
    /// lands in state 0 or 1 with probability ½ each (two samples, one per outcome). Under π
    /// = (switch, stay), by hand with γ = 0.9: V1 = 2 + γ(V0 + V1)/2 and V0 = 1 + γ V1 give
    /// V1 = 2.45/0.145 = 490/29, V0 = 470/29, so Q = (γ V0, V0, V1, γ V0) = (423, 470, 490,
    /// 423)/29.
    fn two_state_chain(absorbing_from_state_1: bool) -> LstdMoments {
        let gamma = 0.9;
        let e = |i: usize| DVector::from_fn(4, |k, _| (k == i) as u8 as f64);
        let policy = [1, 0];
        let feature = |s: usize, a: usize| e(2 * s + a);
        // (s, a, r, s') with the switch/stay moves; state 1 "stay" once to each state.
        let samples = [
            (0, 0, 0.0, 0),
            (0, 1, 1.0, 1),
            (1, 0, 2.0, 1),
            (1, 0, 2.0, 0),
            (1, 1, 0.0, 0),
        ];
        let mut m = LstdMoments::zeros(4);
        for (s, a, r, next) in samples {
            let phi = feature(s, a);
            let psi = if absorbing_from_state_1 && s == 1 {
                phi.clone()
            } else {
                &phi - gamma * feature(next, policy[next])
            };
            m.push(&phi, &psi, r);
        }
        m
    }

    #[test]
    fn lstd_q_is_the_hand_solved_q_of_a_two_state_chain() {
        let w = lstd_weights(&two_state_chain(false)).unwrap();
        let q = [423.0, 470.0, 490.0, 423.0].map(|x| x / 29.0);
        for (k, (got, want)) in w.iter().zip(q).enumerate() {
            assert!(
                (got - want).abs() < 1e-12 * want,
                "Q[{k}] = {got}, want {want}"
            );
        }
        // Every transition out of state 1 absorbing: Q(1, ·) = r(1, ·) = (2, 0), and then
        // Q(0, 0) = γ Q(0, 1), Q(0, 1) = 1 + γ Q(1, 0) = 2.8.
        let w = lstd_weights(&two_state_chain(true)).unwrap();
        let q = [0.9 * 2.8, 2.8, 2.0, 0.0];
        for (k, (got, want)) in w.iter().zip(q).enumerate() {
            assert!((got - want).abs() < 1e-12, "Q[{k}] = {got}, want {want}");
        }
    }

    /// A pair never sampled leaves a zero row in `A`: its weight is 0 (minimum norm) and
    /// the others are still the Q-values of the sampled part.
    #[test]
    fn an_unsampled_pair_gets_zero_weight_and_the_rest_stays_exact() {
        let m = two_state_chain(true);
        let mut padded = LstdMoments::zeros(5);
        padded.a.view_mut((0, 0), (4, 4)).copy_from(&m.a);
        padded.b.rows_mut(0, 4).copy_from(&m.b);
        let w = lstd_weights(&padded).unwrap();
        assert!(w[4].abs() < 1e-12, "{w}");
        assert!((w[1] - 2.8).abs() < 1e-12, "{w}");
    }

    #[test]
    fn stats_stay_finite_with_an_action_never_sampled() {
        let s: Vec<Transition> = pendulum(200)
            .into_iter()
            .filter(|t| t.action != 2)
            .collect();
        let s = featured(&s);
        let next = vec![0; s.len()];
        let m = lstd_moments(&s, &next, DISCOUNT).unwrap();
        assert!(m.c.rows(20, 10).iter().all(|&v| v == 0.0));
        let stats = m.stats().unwrap();
        stats.validate("stats").unwrap();
        assert!(lstd_weights(&m).unwrap().iter().all(|v| v.is_finite()));
        assert!(lstd_moments(&s, &[0], DISCOUNT).is_err());
    }
}
