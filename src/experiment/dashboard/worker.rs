//! The worker thread of the dashboard: runs a [`Job`] (policy iteration + MCMTL and its
//! baselines), publishes cumulative [`Snapshot`]s on a one-slot "latest" channel, and applies
//! the UI's [`Command`]s at the next Gibbs-sweep boundary, logging each in the snapshot.
//!
//! The worker never blocks on the UI: when the slot is full it takes the stale snapshot back
//! out and puts the new one in. While paused it blocks on the command channel (no CPU); a
//! [`Pace`] below full speed waits on the same channel between sweeps, so pacing changes
//! when sweeps happen, never what they compute. The event log ([`LogKind`]) records class
//! births, deaths and merges between consecutive sweeps, each outer iteration's EM step,
//! each policy-iteration step's balanced steps and every command.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TryRecvError, TrySendError};

use crate::benchmark::{contingency, max_weight_assignment};
use crate::experiment::dashboard::config::{JobConfig, check_samples};
use crate::experiment::dashboard::protocol::{Command, Pace};
use crate::experiment::dashboard::snapshot::{
    self, Event, HistoryEntry, LogKind, RunState, Snapshot, TraceEntry,
};
use crate::inference::{Directive, McmtlObserver, SweepInfo};
use crate::model::{ModelSettings, Tau};

/// Why a job stopped before finishing.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The UI asked to quit (or went away).
    Quit,
    /// Start again with the next seed.
    Restart,
    /// Start again on the same tasks with this many samples per task.
    Resample(usize),
    /// Start again on the same tasks and samples with this model.
    Remodel(ModelSettings),
    /// The computation failed; the message is shown in the error panel.
    Failed(String),
}

impl From<crate::Error> for Stop {
    fn from(error: crate::Error) -> Self {
        Stop::Failed(error.to_string())
    }
}

/// What a job must do at a sweep boundary besides continuing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Nothing changed.
    Continue,
    /// Use this τ from now on.
    SetTau(Tau),
}

/// One experiment the worker can run: a pure function of `session.config()` and
/// `session.seed()` that fills `session.snapshot_mut()` and calls
/// [`Session::sweep_boundary`] after every Gibbs sweep.
pub trait Job: Send {
    /// Runs one complete run; returns `Err` when stopped by a command or a failure.
    fn run(&mut self, session: &mut Session) -> Result<(), Stop>;
}

/// How far a paced worker may fall behind its schedule and still catch up.
const CATCH_UP: Duration = Duration::from_millis(50);

/// Minimum time between two throttled publications (20 per second).
const PUBLISH_INTERVAL: Duration = Duration::from_millis(50);

/// The worker's side of one run: the snapshot being built and the two channels.
pub struct Session {
    commands: Receiver<Command>,
    snapshots: Sender<Box<Snapshot>>,
    stale: Receiver<Box<Snapshot>>,
    out_dir: PathBuf,
    snapshot: Snapshot,
    run_started: Instant,
    paused_total: Duration,
    last_publish: Option<Instant>,
    /// Whether the run is paused (also between the boundaries of a single step).
    paused: bool,
    /// When the current blocking pause began.
    paused_since: Option<Instant>,
    pace: Pace,
    /// The earliest time of the next paced sweep.
    next_sweep_at: Option<Instant>,
    /// Commands that arrived while waiting for the pace, applied at the next boundary.
    pending: VecDeque<Command>,
}

impl Session {
    fn new(
        commands: Receiver<Command>,
        snapshots: Sender<Box<Snapshot>>,
        stale: Receiver<Box<Snapshot>>,
        out_dir: PathBuf,
        pace: Pace,
        snapshot: Snapshot,
    ) -> Self {
        Session {
            commands,
            snapshots,
            stale,
            out_dir,
            snapshot,
            run_started: Instant::now(),
            paused_total: Duration::ZERO,
            last_publish: None,
            paused: false,
            paused_since: None,
            pace,
            next_sweep_at: None,
            pending: VecDeque::new(),
        }
    }

