//! Tests of `new_tasks.rs`: new tasks drawn in a running, paused and finished pendulum run,
//! under each method's transfer, and how soon the class probabilities of the default run
//! show.

use std::time::Duration;

use super::*;
use crate::dashboard::config::{RunConfig, Scenario};
use crate::dashboard::jobs::{PendulumJob, job_for, tests};
use crate::dashboard::protocol::{NEW_SAMPLES_DEFAULT, Pace};
use crate::dashboard::snapshot::{LogKind, RunState, Snapshot};
use crate::dashboard::worker::WorkerHandle;
use crate::testing::{finished, wait_for_snapshot};

fn small_job(method: Method) -> Box<PendulumJob> {
    Box::new(PendulumJob {
        new_tasks: NewTasks::new(method),
        ..tests::small_job()
    })
}

fn request(class: Option<usize>) -> Command {
    Command::NewTask(NewTaskRequest { class, samples: 30 })
}

/// The finished run of the tiny job under `method` with `commands` queued before it starts.
fn run(method: Method, commands: &[Command]) -> Snapshot {
    let worker = WorkerHandle::spawn_queued(
        small_job(method),
        tests::tiny_config(2, 2),
        3,
        Pace::Full,
        std::env::temp_dir(),
        commands,
    )
    .unwrap();
    wait_for_snapshot(&worker, Duration::from_secs(30), finished)
}

/// The training steps new task `number`'s class probabilities were logged for.
fn transferred_at(s: &Snapshot, number: usize) -> Vec<usize> {
    s.log
        .iter()
        .filter_map(|e| match &e.kind {
            LogKind::NewTaskClasses {
                number: n, step, ..
            } if *n == number => Some(*step),
            _ => None,
        })
        .collect()
}

fn total(t: &NewTaskTransfer) -> f64 {
    t.classes.iter().map(|c| c.probability).sum::<f64>() + t.new_class
}

#[test]
fn a_new_task_keeps_its_class_and_is_transferred_again_after_every_training_step() {
    let s = run(Method::Mcmtl, &[request(Some(1)), request(None)]);
    assert_eq!(s.state, RunState::Done, "{:?}", s.error);
    assert_eq!(s.new_tasks.len(), 2);
    let first = &s.new_tasks[0];
    assert_eq!((first.number, first.true_class, first.samples), (1, 1, 30));
    for task in &s.new_tasks {
        let t = task
            .transfer
            .as_ref()
            .expect("transferred from the last step");
        assert_eq!(t.step, 2);
        assert!((total(t) - 1.0).abs() < 1e-9, "{t:?}");
        assert!(task.stl.is_some() && t.balanced_steps.is_some(), "{task:?}");
        // Drawn before the first step ended: transferred after each step's new classes.
        assert_eq!(transferred_at(&s, task.number), [1, 2]);
    }
    let outcomes: Vec<&str> = s.commands().map(|(_, outcome)| outcome).collect();
    assert!(
        outcomes.contains(&"new task 1 drawn from class 2, N_new = 30"),
        "{outcomes:?}"
    );
    assert_eq!(
        run(Method::Mcmtl, &[request(Some(1))]).new_tasks[0],
        s.new_tasks[0]
    );
}

#[test]
fn under_scmtl_the_one_class_has_probability_one_and_stl_has_nothing_to_transfer() {
    let s = run(Method::Scmtl, &[request(None)]);
    let t = s.new_tasks[0].transfer.as_ref().unwrap();
    assert_eq!(t.classes.len(), 1);
    assert!((t.classes[0].probability - 1.0).abs() < 1e-12, "{t:?}");
    assert_eq!(t.new_class.to_bits(), 0.0f64.to_bits(), "+0, shown as 0.00");
    let s = run(Method::Stl, &[request(Some(0))]);
    let task = &s.new_tasks[0];
    assert_eq!((task.true_class, task.method), (0, Method::Stl));
    assert!(task.transfer.is_none() && task.stl.is_some(), "{task:?}");
}

