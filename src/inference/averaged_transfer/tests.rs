//! Tests of `averaged_transfer.rs`.

use super::*;
use crate::inference::KeptDraws;
use crate::model::family::ln_noise_evidence;
use crate::model::{
    ClassCov, FullFamily, HyperpriorScale, ModelSettings, NoiseScope, TaskObs, set_evidence,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn task(centre: &DVector<f64>, n: usize, rng: &mut ChaCha8Rng) -> TaskStats {
    let d = centre.len();
    let w = centre + DVector::from_fn(d, |_, _| 0.1 * rng.sample::<f64, _>(StandardNormal));
    let x = DMatrix::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
    let y = &x * &w + DVector::from_fn(n, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
    TaskStats::from_regression(&x, &y).unwrap()
}

fn centres() -> [DVector<f64>; 2] {
    [
        DVector::from_vec(vec![1.0, -1.0, 0.5]),
        DVector::from_vec(vec![-1.0, 1.0, 0.0]),
    ]
}

/// Every option of docs/model.md §10 that changes the transfer, alone and together.
fn models() -> Vec<ModelSettings> {
    let base = ModelSettings::paper();
    vec![
        base,
        ModelSettings {
            noise_scope: NoiseScope::Task,
            ..base
        },
        ModelSettings {
            class_cov: ClassCov::Diag,
            ..base
        },
        ModelSettings {
            class_cov: ClassCov::Iso,
            noise_scope: NoiseScope::Task,
            ..base
        },
        ModelSettings {
            class_cov: ClassCov::Iso,
            tied: true,
            ..base
        },
        ModelSettings {
            tied: true,
            empirical_mean: true,
            hyperprior_scale: HyperpriorScale::Empirical,
            noise_scope: NoiseScope::Task,
            ..base
        },
        ModelSettings::extended(),
    ]
}

/// §3 by explicit inverses: `V = (G/σ² + Σ⁻¹)⁻¹`, `m = V (g/σ² + Σ⁻¹μ)`.
fn dense(p: &ClassParams, s: &TaskStats, noise: f64) -> (DVector<f64>, DMatrix<f64>) {
    let cov_inv = p.cov.clone().try_inverse().unwrap();
    let v = (&s.gram / noise + &cov_inv).try_inverse().unwrap();
    let m = &v * (&s.cross / noise + &cov_inv * &p.mean);
    (m, v)
}

/// The new task's posterior under a class: §3 by explicit inverses under class noise;
/// under task noise `new_task_posterior`'s (its σ² EM is tested on its own).
fn posterior_under(
    theta: &ClassParams,
    s: &TaskStats,
    prior: &ModelPrior,
    em: &EmSettings,
) -> (DVector<f64>, DMatrix<f64>) {
    if prior.settings().noise_scope == NoiseScope::Class {
        return dense(theta, s, theta.noise_var);
    }
    let post = new_task_posterior(&theta.prepare().unwrap(), s, prior, em).unwrap();
    (post.mean, post.cov)
}

/// `w ↦ ln p(w, R | S)` by the ratio of evidences `E(S ∪ {w}) − E(S)` from the class's
/// sums (not the predictive's closed form), plus, under task noise, the task's IG factor
/// by its formula.
type Joint<'a> = Box<dyn Fn(&TaskStats, &DVector<f64>) -> f64 + 'a>;

fn ratio<'a, F: ComponentFamily + 'a>(
    family: F,
    prior: &'a ModelPrior,
    members: &[TaskObs],
) -> Joint<'a> {
    let mut class = family.empty();
    for o in members {
        family.add(&mut class, &family.observe(o)).unwrap();
    }
    let before = family.ln_evidence(&class);
    Box::new(move |s: &TaskStats, w: &DVector<f64>| {
        let (n, q) = (s.n as f64, s.residual(w));
        let mut with = class.clone();
        let obs = family.observe(&prior.class_obs(w.clone(), n, q));
        family.add(&mut with, &obs).unwrap();
        let own = match prior.settings().noise_scope {
            NoiseScope::Class => 0.0,
            NoiseScope::Task => ln_noise_evidence(prior.niw().shape(), prior.niw().rate(), n, q),
        };
        family.ln_evidence(&with) - before + own
    })
}

fn joint<'a>(
    prior: &'a ModelPrior,
    known: Option<&KnownCovFamily>,
    members: &[TaskObs],
) -> Joint<'a> {
    match (known, prior.settings().class_cov) {
        (Some(f), _) => ratio(f.clone(), prior, members),
        (None, ClassCov::Full) => ratio(FullFamily::new(prior.niw()), prior, members),
        (None, _) => ratio(prior.variance_family(), prior, members),
    }
}