    /// The current settings (τ and N as currently applied).
    pub fn config(&self) -> &JobConfig {
        &self.snapshot.config
    }

    /// The seed of this run.
    pub fn seed(&self) -> u64 {
        self.snapshot.seed
    }

    /// The snapshot the job fills in.
    pub fn snapshot_mut(&mut self) -> &mut Snapshot {
        &mut self.snapshot
    }

    /// Publishes the snapshot unless one went out less than 50 ms ago.
    pub fn publish(&mut self) {
        if self
            .last_publish
            .is_none_or(|t| t.elapsed() >= PUBLISH_INTERVAL)
        {
            self.publish_now();
        }
    }

    /// Publishes the snapshot, replacing a stale one the UI has not taken yet.
    pub fn publish_now(&mut self) {
        self.snapshot.elapsed_seconds =
            (self.run_started.elapsed().saturating_sub(self.paused_total)).as_secs_f64();
        let mut message = Box::new(self.snapshot.clone());
        loop {
            match self.snapshots.try_send(message) {
                Ok(()) | Err(TrySendError::Disconnected(_)) => break,
                Err(TrySendError::Full(back)) => {
                    message = back;
                    // Drop the stale snapshot; the new one is cumulative.
                    let _ = self.stale.try_recv();
                }
            }
        }
        self.last_publish = Some(Instant::now());
    }

    /// Adds an entry to the snapshot's event log at the current sweep.
    pub fn note(&mut self, kind: LogKind) {
        self.snapshot.push_log(kind);
    }

    /// The boundary after a Gibbs sweep ([`SessionObserver`] calls it): waits for the
    /// [`Pace`], then [`Session::sweep_boundary`].
    pub fn gibbs_boundary(&mut self) -> Result<Control, Stop> {
        if let Some(interval) = self.pace.interval().filter(|_| !self.paused) {
            let now = Instant::now();
            // On schedule, so the mean rate is the pace; after a pause or a long step of
            // policy iteration, start afresh instead of rushing to catch up.
            let due = self
                .next_sweep_at
                .filter(|&due| due + CATCH_UP > now)
                .unwrap_or(now);
            if due > now {
                // Wait on the command channel: a key press cuts the wait short.
                match self.commands.recv_timeout(due - now) {
                    Ok(command) => self.pending.push_back(command),
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return Err(Stop::Quit),
                }
            }
            self.next_sweep_at = Some(due + interval);
        }
        self.sweep_boundary()
    }

    /// The next command: a pending one first, else from the channel (blocking when
    /// `wait`); `Ok(None)` when none is there.
    fn next_command(&mut self, wait: bool) -> Result<Option<Command>, Stop> {
        if let Some(command) = self.pending.pop_front() {
            return Ok(Some(command));
        }
        if wait {
            return self.commands.recv().map(Some).map_err(|_| Stop::Quit);
        }
        match self.commands.try_recv() {
            Ok(command) => Ok(Some(command)),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(Stop::Quit),
        }
    }

    /// Ends a blocking pause: its time does not count as computing time.
    fn stop_waiting(&mut self) {
        if let Some(t) = self.paused_since.take() {
            self.paused_total += t.elapsed();
        }
    }

    /// Applies the pending commands at a step boundary (after a Gibbs sweep or a step of
    /// policy iteration): blocks while paused, logs every command with
    /// [`crate::experiment::dashboard::snapshot::Progress::gibbs_sweep`], publishes.
    pub fn sweep_boundary(&mut self) -> Result<Control, Stop> {
        let mut control = Control::Continue;
        if self.paused {
            // Back from a single step: show where it got to and wait again.
            self.paused_since = Some(Instant::now());
            self.publish_now();
        }
        while let Some(command) = self.next_command(self.paused)? {
            match command {
                Command::Pause if !self.paused => {
                    self.paused = true;
                    self.paused_since = Some(Instant::now());
                    self.snapshot.state = RunState::Paused;
                    self.log(Command::Pause, "paused".into());
                    self.publish_now();
                }
                Command::Resume if self.paused => {
                    self.paused = false;
                    self.stop_waiting();
                    self.snapshot.state = RunState::Running;
                    self.log(Command::Resume, "resumed".into());
                }
                Command::Step if self.paused => {
                    self.stop_waiting();
                    break;
                }
                Command::Pause | Command::Resume | Command::Step => {}
                other => {
                    if let Some(tau) = self.apply(other)? {
                        control = Control::SetTau(tau);
                    }
                    if self.paused {
                        self.publish_now();
                    }
                }
            }
        }
        self.publish();
        Ok(control)
    }

