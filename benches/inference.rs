//! Criterion benchmarks of the inference hot loops: one Gibbs sweep at d = 30,
//! M = 100, K ≈ 4; one EM iteration at d = 30, M = 100; the sweep at d ∈ {10, 30, 60}.
//!
//! Two sweeps are measured: "cold", from a state whose weight caches are empty, so every
//! (task, class) predictive is computed — the O(M·K·d²) cost, as after each EM step — and
//! "settled", the steady state of a long chain whose classes no longer change.

use bmtl::inference::{GibbsState, e_step, m_step, objective};
use bmtl::model::{Hyperprior, TaskStats};
use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const TASKS: usize = 100;
const CLASSES: usize = 4;

/// ŵ of `TASKS` tasks in `CLASSES` well-separated clusters, with n and q, so K stays ≈ 4.
fn observations(d: usize, rng: &mut ChaCha8Rng) -> (Vec<DVector<f64>>, Vec<f64>, Vec<f64>) {
    let centres: Vec<DVector<f64>> = (0..CLASSES)
        .map(|_| DVector::from_fn(d, |_, _| 10.0 * rng.sample::<f64, _>(StandardNormal)))
        .collect();
    let w = (0..TASKS)
        .map(|m| {
            &centres[m % CLASSES]
                + DVector::from_fn(d, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal))
        })
        .collect();
    (
        w,
        vec![50.0; TASKS],
        (0..TASKS).map(|_| rng.random_range(40.0..60.0)).collect(),
    )
}

fn prior(d: usize) -> Hyperprior {
    Hyperprior::isotropic(d, 0.01, d as f64, 1.0, 2.0, 1.0).expect("valid prior")
}

fn sweep(c: &mut Criterion) {
    for (name, settled) in [
        ("gibbs_sweep_cold_M100_K4", false),
        ("gibbs_sweep_settled_M100_K4", true),
    ] {
        let mut group = c.benchmark_group(name);
        for d in [10, 30, 60] {
            let mut rng = ChaCha8Rng::seed_from_u64(d as u64);
            let p = prior(d);
            let (w, n, q) = observations(d, &mut rng);
            let truth: Vec<usize> = (0..TASKS).map(|m| m % CLASSES).collect();
            let fresh = GibbsState::new(&p, w, n, q, &truth).expect("state");
            let mut state = fresh.clone();
            group.bench_with_input(BenchmarkId::from_parameter(d), &d, |b, _| {
                if settled {
                    b.iter(|| state.sweep(2.0, &mut rng).expect("sweep"));
                } else {
                    b.iter_batched_ref(
                        || fresh.clone(),
                        |s| s.sweep(2.0, &mut rng).expect("sweep"),
                        BatchSize::SmallInput,
                    );
                }
            });
            assert!(
                (3..=5).contains(&state.num_classes()),
                "K drifted to {}",
                state.num_classes()
            );
        }
        group.finish();
    }
}

fn em_iteration(c: &mut Criterion) {
    let d = 30;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let stats: Vec<TaskStats> = (0..TASKS)
        .map(|_| {
            let x = DMatrix::from_fn(60, d, |_, _| rng.random_range(-1.0..1.0));
            let y = DVector::from_fn(60, |_, _| rng.random_range(-1.0..1.0));
            TaskStats::from_regression(&x, &y).expect("stats")
        })
        .collect();
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let p = prior(d);
    let start = p.mode().prepare().expect("mode");
    let posts = e_step(&refs, &start).expect("e-step");
    c.bench_function("em_iteration_d30_M100", |b| {
        b.iter(|| {
            let params = m_step(&refs, &posts, &p);
            let prepared = params.prepare().expect("prepare");
            let next = e_step(&refs, &prepared).expect("e-step");
            objective(&next, &p, &prepared)
        })
    });
}

criterion_group!(benches, sweep, em_iteration);
criterion_main!(benches);