#[test]
fn averaged_transfer_is_the_closed_form_mixture_under_every_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(82);
    let c = centres();
    let train: Vec<TaskStats> = (0..6).map(|t| task(&c[t % 2], 10, &mut rng)).collect();
    let new = task(&c[1], 5, &mut rng);
    let p = Hyperprior::isotropic(3, 0.1, 4.0, 0.5, 2.0, 1.0).unwrap();
    let truth = [0, 1, 0, 1, 0, 1];
    let draws: [&[usize]; 4] = [&truth, &truth, &[0; 6], &[0, 1, 0, 1, 0, 2]];
    for model in models() {
        let settings = McmtlSettings {
            model,
            ..McmtlSettings::regression()
        };
        let em = settings.em;
        let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
        let mut fit = run.fit_partition(&train, &truth, &em).unwrap();
        fit.tau = Some(2.0);
        fit.kept = KeptDraws::new();
        for d in draws {
            fit.kept.push(d);
        }
        let got = AveragedTransfer::new(&fit, &train, &p, &settings)
            .unwrap()
            .transfer(&new)
            .unwrap();

        let paper = ResolvedPrior::paper(&p).unwrap();
        let weights_of = |members: &[usize], run_fit: &ClassFit| {
            if model.paper_weights {
                let refs: Vec<&TaskStats> = members.iter().map(|&t| &train[t]).collect();
                let paper_fit = fit_class(&refs, &paper.prior, &em).unwrap();
                posterior_under(&paper_fit.params, &new, &paper.prior, &em)
            } else {
                posterior_under(&run_fit.params, &new, &run.prior, &em)
            }
        };
        let stl_run = fit_class(&[&new], &run.prior, &em).unwrap();
        let stl_w = if model.paper_weights {
            fit_class(&[&new], &paper.prior, &em).unwrap()
        } else {
            stl_run.clone()
        };
        let (mut mean, mut second) = (DVector::zeros(3), DMatrix::zeros(3, 3));
        let mut probs: Vec<(Vec<usize>, f64)> = Vec::new();
        let mut add = |members: Vec<usize>, p: f64| match probs.iter_mut().find(|x| x.0 == members)
        {
            Some(x) => x.1 += p,
            None => probs.push((members, p)),
        };
        for (labels, weight) in [
            (&truth[..], 0.5),
            (&[0; 6][..], 0.25),
            (&[0, 1, 0, 1, 0, 2][..], 0.25),
        ] {
            let part = run.fit_partition(&train, labels, &em).unwrap();
            let known = model.tied.then(|| {
                KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
            });
            // Laplace's point under the tied family: the posterior under its Gaussian
            // predictive N((k0 μ0 + Σŵ)/k', Σ(1 + 1/k')), with the class's σ² under class
            // noise and the new task's own (EM) for a new class.
            let gaussian_point = |obs: &[TaskObs], noise_var: f64| {
                let niw = run.prior.niw();
                let k = niw.strength() + obs.len() as f64;
                let sum = obs
                    .iter()
                    .fold(niw.mean() * niw.strength(), |acc, o| acc + &o.w);
                let gaussian = ClassParams {
                    mean: sum / k,
                    cov: &part.classes[0].fit.params.cov * (1.0 + 1.0 / k),
                    noise_var,
                };
                if obs.is_empty() {
                    let theta = gaussian.prepare().unwrap();
                    let post = own_noise_posterior(&theta, &new, &run.prior, &em).unwrap();
                    return (post.mean, post.cov);
                }
                posterior_under(&gaussian, &new, &run.prior, &em)
            };
            let mut options = Vec::new();
            for class in &part.classes {
                let obs: Vec<TaskObs> = class
                    .members
                    .iter()
                    .zip(&class.fit.tasks)
                    .map(|(&t, post)| {
                        run.prior.class_obs(
                            post.mean.clone(),
                            train[t].n as f64,
                            train[t].residual(&post.mean),
                        )
                    })
                    .collect();
                let (m, v) = match model.tied {
                    true => gaussian_point(&obs, class.fit.params.noise_var),
                    false => posterior_under(&class.fit.params, &new, &run.prior, &em),
                };
                let ln_e = (class.members.len() as f64).ln()
                    + joint(&run.prior, known.as_ref(), &obs)(&new, &m)
                    + 0.5 * v.determinant().ln();
                let (mw, vw) = weights_of(&class.members, &class.fit);
                options.push((class.members.clone(), ln_e, mw, vw));
            }
            let s0 = &stl_run.tasks[0];
            let niw = run.prior.niw();
            let noise0 = niw.rate() / (niw.shape() + 1.0);
            let (m0, v0) = match model.tied {
                true => gaussian_point(&[], noise0),
                false => (s0.mean.clone(), s0.cov.clone()),
            };
            let ln_new = 2.0f64.ln()
                + joint(&run.prior, known.as_ref(), &[])(&new, &m0)
                + 0.5 * v0.determinant().ln();
            let w0 = &stl_w.tasks[0];
            options.push((Vec::new(), ln_new, w0.mean.clone(), w0.cov.clone()));
            let top = options
                .iter()
                .map(|o| o.1)
                .fold(f64::NEG_INFINITY, f64::max);
            let total: f64 = options.iter().map(|o| (o.1 - top).exp()).sum();
            for (members, ln_w, m, v) in options {
                let omega = weight * (ln_w - top).exp() / total;
                mean += &m * omega;
                second += (&v + &m * m.transpose()) * omega;
                add(members, omega);
            }
        }
        let cov = second - &mean * mean.transpose();
        let label = model.label();
        assert!(
            (&got.mean - &mean).norm() < 1e-6 * mean.norm(),
            "{label}: {} {}",
            got.mean,
            mean
        );
        assert!((&got.cov - &cov).norm() < 1e-6 * cov.norm(), "{label}");
        for (members, p) in &probs {
            let found = got.classes.iter().find(|c| &c.members == members).unwrap();
            assert!(
                (found.probability - p).abs() < 1e-6,
                "{label} {members:?}: {} {p}",
                found.probability
            );
        }
        let total: f64 = got.classes.iter().map(|c| c.probability).sum();
        assert!((total - 1.0).abs() < 1e-12, "{label}");
        // The new task comes from the odd tasks' class: every model puts most of its
        // probability on classes of odd tasks only.
        let odd: f64 = got
            .classes
            .iter()
            .filter(|c| !c.members.is_empty() && c.members.iter().all(|t| t % 2 == 1))
            .map(|c| c.probability)
            .sum();
        assert!(odd > 0.5, "{label}: {:?}", got.classes);
    }
}

