//! Soak test of the worker's command handling (`#[cfg(test)]`): two thousand random commands
//! — pause, resume, τ, N, export into a directory that cannot exist, restart, model switch —
//! sent to a fast fake job, with the invariants checked on every snapshot the UI side sees.
//!
//! No sleeps and no timing: the commands go in random sequences of one to six, each followed
//! by a probe (a τ no other command sets); the test waits for the snapshot that logs the
//! probe, so the worker has applied the whole sequence. Runs are told apart by
//! [`Snapshot::run`]; restarts queued back to back may start one run, so the run count is
//! bounded, while the log (every command once) and the next run's seed, N and model are
//! checked exactly against the sequence.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::dashboard::config::{RunConfig, check_samples};
use crate::dashboard::jobs::fake::fast;
use crate::dashboard::protocol::{Command, Pace};
use crate::dashboard::snapshot::{LogKind, RunState, Snapshot};
use crate::dashboard::worker::WorkerHandle;
use crate::model::ModelSettings;

/// How long the test waits for one snapshot: generous, the fake job needs microseconds.
const PATIENCE: Duration = Duration::from_secs(10);

/// The `i`-th probe's τ: distinct, and above the random commands' range.
fn probe_tau(i: usize) -> f64 {
    200.0 + i as f64
}

/// Checks what holds for every snapshot: no error, a trace of one entry per sweep, and a
/// log within its capacity.
fn check(s: &Snapshot) {
    assert_ne!(s.state, RunState::Error, "{:?}", s.error);
    assert_eq!(s.progress.gibbs_sweep, s.gibbs_trace.len());
    assert!(
        s.gibbs_trace
            .iter()
            .enumerate()
            .all(|(i, e)| e.sweep == i + 1)
    );
    assert!(s.log.len() <= crate::dashboard::snapshot::LOG_CAPACITY);
}

/// Checks that `s` follows `previous`: a later snapshot of the same run only grows (sweeps
/// and log), a new run has a higher number.
fn check_follows(s: &Snapshot, previous: &Snapshot) {
    if s.run == previous.run {
        assert!(
            s.progress.gibbs_sweep >= previous.progress.gibbs_sweep,
            "sweeps went back within run {}: {} after {}",
            s.run,
            s.progress.gibbs_sweep,
            previous.progress.gibbs_sweep
        );
        assert!(
            s.logged >= previous.logged,
            "the log of run {} shrank: {} entries, then {}",
            s.run,
            previous.logged,
            s.logged
        );
    } else {
        // Runs between two snapshots may go unseen; the count is checked at each probe.
        assert!(
            s.run > previous.run,
            "run {} after run {}",
            s.run,
            previous.run
        );
    }
}

/// Whether `command` ends the run it is applied to (a valid N does, a rejected one not).
fn restarts(command: &Command) -> bool {
    match command {
        Command::Restart | Command::ToggleModel => true,
        Command::SetSamples(n) => check_samples(*n).is_ok(),
        _ => false,
    }
}

/// The commands logged since `before` (which must still be in the log): (command, outcome).
fn logged_since(s: &Snapshot, before: &Snapshot) -> Vec<(Command, String)> {
    let new = usize::try_from(s.logged - before.logged).expect("a small count");
    assert!(
        new <= s.log.len(),
        "{new} new entries, the log keeps {}",
        s.log.len()
    );
    s.log
        .iter()
        .skip(s.log.len() - new)
        .filter_map(|e| match &e.kind {
            LogKind::Command {
                command: Some(c),
                outcome,
            } => Some((c.clone(), outcome.clone())),
            _ => None,
        })
        .collect()
}

/// Matches `commands`, in order, against the head of `events`: each command is logged once,
/// pause and resume only when they change the state. Returns the events left over.
fn logged<'e>(
    commands: &[Command],
    mut events: &'e [(Command, String)],
) -> &'e [(Command, String)] {
    for command in commands {
        match events.split_first() {
            Some((e, rest)) if e.0 == *command => events = rest,
            _ if matches!(command, Command::Pause | Command::Resume) => {}
            next => panic!("{command:?} is not logged next: {next:?}"),
        }
    }
    events
}

/// The seed, N and model of the run after `batch`, applied one by one to `s`'s.
fn expected_run(s: &Snapshot, batch: &[Command]) -> (u64, usize, ModelSettings) {
    let (mut seed, mut n, mut model) = (s.seed, s.config.samples_per_task, s.config.model);
    for command in batch {
        match command {
            Command::Restart => seed += 1,
            Command::SetSamples(new) if check_samples(*new).is_ok() => n = *new,
            Command::ToggleModel if model.is_paper() => model = ModelSettings::extended(),
            Command::ToggleModel => model = ModelSettings::paper(),
            _ => {}
        }
    }
    (seed, n, model)
}

