//! Soak test of the worker's command handling (`#[cfg(test)]`): two thousand random commands
//! — pause, resume, τ, N, export into a directory that cannot exist, restart, model switch —
//! sent to a fast fake job, with the invariants checked on every snapshot the UI side sees.
//!
//! No sleeps and no timing: the commands go in random sequences of one to six, each followed
//! by a probe (a τ no other command sets); the test waits for the snapshot that logs the
//! probe, so the worker has applied the whole sequence. Runs are told apart by
//! [`Snapshot::run`], so the run count and the log are checked exactly against the sequence.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::experiment::dashboard::config::{RunConfig, check_samples};
use crate::experiment::dashboard::protocol::{Command, Pace};
use crate::experiment::dashboard::snapshot::{Event, RunState, Snapshot};
use crate::experiment::dashboard::worker::WorkerHandle;
use crate::experiment::dashboard::worker::fake::fast;

/// How long the test waits for one snapshot: generous, the fake job needs microseconds.
const PATIENCE: Duration = Duration::from_secs(10);

/// The `i`-th probe's τ: distinct, and above the random commands' range.
fn probe_tau(i: usize) -> f64 {
    200.0 + i as f64
}

/// Checks what holds for every snapshot: no error, a trace of one entry per sweep, and a
/// log in sweep order after the event that started the run.
fn check(s: &Snapshot) {
    assert_ne!(s.state, RunState::Error, "{:?}", s.error);
    assert_eq!(s.progress.gibbs_sweep, s.gibbs_trace.len());
    assert!(
        s.gibbs_trace
            .iter()
            .enumerate()
            .all(|(i, e)| e.sweep == i + 1)
    );
    // The first event started the run, at the previous run's sweep; the rest are this run's.
    let own = s.events.get(1..).unwrap_or_default();
    assert!(
        own.windows(2).all(|w| w[0].sweep <= w[1].sweep),
        "{:?}",
        s.events
    );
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
            s.events.starts_with(&previous.events),
            "the log of run {} changed: {:?}, then {:?}",
            s.run,
            previous.events,
            s.events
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

/// Matches `commands`, in order, against the head of `events`: each command is logged once,
/// pause and resume only when they change the state. Returns the events left over.
fn logged<'e>(commands: &[Command], mut events: &'e [Event]) -> &'e [Event] {
    for command in commands {
        match events.split_first() {
            Some((e, rest)) if e.command == *command => events = rest,
            _ if matches!(command, Command::Pause | Command::Resume) => {}
            next => panic!("{command:?} is not logged next: {next:?}"),
        }
    }
    events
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
        if s.events.last().is_some_and(|e| e.command == probe) {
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
        assert_eq!(s.run, acknowledged.run + restarted, "{batch:?}");
        runs += restarted;
        // The log the snapshot shows: from the last restart on (its command first), or the
        // acknowledged log and all of the sequence.
        let (shown, new_events) = match batch.iter().rposition(restarts) {
            Some(j) => (&batch[j..], &s.events[..]),
            None => (&batch[..], &s.events[acknowledged.events.len()..]),
        };
        let left = logged(shown, new_events);
        assert!(
            matches!(left, [probe] if probe.command == Command::SetTau(probe_tau(round))),
            "after {batch:?}: {left:?} is not the probe alone"
        );
        for e in new_events.iter().filter(|e| e.command == Command::Export) {
            assert!(e.outcome.starts_with("export failed"), "{}", e.outcome);
            failed_exports += 1;
        }
        acknowledged = s;
        sent += batch.len();
        round += 1;
    }
    assert_eq!(acknowledged.run, runs);
    assert!(runs > 100, "only {runs} runs");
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
