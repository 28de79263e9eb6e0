//! Tests of `worker.rs`.

use super::*;
use crate::dashboard::config::RunConfig;
use crate::dashboard::jobs::fake::{FakeJob, fast};
use crate::dashboard::snapshot::LogKind;
use crate::model::ModelSettings;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

fn assert_send<T: Send>() {}

/// The commands of a snapshot's log: (sweep, command, outcome), oldest first.
fn commands(s: &Snapshot) -> Vec<(usize, Command, String)> {
    s.log
        .iter()
        .filter_map(|e| match &e.kind {
            LogKind::Command {
                command: Some(command),
                outcome,
            } => Some((e.sweep, command.clone(), outcome.clone())),
            _ => None,
        })
        .collect()
}

/// A worker on a fast fake job held after its 5th sweep while `commands` are sent, so
/// that its next boundary finds them all queued: (worker, runs the job started).
fn queued(commands: &[Command]) -> (WorkerHandle, Arc<AtomicUsize>) {
    let (job, reached, release) = fast(1, 20).held_at(5);
    let runs = Arc::clone(&job.runs);
    let worker = spawn(job, 0);
    reached.recv().unwrap();
    for command in commands {
        assert!(worker.send(command.clone()));
    }
    release.send(()).unwrap();
    (worker, runs)
}

/// 40 × `]`: N from 310 to 700.
fn forty_new_sample_counts() -> Vec<Command> {
    (1..=40)
        .map(|i| Command::SetSamples(300 + 10 * i))
        .collect()
}

#[test]
fn quit_pre_empts_a_queue_of_restarts() {
    let mut queue = forty_new_sample_counts();
    queue.push(Command::Quit);
    let (worker, runs) = queued(&queue);
    drop(worker);
    assert_eq!(runs.load(Ordering::SeqCst), 1, "no queued restart ran");
}

#[test]
fn a_burst_of_restarts_starts_one_run_the_last() {
    let mut queue = forty_new_sample_counts();
    queue.push(Command::Restart);
    let (worker, runs) = queued(&queue);
    let last = wait_for(&worker, |s| s.state == RunState::Done);
    assert_eq!(runs.load(Ordering::SeqCst), 2, "one new run");
    assert_eq!(last.run, 2);
    assert_eq!((last.seed, last.config.samples_per_task), (1, 700));
    let outcomes: Vec<String> = commands(&last).into_iter().map(|c| c.2).collect();
    assert_eq!(outcomes.len(), 41, "every command logged once");
    for (i, outcome) in outcomes[..40].iter().enumerate() {
        let (old, new) = (300 + 10 * i, 310 + 10 * i);
        assert_eq!(outcome, &format!("N {old} → {new}, restarting"));
    }
    assert_eq!(outcomes[40], "restarting with seed 1");
    assert_eq!(last.commands_received, 41);
}

#[test]
fn what_crosses_channels_is_send() {
    assert_send::<Command>();
    assert_send::<Box<Snapshot>>();
    assert_send::<Box<dyn Job>>();
}

fn spawn(job: FakeJob, seed: u64) -> WorkerHandle {
    spawn_paced(job, seed, Pace::Full)
}

fn spawn_paced(job: FakeJob, seed: u64, pace: Pace) -> WorkerHandle {
    let (config, _) = RunConfig {
        tasks: Some(4),
        ..RunConfig::default()
    }
    .validate()
    .unwrap();
    WorkerHandle::spawn(Box::new(job), config, seed, pace, std::env::temp_dir()).unwrap()
}

#[test]
fn pace_slows_the_sweeps_but_not_the_numbers() {
    let run = |pace| {
        let started = Instant::now();
        let worker = spawn_paced(fast(2, 20), 7, pace);
        let mut last = wait_for(&worker, |s| s.state == RunState::Done);
        last.elapsed_seconds = 0.0;
        (last, started.elapsed())
    };
    let (full, _) = run(Pace::Full);
    let (paced, took) = run(Pace::PerSecond(500));
    assert_eq!(full, paced, "same seed, same snapshot at any pace");
    // 40 sweeps at most 500 per second: at least 39 intervals of 2 ms.
    assert!(took >= Duration::from_millis(78), "{took:?}");
}

