//! The one parallel map of the crate: independent jobs on a local rayon thread pool, results
//! in job order, stopping at the first failure. Used by both `reproduce` runners
//! ([`crate::experiment::reproduce`]).
//!
//! Reproducibility (docs/model.md §9): a job must be a pure function of its input (every
//! random stream derived from the seed and the job's indices); results are stored by job
//! index, so they are identical for every thread count and scheduling.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError, mpsc};

use crate::error::{Error, Result};

/// The most worker threads a run takes. Results do not depend on the thread count, and
/// beyond the cores more threads only cost start-up time and memory, so the bound is the
/// same on every machine (a command line works everywhere) and above any machine bmtl is
/// run on.
pub const MAX_THREADS: usize = 256;

/// The number of worker threads: `requested` (in `1..=MAX_THREADS`), or all cores (at most
/// [`MAX_THREADS`]) when `None`; errors name `field`.
pub fn resolve_threads(requested: Option<usize>, field: &str) -> Result<usize> {
    match requested {
        Some(t) if (1..=MAX_THREADS).contains(&t) => Ok(t),
        Some(t) => Err(Error::invalid(
            field,
            format!("{t} must be in 1..={MAX_THREADS}"),
        )),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_THREADS))),
    }
}

/// Runs `run` on every job on `threads` workers and returns the outputs in job order.
///
/// Jobs start in decreasing `cost` (ties in job order), so that the last jobs to finish are
/// short ones; `progress(done, total)` is called once before the first job and after each
/// job, one call at a time, with `done` increasing. After a job fails, no further job starts,
/// and the failure of the lowest job index is returned. A panicking job becomes
/// [`Error::Internal`].
pub fn ordered_map<J, T>(
    jobs: &[J],
    threads: usize,
    cost: impl Fn(&J) -> usize,
    run: impl Fn(&J) -> Result<T> + Sync,
    progress: impl FnMut(usize, usize) + Send,
) -> Result<Vec<T>>
where
    J: Sync,
    T: Send,
{
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("bmtl-worker-{i}"))
        .build()
        .map_err(|e| Error::Internal(format!("cannot start {threads} worker threads: {e}")))?;
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cost(&jobs[i])));
    let total = jobs.len();
    let progress = Mutex::new((0, progress));
    if let Ok(mut p) = progress.lock() {
        (p.1)(0, total);
    }
    let failed = AtomicBool::new(false);
    let (sender, receiver) = mpsc::channel();
    pool.scope_fifo(|scope| {
        for &index in &order {
            let (sender, run, failed, progress) = (sender.clone(), &run, &failed, &progress);
            scope.spawn_fifo(move |_| {
                if failed.load(Ordering::Relaxed) {
                    return;
                }
                let result = catch_unwind(AssertUnwindSafe(|| run(&jobs[index])))
                    .unwrap_or_else(|panic| Err(panicked(index, panic.as_ref())));
                if result.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                // The receiver outlives the scope, so sending cannot fail.
                let _ = sender.send((index, result));
                let mut p = progress.lock().unwrap_or_else(PoisonError::into_inner);
                p.0 += 1;
                let done = p.0;
                (p.1)(done, total);
            });
        }
    });
    drop(sender);
    let mut slots: Vec<Option<Result<T>>> = (0..total).map(|_| None).collect();
    for (index, result) in receiver {
        slots[index] = Some(result);
    }
    if let Some(error) = slots.iter().flatten().find_map(|r| r.as_ref().err()) {
        return Err(error.clone());
    }
    slots
        .into_iter()
        .enumerate()
        .map(|(index, slot)| {
            slot.unwrap_or_else(|| {
                Err(Error::Internal(format!(
                    "job {index} neither finished nor failed"
                )))
            })
        })
        .collect()
}

fn panicked(index: usize, payload: &(dyn std::any::Any + Send)) -> Error {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".to_string());
    Error::Internal(format!("job {index} panicked: {message}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: &usize) -> Result<usize> {
        Ok(x * x)
    }

    #[test]
    fn outputs_are_in_job_order_for_every_thread_count() {
        let jobs: Vec<usize> = (0..50).collect();
        let expected: Vec<usize> = jobs.iter().map(|x| x * x).collect();
        for threads in [1, 2, 7] {
            let out = ordered_map(&jobs, threads, |&x| x % 5, square, |_, _| {}).unwrap();
            assert_eq!(out, expected, "{threads} threads");
        }
    }

    #[test]
    fn progress_counts_every_job_once_in_order() {
        let jobs = [3usize, 1, 4, 1, 5];
        let mut calls = Vec::new();
        ordered_map(
            &jobs,
            2,
            |_| 0,
            square,
            |done, total| calls.push((done, total)),
        )
        .unwrap();
        let expected: Vec<(usize, usize)> = (0..=5).map(|d| (d, 5)).collect();
        assert_eq!(calls, expected);
    }

    #[test]
    fn one_thread_starts_jobs_heaviest_first_and_stops_at_a_failure() {
        let jobs = [1usize, 9, 5, 9];
        let started = Mutex::new(Vec::new());
        let err = ordered_map(
            &jobs,
            1,
            |&x| x,
            |&x| {
                started.lock().unwrap().push(x);
                if x == 5 {
                    Err(Error::invalid("x", "five"))
                } else {
                    Ok(x)
                }
            },
            |_, _| {},
        )
        .unwrap_err();
        assert_eq!(err, Error::invalid("x", "five"));
        // 9, 9 (ties in job order), then 5 fails: job 0 (cost 1) never starts.
        assert_eq!(*started.lock().unwrap(), [9, 9, 5]);
    }

    #[test]
    fn a_panicking_job_is_an_internal_error() {
        let jobs = [0usize, 1, 2];
        let err = ordered_map(
            &jobs,
            2,
            |_| 0,
            |&x| if x == 1 { panic!("boom") } else { Ok(x) },
            |_, _| {},
        )
        .unwrap_err();
        assert_eq!(err, Error::Internal("job 1 panicked: boom".into()));
        assert_eq!(err.exit_code(), 1);
    }

    #[test]
    fn thread_counts_outside_the_range_are_rejected_naming_the_field() {
        for bad in [0, MAX_THREADS + 1, 100_000] {
            let err = resolve_threads(Some(bad), "threads").unwrap_err();
            assert!(err.to_string().starts_with("threads:"), "{err}");
            assert!(err.to_string().contains("1..=256"), "{err}");
        }
        assert_eq!(
            resolve_threads(Some(MAX_THREADS), "threads"),
            Ok(MAX_THREADS)
        );
        assert!((1..=MAX_THREADS).contains(&resolve_threads(None, "threads").unwrap()));
    }
}
