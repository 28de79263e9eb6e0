//! Criterion benchmarks of the inference hot loops: one Gibbs sweep at d = 30, M = 100,
//! K ≈ 4, for the paper's full family and for the tied family of `--model extended`; the
//! full family's sweep at d ∈ {10, 30, 60}; one split–merge attempt at d = 30, M = 100 for
//! both families; one EM iteration at d = 30, M = 100.
//!
//! Two sweeps are measured: "cold", from a state whose weight caches are empty, so every
//! (task, class) predictive is computed — the O(M·K·d²) cost, as after each EM step — and
//! "settled", the steady state of a long chain whose classes no longer change.
//!
//! A split–merge attempt is measured on the chain at the true four classes: a random pair,
//! so a quarter of the attempts propose splitting a class of 25 and the rest merging two,
//! each with its launch and restricted scans (nearly all rejected, so the state stays put).

use bmtl::inference::{Gibbs, e_step, m_step, objective};
use bmtl::model::{
    ClassParams, ComponentFamily, FullFamily, Hyperprior, KnownCovFamily, ModelPrior,
    ModelSettings, TaskObs, TaskStats,
};
use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

const TASKS: usize = 100;
const CLASSES: usize = 4;

/// ŵ of `TASKS` tasks in `CLASSES` well-separated clusters, with n and q, so K stays ≈ 4.
fn observations(d: usize, rng: &mut ChaCha8Rng) -> Vec<TaskObs> {
    let centres: Vec<DVector<f64>> = (0..CLASSES)
        .map(|_| DVector::from_fn(d, |_, _| 10.0 * rng.sample::<f64, _>(StandardNormal)))
        .collect();
    (0..TASKS)
        .map(|m| TaskObs {
            w: &centres[m % CLASSES]
                + DVector::from_fn(d, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal)),
            n: 50.0,
            q: rng.random_range(40.0..60.0),
        })
        .collect()
}

fn prior(d: usize) -> Hyperprior {
    Hyperprior::isotropic(d, 0.01, d as f64, 1.0, 2.0, 1.0).expect("valid prior")
}

/// Benchmarks one Gibbs sweep of `family` at dimension `d`: each iteration from a fresh state
/// (cold) or on one long chain (settled); checks that K stayed near the true 4.
fn bench_family<F: ComponentFamily>(
    c: &mut Criterion,
    name: &str,
    d: usize,
    family: &F,
    task_noise: bool,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(d as u64);
    let mut obs = observations(d, &mut rng);
    if task_noise {
        obs.iter_mut().for_each(|o| (o.n, o.q) = (0.0, 0.0));
    }
    let truth: Vec<usize> = (0..TASKS).map(|m| m % CLASSES).collect();
    let fresh = Gibbs::new(family, &obs, &truth).expect("state");
    for (kind, settled) in [("cold", false), ("settled", true)] {
        let mut state = fresh.clone();
        let id = format!("gibbs_sweep_{kind}_M100_K4/{name}");
        c.bench_with_input(BenchmarkId::new(id, d), &d, |b, _| {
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
        let k = state.num_classes();
        assert!((3..=5).contains(&k), "K drifted to {k}");
    }
}

fn sweep(c: &mut Criterion) {
    for d in [10, 30, 60] {
        let p = prior(d);
        bench_family(c, "full", d, &FullFamily::new(&p), false);
    }
    // `--model extended`: a known (tied) covariance; the class sees n = q = 0 (task noise).
    let d = 30;
    let family = KnownCovFamily::new(&prior(d), &(DMatrix::identity(d, d) * 0.01)).expect("Σ");
    bench_family(c, "tied", d, &family, true);
}

/// Benchmarks one split–merge attempt of `family` at dimension `d` on the true classes;
/// checks that K stayed near the true 4.
fn bench_split_merge<F: ComponentFamily>(c: &mut Criterion, name: &str, d: usize, family: &F) {
    let mut rng = ChaCha8Rng::seed_from_u64(d as u64);
    let mut obs = observations(d, &mut rng);
    obs.iter_mut().for_each(|o| (o.n, o.q) = (0.0, 0.0));
    let truth: Vec<usize> = (0..TASKS).map(|m| m % CLASSES).collect();
    let mut state = Gibbs::new(family, &obs, &truth).expect("state");
    let id = format!("split_merge_attempt_M100_K4/{name}");
    c.bench_with_input(BenchmarkId::new(id, d), &d, |b, _| {
        b.iter(|| state.split_merge(2.0, &mut rng).expect("split–merge"));
    });
    let k = state.num_classes();
    assert!((3..=5).contains(&k), "K drifted to {k}");
}

fn split_merge(c: &mut Criterion) {
    let d = 30;
    let p = prior(d);
    let tied = KnownCovFamily::new(&p, &(DMatrix::identity(d, d) * 0.01)).expect("Σ");
    bench_split_merge(c, "tied", d, &tied);
    bench_split_merge(c, "full", d, &FullFamily::new(&p));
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
    let p = ModelPrior::new(&prior(d), ModelSettings::paper()).expect("prior");
    let labels = vec![0; TASKS];
    let mode = p.mode();
    let start = [mode.prepare().expect("mode")];
    let posts = e_step(&refs, &labels, &start, &vec![mode.noise_var; TASKS]).expect("e-step");
    c.bench_function("em_iteration_d30_M100", |b| {
        b.iter(|| {
            let (params, noise) = m_step(&refs, &labels, &posts, &p);
            let prepared: Vec<_> = params
                .iter()
                .map(|c| ClassParams::prepare(c).expect("prepare"))
                .collect();
            let next = e_step(&refs, &labels, &prepared, &noise).expect("e-step");
            objective(&next, &p, &prepared, &noise)
        })
    });
}

criterion_group!(benches, sweep, split_merge, em_iteration);
criterion_main!(benches);