    /// Applies a command other than pause/resume; returns a new τ if it set one.
    fn apply(&mut self, command: Command) -> Result<Option<Tau>, Stop> {
        match command {
            Command::SetTau(tau) => {
                let valid = match Tau::new(tau) {
                    Ok(valid) => valid,
                    Err(e) => {
                        self.log(Command::SetTau(tau), format!("rejected: {e}"));
                        return Ok(None);
                    }
                };
                let old = self.snapshot.config.tau;
                self.snapshot.config.tau = tau;
                self.log(Command::SetTau(tau), format!("τ {old} → {tau}"));
                Ok(Some(valid))
            }
            Command::SetSamples(n) => match check_samples(n) {
                Ok(()) => {
                    let old = self.snapshot.config.samples_per_task;
                    self.log(Command::SetSamples(n), format!("N {old} → {n}, restarting"));
                    Err(Stop::Resample(n))
                }
                Err(e) => {
                    self.log(Command::SetSamples(n), format!("rejected: {e}"));
                    Ok(None)
                }
            },
            Command::Export => {
                let outcome = match snapshot::export(&self.snapshot, &self.out_dir) {
                    Ok(path) => format!("exported to {}", path.display()),
                    Err(e) => format!("export failed: {e}"),
                };
                self.log(Command::Export, outcome);
                Ok(None)
            }
            Command::Restart => {
                let next = self.snapshot.seed.wrapping_add(1);
                self.log(Command::Restart, format!("restarting with seed {next}"));
                Err(Stop::Restart)
            }
            Command::ToggleModel => {
                let old = self.snapshot.config.model;
                let new = if old.is_paper() {
                    ModelSettings::extended()
                } else {
                    ModelSettings::paper()
                };
                self.log(
                    Command::ToggleModel,
                    format!("model {} → {}, restarting", old.label(), new.label()),
                );
                Err(Stop::Remodel(new))
            }
            Command::SetPace(pace) => {
                let old = self.pace;
                self.pace = pace;
                self.next_sweep_at = None;
                self.log(Command::SetPace(pace), format!("pace {old} → {pace}"));
                Ok(None)
            }
            Command::Quit => Err(Stop::Quit),
            Command::Pause | Command::Resume | Command::Step => Ok(None),
        }
    }

    fn log(&mut self, command: Command, outcome: String) {
        let sweep = self.snapshot.progress.gibbs_sweep;
        self.snapshot.push_log(LogKind::Command {
            outcome: outcome.clone(),
        });
        self.snapshot.events.push(Event {
            sweep,
            command,
            outcome,
        });
    }

    /// Waits after a finished or failed run for a command that starts a new one.
    fn idle(&mut self) -> Stop {
        loop {
            let Ok(command) = self.commands.recv() else {
                return Stop::Quit;
            };
            match command {
                Command::Pause | Command::Resume => {}
                other => match self.apply(other) {
                    Ok(_) => self.publish_now(),
                    Err(stop) => return stop,
                },
            }
        }
    }
}

/// Bridges MCMTL's [`McmtlObserver`] to a [`Session`]: records every sweep in the snapshot
/// (trace, progress, classes) and applies the UI's commands at the sweep boundary.
pub struct SessionObserver<'s> {
    session: &'s mut Session,
    policy_iteration: usize,
    sweep_offset: usize,
    stop: Option<Stop>,
    /// The outer iteration of the last sweep seen (0 before the first).
    outer: usize,
}

