//! Geweke's "getting it right" test of the one Gibbs sampler (Geweke 2004, "Getting it
//! right: joint distribution tests of posterior simulators", JASA 99(467)), for every
//! component family, with and without split–merge moves.
//!
//! The successive-conditional simulator alternates drawing the tasks' observations given
//! the partition from the model's generative process (written here independently of the
//! families' formulas: class parameters from the prior, then the observations) and one
//! sampler sweep given the observations. Both steps leave the joint p(partition, data)
//! invariant, so the partition's marginal must stay the Chinese-restaurant prior; its
//! exact moments (E[K], E[largest class]) stand in for the marginal-conditional simulator.
//! A predictive that disagrees with the generative model biases them.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{ChiSquared, Distribution, Gamma, StandardNormal};

use crate::inference::Gibbs;
use crate::math::ln_gamma;
use crate::model::{
    ClassCov, ComponentFamily, FullFamily, Hyperprior, KnownCovFamily, ModelPrior, ModelSettings,
    NoiseScope, TaskObs, VarianceFamily,
};
use crate::testing::all_partitions;

/// Tasks, DP concentration, sample counts per task (class noise sees them), iterations.
const TASKS: usize = 6;
const TAU: f64 = 1.0;
const SAMPLES: [f64; TASKS] = [3.0, 5.0, 4.0, 6.0, 2.0, 7.0];
const ITERATIONS: usize = 12_000;
const BATCHES: usize = 24;

/// A draw of the class parameters a family's generative process uses: a mean, a
/// covariance and a noise variance.
type ClassDraw = (DVector<f64>, DMatrix<f64>, f64);

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// `x ~ IG(a, b)`, i.e. `1/x ~ Gamma(a, rate b)`.
fn inv_gamma(a: f64, b: f64, rng: &mut ChaCha8Rng) -> f64 {
    1.0 / Gamma::new(a, 1.0 / b).expect("valid gamma").sample(rng)
}

/// `N(mean, cov)` by the Cholesky factor of `cov`.
fn gaussian(mean: &DVector<f64>, cov: &DMatrix<f64>, rng: &mut ChaCha8Rng) -> DVector<f64> {
    let l = cov.clone().cholesky().expect("SPD covariance").l();
    mean + l * DVector::from_fn(mean.len(), |_, _| normal(rng))
}

/// The observations of the tasks of one class: `ŵ ~ N(μ, Σ)` and `q = σ² χ²_n`.
fn class_tasks(draw: &ClassDraw, tasks: &[usize], rng: &mut ChaCha8Rng) -> Vec<(usize, TaskObs)> {
    let (mean, cov, noise) = draw;
    tasks
        .iter()
        .map(|&t| {
            let n = SAMPLES[t];
            let q = noise * ChiSquared::new(n).expect("valid χ²").sample(rng);
            (
                t,
                TaskObs {
                    w: gaussian(mean, cov, rng),
                    n,
                    q,
                },
            )
        })
        .collect()
}

/// NIW × IG: `Σ ~ IW(ν0, Σ0)` (as the inverse of a Wishart(ν0, Σ0⁻¹) sum of ν0 outer
/// products; ν0 an integer), `μ ~ N(μ0, Σ/k0)`, `σ² ~ IG(α0, β0)`.
fn full_draw(p: &Hyperprior, rng: &mut ChaCha8Rng) -> ClassDraw {
    let d = p.dim();
    let inv_scale = p.scale().clone().try_inverse().expect("invertible Σ0");
    let zero = DVector::zeros(d);
    let mut wishart = DMatrix::zeros(d, d);
    for _ in 0..p.dof() as usize {
        let z = gaussian(&zero, &inv_scale, rng);
        wishart += &z * z.transpose();
    }
    let cov = wishart.try_inverse().expect("invertible Wishart draw");
    let mean = gaussian(p.mean(), &(&cov / p.strength()), rng);
    (mean, cov, inv_gamma(p.shape(), p.rate(), rng))
}

