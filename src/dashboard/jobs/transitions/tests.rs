//! The transitions job is `learn`'s run: the same partition, weights and policy changes as
//! [`run_learn`] on the same file and seed, for the whole file and for a prefix N; without
//! a `class` column there is no ARI.

use super::*;
use crate::dashboard::protocol::{Command, Pace};
use crate::dashboard::snapshot::{RunState, Snapshot};
use crate::dashboard::worker::WorkerHandle;
use crate::env::default_classes;
use crate::experiment::learn::{LearnResult, NoLearnObserver, run_learn};
use crate::inference::{AveragingSettings, EmSettings, InitialAssignment, McmtlSettings};
use crate::model::ModelSettings;
use crate::rl::{PendulumTask, TaskTransitions};
use crate::testing::{finished, wait_for_snapshot};
use std::time::Duration;

/// Four pendulum tasks of 60 transitions (50 for the last), with or without the class column.
fn file(with_classes: bool) -> TransitionsFile {
    let classes = default_classes();
    let tasks: Vec<PendulumTask> = (0..4)
        .map(|m| PendulumTask::draw(&classes, 1, m, if m == 3 { 50 } else { 60 }))
        .collect();
    TransitionsFile {
        names: (0..4).map(|m| format!("p{m}")).collect(),
        tasks: tasks
            .iter()
            .map(|t| TaskTransitions::from_pendulum(&t.samples))
            .collect(),
        classes: with_classes.then(|| tasks.iter().map(|t| format!("k{}", t.class)).collect()),
        first_lines: vec![2, 62, 122, 182],
        max_action: 2,
    }
}

/// `learn`'s settings, small: 3 steps, 2 outer iterations of 2 sweeps per task.
fn config(seed: u64) -> LearnConfig {
    LearnConfig {
        features: FeatureChoice::Grid { points: 2 },
        actions: None,
        methods: Method::ALL.to_vec(),
        iterations: 3,
        gamma: 0.9,
        mcmtl: McmtlSettings {
            tau: 2.0,
            n_outer: 2,
            gibbs_per_task: 2,
            init: InitialAssignment::Singletons,
            em: EmSettings::default(),
            model: ModelSettings::paper(),
            averaging: AveragingSettings::default(),
        },
        seed,
    }
}

fn bits(v: impl IntoIterator<Item = f64>) -> Vec<u64> {
    v.into_iter().map(f64::to_bits).collect()
}

/// The job's final snapshot, after `commands`.
fn dashboard(file: TransitionsFile, seed: u64, commands: &[Command]) -> Snapshot {
    let (job, job_config) = TransitionsJob::new(file, config(seed), "t.csv", "rbf").unwrap();
    let worker = WorkerHandle::spawn(
        Box::new(job),
        job_config,
        seed,
        Pace::Full,
        std::env::temp_dir(),
    )
    .unwrap();
    let first = wait_for_snapshot(&worker, Duration::from_secs(30), finished);
    if commands.is_empty() {
        return first;
    }
    for command in commands {
        worker.send(command.clone());
    }
    wait_for_snapshot(&worker, Duration::from_secs(30), |s| {
        s.run > first.run && finished(s)
    })
}

/// Asserts that `snapshot` shows what `result` learnt: MCMTL's partition and weights bit
/// for bit, every method's policy change per step.
fn assert_same_run(snapshot: &Snapshot, result: &LearnResult) {
    assert_eq!(snapshot.state, RunState::Done, "{:?}", snapshot.error);
    let mcmtl = &result.methods[Method::Mcmtl.index()];
    assert_eq!(snapshot.partition, mcmtl.classes);
    for (task, w) in snapshot.tasks.iter().zip(&mcmtl.weights) {
        assert_eq!(bits(task.weights.iter().copied()), bits(w.iter().copied()));
    }
    for method in &result.methods {
        let learnt: Vec<u64> = bits(method.records.iter().filter_map(|r| r.policy_change));
        let shown = bits(
            snapshot
                .policy_change
                .iter()
                .map(|p| p.named()[method.method.index()].1),
        );
        assert_eq!(shown, learnt, "{}", method.method);
    }
    assert_eq!(snapshot.policy_change.len(), 2, "steps 2 and 3");
}

#[test]
fn the_job_is_learns_run_bit_for_bit() {
    let snapshot = dashboard(file(true), 7, &[]);
    let problem = config(7)
        .validate(&file(true), "--transitions t.csv")
        .unwrap();
    let learnt = run_learn(&problem, 2, &mut NoLearnObserver).unwrap();
    assert_same_run(&snapshot, &learnt);
    assert_eq!(snapshot.config.samples_per_task, 60, "the largest task");
    assert!(snapshot.ari.is_some());
    let source = snapshot.config.source.as_ref().unwrap();
    assert_eq!(
        (source.actions, source.state_dim, source.dim),
        (3, 2, 3 * 5)
    );
    assert_eq!(source.tasks[3].transitions, 50);
}

#[test]
fn a_smaller_n_is_learn_on_the_first_n_transitions_of_each_task() {
    let snapshot = dashboard(file(true), 7, &[Command::SetSamples(30)]);
    assert_eq!(snapshot.config.samples_per_task, 30);
    let mut prefix = file(true);
    for t in &mut prefix.tasks {
        *t = t.truncated(30);
    }
    let problem = config(7).validate(&prefix, "--transitions t.csv").unwrap();
    let learnt = run_learn(&problem, 1, &mut NoLearnObserver).unwrap();
    assert_same_run(&snapshot, &learnt);
}

#[test]
fn n_is_capped_at_the_largest_task() {
    let (_, job_config) = TransitionsJob::new(file(true), config(0), "t.csv", "rbf").unwrap();
    assert_eq!(job_config.samples_range(), 10..=60);
    let message = job_config.check_samples(61).unwrap_err().to_string();
    assert!(message.contains("10..=60"), "{message}");
}

#[test]
fn without_a_class_column_there_is_no_ari() {
    let snapshot = dashboard(file(false), 2, &[]);
    assert_eq!(snapshot.state, RunState::Done, "{:?}", snapshot.error);
    assert_eq!(snapshot.ari, None);
    assert!(!snapshot.config.has_true_classes());
    assert!(snapshot.tasks.iter().all(|t| t.true_class == 0));
}
