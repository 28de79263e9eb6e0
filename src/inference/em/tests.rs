//! Tests of `em.rs`.

use super::*;
use crate::model::{Hyperprior, ModelSettings};
use crate::testing::regression_tasks as tasks;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn prior(d: usize) -> Hyperprior {
    Hyperprior::isotropic(d, 1.0, d as f64 + 1.0, 2.0, 2.0, 1.0).unwrap()
}

fn paper(d: usize) -> ModelPrior {
    ModelPrior::new(&prior(d), ModelSettings::paper()).unwrap()
}

/// The expected complete-data log posterior `Q(θ) = E_w[ln p(R, w | θ)] + ln p(θ)`, up to
/// θ-free constants, with the expectation under the given posteriors.
fn expected_complete(
    stats: &[&TaskStats],
    post: &[TaskPosterior],
    theta: &ClassParams,
    p: &Hyperprior,
) -> f64 {
    let c = theta.prepare().unwrap();
    let s2 = theta.noise_var;
    let mut q = p.ln_density(&c);
    for (s, t) in stats.iter().zip(post) {
        let eq = s.residual(&t.mean) + s.gram.component_mul(&t.cov).sum();
        q += -(s.n as f64) / 2.0 * s2.ln() - eq / (2.0 * s2);
        let dev = &t.mean - &theta.mean;
        let trace = c.cov_factor().solve_mat(&t.cov).trace();
        q += -0.5 * c.ln_det_cov() - 0.5 * (c.cov_factor().quad_inv(&dev) + trace);
    }
    q
}

fn perturbations(theta: &ClassParams) -> Vec<ClassParams> {
    let d = theta.mean.len();
    let mut out = Vec::new();
    for &eps in &[1e-3, -1e-3] {
        let mut a = theta.clone();
        a.mean[0] += eps;
        out.push(a);
        let mut b = theta.clone();
        b.cov[(1, 1)] *= 1.0 + eps;
        out.push(b);
        let mut c = theta.clone();
        c.cov[(0, d - 1)] += eps * 0.1;
        c.cov[(d - 1, 0)] += eps * 0.1;
        out.push(c);
        let mut e = theta.clone();
        e.noise_var *= 1.0 + eps;
        out.push(e);
    }
    out
}

#[test]
fn m_step_maximises_expected_complete_log_posterior() {
    let stats = tasks(5, 12, 3, 31);
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let p = prior(3);
    let mp = paper(3);
    let labels = [0; 5];
    let start = [p.mode().prepare().unwrap()];
    let post = e_step(&refs, &labels, &start, &[p.mode().noise_var; 5]).unwrap();
    let theta = m_step(&refs, &labels, &post, &mp).0.remove(0);
    let best = expected_complete(&refs, &post, &theta, &p);
    for other in perturbations(&theta) {
        assert!(expected_complete(&refs, &post, &other, &p) < best);
    }
}

#[test]
fn converged_em_is_a_local_maximum_of_the_objective() {
    let stats = tasks(6, 10, 3, 32);
    let tight = EmSettings {
        tolerance: 1e-12,
        max_iterations: 5000,
    };
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let mp = paper(3);
    let fit = fit_class(&refs, &mp, &tight).unwrap();
    assert!(fit.report.converged);
    let at = |theta: &ClassParams| {
        let c = [theta.prepare().unwrap()];
        let noise = [theta.noise_var; 6];
        objective(
            &e_step(&refs, &[0; 6], &c, &noise).unwrap(),
            &mp,
            &c,
            &noise,
        )
    };
    let best = at(&fit.params);
    assert!((best - fit.report.objective()).abs() < 1e-9);
    for other in perturbations(&fit.params) {
        assert!(at(&other) < best);
    }
}