impl<'s> SessionObserver<'s> {
    /// An observer for the MCMTL run of policy iteration `policy_iteration` (1-based); its
    /// sweeps are numbered after those already in the session's trace.
    pub fn new(session: &'s mut Session, policy_iteration: usize) -> Self {
        let sweep_offset = session.snapshot.progress.gibbs_sweep;
        SessionObserver {
            session,
            policy_iteration,
            sweep_offset,
            stop: None,
            outer: 0,
        }
    }

    /// Turns MCMTL's result into the job's: a cancellation becomes the stop that caused it.
    pub fn finish<T>(self, result: crate::Result<T>) -> Result<T, Stop> {
        match result {
            Ok(value) => Ok(value),
            Err(crate::Error::Cancelled) => Err(self.stop.unwrap_or(Stop::Quit)),
            Err(error) => Err(error.into()),
        }
    }
}

impl McmtlObserver for SessionObserver<'_> {
    fn on_sweep(&mut self, info: &SweepInfo<'_>) -> Directive {
        let snapshot = &mut self.session.snapshot;
        let sweep = self.sweep_offset + info.sweep;
        if info.outer != self.outer {
            self.outer = info.outer;
            // The EM step ran before this outer iteration's first sweep.
            snapshot.progress.gibbs_sweep = sweep - 1;
            snapshot.push_log(LogKind::Em {
                policy_iteration: self.policy_iteration,
                outer: info.outer,
                classes: info.em.classes,
                iterations: info.em.iterations,
                converged: info.em.converged,
            });
        }
        snapshot.progress.mcmtl_iteration = info.outer;
        snapshot.progress.gibbs_sweep = sweep;
        snapshot.gibbs_trace.push(TraceEntry {
            sweep,
            policy_iteration: self.policy_iteration,
            outer: info.outer,
            classes: info.classes,
            log_joint: info.log_joint,
        });
        let before: Option<(Vec<usize>, Vec<usize>)> = snapshot
            .tasks
            .iter()
            .map(|t| t.class)
            .collect::<Option<Vec<usize>>>()
            .map(|classes| (classes, snapshot.matched_labels.clone()));
        snapshot.set_assignment(info.assignment);
        let changes = match &before {
            Some((classes, labels)) => {
                class_changes(classes, labels, info.assignment, &snapshot.matched_labels)
            }
            None => class_changes(&[], &[], info.assignment, &snapshot.matched_labels),
        };
        for change in changes {
            snapshot.push_log(change);
        }
        match self.session.gibbs_boundary() {
            Ok(Control::Continue) => Directive::Continue,
            Ok(Control::SetTau(tau)) => Directive::SetTau(tau),
            Err(stop) => {
                self.stop = Some(stop);
                Directive::Cancel
            }
        }
    }
}

/// Births, deaths and merges of classes from one assignment to the next (raw labels, with
/// the matched labels each is shown under). Old and new classes are paired by the most
/// tasks they share ([`max_weight_assignment`] on the old × new contingency table); a new
/// class without a partner sharing a task is born; an old one without such a partner
/// merged into the new class that got all its tasks, or dissolved when they spread out.
fn class_changes(
    before: &[usize],
    before_labels: &[usize],
    after: &[usize],
    after_labels: &[usize],
) -> Vec<LogKind> {
    let label = |labels: &[usize], c: usize| labels.get(c).copied().unwrap_or(c);
    let sizes = |classes: &[usize]| {
        let mut sizes = vec![0; classes.iter().max().map_or(0, |&c| c + 1)];
        for &c in classes {
            sizes[c] += 1;
        }
        sizes
    };
    let new_sizes = sizes(after);
    if before.len() != after.len() {
        // The first sweep of a run: every class is new.
        return (0..new_sizes.len())
            .map(|c| LogKind::ClassBorn {
                class: label(after_labels, c),
                size: new_sizes[c],
            })
            .collect();
    }
    let table = contingency(before, after);
    let pairs = max_weight_assignment(&table);
    let mut partnered = vec![false; new_sizes.len()];
    let mut changes = Vec::new();
    for (old, partner) in pairs.iter().enumerate() {
        match partner {
            Some(new) if table[old][*new] > 0 => partnered[*new] = true,
            _ => {
                let size: usize = table[old].iter().sum();
                if size == 0 {
                    continue;
                }
                let targets: Vec<usize> = (0..new_sizes.len())
                    .filter(|&new| table[old][new] > 0)
                    .collect();
                changes.push(match targets[..] {
                    [into] => LogKind::Merged {
                        from: label(before_labels, old),
                        size,
                        into: label(after_labels, into),
                        total: new_sizes[into],
                    },
                    _ => LogKind::ClassDied {
                        class: label(before_labels, old),
                        size,
                    },
                });
            }
        }
    }
    for (new, &size) in new_sizes.iter().enumerate() {
        if !partnered[new] && size > 0 {
            changes.push(LogKind::ClassBorn {
                class: label(after_labels, new),
                size,
            });
        }
    }
    changes
}

