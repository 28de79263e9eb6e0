//! The worker thread of the dashboard: runs a [`Job`], publishes cumulative [`Snapshot`]s
//! on a one-slot "latest" channel, and applies the UI's [`Command`]s at the next step
//! boundary, logging each in the snapshot. Threads, channels, pace and the run's life cycle
//! only: what a job computes reaches the snapshot as [`Update`]s.
//!
//! The worker never blocks on the UI: when the slot is full it takes the stale snapshot back
//! out and puts the new one in. While paused it blocks on the command channel (no CPU); a
//! [`Pace`] below full speed waits on the same channel between sweeps, so pacing changes
//! when sweeps happen, never what they compute. A `Quit` anywhere in the queue pre-empts
//! the commands before it, and restarts queued back to back start one run, the last.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TryRecvError, TrySendError};

use crate::dashboard::config::JobConfig;
use crate::dashboard::protocol::{Command, NewTaskRequest, Pace};
use crate::dashboard::snapshot::{RunState, Snapshot, Update};
use crate::model::Tau;

/// The run a restart starts: its seed and settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NextRun {
    /// Seed of the run.
    pub seed: u64,
    /// Settings of the run.
    pub config: JobConfig,
}

/// Why a job stopped before finishing.
#[derive(Debug, Clone, PartialEq)]
pub enum Stop {
    /// The UI asked to quit (or went away).
    Quit,
    /// Start this run instead (a restart, a new N or the other model).
    Restart(Box<NextRun>),
    /// The computation failed; the message is shown in the error panel.
    Failed(String),
}

impl From<crate::Error> for Stop {
    fn from(error: crate::Error) -> Self {
        Stop::Failed(error.to_string())
    }
}

/// One experiment the worker can run: a pure function of `session.config()` and
/// `session.seed()` that reports through [`Session::emit`] and calls [`Session::boundary`]
/// (or [`Session::gibbs_boundary`] after a Gibbs sweep) where the UI's commands may apply.
pub trait Job: Send {
    /// Runs one complete run; returns `Err` when stopped by a command or a failure.
    fn run(&mut self, session: &mut Session) -> Result<(), Stop>;

    /// What serves the new tasks asked for ([`Command::NewTask`]) once a run is over;
    /// `None` for a job that draws none, whose session refuses them.
    fn interlude(&mut self) -> Option<&mut dyn Interlude> {
        None
    }
}

/// Work a job does between the steps of a run, while it is paused and after it ended: the
/// new tasks asked for ([`Command::NewTask`]), which the session queues until then. What
/// fails there is logged and leaves the run as it was.
pub trait Interlude {
    /// Serves the requests queued in `session` ([`Session::take_requests`]).
    fn serve(&mut self, session: &mut Session);
}

/// How far a paced worker may fall behind its schedule and still catch up.
const CATCH_UP: Duration = Duration::from_millis(50);

/// Minimum time between two throttled publications (20 per second).
const PUBLISH_INTERVAL: Duration = Duration::from_millis(50);