#[test]
fn objective_never_decreases() {
    for seed in 0..5 {
        let stats = tasks(8, 6, 4, 40 + seed);
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let fit = fit_class(
            &refs,
            &paper(4),
            &EmSettings {
                tolerance: 1e-10,
                max_iterations: 300,
            },
        )
        .unwrap();
        for pair in fit.report.objective_trace.windows(2) {
            assert!(
                pair[1] >= pair[0] - 1e-9 * pair[0].abs(),
                "{} → {}",
                pair[0],
                pair[1]
            );
        }
        assert_eq!(fit.report.objective_trace.len(), fit.report.iterations + 1);
    }
}

const ALL_MODELS: [(ClassCov, NoiseScope); 6] = [
    (ClassCov::Full, NoiseScope::Class),
    (ClassCov::Full, NoiseScope::Task),
    (ClassCov::Diag, NoiseScope::Class),
    (ClassCov::Diag, NoiseScope::Task),
    (ClassCov::Iso, NoiseScope::Class),
    (ClassCov::Iso, NoiseScope::Task),
];

fn model_prior(d: usize, cov: ClassCov, noise: NoiseScope) -> ModelPrior {
    let settings = ModelSettings {
        class_cov: cov,
        noise_scope: noise,
        ..ModelSettings::paper()
    };
    ModelPrior::new(&prior(d), settings).unwrap()
}

/// `Q(θ, σ²) = E_w[ln p(R, w | θ, σ²)] + ln p(θ, σ²)` under any model, up to constants,
/// computed densely (explicit inverse and traces) as an independent check.
fn expected_complete_model(
    stats: &[&TaskStats],
    post: &[TaskPosterior],
    theta: &ClassParams,
    noise: &[f64],
    p: &ModelPrior,
) -> f64 {
    let c = theta.prepare().unwrap();
    let inv = theta.cov.clone().try_inverse().unwrap();
    let ln_det = theta.cov.determinant().ln();
    let mut q = p.ln_density_mean_cov(&c);
    q += match p.settings().noise_scope {
        NoiseScope::Class => p.ln_density_noise(noise[0]),
        NoiseScope::Task => noise.iter().map(|&s2| p.ln_density_noise(s2)).sum(),
    };
    for ((s, t), &s2) in stats.iter().zip(post).zip(noise) {
        let r = s.energy - 2.0 * s.cross.dot(&t.mean) + t.mean.dot(&(&s.gram * &t.mean));
        let eq = r + (&s.gram * &t.cov).trace();
        q += -(s.n as f64) / 2.0 * s2.ln() - eq / (2.0 * s2);
        let dev = &t.mean - &theta.mean;
        q += -0.5 * ln_det - 0.5 * (dev.dot(&(&inv * &dev)) + (&inv * &t.cov).trace());
    }
    q
}

#[test]
fn every_models_m_step_maximises_expected_complete_log_posterior() {
    let stats = tasks(5, 12, 3, 33);
    let refs: Vec<&TaskStats> = stats.iter().collect();
    for (cov, scope) in ALL_MODELS {
        let p = model_prior(3, cov, scope);
        let start = [p.mode().prepare().unwrap()];
        let labels = [0; 5];
        let post = e_step(&refs, &labels, &start, &[0.7, 1.1, 0.9, 1.3, 0.5]).unwrap();
        let (mut thetas, noise) = m_step(&refs, &labels, &post, &p);
        let theta = thetas.remove(0);
        let best = expected_complete_model(&refs, &post, &theta, &noise, &p);
        for eps in [1e-3, -1e-3] {
            let mut others = Vec::new();
            let mut a = theta.clone();
            a.mean[0] += eps;
            others.push((a, noise.clone()));
            let mut b = theta.clone();
            match cov {
                ClassCov::Iso => b.cov *= 1.0 + eps,
                ClassCov::Full | ClassCov::Diag => b.cov[(1, 1)] *= 1.0 + eps,
            }
            others.push((b, noise.clone()));
            if cov == ClassCov::Full {
                let mut c = theta.clone();
                c.cov[(0, 2)] += eps * 0.1;
                c.cov[(2, 0)] += eps * 0.1;
                others.push((c, noise.clone()));
            }
            let mut n = noise.clone();
            match scope {
                NoiseScope::Class => n.iter_mut().for_each(|v| *v *= 1.0 + eps),
                NoiseScope::Task => n[1] *= 1.0 + eps,
            }
            others.push((theta.clone(), n));
            for (other, n) in others {
                let value = expected_complete_model(&refs, &post, &other, &n, &p);
                assert!(value < best, "{cov:?}/{scope:?}: {value} ≥ {best}");
            }
        }
    }
}

