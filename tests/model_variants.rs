//! Evidence for the model extensions of docs/model.md §10 on the inverted pendulum (2 true
//! classes, M = 10): which `ModelSettings` make MCMTL recover the classes.
//!
//! Both tests are `#[ignore]`d (minutes in release mode); run them with
//! `cargo test --release --test model_variants -- --ignored --nocapture`.
//! `BMTL_VARIANTS=name,name`, `BMTL_NS=100,300` and `BMTL_SEEDS=5` restrict the grid.

use std::ops::ControlFlow;

use bmtl::benchmark::adjusted_rand_index;
use bmtl::env::default_classes;
use bmtl::inference::{NoObserver, ResolvedPrior, log_joint_given_weights, partition_log_joint};
use bmtl::model::{ClassCov, HyperpriorScale, ModelSettings, NoiseScope, TaskStats};
use bmtl::rl::{
    EvaluationSettings, GreedyPolicy, IterationObserver, IterationReport, Method, PendulumTask,
    Policy, PolicyIterationSettings, Purpose, balanced_steps, policy_iteration, stream_rng,
    task_stats,
};

const M: usize = 10;

fn model(noise: NoiseScope, cov: ClassCov, scale: HyperpriorScale, sm: usize) -> ModelSettings {
    ModelSettings {
        noise_scope: noise,
        class_cov: cov,
        hyperprior_scale: scale,
        split_merge: sm,
        tied: false,
        empirical_mean: false,
        ..ModelSettings::paper()
    }
}