/// `ln ∫ exp f(w) dw` at d = 1 by the trapezoid rule, 4 001 points over `centre ± half`.
fn ln_integral(f: impl Fn(f64) -> f64, centre: f64, half: f64) -> f64 {
    let points = 4_001;
    let h = 2.0 * half / (points - 1) as f64;
    let values: Vec<f64> = (0..points)
        .map(|i| f(centre - half + h * i as f64))
        .collect();
    let top = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let inner: f64 = values.iter().map(|v| (v - top).exp()).sum::<f64>()
        - 0.5 * ((values[0] - top).exp() + (values[points - 1] - top).exp());
    top + (inner * h).ln()
}

/// One class of K tasks at d = 1 with class weight `ln e_S − ln K` against the integral
/// `ln ∫ exp f_S(w) dw − ½ ln 2π` by the trapezoid rule (4 001 points over ±12
/// posterior s.d., where the integrand is below e⁻⁷⁰ of its peak); and the same for a
/// new class, `ln e_0 − ln τ` against `f_∅` (over ±12 prior s.d. of its widest option).
fn laplace_error(model: ModelSettings, tasks: usize, samples: usize, seed: u64) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centre = DVector::from_vec(vec![1.5]);
    let train: Vec<TaskStats> = (0..tasks)
        .map(|_| task(&centre, samples, &mut rng))
        .collect();
    let new = task(&centre, 8, &mut rng);
    let p = Hyperprior::isotropic(1, 0.5, 3.0, 0.5, 2.0, 1.0).unwrap();
    let settings = McmtlSettings {
        model,
        ..McmtlSettings::regression()
    };
    let em = EmSettings {
        tolerance: 1e-12,
        max_iterations: 10_000,
    };
    let settings = McmtlSettings { em, ..settings };
    let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
    let fit = run.fit_partition(&train, &vec![0; tasks], &em).unwrap();
    let mixture = AveragedTransfer::new(&fit, &train, &p, &settings).unwrap();
    let run_posteriors = RunPosteriors::new(&mixture, std::slice::from_ref(&new));
    let weights = mixture
        .ln_evidences(std::slice::from_ref(&new), &run_posteriors)
        .unwrap();
    let posts = [run_posteriors.class(0).unwrap()];
    let stl = run_posteriors.stl().unwrap();
    let laplace = weights.class[0][0] - (tasks as f64).ln();
    let class = &fit.classes[0];
    let obs: Vec<TaskObs> = class
        .members
        .iter()
        .zip(&class.fit.tasks)
        .map(|(&t, post)| {
            let q = train[t].residual(&post.mean);
            run.prior.class_obs(post.mean.clone(), train[t].n as f64, q)
        })
        .collect();
    let known = model
        .tied
        .then(|| KnownCovFamily::new(run.prior.niw(), &class.fit.params.cov).unwrap());
    let (m, sd) = (posts[0][0].mean[0], posts[0][0].cov[(0, 0)].sqrt());
    let f = joint(&run.prior, known.as_ref(), &obs);
    let ln_2pi = (2.0 * std::f64::consts::PI).ln();
    let quadrature =
        ln_integral(|w| f(&new, &DVector::from_vec(vec![w])), m, 12.0 * sd) - 0.5 * ln_2pi;
    let fresh = weights.fresh[0][0] - mixture.tau.ln();
    let wide = (class.fit.params.cov[(0, 0)] * (1.0 + 1.0 / run.prior.niw().strength()))
        .max(stl[0].cov[(0, 0)])
        .sqrt();
    let f0 = joint(&run.prior, known.as_ref(), &[]);
    let fresh_quadrature = ln_integral(
        |w| f0(&new, &DVector::from_vec(vec![w])),
        stl[0].mean[0],
        12.0 * wide,
    ) - 0.5 * ln_2pi;
    (laplace - quadrature, fresh - fresh_quadrature)
}

