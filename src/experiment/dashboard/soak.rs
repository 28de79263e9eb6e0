//! Soak test of the worker's command handling (`#[cfg(test)]`): two thousand random commands
//! — pause, resume, τ, N, export into a directory that cannot exist, restart, model switch —
//! sent to a fast fake job, with the invariants checked on every snapshot the UI side sees.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::experiment::dashboard::config::RunConfig;
use crate::experiment::dashboard::protocol::{Command, Pace};
use crate::experiment::dashboard::snapshot::{RunState, Snapshot};
use crate::experiment::dashboard::worker::WorkerHandle;
use crate::experiment::dashboard::worker::fake::fast;

/// What identifies one run: a restart, a new N or a model switch starts another (the first
/// event is the command that started it, with the previous run's sweep).
fn run_key(s: &Snapshot) -> (u64, usize, String, usize, Option<String>) {
    (
        s.seed,
        s.config.samples_per_task,
        s.config.model.label(),
        s.history.len(),
        s.events.first().map(|e| format!("{e:?}")),
    )
}

/// Checks one snapshot, and that it follows `previous` if both are of the same run.
fn check(s: &Snapshot, previous: Option<&Snapshot>) {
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
    // A run's log only grows: a snapshot that extends the previous one's log is of its run.
    // Two runs can start with the same event (a model switch there and back at sweep 1, the
    // run between them unseen), so the log must also hold a command the run itself applied.
    if let Some(p) = previous
        && p.events.len() >= 2
        && run_key(p) == run_key(s)
        && s.events.len() >= p.events.len()
        && s.events[..p.events.len()] == p.events[..]
    {
        assert!(
            s.progress.gibbs_sweep >= p.progress.gibbs_sweep,
            "sweeps went back within a run: {} after {} ({:?}, then {:?})",
            s.progress.gibbs_sweep,
            p.progress.gibbs_sweep,
            p.events,
            s.events
        );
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
    let mut previous: Option<Snapshot> = None;
    let mut seen = 0usize;
    let mut last_samples = 0;
    let mut failed_exports = HashSet::new();
    let started = Instant::now();
    for i in 0..2000 {
        let command = match rng.random_range(0..10) {
            0 | 1 => Command::Pause,
            2 | 3 => Command::Resume,
            4 => Command::SetTau(rng.random_range(0.01..100.0)),
            5 => {
                let n = rng.random_range(10..200);
                if n == last_samples {
                    continue;
                }
                last_samples = n;
                Command::SetSamples(n)
            }
            6 | 7 => Command::Export,
            8 => Command::Restart,
            _ => Command::ToggleModel,
        };
        assert!(worker.send(command), "the worker stopped at command {i}");
        if i % 7 == 0 {
            std::thread::sleep(Duration::from_micros(200));
        }
        while let Ok(s) = worker.snapshots().try_recv() {
            check(&s, previous.as_ref());
            for e in s
                .events
                .iter()
                .filter(|e| e.outcome.starts_with("export failed"))
            {
                failed_exports.insert((run_key(&s), e.sweep, e.outcome.clone()));
            }
            previous = Some(*s);
            seen += 1;
        }
    }
    // Whatever state the last command left, a resume and a restart end in a finished run.
    assert!(worker.send(Command::Resume) && worker.send(Command::Restart));
    let deadline = Instant::now() + Duration::from_secs(10);
    let last = loop {
        let s = worker
            .snapshots()
            .recv_timeout(Duration::from_secs(5))
            .expect("the worker went quiet");
        check(&s, previous.as_ref());
        if s.state == RunState::Done || Instant::now() > deadline {
            break s;
        }
        previous = Some(*s);
    };
    assert_eq!(last.state, RunState::Done);
    drop(worker);
    assert!(seen > 50, "only {seen} snapshots seen");
    assert!(!failed_exports.is_empty(), "no export was attempted");
    let left: Vec<_> = std::fs::read_dir(temp.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "only the blocking file remains: {left:?}");
    assert!(started.elapsed() < Duration::from_secs(20));
}