/// The UI's side of the worker: send commands, receive snapshots.
pub struct WorkerHandle {
    commands: Sender<Command>,
    snapshots: Receiver<Box<Snapshot>>,
    thread: Option<JoinHandle<()>>,
}

impl WorkerHandle {
    /// Starts the worker thread on `job`, with the first run's settings, seed and pace;
    /// exports go to `out_dir`.
    pub fn spawn(
        mut job: Box<dyn Job>,
        config: JobConfig,
        seed: u64,
        pace: Pace,
        out_dir: PathBuf,
    ) -> std::io::Result<Self> {
        let (command_tx, command_rx) = crossbeam_channel::unbounded();
        let (snapshot_tx, snapshot_rx) = crossbeam_channel::bounded(1);
        let stale = snapshot_rx.clone();
        let thread = std::thread::Builder::new()
            .name("bmtl-worker".into())
            .spawn(move || {
                let snapshot = Snapshot::new(seed, config, Vec::new());
                let mut session =
                    Session::new(command_rx, snapshot_tx, stale, out_dir, pace, snapshot);
                run_worker(job.as_mut(), &mut session);
            })?;
        Ok(WorkerHandle {
            commands: command_tx,
            snapshots: snapshot_rx,
            thread: Some(thread),
        })
    }

    /// Sends a command; false if the worker has stopped.
    pub fn send(&self, command: Command) -> bool {
        self.commands.send(command).is_ok()
    }

    /// The snapshot channel (one slot, always the latest).
    pub fn snapshots(&self) -> &Receiver<Box<Snapshot>> {
        &self.snapshots
    }
}

impl Drop for WorkerHandle {
    fn drop(&mut self) {
        let _ = self.commands.send(Command::Quit);
        if let Some(thread) = self.thread.take() {
            // A panic was already turned into an ERROR snapshot inside the thread.
            let _ = thread.join();
        }
    }
}

/// The worker loop: run, then on a stop or the end of a run decide what comes next.
fn run_worker(job: &mut dyn Job, session: &mut Session) {
    let mut history: Vec<HistoryEntry> = Vec::new();
    loop {
        session.run_started = Instant::now();
        session.paused_total = Duration::ZERO;
        session.paused = false;
        session.paused_since = None;
        session.publish_now();
        let outcome = catch_unwind(AssertUnwindSafe(|| job.run(session)));
        let stop = match outcome {
            Ok(Ok(())) => {
                let snapshot = &mut session.snapshot;
                snapshot.state = RunState::Done;
                snapshot.push_log(LogKind::Finished {
                    classes: snapshot.class_count(),
                    ari: snapshot.ari,
                });
                if let Some(last) = snapshot.balanced_steps.last() {
                    history.push(HistoryEntry {
                        seed: snapshot.seed,
                        samples_per_task: snapshot.config.samples_per_task,
                        tau: snapshot.config.tau,
                        model: snapshot.config.model,
                        balanced_steps: last.clone(),
                        ari: snapshot.ari,
                    });
                    snapshot.history = history.clone();
                }
                session.publish_now();
                session.idle()
            }
            Ok(Err(Stop::Failed(message))) => fail(session, message),
            Ok(Err(stop)) => stop,
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                fail(session, format!("worker panicked: {message}"))
            }
        };
        let mut config = session.snapshot.config.clone();
        let mut seed = session.snapshot.seed;
        match stop {
            Stop::Quit => return,
            Stop::Restart => seed = seed.wrapping_add(1),
            Stop::Resample(n) => config.samples_per_task = n,
            Stop::Remodel(model) => config.model = model,
            Stop::Failed(_) => {}
        }
        let events = std::mem::take(&mut session.snapshot.events);
        let log = std::mem::take(&mut session.snapshot.log);
        let run = session.snapshot.run + 1;
        session.snapshot = Snapshot::new(seed, config, history.clone());
        session.snapshot.run = run;
        // The command that started this run is the first event of its log; the event log
        // goes on across runs.
        session.snapshot.events = events.into_iter().last().into_iter().collect();
        session.snapshot.log = log;
    }
}