#[test]
fn laplace_evidence_approaches_the_integral_as_the_class_grows() {
    // docs/model.md §10.12: exact in the limit of a known class (many tasks, each known
    // precisely), up to the new task's own noise under task noise (its σ²_new is
    // integrated over 8 samples whatever the class). With imprecise training tasks the
    // untied families keep a gap: θ_S's Σ counts the tasks' Σ_wm, the predictive only
    // the scatter of their ŵ; the tied family's Σ is the family's own.
    let base = ModelSettings::paper();
    for (model, untied) in [
        (base, true),
        (
            ModelSettings {
                noise_scope: NoiseScope::Task,
                ..base
            },
            true,
        ),
        (
            ModelSettings {
                class_cov: ClassCov::Diag,
                ..base
            },
            true,
        ),
        (
            ModelSettings {
                class_cov: ClassCov::Iso,
                tied: true,
                ..base
            },
            false,
        ),
    ] {
        let label = model.label();
        let (few, _) = laplace_error(model, 3, 30, 7);
        let (many, many_fresh) = laplace_error(model, 300, 30, 7);
        let (known, known_fresh) = laplace_error(model, 300, 3000, 7);
        assert!(few.is_finite() && many.is_finite(), "{label}");
        let own_noise = if model.noise_scope == NoiseScope::Task {
            0.02
        } else {
            0.002
        };
        assert!(known.abs() < own_noise, "{label}: {known}");
        if untied {
            assert!(known.abs() < many.abs() / 10.0, "{label}: {many} {known}");
        } else {
            assert!(
                many.abs() < 0.002 && many.abs() < few.abs(),
                "{label}: {few} {many}"
            );
            // A new class about the posterior under its Gaussian predictive, its σ² the
            // new task's own: what remains is the Student-t of 8 samples' noise (measured
            // −0.11; about STL's posterior −0.28 and −0.56).
            for fresh in [many_fresh, known_fresh] {
                assert!(fresh.abs() < 0.15, "{label}: {fresh}");
            }
        }
    }
}

