//! Tests of `averaging.rs`.

use super::*;

fn draws(list: &[&[usize]]) -> KeptDraws {
    let mut kept = KeptDraws::new();
    for d in list {
        kept.push(d);
    }
    kept
}

#[test]
fn co_clustering_counts_pairs_over_draws() {
    let kept = draws(&[&[0, 0, 1], &[3, 3, 3], &[1, 0, 0], &[0, 0, 1]]);
    assert_eq!(kept.len(), 4);
    assert_eq!(kept.distinct().count(), 3);
    let p = kept.co_clustering();
    let expected =
        DMatrix::from_row_slice(3, 3, &[1.0, 0.75, 0.25, 0.75, 1.0, 0.5, 0.25, 0.5, 1.0]);
    assert_eq!(p, expected);
    assert_eq!(kept.last_draw(), Some(&[0, 0, 1][..]));
}

#[test]
fn binder_picks_the_draw_closest_to_the_pairwise_posterior() {
    // Four tasks; {0,1} are together in 4 of 5 draws, {2,3} in 3 of 5, and {0,1,2,3}
    // only once. P: p01 = 0.8, p23 = 0.6, p02 = p03 = p12 = p13 = 0.2.
    // Loss of {01}{23}: 0.2 + 0.4 + 4·0.2 = 1.4; of {01}{2}{3}: 0.2 + 0.6 + 0.8 = 1.6;
    // of {0123}: 0.2 + 0.4 + 4·0.8 = 3.8; of {0}{1}{23}: 0.8 + 0.4 + 0.8 = 2.0.
    let kept = draws(&[
        &[0, 1, 2, 2],
        &[0, 0, 1, 2],
        &[0, 0, 0, 0],
        &[0, 0, 1, 1],
        &[0, 0, 1, 2],
    ]);
    let (point, loss) = kept.binder_point().unwrap();
    assert_eq!(point, &[0, 0, 1, 1]);
    assert!((loss - 1.4).abs() < 1e-12, "{loss}");
    assert!((kept.binder_loss(&[0, 0, 1, 2]) - 1.6).abs() < 1e-12);
    assert!((kept.binder_loss(&[0, 0, 0, 0]) - 3.8).abs() < 1e-12);
    assert!((kept.binder_loss(&[0, 1, 2, 2]) - 2.0).abs() < 1e-12);
    assert_eq!(
        kept.point(PointPartition::LastDraw),
        Some(&[0, 0, 1, 2][..])
    );
}

#[test]
fn binder_ties_go_to_the_earliest_draw() {
    let kept = draws(&[&[0, 1], &[0, 0]]);
    assert_eq!(kept.binder_point().unwrap().0, &[0, 1]);
    let kept = draws(&[&[0, 0], &[0, 1]]);
    assert_eq!(kept.binder_point().unwrap().0, &[0, 0]);
}

/// `n` random draws of `m` tasks in at most `k` classes (raw labels).
fn random_draws(n: usize, m: usize, k: usize, seed: u64) -> Vec<Vec<usize>> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| (0..m).map(|_| rng.random_range(0..k)).collect())
        .collect()
}

#[test]
fn binder_by_contingency_equals_binder_by_pair_counts() {
    for seed in 0..40 {
        let (m, k) = (1 + seed as usize % 9, 1 + seed as usize % 4);
        let list = random_draws(1 + seed as usize % 7, m, k, seed);
        let mut kept = KeptDraws::new();
        for (i, d) in list.iter().enumerate() {
            // Repeats give weights > 1.
            for _ in 0..1 + i % 3 {
                kept.push(d);
            }
        }
        let by_pairs = kept.binder_counts_by_pairs();
        assert_eq!(kept.binder_counts_by_contingency(), by_pairs, "seed {seed}");
        let counts = kept.pair_counts();
        for c in random_draws(3, m, k + 1, seed + 1000) {
            let expected = binder_counts(&canonical_labels(&c), &counts, kept.len());
            assert_eq!(kept.binder_counts_of(&c), expected as u128, "seed {seed}");
        }
    }
}

/// The draws `offer` keeps of `list` (sweep s = index + 1).
fn offered(list: &[Vec<usize>], thin: usize, budget: usize) -> KeptDraws {
    let settings = AveragingSettings {
        burn_in: 0.25,
        thin,
        point: PointPartition::Binder,
    };
    let mut kept = KeptDraws::for_sweeps(&settings, list.len()).with_label_budget(budget);
    for (s, d) in list.iter().enumerate() {
        kept.offer(s + 1, d);
    }
    kept
}

#[test]
fn within_the_budget_offer_keeps_the_scheduled_sweeps() {
    let list = random_draws(40, 6, 3, 7);
    let settings = AveragingSettings {
        burn_in: 0.25,
        thin: 3,
        point: PointPartition::Binder,
    };
    let mut pushed = KeptDraws::new();
    for (s, d) in list.iter().enumerate() {
        if settings.keeps(s + 1, list.len()) {
            pushed.push(d);
        }
    }
    let kept = offered(&list, 3, KEPT_LABEL_BUDGET);
    assert_eq!(kept.thin_used(), 3);
    assert_eq!(kept.len(), pushed.len());
    assert!(kept.distinct().eq(pushed.distinct()));
    assert_eq!(kept.last_draw(), Some(&canonical_labels(&list[39])[..]));
}

#[test]
fn past_the_budget_the_thinning_doubles_as_if_from_the_start() {
    // 40 sweeps, 30 kept after burn-in, nearly all distinct: a budget of 8 partitions of
    // 6 tasks forces Δ = 1 → 2 → 4 (8 sweeps kept).
    let list = random_draws(40, 6, 3, 11);
    let kept = offered(&list, 1, 8 * 6);
    assert_eq!(kept.thin_used(), 4);
    let fresh = offered(&list, 4, 8 * 6);
    assert_eq!(fresh.thin_used(), 4);
    assert_eq!(kept, fresh);
    assert_eq!(kept.len(), 8);
    assert!(kept.distinct().count() <= 8);
    assert_eq!(kept.binder_point(), fresh.binder_point());
    // A budget below one partition still keeps the last sweep.
    let last = offered(&list, 1, 1);
    assert_eq!(last.len(), 1);
    assert_eq!(last.last_draw(), Some(&canonical_labels(&list[39])[..]));
}

#[test]
fn kept_sweeps_follow_burn_in_and_thinning_and_include_the_last() {
    let s = AveragingSettings {
        burn_in: 0.5,
        thin: 3,
        point: PointPartition::Binder,
    };
    let kept: Vec<usize> = (1..=10).filter(|&k| s.keeps(k, 10)).collect();
    assert_eq!(kept, vec![7, 10]);
    let every = AveragingSettings {
        burn_in: 0.0,
        thin: 1,
        ..s
    };
    assert_eq!((1..=4).filter(|&k| every.keeps(k, 4)).count(), 4);
    let last = AveragingSettings {
        thin: usize::MAX,
        ..s
    };
    assert_eq!(
        (1..=4).filter(|&k| last.keeps(k, 4)).collect::<Vec<_>>(),
        [4]
    );
    assert!(AveragingSettings { burn_in: 1.0, ..s }.validate().is_err());
    assert!(AveragingSettings { thin: 0, ..s }.validate().is_err());
}