#[test]
fn a_step_while_paused_runs_one_sweep() {
    let worker = spawn_paced(fast(1, 1000), 0, Pace::PerSecond(200));
    worker.send(Command::Pause);
    let paused = wait_for(&worker, |s| s.state == RunState::Paused);
    for expected in 1..=3 {
        worker.send(Command::Step);
        let stepped = wait_for(&worker, |s| {
            s.progress.gibbs_sweep == paused.progress.gibbs_sweep + expected
        });
        assert_eq!(stepped.state, RunState::Paused);
    }
    std::thread::sleep(Duration::from_millis(30));
    assert!(
        worker.snapshots().try_recv().is_err(),
        "nothing runs between steps"
    );
    worker.send(Command::SetPace(Pace::Full));
    worker.send(Command::Resume);
    let done = wait_for(&worker, |s| s.state == RunState::Done);
    let outcomes: Vec<String> = commands(&done).into_iter().map(|c| c.2).collect();
    assert_eq!(
        outcomes,
        ["paused", "pace 200 sweeps/s → full speed", "resumed"]
    );
    assert!(matches!(
        done.log.back().map(|e| &e.kind),
        Some(LogKind::Finished { .. })
    ));
}

/// Receives snapshots until one satisfies `done` (2 s timeout).
fn wait_for(worker: &WorkerHandle, done: impl Fn(&Snapshot) -> bool) -> Snapshot {
    crate::testing::wait_for_snapshot(worker, Duration::from_secs(2), done)
}

#[test]
fn same_seed_gives_same_snapshots() {
    let run = |seed| {
        let worker = spawn(fast(3, 5), seed);
        let mut last = wait_for(&worker, |s| s.state == RunState::Done);
        last.elapsed_seconds = 0.0;
        last
    };
    let (a, b) = (run(7), run(7));
    assert_eq!(a, b);
    assert_eq!(a.gibbs_trace.len(), 15);
    assert_eq!(a.history.len(), 1);
    assert_ne!(a.gibbs_trace, run(8).gibbs_trace);
}

#[test]
fn pause_stops_progress_until_resume() {
    let worker = spawn(
        FakeJob {
            sweep_delay: Duration::from_millis(2),
            ..fast(1, 10_000)
        },
        0,
    );
    worker.send(Command::Pause);
    let paused = wait_for(&worker, |s| s.state == RunState::Paused);
    std::thread::sleep(Duration::from_millis(60));
    assert!(
        worker.snapshots().try_recv().is_err(),
        "no snapshot while paused"
    );
    worker.send(Command::Resume);
    let resumed = wait_for(&worker, |s| {
        s.progress.gibbs_sweep > paused.progress.gibbs_sweep + 2
    });
    assert_eq!(resumed.state, RunState::Running);
    let log = commands(&resumed);
    let log: Vec<_> = log.iter().map(|c| &c.1).collect();
    assert_eq!(log, [&Command::Pause, &Command::Resume]);
    assert_eq!(commands(&resumed)[0].0, paused.progress.gibbs_sweep);
}

#[test]
fn tau_and_samples_apply_at_the_next_boundary_and_are_logged() {
    let worker = spawn(
        FakeJob {
            sweep_delay: Duration::from_millis(1),
            ..fast(1, 100_000)
        },
        0,
    );
    worker.send(Command::Pause);
    let paused = wait_for(&worker, |s| s.state == RunState::Paused);
    worker.send(Command::SetTau(3.0));
    worker.send(Command::Resume);
    let after = wait_for(&worker, |s| {
        s.config.tau == 3.0 && s.progress.gibbs_sweep > paused.progress.gibbs_sweep
    });
    let (sweep, command, outcome) = commands(&after)[1].clone();
    assert_eq!(command, Command::SetTau(3.0));
    assert_eq!(sweep, paused.progress.gibbs_sweep);
    assert_eq!(outcome, "τ 2 → 3");
    // The fake job's log joint is −N·τ − u, u ∈ [0, 1): the sweep at the pause used
    // τ = 2, the next one the new τ = 3.
    let log_joint_at = |sweep: usize| {
        after
            .gibbs_trace
            .iter()
            .find(|e| e.sweep == sweep)
            .map(|e| e.log_joint)
            .expect("the sweep is in the trace")
    };
    let before = log_joint_at(paused.progress.gibbs_sweep);
    assert!((-601.0..=-600.0).contains(&before), "{before}");
    let next = log_joint_at(paused.progress.gibbs_sweep + 1);
    assert!((-901.0..=-900.0).contains(&next), "{next}");
    worker.send(Command::SetSamples(350));
    let restarted = wait_for(&worker, |s| s.config.samples_per_task == 350);
    assert_eq!(restarted.seed, 0, "same tasks");
    assert_eq!(restarted.config.tau, 3.0);
    assert_eq!(
        commands(&restarted).last().unwrap().1,
        Command::SetSamples(350)
    );
}