/// The kept draws of the enumeration test: every partition of the training tasks, each
/// `round(1000 π_l)` times, π_l ∝ CRP(l; τ) · Π_S exp E_F(S) (its joint under the draw's
/// family at the tasks' EM estimates).
fn enumerated_draws(
    run: &ResolvedPrior,
    train: &[TaskStats],
    em: &EmSettings,
    tau: f64,
) -> Vec<(Vec<usize>, usize)> {
    let partitions = crate::testing::all_partitions(train.len());
    let ln_joint: Vec<f64> = partitions
        .iter()
        .map(|labels| {
            let part = run.fit_partition(train, labels, em).unwrap();
            let known = run.prior.settings().tied.then(|| {
                KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
            });
            part.classes
                .iter()
                .map(|class| {
                    let obs = class_obs(run, train, class);
                    let size = class.members.len();
                    let ln_factorial: f64 = (1..size).map(|i| (i as f64).ln()).sum();
                    tau.ln() + ln_factorial + set_ln_evidence(&run.prior, known.as_ref(), &obs)
                })
                .sum()
        })
        .collect();
    let total = ln_sum_exp(&ln_joint);
    partitions
        .into_iter()
        .zip(&ln_joint)
        .map(|(labels, lj)| (labels, (1000.0 * (lj - total).exp()).round() as usize))
        .filter(|(_, count)| *count > 0)
        .collect()
}

/// `(ŵ_m, n_m, q̂_m)` of a fitted class's tasks, mapped for the family.
fn class_obs(
    run: &ResolvedPrior,
    train: &[TaskStats],
    class: &crate::inference::mcmtl::McmtlClass,
) -> Vec<TaskObs> {
    class
        .members
        .iter()
        .zip(&class.fit.tasks)
        .map(|(&t, post)| {
            let q = train[t].residual(&post.mean);
            run.prior.class_obs(post.mean.clone(), train[t].n as f64, q)
        })
        .collect()
}

/// The family's evidence of a set of observations (the draw's known Σ under `tied`).
fn set_ln_evidence(prior: &ModelPrior, known: Option<&KnownCovFamily>, obs: &[TaskObs]) -> f64 {
    match (known, prior.settings().class_cov) {
        (Some(f), _) => set_evidence(f, obs),
        (None, ClassCov::Full) => set_evidence(&FullFamily::new(prior.niw()), obs),
        (None, _) => set_evidence(&prior.variance_family(), obs),
    }
    .unwrap()
}

