//! Tests of multi-task policy iteration and of transfer to new tasks in it.

use super::*;
use crate::rl::features::FEATURE_DIM;
use crate::rl::{MseSettings, PendulumTask};

/// The paper's Table 2 settings, written out here because rl sits below the
/// experiment layer that owns the presets (`experiment::paper` pins the same numbers).
pub(crate) fn table_2() -> PolicyIterationSettings {
    PolicyIterationSettings {
        iterations: 10,
        gamma: crate::rl::DISCOUNT,
        prior: Hyperprior::isotropic(FEATURE_DIM, 1.0, 30.0, 30.0, 1.1, 0.75).unwrap(),
        em: EmSettings::default(),
        mcmtl: McmtlSettings::pendulum(),
    }
}

pub(crate) fn small_settings() -> PolicyIterationSettings {
    let mut settings = table_2();
    settings.iterations = 3;
    settings.mcmtl.n_outer = 2;
    settings.mcmtl.gibbs_per_task = 2;
    settings
}

fn two_tasks() -> Vec<PendulumTask> {
    let classes = crate::env::default_classes();
    (0..3)
        .map(|m| PendulumTask::draw(&classes, 4, m, 150))
        .collect()
}

struct Recorder {
    seen: Vec<(usize, Option<MseReport>)>,
    stop_after: usize,
}