/// Marks the run as failed, publishes it and waits for what comes next.
fn fail(session: &mut Session, message: String) -> Stop {
    session.snapshot.state = RunState::Error;
    session.snapshot.error = Some(message);
    session.publish_now();
    session.idle()
}

/// A fake job for tests of the worker and of headless runs.
#[cfg(test)]
pub(crate) mod fake {
    use super::*;
    use crate::experiment::dashboard::snapshot::{MethodScores, TaskParams, TaskRecord};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A deterministic stand-in for policy iteration: `iterations` × `sweeps` boundaries,
    /// log joints from a seeded generator scaled by N and τ, waits `sweep_delay` per sweep.
    pub(crate) struct FakeJob {
        pub(crate) iterations: usize,
        pub(crate) sweeps: usize,
        pub(crate) sweep_delay: Duration,
        pub(crate) panic_at: Option<usize>,
    }

    impl Job for FakeJob {
        fn run(&mut self, session: &mut Session) -> Result<(), Stop> {
            let mut rng = ChaCha8Rng::seed_from_u64(session.seed());
            let tasks = session.config().tasks;
            let snapshot = session.snapshot_mut();
            for m in 0..tasks {
                snapshot.tasks.push(TaskRecord {
                    true_class: m % 2,
                    class: None,
                    params: Some(TaskParams {
                        pole_mass: 1.0,
                        pole_length: 0.5,
                        cart_mass: 6.0,
                        noise: 12.0,
                    }),
                    weights: Vec::new(),
                });
            }
            for k in 1..=self.iterations {
                for _ in 0..self.sweeps {
                    std::thread::sleep(self.sweep_delay);
                    let (n, tau) = (
                        session.config().samples_per_task as f64,
                        session.config().tau,
                    );
                    let snapshot = session.snapshot_mut();
                    snapshot.progress.policy_iteration = k;
                    snapshot.progress.gibbs_sweep += 1;
                    if Some(snapshot.progress.gibbs_sweep) == self.panic_at {
                        panic!("fake failure");
                    }
                    let sweep = snapshot.progress.gibbs_sweep;
                    snapshot.gibbs_trace.push(TraceEntry {
                        sweep,
                        policy_iteration: k,
                        outer: 1,
                        classes: 2,
                        log_joint: -n * tau - rng.random::<f64>(),
                    });
                    let assignment: Vec<usize> = (0..tasks).map(|m| m % 2).collect();
                    snapshot.set_assignment(&assignment);
                    session.gibbs_boundary()?;
                }
                let n = session.config().samples_per_task as f64;
                session.snapshot_mut().balanced_steps.push(MethodScores {
                    iteration: k,
                    stl: n,
                    scmtl: n + 1.0,
                    mcmtl: n + 2.0,
                });
            }
            Ok(())
        }
    }