#[test]
fn class_probabilities_match_enumeration_with_exact_evidences_on_a_tiny_case() {
    // docs/model.md §10.12 end to end, every model: three training tasks at d = 1 (two
    // near 1.5, one near −1), kept draws = all five partitions weighed by their joint;
    // the reference weighs each class S of each draw by M_S ∫ p(w, R_new | S) dw, the
    // integral by quadrature of the family's evidence ratio (τ ∫ p(w, R_new | ∅) dw for a
    // new class), without Laplace's method or θ_S. What remains is Laplace's error: the
    // Gaussian about (m_S, V_S) misses the Student-t tails of a small untied class (the
    // singleton {2}, far from the new task: 0.0003 against 0.008), a few hundredths
    // at most, where a wrong count, τ, volume or noise factor moves a probability by
    // tenths.
    let centres = [1.5, 1.5, -1.0];
    let p = Hyperprior::isotropic(1, 0.5, 3.0, 0.5, 2.0, 1.0).unwrap();
    let tau = 1.0;
    let mut worst = 0.0f64;
    for model in models() {
        let mut rng = ChaCha8Rng::seed_from_u64(91);
        let train: Vec<TaskStats> = centres
            .iter()
            .map(|&c| task(&DVector::from_vec(vec![c]), 200, &mut rng))
            .collect();
        let new = task(&DVector::from_vec(vec![1.5]), 6, &mut rng);
        let settings = McmtlSettings {
            model,
            ..McmtlSettings::regression()
        };
        let em = EmSettings {
            tolerance: 1e-12,
            max_iterations: 10_000,
        };
        let settings = McmtlSettings { em, ..settings };
        let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
        let draws = enumerated_draws(&run, &train, &em, tau);
        let mut fit = run.fit_partition(&train, &[0, 0, 1], &em).unwrap();
        fit.tau = Some(tau);
        fit.kept = KeptDraws::new();
        for (labels, count) in &draws {
            for _ in 0..*count {
                fit.kept.push(labels);
            }
        }
        let got = AveragedTransfer::new(&fit, &train, &p, &settings)
            .unwrap()
            .transfer(&new)
            .unwrap();

        let stl = fit_class(&[&new], &run.prior, &em).unwrap().tasks.remove(0);
        let kept: usize = draws.iter().map(|d| d.1).sum();
        let mut expected: Vec<(Vec<usize>, f64)> = Vec::new();
        for (labels, count) in &draws {
            let part = run.fit_partition(&train, labels, &em).unwrap();
            let known = model.tied.then(|| {
                KnownCovFamily::new(run.prior.niw(), &part.classes[0].fit.params.cov).unwrap()
            });
            let integral = |obs: &[TaskObs], centre: f64| {
                let f = joint(&run.prior, known.as_ref(), obs);
                ln_integral(|w| f(&new, &DVector::from_vec(vec![w])), centre, 15.0)
            };
            let mut options: Vec<(Vec<usize>, f64)> = part
                .classes
                .iter()
                .map(|class| {
                    let centre = class.fit.params.mean[0];
                    let size = (class.members.len() as f64).ln();
                    let ln_e = size + integral(&class_obs(&run, &train, class), centre);
                    (class.members.clone(), ln_e)
                })
                .collect();
            options.push((Vec::new(), tau.ln() + integral(&[], stl.mean[0])));
            let total = ln_sum_exp(&options.iter().map(|o| o.1).collect::<Vec<_>>());
            for (members, ln_e) in options {
                let omega = *count as f64 / kept as f64 * (ln_e - total).exp();
                match expected.iter_mut().find(|e| e.0 == members) {
                    Some(e) => e.1 += omega,
                    None => expected.push((members, omega)),
                }
            }
        }
        let label = model.label();
        assert_eq!(got.classes.len(), expected.len(), "{label}");
        for (members, p) in &expected {
            let found = got.classes.iter().find(|c| &c.members == members).unwrap();
            let error = (found.probability - p).abs();
            worst = worst.max(error);
        }
        // Not a degenerate case: the draws disagree on the new task's class.
        let held = expected.iter().filter(|e| e.1 > 0.1).count();
        assert!(held >= 2, "{label}: {expected:?}");
    }
    // Measured: 0.025 (task noise, class {0, 1}: 0.649 against 0.625).
    assert!(worst < 0.03, "{worst}");
}