impl IterationObserver for Recorder {
    fn on_iteration(&mut self, report: &IterationReport<'_>) -> ControlFlow<()> {
        self.seen.push((report.iteration, report.mse));
        if report.iteration >= self.stop_after {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    }
}

#[test]
fn same_seed_same_result_and_observer_sees_every_step() {
    let tasks = two_tasks();
    let settings = small_settings();
    let run = |seed| {
        let mut rec = Recorder {
            seen: Vec::new(),
            stop_after: usize::MAX,
        };
        let r = policy_iteration(
            &tasks,
            Method::Mcmtl,
            &settings,
            seed,
            None,
            &mut rec,
            &mut NoObserver,
        )
        .unwrap();
        (r.weights, rec.seen.len())
    };
    let (a, steps) = run(1);
    assert_eq!(steps, 3);
    assert_eq!(a, run(1).0);
    assert_ne!(a, run(2).0);
}

#[test]
fn mse_is_reported_and_zero_improvement_for_stl_and_cancel_stops() {
    let tasks = two_tasks();
    let settings = small_settings();
    let mse = MseSettings {
        reference_samples: 2000,
        test_states: 50,
    };
    let refs: Vec<MseReference> = tasks
        .iter()
        .enumerate()
        .map(|(m, t)| MseReference::new(&t.params, &mse, 4, m as u64))
        .collect();
    let mut rec = Recorder {
        seen: Vec::new(),
        stop_after: 2,
    };
    let err = policy_iteration(
        &tasks,
        Method::Stl,
        &settings,
        4,
        Some(&refs),
        &mut rec,
        &mut NoObserver,
    )
    .unwrap_err();
    assert_eq!(err, Error::Cancelled);
    assert_eq!(rec.seen.len(), 2);
    for (_, report) in rec.seen {
        let report = report.unwrap();
        assert!(report.stl.is_finite() && report.stl > 0.0);
        assert_eq!(report.improvement, 0.0);
    }
    let reference = refs[0].reference_weights(&Policy::Random, 0.9).unwrap();
    assert_eq!(refs[0].mse(&reference, &reference), 0.0);
}

/// Training tasks of both pendulum classes and new tasks drawn from their own seed.
fn train_and_new(n_train: usize, n_new: usize) -> (Vec<PendulumTask>, Vec<PendulumTask>) {
    let classes = crate::env::default_classes();
    let train = (0..4)
        .map(|m| PendulumTask::draw(&classes, 21, m, n_train))
        .collect();
    let new = (0..2)
        .map(|m| PendulumTask::draw(&classes, 22, m, n_new))
        .collect();
    (train, new)
}

/// The last step of `method`'s policy iteration on `tasks`.
fn last_step(tasks: &[PendulumTask], method: Method, settings: &PolicyIterationSettings) -> Step {
    let mut run = PolicyIteration::new(tasks, method, 21).unwrap();
    let mut last = None;
    for _ in 0..settings.iterations {
        last = Some(run.step(settings, &mut NoObserver).unwrap());
    }
    last.unwrap()
}

/// The weights of `steps` steps of policy iteration on `new` under `transfer`.
fn transferred_steps(new: &[PendulumTask], transfer: &Transfer, steps: usize) -> Vec<Step> {
    let settings = small_settings();
    let mut run = PolicyIteration::transferred(new, transfer, 22).unwrap();
    (0..steps)
        .map(|_| run.step(&settings, &mut NoObserver).unwrap())
        .collect()
}

#[test]
fn scmtl_transfer_is_the_posterior_under_the_training_class_by_hand() {
    let settings = small_settings();
    let (train, new) = train_and_new(120, 30);
    let trained = last_step(&train, Method::Scmtl, &settings);
    let transfer = trained.transfer(&settings).unwrap();
    let steps = transferred_steps(&new, &transfer, 2);
    // θ̂ of SCMTL on the training tasks' last statistics, and §3 by explicit inverses:
    // V = (G/σ² + Σ⁻¹)⁻¹, m = V (g/σ² + Σ⁻¹ μ), on each step's statistics of the new task.
    let theta = Learner::new(&settings.prior, &settings.learner_settings(Method::Scmtl))
        .scmtl(&trained.stats)
        .unwrap()
        .classes
        .remove(0)
        .fit
        .params;
    let cov_inv = theta.cov.clone().try_inverse().unwrap();
    for step in &steps {
        for (m, s) in step.stats.iter().enumerate() {
            let v = (&s.gram / theta.noise_var + &cov_inv)
                .try_inverse()
                .unwrap();
            let mean = &v * (&s.cross / theta.noise_var + &cov_inv * &theta.mean);
            let got = &step.weights[m];
            assert!((got - &mean).norm() < 1e-8 * mean.norm(), "{got} {mean}");
            let fit = &step.transfer.as_ref().unwrap()[m];
            assert_eq!(fit.classes.len(), 1);
            assert_eq!(fit.classes[0].members, [0, 1, 2, 3]);
        }
    }
    // Step 2 evaluates the greedy policy of step 1 on the same samples.
    assert_eq!(
        steps[1].evaluated[0],
        Policy::Greedy(steps[0].weights[0].clone())
    );
    // Ignoring the prior (STL under ψ0) gives other weights on the same statistics.
    let stl = evaluate(
        Method::Stl,
        &steps[0].stats,
        &settings,
        &mut stream_rng(0, 0, Purpose::Mcmtl),
        &mut NoObserver,
    )
    .unwrap();
    let gap = (&stl.weights[0] - &steps[0].weights[0]).norm();
    assert!(gap > 1e-3 * stl.weights[0].norm(), "gap {gap}");
}

#[test]
fn mcmtl_transfer_with_one_class_and_no_new_class_is_scmtl_transfer() {
    let settings = small_settings();
    let (train, new) = train_and_new(120, 30);
    let trained = last_step(&train, Method::Scmtl, &settings);
    let scmtl = trained.transfer(&settings).unwrap();
    let learner = settings.learner_settings(Method::Mcmtl);
    let mut fit = crate::inference::ResolvedPrior::paper(&settings.prior)
        .unwrap()
        .fit_partition(&trained.stats, &[0; 4], &learner.em)
        .unwrap();
    // A vanishing τ: the new task never opens a class of its own.
    fit.tau = Some(1e-300);
    let mcmtl = Transfer::new(
        Method::Mcmtl,
        &fit,
        &trained.stats,
        &settings.prior,
        &learner,
    )
    .unwrap();
    assert_eq!(mcmtl.method(), Method::Mcmtl);
    let (a, b) = (
        transferred_steps(&new, &scmtl, 2),
        transferred_steps(&new, &mcmtl, 2),
    );
    for (x, y) in a.iter().zip(&b) {
        for (wx, wy) in x.weights.iter().zip(&y.weights) {
            assert!((wx - wy).norm() < 1e-9 * wx.norm(), "{wx} {wy}");
        }
        let classes = &y.transfer.as_ref().unwrap()[0].classes;
        assert!((classes[0].probability - 1.0).abs() < 1e-12, "{classes:?}");
    }
}

#[test]
fn transfer_is_refused_from_stl_lspi_and_transferred_steps() {
    let settings = small_settings();
    let (train, new) = train_and_new(60, 20);
    for estimator in [Estimator::Bayesian(Method::Stl), Estimator::Lspi] {
        let mut run = PolicyIteration::new(&train, estimator, 1).unwrap();
        let step = run.step(&settings, &mut NoObserver).unwrap();
        let err = step.transfer(&settings).unwrap_err().to_string();
        assert!(err.starts_with("estimator:"), "{err}");
    }
    let transfer = last_step(&train, Method::Mcmtl, &settings)
        .transfer(&settings)
        .unwrap();
    let step = transferred_steps(&new, &transfer, 1).remove(0);
    assert_eq!(step.estimator, Estimator::Bayesian(Method::Mcmtl));
    assert!(step.mcmtl.is_none());
    let probabilities: f64 = step.transfer.as_ref().unwrap()[0]
        .classes
        .iter()
        .map(|c| c.probability)
        .sum();
    assert!((probabilities - 1.0).abs() < 1e-12);
    assert!(step.transfer(&settings).is_err());
}