/// The tied model's expected complete-data log posterior, from the one-class
/// [`expected_complete_model`] per class, with Σ's prior counted once:
/// `ln p(Σ) = ln p(μ0, Σ) − ln N(μ0; μ0, Σ/k0)`.
fn expected_complete_tied(
    stats: &[&TaskStats],
    labels: &[usize],
    post: &[TaskPosterior],
    thetas: &[ClassParams],
    noise: &[f64],
    p: &ModelPrior,
) -> f64 {
    let d = p.dim() as f64;
    let mut total = 0.0;
    for (c, theta) in thetas.iter().enumerate() {
        let members: Vec<usize> = (0..labels.len()).filter(|&t| labels[t] == c).collect();
        let s: Vec<&TaskStats> = members.iter().map(|&t| stats[t]).collect();
        let q: Vec<TaskPosterior> = members.iter().map(|&t| post[t].clone()).collect();
        let n: Vec<f64> = match p.settings().noise_scope {
            NoiseScope::Class => vec![theta.noise_var; members.len()],
            NoiseScope::Task => members.iter().map(|&t| noise[t]).collect(),
        };
        total += expected_complete_model(&s, &q, theta, &n, p);
    }
    let at_mu0 = ClassParams {
        mean: p.niw().mean().clone(),
        ..thetas[0].clone()
    };
    let ln_det = thetas[0].cov.determinant().ln();
    let ln_sigma = p.ln_density_mean_cov(&at_mu0.prepare().unwrap())
        + 0.5 * d * (2.0 * std::f64::consts::PI / p.niw().strength()).ln()
        + 0.5 * ln_det;
    total - (thetas.len() - 1) as f64 * ln_sigma
}

#[test]
fn tied_m_step_maximises_expected_complete_log_posterior() {
    let stats = tasks(6, 12, 3, 38);
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let labels = [0, 1, 0, 2, 1, 0];
    for (cov, scope) in ALL_MODELS {
        let p = model_prior(3, cov, scope);
        let start = vec![p.mode().prepare().unwrap(); 3];
        let noise0 = [0.7, 1.1, 0.9, 1.3, 0.5, 0.8];
        let post = e_step(&refs, &labels, &start, &noise0).unwrap();
        let (thetas, noise) = m_step(&refs, &labels, &post, &p);
        let best = expected_complete_tied(&refs, &labels, &post, &thetas, &noise, &p);
        for eps in [1e-3, -1e-3] {
            let mut others = Vec::new();
            let mut a = thetas.clone();
            a[1].mean[0] += eps;
            others.push((a, noise.clone()));
            let mut b = thetas.clone();
            for t in b.iter_mut() {
                match cov {
                    ClassCov::Iso => t.cov *= 1.0 + eps,
                    ClassCov::Full | ClassCov::Diag => t.cov[(1, 1)] *= 1.0 + eps,
                }
            }
            others.push((b, noise.clone()));
            if cov == ClassCov::Full {
                let mut c = thetas.clone();
                for t in c.iter_mut() {
                    t.cov[(0, 2)] += eps * 0.1;
                    t.cov[(2, 0)] += eps * 0.1;
                }
                others.push((c, noise.clone()));
            }
            let (mut t, mut n) = (thetas.clone(), noise.clone());
            match scope {
                NoiseScope::Class => t[2].noise_var *= 1.0 + eps,
                NoiseScope::Task => n[1] *= 1.0 + eps,
            }
            others.push((t, n));
            for (other, n) in others {
                let value = expected_complete_tied(&refs, &labels, &post, &other, &n, &p);
                assert!(value < best, "{cov:?}/{scope:?}: {value} ≥ {best}");
            }
        }
    }
}

