//! Tests of `gibbs.rs`.

use super::*;
use crate::model::{ClassCov, ClassSums, FullFamily, Hyperprior, KnownCovFamily};
use crate::testing::variance_prior;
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
        assert!((run.sum_n - batch.sum_n).abs() < 1e-9 && (run.sum_q - batch.sum_q).abs() < 1e-9);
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
    let mut g = Gibbs::new(&family, &obs, &a).unwrap();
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
fn the_cached_log_joint_equals_a_rebuilt_states_after_every_move() {
    // The per-class terms are reused while a class keeps its stamp: after each sweep or
    // split–merge move (both change classes, drop and append them) the log joint must
    // equal that of a state built afresh from the assignment, whose terms are all new.
    let mut rng = ChaCha8Rng::seed_from_u64(66);
    let (d, m, tau) = (3, 24, 1.1);
    let p = prior(d);
    let obs = observations(m, d, &mut rng);
    let family = FullFamily::new(&p);
    let mut g = Gibbs::new(&family, &obs, &(0..m).collect::<Vec<_>>()).unwrap();
    let mut classes_seen = std::collections::BTreeSet::new();
    for round in 0..40 {
        if round % 2 == 0 {
            g.sweep(tau, &mut rng).unwrap();
        } else {
            g.split_merge(tau, &mut rng).unwrap();
        }
        classes_seen.insert(g.num_classes());
        let cached = g.log_joint(tau);
        let rebuilt = Gibbs::new(&family, &obs, &g.assignment())
            .unwrap()
            .log_joint(tau);
        assert!(
            (cached - rebuilt).abs() <= 1e-9 * rebuilt.abs().max(1.0),
            "round {round}: {cached} vs {rebuilt}"
        );
    }
    assert!(classes_seen.len() > 2, "K visited only {classes_seen:?}");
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

#[test]
fn canonical_labels_agree_for_small_and_large_labels() {
    // Labels below M take the table, any larger label the map: shifting every label by M
    // moves an assignment from one to the other and must not change the result.
    assert_eq!(canonical_labels(&[1, 3, 1, 0]), vec![0, 1, 0, 2]);
    assert_eq!(canonical_labels(&[]), Vec::<usize>::new());
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for m in 1..40 {
        let small: Vec<usize> = (0..m).map(|_| rng.random_range(0..m)).collect();
        let large: Vec<usize> = small.iter().map(|&c| c + m).collect();
        assert_eq!(
            canonical_labels(&small),
            canonical_labels(&large),
            "{small:?}"
        );
        let labels = canonical_labels(&small);
        for (t, &c) in labels.iter().enumerate() {
            assert!(c <= labels[..t].iter().copied().max().map_or(0, |v| v + 1));
        }
    }
}
