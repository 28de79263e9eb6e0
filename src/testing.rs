//! Helpers shared by the crate's unit tests: self-deleting temporary directories, bounded
//! waits for a condition (worker threads, files appearing) and for a dashboard worker's
//! snapshot, and the class-noise prior of a covariance family.

use std::time::{Duration, Instant};

use crate::dashboard::snapshot::Snapshot;
use crate::dashboard::worker::WorkerHandle;
use crate::model::{ClassCov, Hyperprior, ModelPrior, ModelSettings, NoiseScope, TaskStats};

/// A fresh, empty directory under the system's temporary directory, deleted when dropped
/// (also when the test fails).
pub(crate) fn temp_dir() -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix("bmtl-test-")
        .tempdir()
        .expect("the system temporary directory is writable")
}

/// Polls `condition` every millisecond until it holds (→ `true`) or `timeout` has passed
/// (→ `false`).
pub(crate) fn wait_for(timeout: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if condition() {
            return true;
        }
        if Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Receives `worker`'s snapshots until one satisfies `done`; panics after `timeout`.
pub(crate) fn wait_for_snapshot(
    worker: &WorkerHandle,
    timeout: Duration,
    done: impl Fn(&Snapshot) -> bool,
) -> Snapshot {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let snapshot = worker
            .snapshots()
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("no matching snapshot within {timeout:?}"));
        if done(&snapshot) {
            return *snapshot;
        }
    }
}

/// Every set partition of `0..m`, as canonical label vectors (the enumeration tests of the
/// Gibbs samplers); there are Bell(m) of them.
pub(crate) fn all_partitions(m: usize) -> Vec<Vec<usize>> {
    let mut out = vec![vec![0]];
    for _ in 1..m {
        out = out
            .into_iter()
            .flat_map(|p| {
                let k = p.iter().max().map_or(0, |v| v + 1);
                (0..=k).map(move |c| {
                    let mut q = p.clone();
                    q.push(c);
                    q
                })
            })
            .collect();
    }
    out
}

/// Whether a worker's run has ended (done or failed).
pub(crate) fn finished(snapshot: &Snapshot) -> bool {
    use crate::dashboard::snapshot::RunState;
    matches!(snapshot.state, RunState::Done | RunState::Error)
}

/// `m` regression tasks `y = Xw + noise` (`n` samples, dimension `d`), their `w` around the
/// common centre `(−1, 0, 1, …)` with spread 0.5, noise 0.3 (the EM and learner tests).
pub(crate) fn regression_tasks(m: usize, n: usize, d: usize, seed: u64) -> Vec<TaskStats> {
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let centre = DVector::from_fn(d, |i, _| i as f64 - 1.0);
    (0..m)
        .map(|_| {
            let w =
                &centre + DVector::from_fn(d, |_, _| 0.5 * rng.sample::<f64, _>(StandardNormal));
            let x = DMatrix::from_fn(n, d, |_, _| rng.random_range(-1.0..1.0));
            let y =
                &x * &w + DVector::from_fn(n, |_, _| 0.3 * rng.sample::<f64, _>(StandardNormal));
            TaskStats::from_regression(&x, &y).expect("finite regression data")
        })
        .collect()
}

/// The paper's model with class noise and the given covariance family under `p`: the
/// variance families' tests (Gibbs, split–merge) build their priors with it.
pub(crate) fn variance_prior(p: &Hyperprior, class_cov: ClassCov) -> ModelPrior {
    let settings = ModelSettings {
        class_cov,
        noise_scope: NoiseScope::Class,
        ..ModelSettings::paper()
    };
    ModelPrior::new(p, settings).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    #[test]
    fn partitions_are_counted_by_the_bell_numbers() {
        let counts: Vec<usize> = (1..=5).map(|m| all_partitions(m).len()).collect();
        assert_eq!(counts, [1, 2, 5, 15, 52]);
    }

    #[test]
    fn temporary_directories_are_distinct_and_removed() {
        let (a, b) = (temp_dir(), temp_dir());
        assert_ne!(a.path(), b.path());
        let path = a.path().to_path_buf();
        std::fs::write(path.join("x"), "1").unwrap();
        drop(a);
        assert!(!path.exists());
    }

    #[test]
    fn wait_for_sees_another_thread_and_gives_up_in_time() {
        let flag = Arc::new(AtomicBool::new(false));
        let setter = Arc::clone(&flag);
        let handle = std::thread::spawn(move || setter.store(true, Ordering::SeqCst));
        assert!(wait_for(Duration::from_secs(5), || flag.load(Ordering::SeqCst)));
        handle.join().unwrap();
        let start = Instant::now();
        assert!(!wait_for(Duration::from_millis(20), || false));
        assert!(start.elapsed() >= Duration::from_millis(20));
    }
}
