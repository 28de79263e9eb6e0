//! Criterion benchmarks of posterior averaging (docs/model.md §10.5): the extra
//! cost of MCMTL's kept draws, and averaged vs last-draw transfer, on the regression
//! benchmark at the paper's Table 1 settings (E2/E3 tasks, N = 20).
//!
//! `mcmtl_M{m}/last_draw_only` keeps one draw (Δ = ∞, as the paper) and returns it;
//! `mcmtl_M{m}/default` keeps every sweep of the last outer iteration's second half and
//! returns the Binder point partition. The ratio of the two is the cost of the kept draws.

use bmtl::benchmark::{ClassChoice, RegressionClasses, TaskGenerator, regression_stats};
use bmtl::experiment::paper;
use bmtl::inference::{
    AveragedTransfer, AveragingSettings, McmtlSettings, NoObserver, PointPartition, mcmtl,
    transfer_mcmtl,
};
use bmtl::model::TaskStats;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn tasks(m: usize, scope: u64) -> Vec<TaskStats> {
    let classes = RegressionClasses::spec_default().expect("classes");
    let generator =
        TaskGenerator::new(&classes, 2010, 0, scope, ClassChoice::Uniform).expect("generator");
    regression_stats(&generator.tasks(m, 20)).expect("stats")
}

fn last_draw_only() -> McmtlSettings {
    McmtlSettings {
        averaging: AveragingSettings {
            thin: usize::MAX,
            point: PointPartition::LastDraw,
            ..AveragingSettings::default()
        },
        ..paper::regression_mcmtl()
    }
}

fn kept_draws(c: &mut Criterion) {
    let prior = paper::REGRESSION_PRIOR.hyperprior().expect("prior");
    for m in [16, 40] {
        let stats = tasks(m, 1000);
        let mut group = c.benchmark_group(format!("mcmtl_M{m}"));
        group.sample_size(10);
        for (name, settings) in [
            ("last_draw_only", last_draw_only()),
            ("default", paper::regression_mcmtl()),
        ] {
            group.bench_function(name, |b| {
                b.iter(|| {
                    let mut rng = ChaCha8Rng::seed_from_u64(1);
                    mcmtl(&stats, &prior, &settings, &mut rng, &mut NoObserver).expect("fit")
                })
            });
        }
        group.finish();
    }
}

fn transfer(c: &mut Criterion) {
    let prior = paper::REGRESSION_PRIOR.hyperprior().expect("prior");
    let settings = paper::regression_mcmtl();
    let train = tasks(32, 1000);
    let new = tasks(100, 2000);
    let fit = mcmtl(
        &train,
        &prior,
        &settings,
        &mut ChaCha8Rng::seed_from_u64(1),
        &mut NoObserver,
    )
    .expect("fit");
    let mut group = c.benchmark_group("transfer_100_new_tasks_M32");
    group.sample_size(10);
    group.bench_function("last_draw", |b| {
        b.iter(|| {
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            for s in &new {
                transfer_mcmtl(&fit, &train, &prior, s, &settings, &mut rng).expect("transfer");
            }
        })
    });
    group.bench_function("averaged", |b| {
        b.iter(|| {
            let averaged = AveragedTransfer::new(&fit, &train, &prior, &settings).expect("mix");
            for s in &new {
                averaged.transfer(s).expect("transfer");
            }
        })
    });
    group.finish();
}

criterion_group!(benches, kept_draws, transfer);
criterion_main!(benches);
