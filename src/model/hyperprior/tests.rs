//! Tests of `hyperprior.rs`.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn prior(d: usize) -> Hyperprior {
    let mut scale = DMatrix::identity(d, d) * 2.0;
    scale[(0, 1)] = 0.3;
    scale[(1, 0)] = 0.3;
    Hyperprior::new(
        DVector::from_fn(d, |i, _| i as f64 * 0.5),
        1.5,
        d as f64 + 1.0,
        scale,
        2.0,
        1.5,
    )
    .unwrap()
}

fn random_task(d: usize, rng: &mut ChaCha8Rng) -> (DVector<f64>, f64, f64) {
    (
        DVector::from_fn(d, |_, _| rng.random_range(-2.0..2.0)),
        rng.random_range(5..30) as f64,
        rng.random_range(0.5..20.0),
    )
}

fn evidence(p: &Hyperprior, sums: &ClassSums) -> f64 {
    let post = p.posterior(sums).unwrap();
    p.ln_evidence(
        sums.count,
        post.scale_factor().ln_det(),
        post.shape(),
        post.rate(),
    )
}

#[test]
fn predictive_is_ratio_of_marginals() {
    let d = 3;
    let p = prior(d);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut sums = ClassSums::empty(d);
    for _ in 0..4 {
        let (w, n, q) = random_task(d, &mut rng);
        let before = evidence(&p, &sums);
        let pred = p.posterior(&sums).unwrap().ln_predictive(&w, n, q);
        sums.add(&w, n, q);
        let after = evidence(&p, &sums);
        assert!(
            (after - before - pred).abs() < 1e-9,
            "{after} − {before} ≠ {pred}"
        );
    }
}

#[test]
fn evidence_of_nothing_is_zero_and_posterior_scale_matches_scatter_form() {
    let d = 2;
    let p = prior(d);
    assert!(evidence(&p, &ClassSums::empty(d)).abs() < 1e-12);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let tasks: Vec<_> = (0..5).map(|_| random_task(d, &mut rng)).collect();
    let mut sums = ClassSums::empty(d);
    tasks.iter().for_each(|(w, n, q)| sums.add(w, *n, *q));
    let k = tasks.len() as f64;
    let mean_w = &sums.sum_w / k;
    let mut scatter = p.scale().clone();
    for (w, _, _) in &tasks {
        scatter += (w - &mean_w) * (w - &mean_w).transpose();
    }
    let dev = &mean_w - p.mean();
    scatter += &dev * dev.transpose() * (p.strength() * k / (p.strength() + k));
    assert!((p.posterior(&sums).unwrap().scale() - scatter).norm() < 1e-10);
}

#[test]
fn one_dimensional_predictive_matches_student_t_times_gamma_ratio() {
    // d = 1: the NIW predictive of w is Student-t with ν − d + 1 = ν degrees of freedom,
    // location μ and squared scale Σ(k+1)/(kν) (Murphy 2007, "Conjugate Bayesian
    // analysis of the Gaussian distribution", §9); the IG part is the Gamma-ratio.
    let p = Hyperprior::new(
        DVector::from_vec(vec![0.5]),
        2.0,
        3.0,
        DMatrix::from_element(1, 1, 1.7),
        2.5,
        1.2,
    )
    .unwrap();
    let (w, n, q) = (1.3, 4.0, 2.2);
    let nu = 3.0;
    let s2 = 1.7 * 3.0 / (2.0 * nu);
    let z = (w - 0.5f64).powi(2) / (nu * s2);
    let ln_t = ln_gamma((nu + 1.0) / 2.0)
        - ln_gamma(nu / 2.0)
        - 0.5 * (nu * PI * s2).ln()
        - (nu + 1.0) / 2.0 * z.ln_1p();
    let ln_ig = 2.5 * 1.2f64.ln() - ln_gamma(2.5) + ln_gamma(2.5 + n / 2.0)
        - (2.5 + n / 2.0) * (1.2 + q / 2.0f64).ln();
    let got = p.ln_predictive(&DVector::from_vec(vec![w]), n, q);
    assert!(
        (got - ln_t - ln_ig).abs() < 1e-10,
        "{got} vs {}",
        ln_t + ln_ig
    );
}

#[test]
fn incremental_add_and_remove_match_batch_posterior() {
    let d = 3;
    let p = prior(d);
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let tasks: Vec<_> = (0..4).map(|_| random_task(d, &mut rng)).collect();
    let mut sums = ClassSums::empty(d);
    let mut post = p.clone();
    for (w, n, q) in &tasks {
        sums.add(w, *n, *q);
        post.add_task(w, *n, *q).unwrap();
    }
    let (w, n, q) = &tasks[1];
    sums.remove(w, *n, *q);
    post.remove_task(w, *n, *q).unwrap();
    let batch = p.posterior(&sums).unwrap();
    assert!((post.mean() - batch.mean()).norm() < 1e-10);
    assert!((post.scale() - batch.scale()).norm() < 1e-9);
    assert!((post.scale_factor().matrix() - batch.scale()).norm() < 1e-9);
    assert!(
        (post.strength() - batch.strength()).abs() < 1e-12
            && (post.dof() - batch.dof()).abs() < 1e-12
    );
    assert!(
        (post.shape() - batch.shape()).abs() < 1e-12 && (post.rate() - batch.rate()).abs() < 1e-12
    );
    let mut scratch = vec![0.0; d];
    let (w2, n2, q2) = &tasks[0];
    let slow = batch.ln_predictive(w2, *n2, *q2);
    assert!((post.ln_predictive_with(w2.as_slice(), *n2, *q2, &mut scratch) - slow).abs() < 1e-9);
}

#[test]
fn sums_remove_undoes_add() {
    let d = 3;
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let mut sums = ClassSums::empty(d);
    let a = random_task(d, &mut rng);
    let b = random_task(d, &mut rng);
    sums.add(&a.0, a.1, a.2);
    let only_a = sums.clone();
    sums.add(&b.0, b.1, b.2);
    sums.remove(&b.0, b.1, b.2);
    assert!((sums.sum_wwt - only_a.sum_wwt).norm() < 1e-12 && sums.count == 1);
}

#[test]
fn invalid_hyperpriors_name_the_field() {
    let d = 3;
    let cfg = |nu0: f64, k0: f64| HyperpriorConfig {
        mu0: vec![0.0; d],
        k0,
        nu0,
        sigma0: vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ],
        alpha0: 1.0,
        beta0: 1.0,
    };
    assert!(
        cfg(2.0, 1.0)
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("hyperprior.nu0")
    );
    assert!(
        cfg(4.0, 0.0)
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("hyperprior.k0")
    );
    let mut bad = cfg(4.0, 1.0);
    bad.sigma0[2][2] = -1.0;
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .starts_with("hyperprior.sigma0")
    );
    bad.sigma0.pop();
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .starts_with("hyperprior.sigma0")
    );
    assert!(cfg(4.0, 1.0).validate().is_ok());
}
