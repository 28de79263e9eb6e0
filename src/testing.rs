//! Helpers shared by the crate's unit tests: self-deleting temporary directories and a
//! bounded wait for a condition (worker threads, files appearing).

use std::time::{Duration, Instant};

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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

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
