//! Criterion benchmarks of the pendulum experiment: simulated steps per second with greedy
//! action selection, and one full cell of Fig. 5b (M = 10, N = 500, 10 policy-iteration
//! steps with STL, SCMTL and MCMTL at the paper's settings, evaluation included).

use std::hint::black_box;

use bmtl::env::{PendulumParams, default_classes, step};
use bmtl::experiment::paper;
use bmtl::experiment::reproduce::pendulum::run_cell;
use bmtl::rl::{
    EvaluationSettings, FEATURE_DIM, GreedyPolicy, PendulumTask, Purpose, random_start,
    state_block, stream_rng,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::DVector;

const STEPS: u64 = 100_000;

fn greedy_steps(c: &mut Criterion) {
    let params = PendulumParams::NOMINAL;
    // Fixed arbitrary weights: the cost of acting does not depend on their values.
    let weights = DVector::from_fn(FEATURE_DIM, |i, _| ((i * 7) % 5) as f64 - 2.0);
    let policy = GreedyPolicy::new(&weights).expect("30 finite weights");
    let mut group = c.benchmark_group("pendulum");
    group.throughput(Throughput::Elements(STEPS));
    group.bench_function("greedy_steps", |b| {
        let mut rng = stream_rng(1, 0, Purpose::Evaluation);
        let mut state = random_start(&mut rng);
        b.iter(|| {
            for _ in 0..STEPS {
                let o = step(&params, state, policy.action(&state_block(state)), &mut rng);
                state = if o.failed {
                    random_start(&mut rng)
                } else {
                    o.next
                };
            }
            black_box(state)
        });
    });
    group.finish();
}

fn fig5b_largest_cell(c: &mut Criterion) {
    let settings = paper::pendulum_policy_iteration().expect("paper settings are valid");
    let classes = default_classes();
    let seed = 2010;
    let tasks: Vec<PendulumTask> = (0..10)
        .map(|m| PendulumTask::draw(&classes, seed, m, 500))
        .collect();
    let mut group = c.benchmark_group("pendulum");
    group.sample_size(10);
    group.bench_function("fig5b_cell_m10_n500", |b| {
        b.iter(|| {
            run_cell(&tasks, &settings, &EvaluationSettings::default(), seed).expect("cell runs")
        })
    });
    group.finish();
}

criterion_group!(benches, greedy_steps, fig5b_largest_cell);
criterion_main!(benches);
