//! Tests of `mcmtl.rs`.

use super::*;
use crate::inference::{Learner, PointPartition};
use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Regression tasks from two well-separated classes; task t is in class t % 2.
fn two_class_tasks(m: usize, n: usize, seed: u64) -> Vec<TaskStats> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centres = [
        DVector::from_vec(vec![3.0, -2.0, 1.0]),
        DVector::from_vec(vec![-3.0, 2.0, 0.0]),
    ];
    (0..m)
        .map(|t| {
            let w = &centres[t % 2]
                + DVector::from_fn(3, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal));
            let x = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
            let y =
                &x * &w + DVector::from_fn(n, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
            TaskStats::from_regression(&x, &y).unwrap()
        })
        .collect()
}

/// Σ0 = 0.1·I: within-class spread of about 0.1–0.3, well below the class separation;
/// k0 = 0.01: class means may lie far from μ0 (under NIW, `μ ~ N(μ0, Σ/k0)` ties their
/// spread to the within-class scale). The DP evidence then favours the true classes.
fn prior() -> Hyperprior {
    Hyperprior::isotropic(3, 0.01, 3.0, 0.1, 2.0, 1.0).unwrap()
}

#[test]
fn refitting_reuses_unchanged_classes_bit_for_bit() {
    let stats = two_class_tasks(6, 12, 31);
    let (first, second) = ([0, 0, 1, 1, 2, 2], [0, 0, 1, 1, 1, 3]);
    for model in [ModelSettings::paper(), ModelSettings::extended()] {
        let resolved = ResolvedPrior::resolve(&stats, &prior(), &model, &EmSettings::default())
            .expect("resolved prior");
        let em = EmSettings::default();
        let mut fits = PartitionFits::default();
        for assignment in [&first[..], &second, &second, &first] {
            let cached = fits
                .fit(&stats, &resolved, assignment, &em)
                .expect("cached");
            let fresh = resolved
                .fit_partition(&stats, assignment, &em)
                .expect("fresh");
            assert_eq!(cached, fresh, "{} on {assignment:?}", model.label());
        }
    }
}

fn settings() -> McmtlSettings {
    McmtlSettings {
        tau: 1.0,
        n_outer: 3,
        gibbs_per_task: 5,
        init: InitialAssignment::Singletons,
        em: EmSettings::default(),
        model: ModelSettings::paper(),
        averaging: AveragingSettings::default(),
    }
}

#[test]
fn recovers_two_separated_classes_and_records_the_trace() {
    let stats = two_class_tasks(10, 15, 71);
    let p = prior();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let fit = mcmtl(&stats, &p, &settings(), &mut rng, &mut NoObserver).unwrap();
    let truth: Vec<usize> = (0..10).map(|t| t % 2).collect();
    assert_eq!(fit.assignment, truth);
    assert_eq!(fit.trace.len(), 3 * 5 * 10);
    assert_eq!(fit.trace.last().unwrap().classes, 2);
    assert_eq!(fit.tau, Some(1.0));
    for (c, class) in fit.classes.iter().enumerate() {
        assert!(class.members.iter().all(|&t| fit.assignment[t] == c));
    }
}