#[test]
fn toggling_the_model_reruns_the_same_tasks_and_keeps_both_in_history() {
    // The pendulum's default model is `extended`; `m` switches to the paper's and back.
    let worker = spawn(fast(2, 3), 4);
    wait_for(&worker, |s| s.state == RunState::Done);
    worker.send(Command::ToggleModel);
    let paper = wait_for(&worker, |s| {
        s.state == RunState::Done && s.config.model.is_paper()
    });
    assert_eq!(paper.seed, 4, "same tasks and samples");
    let (_, command, outcome) = commands(&paper).last().unwrap().clone();
    assert_eq!(command, Command::ToggleModel);
    assert_eq!(outcome, "model extended → paper, restarting");
    let models: Vec<ModelSettings> = paper.history.iter().map(|h| h.model).collect();
    assert_eq!(models, [ModelSettings::extended(), ModelSettings::paper()]);
    worker.send(Command::ToggleModel);
    let back = wait_for(&worker, |s| {
        s.state == RunState::Done && s.history.len() == 3
    });
    assert_eq!(back.config.model, ModelSettings::extended());
}

/// After DONE the clock stands still: an export and a τ change 60 ms later publish the
/// same computing time; the τ change is logged with short digits.
#[test]
fn the_computing_time_stops_with_the_run() {
    let temp = crate::testing::temp_dir();
    let (config, _) = RunConfig::default().validate().unwrap();
    let job = Box::new(fast(1, 2));
    let worker =
        WorkerHandle::spawn(job, config, 5, Pace::Full, temp.path().to_path_buf()).unwrap();
    let done = wait_for(&worker, |s| s.state == RunState::Done);
    std::thread::sleep(Duration::from_millis(60));
    worker.send(Command::Export);
    worker.send(Command::SetTau(2.0 / 1.5));
    let later = wait_for(&worker, |s| commands(s).len() == 2);
    assert_eq!(later.elapsed_seconds, done.elapsed_seconds);
    assert_eq!(commands(&later)[1].2, "τ 2 → 1.333");
}

#[test]
fn done_run_keeps_history_over_new_sample_counts_and_restarts() {
    let worker = spawn(fast(2, 3), 0);
    wait_for(&worker, |s| s.state == RunState::Done);
    worker.send(Command::SetSamples(100));
    let second = wait_for(&worker, |s| {
        s.state == RunState::Done && s.config.samples_per_task == 100
    });
    let ns: Vec<usize> = second.history.iter().map(|h| h.samples_per_task).collect();
    assert_eq!(ns, [300, 100]);
    assert_eq!(second.history[1].balanced_steps.mcmtl, 102.0);
    worker.send(Command::Restart);
    let third = wait_for(&worker, |s| s.seed == 1 && s.state == RunState::Done);
    assert_eq!(third.history.len(), 3);
}

#[test]
fn a_panic_becomes_an_error_snapshot() {
    let worker = spawn(
        FakeJob {
            panic_at: Some(4),
            ..fast(1, 10)
        },
        0,
    );
    let failed = wait_for(&worker, |s| s.state == RunState::Error);
    assert_eq!(
        failed.error.as_deref(),
        Some("worker panicked: fake failure")
    );
    worker.send(Command::Restart);
    let again = wait_for(&worker, |s| s.seed == 1);
    assert_eq!(commands(&again).last().unwrap().1, Command::Restart);
}

#[test]
fn export_is_logged_and_a_failure_does_not_stop_the_run() {
    let temp = crate::testing::temp_dir();
    let dir = temp.path().to_path_buf();
    let (config, _) = RunConfig::default().validate().unwrap();
    let job = Box::new(fast(1, 2));
    let worker = WorkerHandle::spawn(job, config.clone(), 5, Pace::Full, dir.clone()).unwrap();
    wait_for(&worker, |s| s.state == RunState::Done);
    worker.send(Command::Export);
    let exported = wait_for(&worker, |s| !commands(s).is_empty());
    assert!(commands(&exported)[0].2.starts_with("exported to "));
    assert!(
        dir.join("bmtl-snapshot-run1-seed5-N300-extended-k1.json")
            .is_file()
    );
    let blocked = dir.join("bmtl-snapshot-run1-seed5-N300-extended-k1.json");
    let worker = WorkerHandle::spawn(Box::new(fast(1, 2)), config, 5, Pace::Full, blocked).unwrap();
    wait_for(&worker, |s| s.state == RunState::Done);
    worker.send(Command::Export);
    let failed = wait_for(&worker, |s| !commands(s).is_empty());
    assert!(commands(&failed)[0].2.starts_with("export failed: "));
}
