//! `learn` on the built-in pendulum's transitions, written to CSV and read back with the
//! shipped Lagoudakis–Parr features file, gives the built-in run's weights, partitions and
//! greedy actions bit for bit: the pendulum is one source of transitions for the one
//! policy-iteration loop.

use bmtl::env::default_classes;
use bmtl::experiment::learn::csv::{read_transitions, write_transitions};
use bmtl::experiment::learn::output::Policies;
use bmtl::experiment::learn::{
    FeatureChoice, LearnConfig, LearnProblem, NoLearnObserver, run_learn,
};
use bmtl::experiment::paper;
use bmtl::inference::{Method, NoObserver};
use bmtl::rl::{
    LearningTask, NoIterationObserver, PendulumTask, PolicyIterationSettings, RbfConfig,
    TaskTransitions, greedy_action, policy_iteration,
};

const SEED: u64 = 7;

fn small_settings() -> PolicyIterationSettings {
    let mut s = paper::pendulum_policy_iteration().unwrap();
    s.iterations = 3;
    s.mcmtl.n_outer = 2;
    s.mcmtl.gibbs_per_task = 3;
    s
}

fn pendulum_tasks(m: u64, n: usize) -> Vec<PendulumTask> {
    let classes = default_classes();
    (0..m)
        .map(|i| PendulumTask::draw(&classes, SEED, i, n))
        .collect()
}

/// The pendulum tasks through CSV text and the shipped features file.
fn problem_from_csv(tasks: &[PendulumTask], settings: &PolicyIterationSettings) -> LearnProblem {
    let names: Vec<String> = (0..tasks.len()).map(|m| format!("p{m}")).collect();
    let labels: Vec<String> = tasks.iter().map(|t| t.class.to_string()).collect();
    let transitions: Vec<TaskTransitions> = tasks
        .iter()
        .map(|t| TaskTransitions::from_pendulum(&t.samples))
        .collect();
    let mut csv = Vec::new();
    write_transitions(&mut csv, &names, &transitions, Some(&labels)).unwrap();
    let file = read_transitions(&csv[..], "t.csv", u64::MAX).unwrap();
    let features_file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/lagoudakis-parr-features.json"
    );
    let config: RbfConfig =
        serde_json::from_str(&std::fs::read_to_string(features_file).unwrap()).unwrap();
    LearnConfig {
        features: FeatureChoice::Explicit(config),
        actions: Some(3),
        methods: Method::ALL.to_vec(),
        iterations: settings.iterations,
        gamma: 0.9,
        mcmtl: settings.mcmtl,
        seed: SEED,
    }
    .validate(&file, "t.csv")
    .unwrap()
}

fn bits(v: impl IntoIterator<Item = f64>) -> Vec<u64> {
    v.into_iter().map(f64::to_bits).collect()
}

#[test]
fn learn_on_pendulum_transitions_equals_the_built_in_run_bit_for_bit() {
    let settings = small_settings();
    let tasks = pendulum_tasks(4, 120);
    let problem = problem_from_csv(&tasks, &settings);
    // The same samples give the same feature blocks, hence the same statistics.
    for (built_in, read) in tasks.iter().zip(&problem.tasks) {
        assert_eq!(built_in.featured(), read);
    }
    let learned = run_learn(&problem, 2, &mut NoLearnObserver).unwrap();
    for result in &learned.methods {
        let built_in = policy_iteration(
            &tasks,
            result.method,
            &settings,
            SEED,
            None,
            &mut NoIterationObserver,
            &mut NoObserver,
        )
        .unwrap();
        for (m, (a, b)) in built_in.weights.iter().zip(&result.weights).enumerate() {
            assert_eq!(
                bits(a.iter().copied()),
                bits(b.iter().copied()),
                "{} task {m}",
                result.method
            );
            let actions: Vec<usize> = (0..tasks[m].featured().len())
                .map(|i| greedy_action(a.as_slice(), tasks[m].featured().block(i)))
                .collect();
            assert_eq!(actions, result.greedy_actions[m]);
        }
        let classes: Vec<usize> = built_in.summaries.iter().map(|s| s.classes).collect();
        let read: Vec<usize> = result.records.iter().map(|r| r.classes).collect();
        assert_eq!(classes, read, "{}", result.method);
        if let (Some(a), Some(b)) = (&built_in.last_mcmtl, &result.mcmtl) {
            assert_eq!(a.assignment, b.assignment);
        }
        assert_eq!(result.method == Method::Mcmtl, result.mcmtl.is_some());
    }
}

#[test]
fn policies_json_acts_as_the_learned_greedy_policy() {
    let settings = small_settings();
    let tasks = pendulum_tasks(3, 80);
    let problem = problem_from_csv(&tasks, &settings);
    let learned = run_learn(&problem, 1, &mut NoLearnObserver).unwrap();
    let json = serde_json::to_string(&Policies::of(&problem, &learned)).unwrap();
    let policies = Policies::parse(&json).unwrap();
    assert_eq!(policies.features.dim, 30);
    for result in &learned.methods {
        for (m, task) in tasks.iter().enumerate() {
            let policy = policies.policy(result.method, &format!("p{m}")).unwrap();
            for (i, t) in task.samples.iter().enumerate() {
                let state = [t.state.x, t.state.y];
                assert_eq!(policy.act(&state).unwrap(), result.greedy_actions[m][i]);
            }
        }
    }
    assert!(policies.policy(Method::Mcmtl, "nope").is_err());
    assert!(Policies::parse(&json.replacen("\"version\":1", "\"version\":2", 1)).is_err());
}