#[test]
fn tied_em_objective_never_decreases_and_shares_sigma() {
    let em = EmSettings {
        tolerance: 1e-10,
        max_iterations: 300,
    };
    for (cov, scope) in ALL_MODELS {
        let stats = tasks(8, 6, 4, 70);
        let refs: Vec<&TaskStats> = stats.iter().collect();
        let p = model_prior(4, cov, scope);
        let fits = fit_classes(&refs, &[0, 0, 1, 1, 0, 2, 2, 1], &p, &em).unwrap();
        assert_eq!(fits.len(), 3);
        let trace = &fits[0].report.objective_trace;
        assert!(trace.len() > 3, "{cov:?}/{scope:?}");
        for pair in trace.windows(2) {
            assert!(
                pair[1] >= pair[0] - 1e-9 * pair[0].abs(),
                "{cov:?}/{scope:?}: {} → {}",
                pair[0],
                pair[1]
            );
        }
        assert!(fits.iter().all(|f| f.params.cov == fits[0].params.cov));
        assert!(fits.iter().map(|f| f.tasks.len()).eq([3, 3, 2]));
    }
}

#[test]
fn every_models_em_objective_never_decreases() {
    for (cov, scope) in ALL_MODELS {
        for seed in 0..3 {
            let stats = tasks(8, 6, 4, 60 + seed);
            let refs: Vec<&TaskStats> = stats.iter().collect();
            let fit = fit_class(
                &refs,
                &model_prior(4, cov, scope),
                &EmSettings {
                    tolerance: 1e-10,
                    max_iterations: 300,
                },
            )
            .unwrap();
            assert!(fit.report.iterations > 2, "{cov:?}/{scope:?}");
            for pair in fit.report.objective_trace.windows(2) {
                assert!(
                    pair[1] >= pair[0] - 1e-9 * pair[0].abs(),
                    "{cov:?}/{scope:?}: {} → {}",
                    pair[0],
                    pair[1]
                );
            }
            assert_eq!(fit.task_noise.is_some(), scope == NoiseScope::Task);
        }
    }
}

#[test]
fn task_noise_m_step_is_the_per_task_formula() {
    // σ²_m = (β0 + ½ (q_m(μ_wm) + tr(G_m Σ_wm))) / (α0 + 1 + ½ n_m), tasks of unequal n.
    let mut stats = tasks(3, 10, 3, 34);
    stats[2] = tasks(1, 25, 3, 35).remove(0);
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let p = model_prior(3, ClassCov::Diag, NoiseScope::Task);
    let start = [p.mode().prepare().unwrap()];
    let post = e_step(&refs, &[0; 3], &start, &[1.0; 3]).unwrap();
    let (_, noise) = m_step(&refs, &[0; 3], &post, &p);
    for ((s, t), got) in refs.iter().zip(&post).zip(&noise) {
        let q = s.energy - 2.0 * s.cross.dot(&t.mean) + t.mean.dot(&(&s.gram * &t.mean));
        let expected =
            (1.0 + 0.5 * (q + (&s.gram * &t.cov).trace())) / (2.0 + 1.0 + 0.5 * s.n as f64);
        assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
    }
    assert!(
        (noise[0] - noise[2]).abs() > 1e-6,
        "tasks must get their own σ²"
    );
}