#[test]
fn tied_class_weights_are_the_ratio_of_marginals_when_the_noise_is_known() {
    // docs/model.md §10.12: under the tied family the predictive of w is the Gaussian
    // N(μ'_S, Σ(1 + 1/k')) and, with σ² pinned by IG(α0, β0 = α0 s) at α0 = 10⁸, p(R | w)
    // is Gaussian too, so Laplace's method about the posterior under the predictive is
    // exact for every option, a new class included, at any d: the class weights are the
    // ratio of the Gaussian marginals ln M_S + ln p(R | μ'_S, Σ(1 + 1/k'), s) and
    // ln τ + ln p(R | μ0, Σ(1 + 1/k0), s). About STL's posterior instead (a prior other
    // than the new class's predictive) the new class's weight is off by several nats at
    // d = 5.
    let d = 5;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let centres = [
        DVector::from_element(d, 0.6),
        DVector::from_element(d, -0.6),
    ];
    let train: Vec<TaskStats> = (0..6)
        .map(|t| task(&centres[t % 2], 12, &mut rng))
        .collect();
    let new = task(&centres[1], 3, &mut rng);
    let s = 0.25;
    let p = Hyperprior::isotropic(d, 0.5, d as f64 + 2.0, 1.0, 1e8, 1e8 * s).unwrap();
    let model = ModelSettings {
        class_cov: ClassCov::Iso,
        tied: true,
        ..ModelSettings::paper()
    };
    let settings = McmtlSettings {
        model,
        ..McmtlSettings::regression()
    };
    let em = settings.em;
    let run = ResolvedPrior::resolve(&train, &p, &model, &em).unwrap();
    let mut fit = run.fit_partition(&train, &[0, 1, 0, 1, 0, 1], &em).unwrap();
    fit.tau = Some(2.0);
    fit.kept = KeptDraws::new();
    let got = AveragedTransfer::new(&fit, &train, &p, &settings)
        .unwrap()
        .transfer(&new)
        .unwrap();

    let niw = run.prior.niw();
    let shared = &fit.classes[0].fit.params.cov;
    let marginal = |mean: DVector<f64>, k: f64| {
        let theta = ClassParams {
            mean,
            cov: shared * (1.0 + 1.0 / k),
            noise_var: s,
        };
        theta
            .prepare()
            .unwrap()
            .posterior(&new)
            .unwrap()
            .ln_marginal
    };
    let mut ln_w: Vec<f64> = fit
        .classes
        .iter()
        .map(|class| {
            let k = niw.strength() + class.members.len() as f64;
            let sum = class
                .fit
                .tasks
                .iter()
                .fold(niw.mean() * niw.strength(), |acc, t| acc + &t.mean);
            (class.members.len() as f64).ln() + marginal(sum / k, k)
        })
        .collect();
    ln_w.push(2.0f64.ln() + marginal(niw.mean().clone(), niw.strength()));
    let total = ln_sum_exp(&ln_w);
    for (option, ln) in got.classes.iter().zip(&ln_w) {
        let expected = (ln - total).exp();
        assert!(
            (option.probability - expected).abs() < 1e-4,
            "{:?}: {} against {expected}",
            option.members,
            option.probability
        );
    }
    assert_eq!(got.classes.len(), ln_w.len());
    // Every option counts: a wrong volume term would move tenths.
    assert!(
        got.classes.iter().all(|c| c.probability > 0.05),
        "{:?}",
        got.classes
    );
}
