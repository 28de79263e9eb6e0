//! Criterion benchmarks of the pendulum experiment: simulated steps per second with greedy
//! action selection (one stream step by step; and the balanced-steps evaluation of eight
//! tasks, one task after another and in lockstep), and one full cell of Fig. 5b (M = 10, N = 500, 10 policy-iteration
//! steps with STL, SCMTL and MCMTL at the paper's settings, evaluation included); and a new
//! task's transfer as the dashboard runs it (the prior prepared from MCMTL's last step on the
//! default run's training tasks, then policy iteration under it on N_new = 50 samples: what
//! precedes its class probabilities on the screen).

use std::hint::black_box;

use bmtl::env::{PendulumParams, default_classes, step};
use bmtl::experiment::paper;
use bmtl::experiment::reproduce::pendulum::run_cell;
use bmtl::inference::{Method, NoObserver};
use bmtl::model::ModelSettings;
use bmtl::rl::{
    BLOCK_LEN, EvaluationJob, EvaluationSettings, FEATURE_DIM, GreedyPolicy, PendulumTask,
    PolicyIteration, Purpose, RBF_CENTRES, balanced_steps, balanced_steps_batch, random_start,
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

/// Eight tasks of Fig. 5's classes evaluated as `mean_balanced_steps` does (30 episodes of at
/// most 3000 steps, each task's own stream) under a bang-bang policy that pushes against
/// θ + θ̇/2, so that episodes are long as under a learned policy.
fn evaluation_steps(c: &mut Criterion) {
    let classes = default_classes();
    let tasks: Vec<PendulumParams> = (0..8)
        .map(|m| classes.draw(&mut stream_rng(2010, m, Purpose::TaskDraw)).1)
        .collect();
    let mut weights = DVector::zeros(FEATURE_DIM);
    for (i, &(angle, velocity)) in RBF_CENTRES.iter().enumerate() {
        weights[2 * BLOCK_LEN + 1 + i] = angle + velocity / 2.0;
        weights[1 + i] = -(angle + velocity / 2.0);
    }
    let policy = GreedyPolicy::new(&weights).expect("30 finite weights");
    let settings = EvaluationSettings::default();
    let jobs = || {
        tasks.iter().enumerate().map(|(m, params)| EvaluationJob {
            params,
            policy: &policy,
            rng: stream_rng(1, m as u64, Purpose::Evaluation),
        })
    };
    // Balanced steps only: a failing step per failed episode is not counted, so the
    // throughput is a lower bound.
    let balanced: f64 = balanced_steps_batch(jobs(), &settings).iter().sum();
    let steps = (balanced * settings.episodes as f64).round() as u64;
    let mut group = c.benchmark_group("pendulum");
    group.sample_size(20);
    group.throughput(Throughput::Elements(steps));
    group.bench_function("evaluation_steps_sequential", |b| {
        b.iter(|| {
            jobs()
                .map(|mut job| balanced_steps(job.params, job.policy, &settings, &mut job.rng))
                .sum::<f64>()
        })
    });
    group.bench_function("evaluation_steps_batch", |b| {
        b.iter(|| balanced_steps_batch(jobs(), &settings))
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

/// The dashboard's default run (`extended`, M = 10, N = 300) after two MCMTL policy-iteration
/// steps; a new task of N_new = 50 drawn from the run's new-task seed.
fn new_task_transfer(c: &mut Criterion) {
    let mut settings = paper::pendulum_policy_iteration().expect("paper settings are valid");
    settings.mcmtl.model = ModelSettings::extended();
    let classes = default_classes();
    let seed = 0;
    let train: Vec<PendulumTask> = (0..10)
        .map(|m| PendulumTask::draw(&classes, seed, m, 300))
        .collect();
    let mut run = PolicyIteration::new(&train, Method::Mcmtl, seed).expect("valid run");
    run.step(&settings, &mut NoObserver).expect("step 1");
    let last = run.step(&settings, &mut NoObserver).expect("step 2");
    let new = [PendulumTask::draw(&classes, seed ^ 0x9e37, 0, 50)];
    let mut group = c.benchmark_group("pendulum");
    group.sample_size(10);
    group.bench_function("new_task_transfer_n50", |b| {
        b.iter(|| {
            let transfer = last.transfer(&settings).expect("transfer prepared");
            let mut pi = PolicyIteration::transferred(&new, &transfer, seed).expect("valid run");
            black_box(pi.run(&settings, &mut NoObserver).expect("steps").transfer)
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    greedy_steps,
    evaluation_steps,
    fig5b_largest_cell,
    new_task_transfer
);
criterion_main!(benches);