/// NIG per dimension (diag) or shared (iso): `v ~ IG(a_v, b_v)`, `μ_j ~ N(μ0j, v_j/k0)`.
fn variance_draw(f: &VarianceFamily, rng: &mut ChaCha8Rng) -> ClassDraw {
    let d = f.mean.len();
    let shared = inv_gamma(f.shape, f.rates[0], rng);
    let v = DVector::from_fn(d, |j, _| {
        if f.isotropic {
            shared
        } else {
            inv_gamma(f.shape, f.rates[j], rng)
        }
    });
    let mean = DVector::from_fn(d, |j, _| {
        f.mean[j] + (v[j] / f.strength).sqrt() * normal(rng)
    });
    let noise = inv_gamma(f.noise_shape, f.noise_rate, rng);
    (mean, DMatrix::from_diagonal(&v), noise)
}

/// Known Σ: `μ ~ N(μ0, Σ/k0)`, `σ² ~ IG(α0, β0)`.
fn known_draw(p: &Hyperprior, cov: &DMatrix<f64>, rng: &mut ChaCha8Rng) -> ClassDraw {
    let mean = gaussian(p.mean(), &(cov / p.strength()), rng);
    (mean, cov.clone(), inv_gamma(p.shape(), p.rate(), rng))
}

/// A partition of the tasks from the Chinese-restaurant process CRP(τ).
fn crp(rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut labels: Vec<usize> = Vec::with_capacity(TASKS);
    let mut sizes: Vec<usize> = Vec::new();
    for t in 0..TASKS {
        let u = rng.random::<f64>() * (t as f64 + TAU);
        let mut acc = 0.0;
        let c = sizes
            .iter()
            .position(|&s| {
                acc += s as f64;
                u < acc
            })
            .unwrap_or(sizes.len());
        if c == sizes.len() {
            sizes.push(0);
        }
        sizes[c] += 1;
        labels.push(c);
    }
    labels
}

/// (K, the largest class size) of a partition.
fn statistics(labels: &[usize]) -> [f64; 2] {
    let k = labels.iter().max().map_or(0, |&c| c + 1);
    let largest = (0..k)
        .map(|c| labels.iter().filter(|&&l| l == c).count())
        .max()
        .unwrap_or(0);
    [k as f64, largest as f64]
}

/// The exact CRP(τ) means of [`statistics`], by enumerating the partitions:
/// `P(c) = τ^K Γ(τ)/Γ(τ+M) Π_c Γ(M_c)`.
fn exact_means() -> [f64; 2] {
    let mut means = [0.0; 2];
    for c in all_partitions(TASKS) {
        let k = c.iter().max().map_or(0, |&l| l + 1);
        let ln_p = k as f64 * TAU.ln() + ln_gamma(TAU) - ln_gamma(TAU + TASKS as f64)
            + (0..k)
                .map(|l| ln_gamma(c.iter().filter(|&&x| x == l).count() as f64))
                .sum::<f64>();
        let s = statistics(&c);
        for (mean, v) in means.iter_mut().zip(s) {
            *mean += ln_p.exp() * v;
        }
    }
    means
}

/// The successive-conditional simulator: per iteration, observations given the partition
/// (one `draw` per class), then one sweep and `moves` split–merge attempts. Returns, per
/// statistic, the mean and its batch-means standard error.
fn successive_conditional<F: ComponentFamily>(
    family: &F,
    draw: impl Fn(&mut ChaCha8Rng) -> ClassDraw,
    moves: usize,
    seed: u64,
) -> [(f64, f64); 2] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut labels = crp(&mut rng);
    let mut batch_sums = vec![[0.0; 2]; BATCHES];
    for it in 0..ITERATIONS {
        let k = labels.iter().max().map_or(0, |&c| c + 1);
        let mut obs: Vec<Option<TaskObs>> = vec![None; TASKS];
        for c in 0..k {
            let members: Vec<usize> = (0..TASKS).filter(|&t| labels[t] == c).collect();
            let params = draw(&mut rng);
            for (t, o) in class_tasks(&params, &members, &mut rng) {
                obs[t] = Some(o);
            }
        }
        let obs: Vec<TaskObs> = obs
            .into_iter()
            .map(|o| o.expect("every task drawn"))
            .collect();
        let mut gibbs = Gibbs::new(family, &obs, &labels).expect("sampler");
        gibbs.sweep(TAU, &mut rng).expect("sweep");
        for _ in 0..moves {
            gibbs.split_merge(TAU, &mut rng).expect("split–merge");
        }
        labels = gibbs.assignment();
        let s = statistics(&labels);
        let batch = &mut batch_sums[it * BATCHES / ITERATIONS];
        batch[0] += s[0];
        batch[1] += s[1];
    }
    let per_batch = (ITERATIONS / BATCHES) as f64;
    let mut out = [(0.0, 0.0); 2];
    for (i, o) in out.iter_mut().enumerate() {
        let means: Vec<f64> = batch_sums.iter().map(|b| b[i] / per_batch).collect();
        let mean = means.iter().sum::<f64>() / BATCHES as f64;
        let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
        *o = (mean, (var / BATCHES as f64).sqrt());
    }
    out
}