#[test]
fn co_clustering_matches_the_exact_posterior_by_enumeration() {
    // Five tasks, few samples, close centres: the partition posterior is spread out.
    // With one outer iteration from singletons the sampler targets p(c | ŵ^STL, R)
    // exactly, which enumeration over the Bell(5) = 52 partitions gives.
    let mut rng = ChaCha8Rng::seed_from_u64(91);
    let centres = [
        DVector::from_vec(vec![0.6, -0.4, 0.2]),
        DVector::from_vec(vec![-0.6, 0.4, 0.0]),
    ];
    let stats: Vec<TaskStats> = (0..5)
        .map(|t| {
            let w = &centres[t % 2]
                + DVector::from_fn(3, |_, _| 0.2 * rng.sample::<f64, _>(StandardNormal));
            let x = DMatrix::from_fn(6, 3, |_, _| rng.random_range(-1.0..1.0));
            let y =
                &x * &w + DVector::from_fn(6, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
            TaskStats::from_regression(&x, &y).unwrap()
        })
        .collect();
    let p = Hyperprior::isotropic(3, 0.5, 4.0, 0.3, 2.0, 1.0).unwrap();
    let s = McmtlSettings {
        n_outer: 1,
        gibbs_per_task: 4000,
        averaging: AveragingSettings {
            burn_in: 0.05,
            ..AveragingSettings::default()
        },
        ..settings()
    };
    let fit = mcmtl(&stats, &p, &s, &mut rng, &mut NoObserver).unwrap();
    assert_eq!(fit.kept.len(), 19_000);
    let resolved = ResolvedPrior::resolve(&stats, &p, &s.model, &s.em).unwrap();
    let stl = ResolvedPrior::paper(&p)
        .unwrap()
        .fit_partition(&stats, &[0, 1, 2, 3, 4], &s.em)
        .unwrap()
        .weights();
    let partitions = crate::testing::all_partitions(5);
    let ln_joint: Vec<f64> = partitions
        .iter()
        .map(|c| log_joint_given_weights(&stats, &resolved, stl.clone(), c, s.tau).unwrap())
        .collect();
    let total = crate::math::ln_sum_exp(&ln_joint);
    let mut exact = DMatrix::<f64>::zeros(5, 5);
    for (c, lj) in partitions.iter().zip(&ln_joint) {
        let prob = (lj - total).exp();
        for i in 0..5 {
            for j in 0..5 {
                if c[i] == c[j] {
                    exact[(i, j)] += prob;
                }
            }
        }
    }
    let sampled = fit.kept.co_clustering();
    let error = (&sampled - &exact).abs().max();
    // The posterior is not degenerate: some pairs are far from 0 and 1.
    assert!(exact.iter().any(|&v| (0.2..0.8).contains(&v)), "{exact}");
    assert!(
        error < 0.03,
        "max |P − P_exact| = {error}\n{sampled}\n{exact}"
    );
}

#[test]
fn point_partition_is_the_least_binder_draw_and_last_draw_is_the_paper() {
    let stats = two_class_tasks(8, 6, 76);
    let p = prior();
    let run = |point| {
        let s = McmtlSettings {
            averaging: AveragingSettings {
                point,
                ..AveragingSettings::default()
            },
            ..settings()
        };
        mcmtl(
            &stats,
            &p,
            &s,
            &mut ChaCha8Rng::seed_from_u64(4),
            &mut NoObserver,
        )
        .unwrap()
    };
    let (binder, last) = (run(PointPartition::Binder), run(PointPartition::LastDraw));
    // Recording kept draws consumes no random numbers: the same chain either way.
    assert_eq!(binder.trace, last.trace);
    assert_eq!(binder.kept, last.kept);
    assert_eq!(
        Some(binder.assignment.as_slice()),
        binder.kept.binder_point().map(|b| b.0)
    );
    assert_eq!(Some(last.assignment.as_slice()), last.kept.last_draw());
    let loss = binder.kept.binder_loss(&binder.assignment);
    assert!(
        binder
            .kept
            .distinct()
            .all(|(c, _)| binder.kept.binder_loss(c) >= loss)
    );
    // The kept draws: sweeps after half of the last outer iteration's 5 × 8.
    assert_eq!(binder.kept.len(), 20);
    let refit = refit_partition(&stats, &p, &settings(), &binder, &last.assignment).unwrap();
    assert_eq!(refit.classes, last.classes);
}

#[test]
fn tied_model_recovers_the_classes_with_one_shared_covariance() {
    let stats = two_class_tasks(10, 40, 71);
    let s = McmtlSettings {
        model: ModelSettings {
            paper_weights: false,
            ..ModelSettings::extended()
        },
        ..settings()
    };
    let p = Hyperprior::isotropic(3, 1.0, 3.0, 1.0, 2.0, 1.0).unwrap();
    let fit = mcmtl(
        &stats,
        &p,
        &s,
        &mut ChaCha8Rng::seed_from_u64(3),
        &mut NoObserver,
    )
    .unwrap();
    let truth: Vec<usize> = (0..10).map(|t| t % 2).collect();
    assert_eq!(fit.assignment, truth);
    let cov = &fit.classes[0].fit.params.cov;
    assert!(fit.classes.iter().all(|c| &c.fit.params.cov == cov));
    assert_ne!(
        fit.classes[0].fit.params.mean,
        fit.classes[1].fit.params.mean
    );
}

#[test]
fn paper_weights_refit_the_final_partition_under_the_paper_model() {
    let stats = two_class_tasks(10, 40, 71);
    let p = Hyperprior::isotropic(3, 1.0, 3.0, 1.0, 2.0, 1.0).unwrap();
    let clustering = ModelSettings {
        paper_weights: false,
        ..ModelSettings::extended()
    };
    let run = |model| {
        let s = McmtlSettings {
            model,
            ..settings()
        };
        mcmtl(
            &stats,
            &p,
            &s,
            &mut ChaCha8Rng::seed_from_u64(3),
            &mut NoObserver,
        )
        .unwrap()
    };
    let (own, paper) = (run(clustering), run(ModelSettings::extended()));
    // Same chain (the sampler never sees the returned weights), paper EM at the end.
    assert_eq!(own.assignment, paper.assignment);
    assert_eq!(own.trace, paper.trace);
    let refit = ResolvedPrior::paper(&p)
        .unwrap()
        .fit_partition(&stats, &paper.assignment, &EmSettings::default())
        .unwrap();
    assert_eq!(paper.classes, refit.classes);
    assert_eq!(paper.prior_scale, own.prior_scale);
    // STL and SCMTL under `paper_weights` are the paper's.
    let ext = McmtlSettings {
        model: ModelSettings::extended(),
        ..settings()
    };
    let paper = settings();
    let (ext, paper) = (Learner::new(&p, &ext), Learner::new(&p, &paper));
    assert_eq!(ext.scmtl(&stats).unwrap(), paper.scmtl(&stats).unwrap());
    assert_eq!(ext.stl(&stats).unwrap(), paper.stl(&stats).unwrap());
}

#[test]
fn same_seed_same_result_and_the_starts_from_single_tasks_find_the_classes() {
    let stats = two_class_tasks(6, 10, 72);
    let p = prior();
    let run = |seed: u64, init| {
        let s = McmtlSettings { init, ..settings() };
        mcmtl(
            &stats,
            &p,
            &s,
            &mut ChaCha8Rng::seed_from_u64(seed),
            &mut NoObserver,
        )
        .unwrap()
    };
    assert_eq!(
        run(5, InitialAssignment::Singletons),
        run(5, InitialAssignment::Singletons)
    );
    for init in [InitialAssignment::Singletons, InitialAssignment::Sequential] {
        assert_eq!(run(5, init).assignment, vec![0, 1, 0, 1, 0, 1], "{init:?}");
    }
    // From one class the ŵ are SCMTL's, shrunk towards the one mean: these few sweeps
    // do not split it.
    assert_eq!(run(5, InitialAssignment::One).assignment, vec![0; 6]);
}

struct Scripted {
    seen: Vec<(usize, f64)>,
}

impl McmtlObserver for Scripted {
    fn on_sweep(&mut self, info: &SweepInfo<'_>) -> Directive {
        self.seen.push((info.sweep, info.tau));
        match info.sweep {
            3 => Directive::SetTau(Tau::new(0.25).unwrap()),
            7 => Directive::Cancel,
            _ => Directive::Continue,
        }
    }
}

#[test]
fn observer_changes_tau_at_the_next_sweep_and_cancels() {
    let stats = two_class_tasks(4, 10, 73);
    let p = prior();
    let mut obs = Scripted { seen: Vec::new() };
    let r = mcmtl(
        &stats,
        &p,
        &settings(),
        &mut ChaCha8Rng::seed_from_u64(2),
        &mut obs,
    );
    assert_eq!(r.unwrap_err(), Error::Cancelled);
    let taus: Vec<f64> = obs.seen.iter().map(|s| s.1).collect();
    assert_eq!(taus, vec![1.0, 1.0, 1.0, 0.25, 0.25, 0.25, 0.25]);
}

#[test]
fn invalid_settings_name_the_field() {
    let stats = two_class_tasks(2, 5, 74);
    let p = prior();
    let bad = McmtlSettings {
        tau: 0.0,
        ..settings()
    };
    let err = mcmtl(
        &stats,
        &p,
        &bad,
        &mut ChaCha8Rng::seed_from_u64(0),
        &mut NoObserver,
    )
    .unwrap_err();
    assert!(err.to_string().starts_with("tau"));
    let bad = McmtlSettings {
        gibbs_per_task: 0,
        ..settings()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .starts_with("gibbs_per_task")
    );
}

#[test]
fn oracle_assignment_fits_each_class_separately() {
    let stats = two_class_tasks(6, 10, 75);
    let p = prior();
    let paper = ResolvedPrior::paper(&p).unwrap();
    let em = EmSettings::default();
    let fit = paper
        .fit_partition(&stats, &[4, 9, 4, 9, 4, 9], &em)
        .unwrap();
    assert_eq!(fit.assignment, vec![0, 1, 0, 1, 0, 1]);
    let alone = paper
        .scmtl(&[stats[1].clone(), stats[3].clone(), stats[5].clone()], &em)
        .unwrap()
        .classes
        .remove(0)
        .fit;
    assert_eq!(fit.classes[1].fit, alone);
    assert_eq!(fit.task_posterior(3), &alone.tasks[1]);
}