/// The paper's M-step (docs/model.md §4) summed in the paper's order: Σ0 first, then
/// `k0 (μ−μ0)(μ−μ0)ᵀ`, then each task's `Σ_wm + (μ_wm−μ)(μ_wm−μ)ᵀ`; σ² from one running sum.
fn paper_order_m_step(
    stats: &[&TaskStats],
    tasks: &[TaskPosterior],
    p: &Hyperprior,
) -> ClassParams {
    let (m, d, k0) = (tasks.len() as f64, p.dim() as f64, p.strength());
    let mut mean = p.mean() * k0;
    tasks.iter().for_each(|t| mean += &t.mean);
    mean /= k0 + m;
    let dev0 = &mean - p.mean();
    let mut scatter = p.scale() + &dev0 * dev0.transpose() * k0;
    let (mut e, mut n) = (0.0, 0.0);
    for (s, t) in stats.iter().zip(tasks) {
        let dev = &t.mean - &mean;
        scatter += &t.cov;
        scatter.ger(1.0, &dev, &dev, 1.0);
        e += s.residual(&t.mean) + s.gram.component_mul(&t.cov).sum();
        n += s.n as f64;
    }
    ClassParams {
        mean,
        cov: symmetrize(scatter / (p.dof() + m + d + 2.0)),
        noise_var: (p.rate() + 0.5 * e) / (p.shape() + 1.0 + 0.5 * n),
    }
}

#[test]
fn paper_model_m_step_and_objective_keep_the_paper_order_bit_for_bit() {
    let stats = tasks(5, 9, 3, 36);
    let refs: Vec<&TaskStats> = stats.iter().collect();
    let (p, mp) = (prior(3), paper(3));
    let fit = fit_class(&refs, &mp, &EmSettings::default()).unwrap();
    let (mut got, noise) = m_step(&refs, &[0; 5], &fit.tasks, &mp);
    let expected = paper_order_m_step(&refs, &fit.tasks, &p);
    assert_eq!(got[0], expected);
    assert!(noise.iter().all(|&s2| s2 == expected.noise_var));
    let class = [got.remove(0).prepare().unwrap()];
    let post = e_step(&refs, &[0; 5], &class, &noise).unwrap();
    let paper_objective = post.iter().map(|t| t.ln_marginal).sum::<f64>() + p.ln_density(&class[0]);
    assert_eq!(objective(&post, &mp, &class, &noise), paper_objective);
    assert!(fit.task_noise.is_none() && fit.report.converged);
}

#[test]
fn em_on_merged_statistics_is_em_on_the_batch() {
    // One task's data in two halves: TaskStats::merge of the halves and the statistics of
    // the whole batch are the same numbers up to rounding, so EM must agree.
    let mut rng = ChaCha8Rng::seed_from_u64(39);
    let x = DMatrix::from_fn(20, 3, |_, _| rng.random_range(-1.0..1.0));
    let y = DVector::from_fn(20, |i, _| x[(i, 0)] - 2.0 * x[(i, 2)] + 0.1 * i as f64);
    let half = |r: std::ops::Range<usize>| {
        let rows: Vec<usize> = r.collect();
        TaskStats::from_regression(&x.select_rows(&rows), &y.select_rows(&rows)).unwrap()
    };
    let merged = half(0..12).merge(&half(12..20));
    let batch = TaskStats::from_regression(&x, &y).unwrap();
    let em = EmSettings::default();
    for (cov, scope) in ALL_MODELS {
        let p = model_prior(3, cov, scope);
        let a = fit_class(&[&merged, &stats_of(40)], &p, &em).unwrap();
        let b = fit_class(&[&batch, &stats_of(40)], &p, &em).unwrap();
        for (s, t) in a.tasks.iter().zip(&b.tasks) {
            let gap = (&s.mean - &t.mean).amax();
            assert!(gap < 1e-9, "{cov:?}/{scope:?}: {gap}");
        }
        assert!((a.params.noise_var / b.params.noise_var - 1.0).abs() < 1e-9);
    }
}

fn stats_of(seed: u64) -> TaskStats {
    tasks(1, 15, 3, seed).remove(0)
}