    pub(crate) fn fast(iterations: usize, sweeps: usize) -> FakeJob {
        FakeJob {
            iterations,
            sweeps,
            sweep_delay: Duration::ZERO,
            panic_at: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fake::{FakeJob, fast};
    use super::*;
    use crate::experiment::dashboard::config::RunConfig;
    use crate::experiment::dashboard::snapshot::{TaskParams, TaskRecord};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn assert_send<T: Send>() {}

    /// A session wired to channels the test holds: (session, commands in, snapshots out).
    fn bare_session() -> (Session, Sender<Command>, Receiver<Box<Snapshot>>) {
        let (command_tx, commands) = crossbeam_channel::unbounded();
        let (snapshots, snapshot_rx) = crossbeam_channel::bounded(1);
        let (config, _) = RunConfig::default().validate().unwrap();
        let session = Session::new(
            commands,
            snapshots,
            snapshot_rx.clone(),
            std::env::temp_dir(),
            Pace::Full,
            Snapshot::new(0, config, Vec::new()),
        );
        (session, command_tx, snapshot_rx)
    }

    /// Two well-separated groups of 1-d regression tasks (y = ±3 x + small noise).
    fn two_group_stats() -> Vec<crate::model::TaskStats> {
        use nalgebra::{DMatrix, DVector};
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        (0..4)
            .map(|m| {
                let slope = if m < 2 { 3.0 } else { -3.0 };
                let x = DMatrix::from_fn(20, 1, |i, _| i as f64 / 10.0 - 1.0);
                let y = DVector::from_fn(20, |i, _| {
                    slope * x[(i, 0)] + 0.1 * (rng.random::<f64>() - 0.5)
                });
                crate::model::TaskStats::from_regression(&x, &y).unwrap()
            })
            .collect()
    }

    #[test]
    fn observer_records_sweeps_and_passes_tau_and_cancel_to_mcmtl() {
        use crate::inference::{McmtlSettings, mcmtl};
        use crate::model::Hyperprior;
        let prior = Hyperprior::isotropic(1, 1.0, 2.0, 10.0, 2.0, 1.0).unwrap();
        let settings = McmtlSettings {
            n_outer: 2,
            gibbs_per_task: 2,
            ..McmtlSettings::pendulum()
        };
        let stats = two_group_stats();
        let (mut session, commands, _snapshots) = bare_session();
        session.snapshot.tasks = (0..4)
            .map(|m| TaskRecord {
                true_class: m / 2,
                class: None,
                params: Some(TaskParams {
                    pole_mass: 1.0,
                    pole_length: 1.0,
                    cart_mass: 1.0,
                    noise: 1.0,
                }),
                weights: Vec::new(),
            })
            .collect();
        commands.send(Command::SetTau(5.0)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut observer = SessionObserver::new(&mut session, 1);
        let result = mcmtl(&stats, &prior, &settings, &mut rng, &mut observer);
        let fit = observer.finish(result).unwrap();
        assert_eq!(fit.tau, Some(5.0));
        assert_eq!(session.snapshot.gibbs_trace.len(), 16);
        assert_eq!(session.snapshot.progress.gibbs_sweep, 16);
        assert_eq!(session.snapshot.events[0].sweep, 1);
        let em: Vec<_> = session
            .snapshot
            .log
            .iter()
            .filter_map(|e| match e.kind {
                LogKind::Em {
                    outer, converged, ..
                } => Some((e.sweep, outer, converged)),
                _ => None,
            })
            .collect();
        assert_eq!(
            em,
            [(0, 1, true), (8, 2, true)],
            "one EM entry per outer iteration"
        );
        assert!(
            matches!(session.snapshot.log[1].kind, LogKind::ClassBorn { .. }),
            "the first sweep's classes are born: {:?}",
            session.snapshot.log
        );
        let classes: Vec<_> = session.snapshot.tasks.iter().map(|t| t.class).collect();
        let expected: Vec<_> = fit.assignment.iter().map(|&c| Some(c)).collect();
        assert_eq!(classes, expected, "the last sweep's assignment is shown");
        commands.send(Command::Quit).unwrap();
        let mut observer = SessionObserver::new(&mut session, 2);
        let result = mcmtl(&stats, &prior, &settings, &mut rng, &mut observer);
        assert_eq!(observer.finish(result).unwrap_err(), Stop::Quit);
        assert_eq!(session.snapshot.gibbs_trace.last().unwrap().sweep, 17);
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
        let outcomes: Vec<&str> = done.events.iter().map(|e| e.outcome.as_str()).collect();
        assert_eq!(
            outcomes,
            ["paused", "pace 200 sweeps/s → full speed", "resumed"]
        );
        assert!(matches!(
            done.log.last().map(|e| &e.kind),
            Some(LogKind::Finished { .. })
        ));
    }

    #[test]
    fn class_changes_name_births_merges_and_dissolutions() {
        // Classes 0 = {0, 1}, 1 = {2}, 2 = {3, 4, 5}; labels shown as given.
        let before = [0, 0, 1, 2, 2, 2];
        let labels = [0, 1, 2];
        // Task 2 joins class 0 (class 1 merges into it); task 3 leaves class 2 for a new one.
        let after = [0, 0, 0, 1, 2, 2];
        let changes = class_changes(&before, &labels, &after, &[0, 3, 1]);
        assert_eq!(
            changes,
            [
                LogKind::Merged {
                    from: 1,
                    size: 1,
                    into: 0,
                    total: 3
                },
                LogKind::ClassBorn { class: 3, size: 1 },
            ]
        );
        // Class 2 = {6, 7} goes to both remaining classes.
        let spread = class_changes(
            &[0, 0, 0, 1, 1, 1, 2, 2],
            &[0, 1, 2],
            &[0, 0, 0, 1, 1, 1, 0, 1],
            &[0, 1],
        );
        assert!(
            spread == [LogKind::ClassDied { class: 2, size: 2 }],
            "{spread:?}"
        );
        assert!(class_changes(&after, &[0, 1, 2], &after, &[0, 1, 2]).is_empty());
        assert_eq!(
            class_changes(&[], &[], &[0, 0], &[1]),
            [LogKind::ClassBorn { class: 1, size: 2 }]
        );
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
        let log: Vec<_> = resumed.events.iter().map(|e| &e.command).collect();
        assert_eq!(log, [&Command::Pause, &Command::Resume]);
        assert_eq!(resumed.events[0].sweep, paused.progress.gibbs_sweep);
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
        let event = &after.events[1];
        assert_eq!(event.command, Command::SetTau(3.0));
        assert_eq!(event.sweep, paused.progress.gibbs_sweep);
        assert_eq!(event.outcome, "τ 2 → 3");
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
        assert_eq!(restarted.events[0].command, Command::SetSamples(350));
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
        assert_eq!(paper.events[0].command, Command::ToggleModel);
        assert_eq!(
            paper.events[0].outcome,
            "model extended → paper, restarting"
        );
        let models: Vec<ModelSettings> = paper.history.iter().map(|h| h.model).collect();
        assert_eq!(models, [ModelSettings::extended(), ModelSettings::paper()]);
        worker.send(Command::ToggleModel);
        let back = wait_for(&worker, |s| {
            s.state == RunState::Done && s.history.len() == 3
        });
        assert_eq!(back.config.model, ModelSettings::extended());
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
        assert_eq!(again.events[0].command, Command::Restart);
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
        let exported = wait_for(&worker, |s| !s.events.is_empty());
        assert!(exported.events[0].outcome.starts_with("exported to "));
        assert!(dir.join("bmtl-snapshot-5-1.json").is_file());
        let blocked = dir.join("bmtl-snapshot-5-1.json");
        let worker =
            WorkerHandle::spawn(Box::new(fast(1, 2)), config, 5, Pace::Full, blocked).unwrap();
        wait_for(&worker, |s| s.state == RunState::Done);
        worker.send(Command::Export);
        let failed = wait_for(&worker, |s| !s.events.is_empty());
        assert!(failed.events[0].outcome.starts_with("export failed: "));
    }
}
