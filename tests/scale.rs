//! Scale test (ignored by default; `cargo test --release --test scale -- --ignored`):
//! `fit` on M = 20 000 small tasks (d = 2, two classes, 5 samples each) from the default
//! singleton start, one outer iteration of M sweeps. Peak resident memory, read from
//! `/proc/<pid>/status` (VmHWM) while the child runs, must stay under 200 MB.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

/// M tasks of two classes, `w = (1, −1)` or `(4, 1)`, 5 samples `x ~ U[−1, 1]`, noise 0.3.
fn tasks_json(m: usize) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(20_000);
    let tasks: Vec<serde_json::Value> = (0..m)
        .map(|t| {
            let w = if t % 2 == 0 { [1.0, -1.0] } else { [4.0, 1.0] };
            let xs: Vec<f64> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
            let features: Vec<[f64; 2]> = xs.iter().map(|&x| [1.0, x]).collect();
            let targets: Vec<f64> = xs
                .iter()
                .map(|&x| w[0] + w[1] * x + 0.3 * (rng.random::<f64>() - 0.5))
                .collect();
            serde_json::json!({"features": features, "targets": targets})
        })
        .collect();
    serde_json::json!({"noise": "white", "tasks": tasks}).to_string()
}

/// The peak resident set of a live process in kB, `None` once it has gone.
fn peak_rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
#[ignore = "minutes on 2 cores: run with --ignored"]
fn fit_of_20000_tasks_from_singletons_stays_under_200_mb() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("tasks.json");
    std::fs::write(&data, tasks_json(20_000)).unwrap();
    let started = Instant::now();
    let mut child = Command::new(BIN)
        .args(["fit", "--gibbs-per-task", "1", "--outer", "1", "--data"])
        .arg(&data)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut peak = 0;
    while child.try_wait().unwrap().is_none() {
        if let Some(kb) = peak_rss_kb(child.id()) {
            peak = peak.max(kb);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!(
        "M = 20000: peak RSS {} MB, {:.0} s",
        peak / 1024,
        started.elapsed().as_secs_f64()
    );
    assert!(peak < 200 * 1024, "peak RSS {peak} kB");
}
