//! A fake job for tests of the worker, the UI and headless runs (`#[cfg(test)]`): a
//! deterministic stand-in for policy iteration that costs microseconds.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::dashboard::snapshot::{
    Improvement, MethodScores, SweepRecord, TaskParams, TaskRecord, Update,
};
use crate::dashboard::worker::{Job, Session, Stop};

/// `iterations` × `sweeps` boundaries, log joints from a seeded generator scaled by N and τ
/// (−N·τ − u, u ∈ [0, 1)), `sweep_delay` per sweep; counts the runs it starts.
pub(crate) struct FakeJob {
    pub(crate) iterations: usize,
    pub(crate) sweeps: usize,
    pub(crate) sweep_delay: Duration,
    pub(crate) panic_at: Option<usize>,
    pub(crate) runs: Arc<AtomicUsize>,
    /// Where the first run stops until the test lets it go on.
    pub(crate) gate: Option<Gate>,
}

/// A point in the first run, after a sweep and before its boundary, where the job says it
/// got there and waits: commands sent meanwhile are all queued when the boundary looks.
pub(crate) struct Gate {
    /// The sweep after which the job waits.
    pub(crate) sweep: usize,
    /// Told when the job got there.
    pub(crate) reached: Sender<()>,
    /// Waited on.
    pub(crate) release: Receiver<()>,
}

impl FakeJob {
    /// This job, held after sweep `sweep` of its first run: (job, reached, release).
    pub(crate) fn held_at(self, sweep: usize) -> (FakeJob, Receiver<()>, Sender<()>) {
        let (reached, reached_rx) = crossbeam_channel::bounded(1);
        let (release_tx, release) = crossbeam_channel::bounded(1);
        let gate = Gate {
            sweep,
            reached,
            release,
        };
        let job = FakeJob {
            gate: Some(gate),
            ..self
        };
        (job, reached_rx, release_tx)
    }
}

impl Job for FakeJob {
    fn run(&mut self, session: &mut Session) -> Result<(), Stop> {
        self.runs.fetch_add(1, Ordering::SeqCst);
        let mut rng = ChaCha8Rng::seed_from_u64(session.seed());
        let tasks = session.config().tasks;
        let records = (0..tasks)
            .map(|m| TaskRecord {
                true_class: m % 2,
                class: None,
                params: Some(TaskParams {
                    pole_mass: 1.0,
                    pole_length: 0.5,
                    cart_mass: 6.0,
                    noise: 12.0,
                }),
                weights: Vec::new(),
            })
            .collect();
        session.emit(Update::Tasks(records));
        for k in 1..=self.iterations {
            session.emit(Update::PolicyIteration(k));
            for _ in 0..self.sweeps {
                std::thread::sleep(self.sweep_delay);
                if Some(session.snapshot().progress.gibbs_sweep + 1) == self.panic_at {
                    panic!("fake failure");
                }
                let (n, tau) = (
                    session.config().samples_per_task as f64,
                    session.config().tau,
                );
                session.emit(Update::Sweep(SweepRecord {
                    policy_iteration: k,
                    outer: 1,
                    classes: 2,
                    log_joint: -n * tau - rng.random::<f64>(),
                    assignment: (0..tasks).map(|m| m % 2).collect(),
                    em: None,
                }));
                if let Some(gate) = self
                    .gate
                    .take_if(|g| g.sweep == session.snapshot().progress.gibbs_sweep)
                {
                    let _ = gate.reached.send(());
                    let _ = gate.release.recv();
                }
                session.gibbs_boundary()?;
            }
            let n = session.config().samples_per_task as f64;
            session.emit(Update::Scores {
                scores: MethodScores {
                    iteration: k,
                    stl: n,
                    scmtl: n + 1.0,
                    mcmtl: n + 2.0,
                    lspi: Some(n - 1.0),
                },
                improvement: Improvement {
                    iteration: k,
                    scmtl: 0.0,
                    mcmtl: 0.0,
                },
            });
        }
        Ok(())
    }
}

/// A fake job of `iterations` × `sweeps` sweeps without delay.
pub(crate) fn fast(iterations: usize, sweeps: usize) -> FakeJob {
    FakeJob {
        iterations,
        sweeps,
        sweep_delay: Duration::ZERO,
        panic_at: None,
        runs: Arc::new(AtomicUsize::new(0)),
        gate: None,
    }
}