/// A random command: pause, resume, τ, N (now and then outside the allowed range: rejected,
/// logged, no restart), export, restart, model switch.
fn random_command(rng: &mut ChaCha8Rng) -> Command {
    match rng.random_range(0..10) {
        0 | 1 => Command::Pause,
        2 | 3 => Command::Resume,
        4 => Command::SetTau(rng.random_range(0.01..100.0)),
        5 => Command::SetSamples(rng.random_range(5..200)),
        6 | 7 => Command::Export,
        8 => Command::Restart,
        _ => Command::ToggleModel,
    }
}

/// Receives snapshots until one logs the `i`-th probe; checks each on the way.
fn wait_for_probe(worker: &WorkerHandle, i: usize, last: &mut Snapshot) -> Snapshot {
    let probe = Command::SetTau(probe_tau(i));
    loop {
        let s = worker
            .snapshots()
            .recv_timeout(PATIENCE)
            .unwrap_or_else(|e| panic!("no snapshot logs probe {i}: {e}"));
        check(&s);
        check_follows(&s, last);
        *last = (*s).clone();
        if s.commands().last().is_some_and(|(c, _)| c == Some(&probe)) {
            return *s;
        }
    }
}

#[test]
fn thousands_of_random_commands_keep_the_worker_consistent() {
    let temp = crate::testing::temp_dir();
    // Exports go into a "directory" that is a regular file: every one fails.
    let blocker = temp.path().join("not-a-directory");
    std::fs::write(&blocker, b"x").unwrap();
    let (mut config, _) = RunConfig::default().validate().unwrap();
    config.tasks = 3;
    let worker = WorkerHandle::spawn(
        Box::new(fast(3, 15)),
        config,
        0,
        Pace::Full,
        blocker.clone(),
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let started = Instant::now();
    let mut last = *worker
        .snapshots()
        .recv_timeout(PATIENCE)
        .expect("the worker publishes its first run");
    assert_eq!(last.run, 1);
    let mut acknowledged = last.clone();
    let (mut sent, mut round, mut runs, mut failed_exports) = (0, 0, 1, 0);
    while sent < 2000 {
        // A sequence of one to six commands, then the probe.
        let batch: Vec<Command> = (0..rng.random_range(1..=6))
            .map(|_| random_command(&mut rng))
            .collect();
        for command in &batch {
            assert!(worker.send(command.clone()), "the worker stopped");
        }
        assert!(worker.send(Command::SetTau(probe_tau(round))));
        let s = wait_for_probe(&worker, round, &mut last);
        let restarted = batch.iter().filter(|c| restarts(c)).count() as u64;
        let first = acknowledged.run + u64::from(restarted > 0);
        assert!(
            (first..=acknowledged.run + restarted).contains(&s.run),
            "run {} after run {} and {batch:?}",
            s.run,
            acknowledged.run
        );
        runs = s.run;
        let (seed, n, model) = expected_run(&acknowledged, &batch);
        assert_eq!(
            (s.seed, s.config.samples_per_task, s.config.model),
            (seed, n, model),
            "{batch:?}"
        );
        let new_events = logged_since(&s, &acknowledged);
        let left = logged(&batch, &new_events);
        assert!(
            matches!(left, [probe] if probe.0 == Command::SetTau(probe_tau(round))),
            "after {batch:?}: {left:?} is not the probe alone"
        );
        for (_, outcome) in new_events.iter().filter(|e| e.0 == Command::Export) {
            assert!(outcome.starts_with("export failed"), "{outcome}");
            failed_exports += 1;
        }
        acknowledged = s;
        sent += batch.len();
        round += 1;
    }
    assert_eq!(acknowledged.run, runs);
    assert!(runs > 50, "only {runs} runs");
    assert!(
        failed_exports > 100,
        "only {failed_exports} exports seen failing"
    );
    // Whatever state the last command left, a resume and a restart end in a finished run.
    assert!(worker.send(Command::Resume) && worker.send(Command::Restart));
    let done = loop {
        let s = worker
            .snapshots()
            .recv_timeout(PATIENCE)
            .expect("the worker went quiet");
        check(&s);
        check_follows(&s, &last);
        last = (*s).clone();
        if s.state == RunState::Done && s.run == runs + 1 {
            break s;
        }
    };
    assert_eq!(
        done.progress.gibbs_sweep, 45,
        "three iterations of 15 sweeps"
    );
    drop(worker);
    let left: Vec<_> = std::fs::read_dir(temp.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "only the blocking file remains: {left:?}");
    assert!(started.elapsed() < Duration::from_secs(20));
}