/// The largest |z| of the two statistics against the exact prior means.
fn worst_z<F: ComponentFamily>(
    family: &F,
    draw: impl Fn(&mut ChaCha8Rng) -> ClassDraw,
    moves: usize,
    seed: u64,
) -> f64 {
    let exact = exact_means();
    successive_conditional(family, draw, moves, seed)
        .iter()
        .zip(exact)
        .map(|((mean, se), e)| (mean - e).abs() / se)
        .fold(0.0, f64::max)
}

fn prior() -> Hyperprior {
    let scale = DMatrix::from_row_slice(2, 2, &[0.5, 0.1, 0.1, 0.3]);
    Hyperprior::new(
        DVector::from_vec(vec![0.2, -0.1]),
        0.5,
        4.0,
        scale,
        3.0,
        2.0,
    )
    .expect("valid prior")
}

fn variance_family(p: &Hyperprior, class_cov: ClassCov) -> VarianceFamily {
    let settings = ModelSettings {
        class_cov,
        noise_scope: NoiseScope::Class,
        ..ModelSettings::paper()
    };
    ModelPrior::new(p, settings)
        .expect("model prior")
        .variance_family()
}

/// |z| < 4 for both statistics (a false alarm about once in 8 000 per statistic): the
/// batch-means standard error accounts for the chain's autocorrelation, 24 batches of 500.
const Z_MAX: f64 = 4.0;

#[test]
fn every_family_gets_it_right_with_and_without_split_merge() {
    let p = prior();
    let cov = DMatrix::from_row_slice(2, 2, &[0.4, 0.05, 0.05, 0.2]);
    let full = FullFamily::new(&p);
    let diag = variance_family(&p, ClassCov::Diag);
    let iso = variance_family(&p, ClassCov::Iso);
    let known = KnownCovFamily::new(&p, &cov).expect("SPD Σ");
    for moves in [0, 1] {
        let seed = 7 + moves as u64;
        let z = [
            ("full", worst_z(&full, |r| full_draw(&p, r), moves, seed)),
            (
                "diag",
                worst_z(&diag, |r| variance_draw(&diag, r), moves, seed),
            ),
            (
                "iso",
                worst_z(&iso, |r| variance_draw(&iso, r), moves, seed),
            ),
            (
                "tied",
                worst_z(&known, |r| known_draw(&p, &cov, r), moves, seed),
            ),
        ];
        for (family, z) in z {
            assert!(z < Z_MAX, "{family}, split–merge {moves}: |z| = {z}");
        }
    }
}

#[test]
fn a_family_that_disagrees_with_the_data_is_caught() {
    // The same test with the tied family told a covariance 4× smaller than the data's:
    // the sampler then splits classes too often and E[K] drifts far from the prior's.
    let p = prior();
    let cov = DMatrix::from_row_slice(2, 2, &[0.4, 0.05, 0.05, 0.2]);
    let wrong = KnownCovFamily::new(&p, &(&cov / 4.0)).expect("SPD Σ");
    let z = worst_z(&wrong, |r| known_draw(&p, &cov, r), 0, 9);
    assert!(z > 2.0 * Z_MAX, "|z| = {z}");
}