/// The variants compared, by name: the model and k0 (the paper's k0 = 1; a small k0 frees
/// the class means from the within-class scale, beyond docs/model.md §10).
fn variants() -> Vec<(&'static str, ModelSettings, f64, f64)> {
    use ClassCov::*;
    use HyperpriorScale::*;
    use NoiseScope::*;
    let all = vec![
        ("paper", ModelSettings::paper(), 1.0, 30.0),
        ("task-full-fixed", model(Task, Full, Fixed, 0), 1.0, 30.0),
        ("task-full-emp", model(Task, Full, Empirical, 0), 1.0, 30.0),
        ("task-diag-fixed", model(Task, Diag, Fixed, 0), 1.0, 30.0),
        ("task-diag-emp", model(Task, Diag, Empirical, 0), 1.0, 30.0),
        ("task-iso-emp", model(Task, Iso, Empirical, 0), 1.0, 30.0),
        (
            "class-diag-emp",
            model(Class, Diag, Empirical, 0),
            1.0,
            30.0,
        ),
        (
            "k0=0.01 task-full-emp",
            model(Task, Full, Empirical, 0),
            0.01,
            30.0,
        ),
        (
            "k0=0.01 task-diag-emp",
            model(Task, Diag, Empirical, 0),
            0.01,
            30.0,
        ),
        (
            "nu0=59 task-diag-emp",
            model(Task, Diag, Empirical, 0),
            1.0,
            59.0,
        ),
        (
            "nu0=129 task-diag-emp",
            model(Task, Diag, Empirical, 0),
            1.0,
            129.0,
        ),
        (
            "nu0=59 task-iso-emp",
            model(Task, Iso, Empirical, 0),
            1.0,
            59.0,
        ),
        (
            "nu0=59 task-full-emp",
            model(Task, Full, Empirical, 0),
            1.0,
            59.0,
        ),
        (
            "nu0=129 task-full-emp",
            model(Task, Full, Empirical, 0),
            1.0,
            129.0,
        ),
        (
            "nu0=59 k0=0.01 task-diag-emp",
            model(Task, Diag, Empirical, 0),
            0.01,
            59.0,
        ),
        (
            "nu0=129 k0=0.01 task-diag-emp",
            model(Task, Diag, Empirical, 0),
            0.01,
            129.0,
        ),
        (
            "nu0=129 k0=0.01 task-full-emp",
            model(Task, Full, Empirical, 0),
            0.01,
            129.0,
        ),
        (
            "task-diag-emp-sm",
            model(Task, Diag, Empirical, 1),
            1.0,
            30.0,
        ),
        (
            "nu0=59 task-diag-emp-sm",
            model(Task, Diag, Empirical, 1),
            1.0,
            59.0,
        ),
        (
            "task-full-emp-sm",
            model(Task, Full, Empirical, 1),
            1.0,
            30.0,
        ),
    ];
    // Tied covariance (docs/model.md §10.6): the same models with one Σ shared by the classes.
    let tied = |m: ModelSettings| ModelSettings { tied: true, ..m };
    let pw = |m: ModelSettings| ModelSettings {
        paper_weights: true,
        ..m
    };
    let mu = |m: ModelSettings| ModelSettings {
        empirical_mean: true,
        ..m
    };
    let mut all = all;
    all.extend([
        (
            "tied-task-full-fixed",
            tied(model(Task, Full, Fixed, 0)),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-fixed",
            tied(model(Task, Diag, Fixed, 0)),
            1.0,
            30.0,
        ),
        (
            "tied-task-iso-fixed",
            tied(model(Task, Iso, Fixed, 0)),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-emp",
            tied(model(Task, Diag, Empirical, 0)),
            1.0,
            30.0,
        ),
        (
            "tied-class-full-fixed",
            tied(model(Class, Full, Fixed, 0)),
            1.0,
            30.0,
        ),
        (
            "tied-task-full-fixed-sm",
            tied(model(Task, Full, Fixed, 1)),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-fixed-sm",
            tied(model(Task, Diag, Fixed, 1)),
            1.0,
            30.0,
        ),
        (
            "tied-task-iso-fixed-mu",
            mu(tied(model(Task, Iso, Fixed, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-fixed-mu",
            mu(tied(model(Task, Diag, Fixed, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-full-fixed-mu",
            mu(tied(model(Task, Full, Fixed, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-iso-emp-mu",
            mu(tied(model(Task, Iso, Empirical, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-emp-mu",
            mu(tied(model(Task, Diag, Empirical, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-full-emp-mu",
            mu(tied(model(Task, Full, Empirical, 0))),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-emp-mu-sm",
            mu(tied(model(Task, Diag, Empirical, 1))),
            1.0,
            30.0,
        ),
        (
            "tied-task-iso-emp-mu-sm",
            mu(tied(model(Task, Iso, Empirical, 1))),
            1.0,
            30.0,
        ),
        (
            "tied-task-diag-emp-mu-sm-pw",
            pw(mu(tied(model(Task, Diag, Empirical, 1)))),
            1.0,
            30.0,
        ),
        (
            "tied-task-iso-emp-mu-sm-pw",
            pw(mu(tied(model(Task, Iso, Empirical, 1)))),
            1.0,
            30.0,
        ),
        (
            "task-diag-emp-mu",
            mu(model(Task, Diag, Empirical, 0)),
            1.0,
            30.0,
        ),
        (
            "task-full-fixed-mu",
            mu(model(Task, Full, Fixed, 0)),
            1.0,
            30.0,
        ),
        (
            "k0=0.1 tied-task-diag-fixed",
            tied(model(Task, Diag, Fixed, 0)),
            0.1,
            30.0,
        ),
        (
            "k0=3 tied-task-diag-fixed",
            tied(model(Task, Diag, Fixed, 0)),
            3.0,
            30.0,
        ),
        (
            "k0=10 tied-task-diag-fixed",
            tied(model(Task, Diag, Fixed, 0)),
            10.0,
            30.0,
        ),
        (
            "k0=3 tied-task-full-fixed",
            tied(model(Task, Full, Fixed, 0)),
            3.0,
            30.0,
        ),
    ]);
    match std::env::var("BMTL_VARIANTS") {
        Ok(names) => {
            let names: Vec<&str> = names.split(',').collect();
            all.into_iter()
                .filter(|(n, _, _, _)| names.contains(n))
                .collect()
        }
        Err(_) => all,
    }
}

fn grid() -> (Vec<usize>, u64) {
    let ns = std::env::var("BMTL_NS")
        .map(|v| v.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or_else(|_| vec![100, 300, 500]);
    let seeds = std::env::var("BMTL_SEEDS").map_or(10, |v| v.parse().unwrap());
    (ns, seeds)
}

fn draw_tasks(seed: u64, n: usize) -> Vec<PendulumTask> {
    let classes = default_classes();
    (0..M as u64)
        .map(|m| PendulumTask::draw(&classes, seed, m, n))
        .collect()
}

fn settings(model: ModelSettings, k0: f64, nu0: f64) -> PolicyIterationSettings {
    let mut s = bmtl::experiment::paper::pendulum_policy_iteration().unwrap();
    s.mcmtl.model = model;
    let p = &s.prior;
    s.prior = bmtl::model::Hyperprior::isotropic(
        p.dim(),
        k0,
        nu0,
        p.scale()[(0, 0)],
        p.shape(),
        p.rate(),
    )
    .unwrap();
    s
}

/// ln p of the one-class, true and singleton partitions under the variant, and its scale.
fn partition_joints(
    stats: &[TaskStats],
    truth: &[usize],
    s: &PolicyIterationSettings,
) -> ([f64; 5], Option<f64>) {
    let resolved = ResolvedPrior::resolve(stats, &s.prior, &s.mcmtl.model, &s.mcmtl.em).unwrap();
    let at =
        |a: &[usize]| partition_log_joint(stats, &resolved, a, &s.mcmtl.em, s.mcmtl.tau).unwrap();
    let singletons: Vec<usize> = (0..stats.len()).collect();
    let stl = resolved
        .fit_partition(stats, &singletons, &s.mcmtl.em)
        .unwrap()
        .weights();
    let on_stl = |a: &[usize]| {
        log_joint_given_weights(stats, &resolved, stl.clone(), a, s.mcmtl.tau).unwrap()
    };
    (
        [
            at(&vec![0; stats.len()]),
            at(truth),
            at(&singletons),
            on_stl(&vec![0; stats.len()]),
            on_stl(truth),
        ],
        resolved.scale,
    )
}

fn fmt_scale(s: Option<f64>) -> String {
    s.map_or("-".into(), |v| format!("{v:.3e}"))
}

/// Step 1 only (random policy): does the true partition beat one class under the model?
#[test]
#[ignore]
fn pendulum_partition_evidence_by_variant() {
    let (ns, seeds) = grid();
    println!(
        "variant | N | mean ln p(one) | mean ln p(true) | mean ln p(singletons) | true − one min … max | runs true > one | scale range"
    );
    for (name, model, k0, nu0) in variants() {
        let s = settings(model, k0, nu0);
        for &n in &ns {
            let (mut sums, mut wins, mut gaps, mut scales) = ([0.0; 3], 0, Vec::new(), Vec::new());
            let (mut stl_wins, mut stl_gaps) = (0, Vec::new());
            for seed in 0..seeds {
                let tasks = draw_tasks(seed, n);
                let truth: Vec<usize> = tasks.iter().map(|t| t.class).collect();
                let stats: Vec<TaskStats> = tasks
                    .iter()
                    .enumerate()
                    .map(|(m, t)| task_stats(t, &Policy::Random, seed, m, s.gamma).unwrap())
                    .collect();
                let (lj, scale) = partition_joints(&stats, &truth, &s);
                (0..3).for_each(|i| sums[i] += lj[i] / seeds as f64);
                wins += usize::from(lj[1] > lj[0]);
                gaps.push(lj[1] - lj[0]);
                stl_wins += usize::from(lj[4] > lj[3]);
                stl_gaps.push(lj[4] - lj[3]);
                scales.extend(scale);
            }
            let (gmin, gmax) = min_max(&gaps);
            let (smin, smax) = min_max(&scales);
            let (tmin, tmax) = min_max(&stl_gaps);
            println!(
                "{name} | {n} | {:.1} | {:.1} | {:.1} | {gmin:.1} … {gmax:.1} | {wins}/{seeds} | {tmin:.1} … {tmax:.1} | {stl_wins}/{seeds} | {}",
                sums[0],
                sums[1],
                sums[2],
                if scales.is_empty() {
                    "-".into()
                } else {
                    format!("{smin:.3e} … {smax:.3e}")
                }
            );
        }
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

/// Records every step's weights and MCMTL assignment.
#[derive(Default)]
struct Steps {
    weights: Vec<Vec<nalgebra::DVector<f64>>>,
    assignments: Vec<Vec<usize>>,
}

impl IterationObserver for Steps {
    fn on_iteration(&mut self, r: &IterationReport<'_>) -> ControlFlow<()> {
        self.weights.push(r.weights.to_vec());
        self.assignments
            .push(r.assignment.map(<[usize]>::to_vec).unwrap_or_default());
        ControlFlow::Continue(())
    }
}

fn greedy_policies(weights: &[nalgebra::DVector<f64>]) -> Vec<GreedyPolicy> {
    weights
        .iter()
        .map(|w| GreedyPolicy::new(w).unwrap())
        .collect()
}

fn mean_balanced_steps(tasks: &[PendulumTask], policies: &[GreedyPolicy], seed: u64) -> f64 {
    let eval = EvaluationSettings::default();
    tasks
        .iter()
        .zip(policies)
        .enumerate()
        .map(|(m, (t, p))| {
            balanced_steps(
                &t.params,
                p,
                &eval,
                &mut stream_rng(seed, m as u64, Purpose::Evaluation),
            )
        })
        .sum::<f64>()
        / tasks.len() as f64
}

/// Full policy iteration with MCMTL per variant: K, ARI and the partition log joints at each
/// step, the scale, and balanced steps of MCMTL vs SCMTL under the same variant.
#[test]
#[ignore]
fn pendulum_model_variants() {
    let (ns, seeds) = grid();
    for (name, model, k0, nu0) in variants() {
        let s = settings(model, k0, nu0);
        println!("## {name}");
        println!(
            "seed | N | K per step | ARI per step | steps true > one | (true − one) step 1, 10 | (true − singletons) step 1, 10 | scale step 1, 10 | balanced MCMTL | balanced SCMTL"
        );
        for &n in &ns {
            let (mut ari_sum, mut k2, mut bal_mc, mut bal_sc) = (0.0, 0, 0.0, 0.0);
            for seed in 0..seeds {
                let tasks = draw_tasks(seed, n);
                let truth: Vec<usize> = tasks.iter().map(|t| t.class).collect();
                let mut steps = Steps::default();
                let mc = policy_iteration(
                    &tasks,
                    Method::Mcmtl,
                    &s,
                    seed,
                    None,
                    &mut steps,
                    &mut NoObserver,
                )
                .unwrap();
                let sc = policy_iteration(
                    &tasks,
                    Method::Scmtl,
                    &s,
                    seed,
                    None,
                    &mut bmtl::rl::NoIterationObserver,
                    &mut NoObserver,
                )
                .unwrap();
                let mut policies = vec![Policy::Random; M];
                let (mut ks, mut aris, mut wins, mut gaps, mut gaps_s, mut scales) = (
                    String::new(),
                    Vec::new(),
                    0,
                    Vec::new(),
                    Vec::new(),
                    Vec::new(),
                );
                for (k, w) in steps.weights.iter().enumerate() {
                    let stats: Vec<TaskStats> = tasks
                        .iter()
                        .zip(&policies)
                        .enumerate()
                        .map(|(m, (t, p))| task_stats(t, p, seed, m, s.gamma).unwrap())
                        .collect();
                    let (lj, scale) = partition_joints(&stats, &truth, &s);
                    let a = &steps.assignments[k];
                    ks.push_str(&(a.iter().max().map_or(0, |v| v + 1)).to_string());
                    aris.push(adjusted_rand_index(a, &truth).unwrap());
                    wins += usize::from(lj[1] > lj[0]);
                    gaps.push(lj[1] - lj[0]);
                    gaps_s.push(lj[1] - lj[2]);
                    scales.push(scale);
                    policies = w.iter().cloned().map(Policy::Greedy).collect();
                }
                let last = aris.len() - 1;
                let bm = mean_balanced_steps(&tasks, &greedy_policies(&mc.weights), seed);
                let bs = mean_balanced_steps(&tasks, &greedy_policies(&sc.weights), seed);
                ari_sum += aris[last];
                k2 += usize::from(mc.summaries[last].classes == 2);
                bal_mc += bm;
                bal_sc += bs;
                println!(
                    "{seed} | {n} | {ks} | {} | {wins}/{} | {:.1}, {:.1} | {:.1}, {:.1} | {}, {} | {bm:.0} | {bs:.0}",
                    aris.iter()
                        .map(|a| format!("{a:.2}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                    aris.len(),
                    gaps[0],
                    gaps[last],
                    gaps_s[0],
                    gaps_s[last],
                    fmt_scale(scales[0]),
                    fmt_scale(scales[last]),
                );
            }
            let sf = seeds as f64;
            println!(
                "**{name} N = {n}: final ARI mean {:.2}, runs with K = 2 at the end {k2}/{seeds}, balanced steps MCMTL {:.0} vs SCMTL {:.0}**",
                ari_sum / sf,
                bal_mc / sf,
                bal_sc / sf
            );
        }
    }
}

/// Policy iteration with the true classes given (EM per true class, no Gibbs) under each
/// variant: the balanced steps MCMTL could reach if it recovered the classes exactly.
#[test]
#[ignore]
fn pendulum_oracle_classes() {
    let (ns, seeds) = grid();
    for (name, model, k0, nu0) in variants() {
        let s = settings(model, k0, nu0);
        for &n in &ns {
            let mut total = 0.0;
            let mut per_seed = Vec::new();
            for seed in 0..seeds {
                let tasks = draw_tasks(seed, n);
                let truth: Vec<usize> = tasks.iter().map(|t| t.class).collect();
                let mut policies = vec![Policy::Random; M];
                let mut greedy = Vec::new();
                for _ in 0..s.iterations {
                    let stats: Vec<TaskStats> = tasks
                        .iter()
                        .zip(&policies)
                        .enumerate()
                        .map(|(m, (t, p))| task_stats(t, p, seed, m, s.gamma).unwrap())
                        .collect();
                    let resolved =
                        ResolvedPrior::resolve(&stats, &s.prior, &s.mcmtl.model, &s.mcmtl.em)
                            .unwrap();
                    let w = resolved
                        .fit_partition(&stats, &truth, &s.mcmtl.em)
                        .unwrap()
                        .weights();
                    greedy = greedy_policies(&w);
                    policies = w.into_iter().map(Policy::Greedy).collect();
                }
                let b = mean_balanced_steps(&tasks, &greedy, seed);
                per_seed.push(format!("{b:.0}"));
                total += b;
            }
            println!(
                "**oracle {name} N = {n}: balanced steps {:.0}** ({})",
                total / seeds as f64,
                per_seed.join(" ")
            );
        }
    }
}
