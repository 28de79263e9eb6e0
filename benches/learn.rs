//! Criterion benchmarks of `bmtl-tui learn`: reading a transitions CSV (rows per second, k = 4),
//! featurising it (G = 3, d = 164), and the kernels of one policy-iteration step on one task
//! of 2 000 transitions: LSTD moments, the statistics from them, and the greedy next actions.

use std::hint::black_box;

use bmtl::experiment::learn::csv::{read_transitions, write_transitions};
use bmtl::rl::{
    FeaturedSamples, Policy, Purpose, RbfFeatures, TaskTransitions, lstd_moments, next_actions,
    stream_rng,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::DVector;
use rand::Rng;

const K: usize = 4;

/// `tasks` tasks of `n` transitions with k = 4 states in [−1, 1], two actions.
fn transitions(tasks: usize, n: usize) -> Vec<TaskTransitions> {
    let mut rng = stream_rng(1, 0, Purpose::Samples);
    (0..tasks)
        .map(|_| {
            let mut t = TaskTransitions::new(K);
            for _ in 0..n {
                let s: [f64; K] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                let next: [f64; K] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
                t.push(
                    &s,
                    rng.random_range(0..2),
                    rng.random(),
                    &next,
                    rng.random_bool(0.05),
                );
            }
            t
        })
        .collect()
}

fn read_csv(c: &mut Criterion) {
    let rows = 1_000_000;
    let tasks = transitions(500, rows / 500);
    let names: Vec<String> = (0..tasks.len()).map(|m| format!("task-{m}")).collect();
    let mut csv = Vec::new();
    write_transitions(&mut csv, &names, &tasks, None).expect("writing to memory");
    let mut group = c.benchmark_group("learn");
    group.sample_size(10);
    group.throughput(Throughput::Elements(rows as u64));
    group.bench_function("read_csv_1m_rows_k4", |b| {
        b.iter(|| read_transitions(black_box(&csv[..]), "bench", u64::MAX).expect("valid CSV"))
    });
    group.finish();
}

fn step_kernels(c: &mut Criterion) {
    let tasks = transitions(1, 2000);
    let features = RbfFeatures::grid(2, &[-0.9; K], &[0.9; K], 3).expect("d = 164 fits");
    let mut group = c.benchmark_group("learn");
    group.throughput(Throughput::Elements(2000));
    group.bench_function("featurise_n2000_d164", |b| {
        b.iter(|| FeaturedSamples::new(black_box(&tasks[0]), &features).expect("fits"))
    });
    let featured = FeaturedSamples::new(&tasks[0], &features).expect("fits");
    let weights = DVector::from_fn(features.dim(), |i, _| ((i * 7) % 5) as f64 - 2.0);
    let greedy = Policy::Greedy(weights);
    group.bench_function("greedy_next_actions_n2000_d164", |b| {
        b.iter(|| {
            next_actions(
                &featured,
                &greedy,
                &mut stream_rng(1, 0, Purpose::RandomNextActions),
            )
        })
    });
    let next = next_actions(
        &featured,
        &greedy,
        &mut stream_rng(1, 0, Purpose::RandomNextActions),
    );
    group.bench_function("lstd_moments_n2000_d164", |b| {
        b.iter(|| lstd_moments(&featured, black_box(&next), 0.9).expect("moments"))
    });
    let moments = lstd_moments(&featured, &next, 0.9).expect("moments");
    group.throughput(Throughput::Elements(1));
    group.bench_function("lstd_stats_d164", |b| {
        b.iter(|| moments.stats().expect("stats"))
    });
    group.finish();
}

criterion_group!(benches, read_csv, step_kernels);
criterion_main!(benches);
