//! Tests of `split_merge.rs`.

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
            println!("family {family_kind} seed {seed}: split–merge {with:?}, Gibbs {without:?}");
            assert!(with.is_some_and(|s| s <= 5), "split–merge: {with:?}");
            assert!(without.is_none(), "plain Gibbs: {without:?}");
        }
    }
}

/// Checks every choice the launch keeps for its current state against weighing afresh;
/// returns how many it keeps.
fn check_kept_choices<F: ComponentFamily>(
    g: &Gibbs<'_, F>,
    launch: &mut Launch<F::Component>,
) -> usize {
    let mut kept = 0;
    for idx in 0..launch.members.len() {
        let Some((state, choice)) = launch.weighed[idx] else {
            continue;
        };
        if state != launch.state {
            continue;
        }
        launch.weighed[idx] = None;
        let fresh = g.choice(launch, idx).unwrap();
        assert_eq!(format!("{choice:?}"), format!("{fresh:?}"), "member {idx}");
        kept += 1;
    }
    kept
}

#[test]
fn kept_choices_equal_choices_weighed_afresh_for_every_family() {
    // The launch reuses a member's choice while no member has changed sides since it was
    // weighed; after every kind of scan, each choice it would reuse must be the one
    // weighing the current components gives, to the bit.
    let p = Hyperprior::isotropic(3, 1e-6, 4.0, 0.1, 2.0, 1.0).unwrap();
    let cov = DMatrix::from_row_slice(3, 3, &[0.3, 0.05, 0.0, 0.05, 0.2, 0.0, 0.0, 0.0, 0.4]);
    let tied = KnownCovFamily::new(&p, &cov).unwrap();
    let diag = variance_prior(&p, ClassCov::Diag).variance_family();
    let full = FullFamily::new(&p);
    fn run<F: ComponentFamily>(family: &F, seed: u64) -> usize {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = Gibbs::new(family, &three_clusters(), &[0; 12]).unwrap();
        let mut launch = g.launch(0, 1, (2..12).collect(), &mut rng).unwrap();
        let mut kept = 0;
        for _ in 0..LAUNCH_SCANS {
            g.restricted_scan(&mut launch, Scan::Launch, &mut rng)
                .unwrap();
            kept += check_kept_choices(&g, &mut launch);
        }
        g.restricted_scan(&mut launch, Scan::Propose, &mut rng)
            .unwrap();
        kept += check_kept_choices(&g, &mut launch);
        let flipped: Vec<bool> = launch.side_i.iter().map(|s| !s).collect();
        g.restricted_scan(&mut launch, Scan::Reverse(&flipped), &mut rng)
            .unwrap();
        kept + check_kept_choices(&g, &mut launch)
    }
    for seed in 0..4 {
        for (name, kept) in [
            ("tied", run(&tied, seed)),
            ("diag", run(&diag, seed)),
            ("full", run(&full, seed)),
        ] {
            assert!(
                kept > 10,
                "{name}, seed {seed}: only {kept} kept choices checked"
            );
        }
    }
}