/// The worker's side of one session: the snapshot being built and the two channels.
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
    /// Commands taken from the channel and not yet handled.
    pending: VecDeque<Command>,
    /// Whether the job serves [`Command::NewTask`] ([`Job::interlude`]).
    serves_new_tasks: bool,
    /// New tasks asked for and not yet served.
    requests: Vec<NewTaskRequest>,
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
            serves_new_tasks: false,
            requests: Vec::new(),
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

    /// The new tasks asked for since the last call, oldest first.
    pub fn take_requests(&mut self) -> Vec<NewTaskRequest> {
        std::mem::take(&mut self.requests)
    }

    /// The snapshot so far (read-only: it changes through [`Session::emit`]).
    pub fn snapshot(&self) -> &Snapshot {
        &self.snapshot
    }

    /// Applies `update` to the snapshot and publishes it: at once for a milestone
    /// ([`Update::is_milestone`]), else unless one went out less than 50 ms ago.
    pub fn emit(&mut self, update: Update) {
        let now = update.is_milestone();
        self.snapshot.apply(update);
        if now {
            self.publish_now();
        } else {
            self.publish();
        }
    }

    fn publish(&mut self) {
        if self
            .last_publish
            .is_none_or(|t| t.elapsed() >= PUBLISH_INTERVAL)
        {
            self.publish_now();
        }
    }

    /// The run's computing time so far: since it started, less its pauses (the current one
    /// included); `None` once it is over, when the clock stands still whatever is done
    /// afterwards (an export, a τ change).
    fn computing_time(&self) -> Option<Duration> {
        if matches!(self.snapshot.state, RunState::Done | RunState::Error) {
            return None;
        }
        let pausing = self.paused_since.map_or(Duration::ZERO, |t| t.elapsed());
        Some(
            self.run_started
                .elapsed()
                .saturating_sub(self.paused_total + pausing),
        )
    }

    /// Records the computing time of a run that has just ended, before it is marked so.
    fn stop_clock(&mut self) {
        if let Some(computing) = self.computing_time() {
            self.snapshot
                .apply(Update::Elapsed(computing.as_secs_f64()));
        }
    }

    /// Publishes the snapshot, replacing a stale one the UI has not taken yet.
    fn publish_now(&mut self) {
        if let Some(computing) = self.computing_time() {
            self.snapshot
                .apply(Update::Elapsed(computing.as_secs_f64()));
        }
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

    /// The boundary after a Gibbs sweep: waits for the [`Pace`], then
    /// [`Session::boundary`].
    pub fn gibbs_boundary(&mut self) -> Result<Option<Tau>, Stop> {
        self.pace_wait()?;
        self.boundary()
    }

    /// [`Session::gibbs_boundary`] serving new tasks as [`Session::boundary_with`] does.
    pub fn gibbs_boundary_with(
        &mut self,
        interlude: &mut dyn Interlude,
    ) -> Result<Option<Tau>, Stop> {
        self.pace_wait()?;
        self.boundary_with(interlude)
    }

    /// Waits for the [`Pace`] before the next Gibbs sweep.
    fn pace_wait(&mut self) -> Result<(), Stop> {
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
        Ok(())
    }

    /// Moves every command waiting in the channel to `pending`; a `Quit` among them (or a
    /// closed channel) pre-empts everything queued before it.
    fn drain(&mut self) -> Result<(), Stop> {
        loop {
            match self.commands.try_recv() {
                Ok(command) => self.pending.push_back(command),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return Err(Stop::Quit),
            }
        }
        if self.pending.contains(&Command::Quit) {
            return Err(Stop::Quit);
        }
        Ok(())
    }

    /// The next command to handle, blocking for one when `wait`; `Ok(None)` when none is
    /// there. Counted in [`Snapshot::commands_received`].
    fn next_command(&mut self, wait: bool) -> Result<Option<Command>, Stop> {
        if wait && self.pending.is_empty() {
            let command = self.commands.recv().map_err(|_| Stop::Quit)?;
            self.pending.push_back(command);
        }
        self.drain()?;
        let command = self.pending.pop_front();
        if command.is_some() {
            self.snapshot.apply(Update::Received);
        }
        Ok(command)
    }

    /// Ends a blocking pause: its time does not count as computing time.
    fn stop_waiting(&mut self) {
        if let Some(t) = self.paused_since.take() {
            self.paused_total += t.elapsed();
        }
    }

    /// Applies the pending commands at a step boundary (after a Gibbs sweep or a step of
    /// policy iteration): blocks while paused, logs every command at the current sweep,
    /// publishes. Returns the new τ when one was set.
    pub fn boundary(&mut self) -> Result<Option<Tau>, Stop> {
        self.wait_at_boundary(false)
    }

    /// [`Session::boundary`], then the new tasks asked for are served by `interlude`; while
    /// paused they are served as they come, and the pause goes on.
    pub fn boundary_with(&mut self, interlude: &mut dyn Interlude) -> Result<Option<Tau>, Stop> {
        let mut tau = None;
        loop {
            tau = self.wait_at_boundary(true)?.or(tau);
            if self.requests.is_empty() {
                return Ok(tau);
            }
            interlude.serve(self);
            self.publish_now();
            if !self.paused {
                return Ok(tau);
            }
        }
    }

    /// The body of [`Session::boundary`]; with `serving`, a pause is left (and taken up
    /// again by the caller) when a new task is asked for.
    fn wait_at_boundary(&mut self, serving: bool) -> Result<Option<Tau>, Stop> {
        let mut tau = None;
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
                    self.snapshot.apply(Update::State(RunState::Paused));
                    self.log(Command::Pause, "paused".into());
                    self.publish_now();
                }
                Command::Resume if self.paused => {
                    self.paused = false;
                    self.stop_waiting();
                    self.snapshot.apply(Update::State(RunState::Running));
                    self.log(Command::Resume, "resumed".into());
                }
                Command::Step if self.paused => {
                    self.stop_waiting();
                    break;
                }
                Command::Pause | Command::Resume | Command::Step => {}
                other => {
                    tau = self.apply(other)?.or(tau);
                    if self.paused && serving && !self.requests.is_empty() {
                        self.stop_waiting();
                        break;
                    }
                    if self.paused {
                        self.publish_now();
                    }
                }
            }
        }
        self.publish();
        Ok(tau)
    }

    fn log(&mut self, command: Command, outcome: String) {
        self.snapshot.apply(Update::Command { command, outcome });
    }

    /// Waits after a finished or failed run for a command that starts a new one, the new
    /// tasks asked for meanwhile served by `interlude`.
    fn idle(&mut self, mut interlude: Option<&mut dyn Interlude>) -> Stop {
        loop {
            let command = match self.next_command(true) {
                Ok(Some(command)) => command,
                Ok(None) => continue,
                Err(stop) => return stop,
            };
            match command {
                Command::Pause | Command::Resume | Command::Step => {}
                other => {
                    if let Err(stop) = self.apply(other) {
                        return stop;
                    }
                    if let Some(interlude) = interlude.as_deref_mut()
                        && !self.requests.is_empty()
                    {
                        interlude.serve(self);
                    }
                    self.publish_now();
                }
            }
        }
    }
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
        job: Box<dyn Job>,
        config: JobConfig,
        seed: u64,
        pace: Pace,
        out_dir: PathBuf,
    ) -> std::io::Result<Self> {
        Self::spawn_queued(job, config, seed, pace, out_dir, &[])
    }

    /// [`WorkerHandle::spawn`] with `queued` already waiting when the worker starts, so they
    /// apply at its first boundary whatever the scheduling.
    pub(crate) fn spawn_queued(
        mut job: Box<dyn Job>,
        config: JobConfig,
        seed: u64,
        pace: Pace,
        out_dir: PathBuf,
        queued: &[Command],
    ) -> std::io::Result<Self> {
        let (command_tx, command_rx) = crossbeam_channel::unbounded();
        for command in queued {
            // The receiver is alive: it is moved into the thread below.
            let _ = command_tx.send(command.clone());
        }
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

    /// Tells the worker to quit and lets it go without waiting: for a process about to
    /// exit, whose worker may be inside a long step with no boundary to see the `Quit` at.
    pub fn detach(mut self) {
        let _ = self.commands.send(Command::Quit);
        self.thread = None;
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
    loop {
        session.run_started = Instant::now();
        session.paused_total = Duration::ZERO;
        session.paused = false;
        session.paused_since = None;
        session.serves_new_tasks = job.interlude().is_some();
        session.requests.clear();
        session.publish_now();
        let outcome = catch_unwind(AssertUnwindSafe(|| job.run(session)));
        let stop = match outcome {
            Ok(Ok(())) => {
                session.stop_clock();
                session.emit(Update::Finished);
                session.idle(job.interlude())
            }
            Ok(Err(Stop::Failed(message))) => fail(session, message, job),
            Ok(Err(stop)) => stop,
            Err(panic) => {
                let message = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                fail(session, format!("worker panicked: {message}"), job)
            }
        };
        let next = match stop {
            Stop::Quit => return,
            Stop::Restart(next) => *next,
            Stop::Failed(_) => NextRun {
                seed: session.snapshot.seed,
                config: session.snapshot.config.clone(),
            },
        };
        session.snapshot.apply(Update::NewRun {
            seed: next.seed,
            config: next.config,
        });
    }
}

/// Marks the run as failed, publishes it and waits for what comes next.
fn fail(session: &mut Session, message: String, job: &mut dyn Job) -> Stop {
    session.stop_clock();
    session.emit(Update::Failed(message));
    session.idle(job.interlude())
}

/// A session wired to channels the test holds: (session, commands in, snapshots out).
#[cfg(test)]
pub(crate) fn bare_session() -> (Session, Sender<Command>, Receiver<Box<Snapshot>>) {
    let (command_tx, commands) = crossbeam_channel::unbounded();
    let (snapshots, snapshot_rx) = crossbeam_channel::bounded(1);
    let (config, _) = crate::dashboard::config::RunConfig::default()
        .validate()
        .expect("the default settings are valid");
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

mod commands;
#[cfg(test)]
mod tests;