#[test]
fn new_tasks_are_served_while_paused_and_after_the_run_and_bad_ones_refused() {
    let worker = WorkerHandle::spawn_queued(
        small_job(Method::Mcmtl),
        tests::tiny_config(2, 2),
        3,
        Pace::Full,
        std::env::temp_dir(),
        &[Command::Pause, request(Some(0)), request(Some(5))],
    )
    .unwrap();
    let refusal = |s: &Snapshot| {
        s.commands()
            .map(|(_, outcome)| outcome.to_string())
            .find(|o| o.contains("not a class"))
    };
    let paused = wait_for_snapshot(&worker, Duration::from_secs(30), |s| {
        s.new_tasks.first().is_some_and(|t| t.stl.is_some()) && refusal(s).is_some()
    });
    assert_eq!(paused.state, RunState::Paused);
    assert_eq!(paused.progress.gibbs_sweep, 0, "the pause goes on");
    assert!(paused.new_tasks[0].transfer.is_none(), "no classes yet");
    assert_eq!(
        refusal(&paused).unwrap(),
        "rejected: class: 6 is not a class: there are 2"
    );
    worker.send(Command::Resume);
    wait_for_snapshot(&worker, Duration::from_secs(30), finished);
    worker.send(request(None));
    let after = wait_for_snapshot(&worker, Duration::from_secs(30), |s| {
        s.new_tasks.len() == 2 && s.new_tasks[1].stl.is_some()
    });
    assert_eq!(after.state, RunState::Done);
    assert_eq!(after.new_tasks[1].transfer.as_ref().unwrap().step, 2);
    let (mut config, _) = RunConfig {
        scenario: Some(Scenario::Regression),
        tasks: Some(4),
        samples_per_task: Some(20),
        ..RunConfig::default()
    }
    .validate()
    .unwrap();
    config.n_outer = 1;
    config.gibbs_per_task = 1;
    let regression = WorkerHandle::spawn_queued(
        job_for(Scenario::Regression, Method::Mcmtl).unwrap(),
        config,
        1,
        Pace::Full,
        std::env::temp_dir(),
        &[request(None)],
    )
    .unwrap();
    let s = wait_for_snapshot(&regression, Duration::from_secs(30), finished);
    assert!(s.new_tasks.is_empty());
    let outcome = s.commands().next().unwrap().1;
    assert_eq!(
        outcome,
        "rejected: the regression scenario draws no new tasks"
    );
}

/// The default run (M = 10, N = 300, the paper's evaluation) once its first step has
/// ended: a new task's class probabilities show at once, its balanced steps soon after.
#[test]
fn the_default_run_shows_a_new_tasks_class_probabilities_then_its_balanced_steps() {
    let (config, seed) = RunConfig::default().validate().unwrap();
    let worker = WorkerHandle::spawn(
        Box::new(PendulumJob::paper()),
        config,
        seed,
        Pace::DEFAULT,
        std::env::temp_dir(),
    )
    .unwrap();
    wait_for_snapshot(&worker, Duration::from_secs(120), |s| {
        s.progress.policy_iteration >= 2 && s.progress.gibbs_sweep > 2100
    });
    worker.send(Command::NewTask(NewTaskRequest {
        class: None,
        samples: NEW_SAMPLES_DEFAULT,
    }));
    let shown = wait_for_snapshot(&worker, Duration::from_secs(30), |s| {
        s.new_tasks.first().is_some_and(|t| t.transfer.is_some())
    });
    let scored = wait_for_snapshot(&worker, Duration::from_secs(30), |s| {
        s.new_tasks.first().is_some_and(|t| t.stl.is_some())
    });
    assert_eq!(shown.new_tasks[0].transfer.as_ref().unwrap().step, 1);
    let task = &scored.new_tasks[0];
    let transfer = task.transfer.as_ref().unwrap();
    let total: f64 =
        transfer.classes.iter().map(|c| c.probability).sum::<f64>() + transfer.new_class;
    assert!((total - 1.0).abs() < 1e-9, "{total}");
    assert!(transfer.balanced_steps.is_some());
}
