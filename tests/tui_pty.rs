//! End-to-end tests of the real `bmtl-tui` binary: runs under a pseudo-terminal (made by
//! util-linux `script`, part of every Debian base system) — one that sees the panels,
//! presses space, `+`, `e` and `q` and checks the exported snapshot and the exit code, one
//! that changes the pace, steps while paused and scrolls the task table — and the clear
//! refusal to start the dashboard without a terminal.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bmtl::dashboard::protocol::{Command as WorkerCommand, Pace};
use bmtl::dashboard::snapshot::{self, RunState};

mod common;

use common::{Script, script_available, wait_until};

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bmtl-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The dashboard under a pseudo-terminal of `cols × rows`: its output so far, and its keys.
struct Pty {
    script: Script,
    stdin: std::process::ChildStdin,
}

impl Pty {
    /// Starts `bmtl-tui ARGS`, or `None` when `script` is not installed.
    fn start(args: &str, cols: u16, rows: u16) -> Option<Pty> {
        if !script_available() {
            return None;
        }
        let inner = format!("stty cols {cols} rows {rows} && exec {BIN} {args}");
        let mut script = Script::spawn(&inner);
        let stdin = script.child.stdin.take().unwrap();
        Some(Pty { script, stdin })
    }

    /// Waits up to `timeout` until every word was drawn (ratatui moves the cursor over
    /// unchanged cells, so look for words, not lines).
    fn expect(&self, timeout: Duration, words: &[&str]) {
        let seen = |word: &str| self.script.output.lock().unwrap().contains(word);
        assert!(
            wait_until(timeout, || words.iter().all(|w| seen(w))),
            "not drawn: {words:?} in {}",
            self.script.output.lock().unwrap()
        );
    }

    /// Forgets the output so far (to look for what the next key draws).
    fn clear(&self) {
        self.script.output.lock().unwrap().clear();
    }

    fn press(&mut self, keys: &str) {
        self.stdin.write_all(keys.as_bytes()).unwrap();
        self.stdin.flush().unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }

    /// Presses `q` and returns the exit status.
    fn quit(mut self) -> std::process::ExitStatus {
        self.press("q");
        let deadline = Instant::now() + Duration::from_secs(20);
        let status = loop {
            if let Some(status) = self.script.child.try_wait().unwrap() {
                break status;
            }
            if Instant::now() > deadline {
                let _ = self.script.child.kill();
                panic!("bmtl-tui did not quit on q");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        self.script.join_reader();
        status
    }
}

/// The one JSON file in `dir`, if any.
fn exported(dir: &std::path::Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "json"))
}

#[test]
fn dashboard_under_a_pty_pauses_sets_tau_exports_and_quits() {
    let dir = temp_dir("pty");
    let args = format!(
        "--tasks 2 --samples 40 --seed 3 --out-dir {}",
        dir.display()
    );
    // Wide enough for the clusters and the event log beside the charts.
    let Some(mut pty) = Pty::start(&args, 120, 36) else {
        return;
    };
    pty.expect(
        Duration::from_secs(30),
        &["Tasks", "Gibbs", "Balanced", "MSE", "Events", "RUNNING"],
    );
    pty.press(" ");
    pty.press("+");
    pty.press("e");
    assert!(
        wait_until(Duration::from_secs(20), || exported(&dir).is_some()),
        "no snapshot exported"
    );
    let status = pty.quit();
    assert!(status.success(), "exit status {status:?}");
    let path = exported(&dir).unwrap();
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    assert!(name.starts_with("bmtl-snapshot-run1-seed3-"), "{name}");
    let snapshot = snapshot::load(&path).unwrap();
    assert_eq!(snapshot.seed, 3);
    assert_eq!(snapshot.state, RunState::Paused);
    assert_eq!(snapshot.config.tau, 3.0);
    let commands: Vec<_> = snapshot
        .commands()
        .filter_map(|(c, _)| c.cloned())
        .collect();
    assert_eq!(commands, [WorkerCommand::Pause, WorkerCommand::SetTau(3.0)]);
    assert!(!name.starts_with('.'), "no temporary file left: {name}");
    let left = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(left, 1, "only the snapshot in the output directory");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn pace_step_and_scrolling_under_a_pty_at_80_by_24() {
    let dir = temp_dir("pace");
    let args = format!(
        "--pace 20 --tasks 30 --samples 40 --seed 5 --out-dir {}",
        dir.display()
    );
    let Some(mut pty) = Pty::start(&args, 80, 24) else {
        return;
    };
    pty.expect(Duration::from_secs(30), &["RUNNING", "Gibbs"]);
    // At 80×24 the event log takes the charts' place on `l`; it shows the first sweep's
    // classes: Gibbs sampling has begun.
    pty.press("l");
    pty.expect(Duration::from_secs(60), &["born"]);
    pty.press(">");
    pty.press(" ");
    pty.press("e");
    assert!(
        wait_until(Duration::from_secs(20), || exported(&dir).is_some()),
        "no snapshot exported"
    );
    let path = exported(&dir).unwrap();
    let paused = snapshot::load(&path).unwrap();
    assert_eq!(paused.state, RunState::Paused);
    let commands: Vec<_> = paused.commands().filter_map(|(c, _)| c.cloned()).collect();
    assert_eq!(
        commands,
        [
            WorkerCommand::SetPace(Pace::PerSecond(100)),
            WorkerCommand::Pause
        ]
    );
    // At most 100 sweeps per second of computing time (20 before `>`), one at the start.
    let sweeps = paused.progress.gibbs_sweep as f64;
    assert!(
        sweeps <= 100.0 * paused.elapsed_seconds + 1.0,
        "{sweeps} sweeps in {} s",
        paused.elapsed_seconds
    );
    assert!(sweeps >= 1.0, "the run reached Gibbs sampling");
    std::fs::remove_file(&path).unwrap();
    pty.press(".");
    pty.press("e");
    assert!(
        wait_until(Duration::from_secs(20), || exported(&dir).is_some()),
        "no second snapshot"
    );
    let stepped = snapshot::load(&exported(&dir).unwrap()).unwrap();
    assert_eq!(stepped.state, RunState::Paused);
    assert_eq!(
        stepped.progress.gibbs_sweep,
        paused.progress.gibbs_sweep + 1,
        "`.` ran one sweep"
    );
    // The clusters in the log's place, then xterm's End key scrolls the task table.
    pty.press("c");
    pty.expect(Duration::from_secs(10), &["Tasks"]);
    pty.clear();
    pty.press("\x1b[F");
    pty.expect(Duration::from_secs(10), &["–29 of 30"]);
    let status = pty.quit();
    assert!(status.success(), "exit status {status:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_a_terminal_the_dashboard_refuses_clearly() {
    let output = Command::new(BIN)
        .args(["--tasks", "2"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("needs a terminal") && stderr.contains("--headless"),
        "{stderr}"
    );
}

#[test]
fn invalid_flags_name_the_flag_and_range() {
    let output = Command::new(BIN).args(["--tasks", "1"]).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--tasks") && stderr.contains("2..=100"),
        "{stderr}"
    );
}

#[test]
fn replay_of_a_malformed_file_names_the_line() {
    let dir = temp_dir("replay");
    let file = dir.join("broken.json");
    std::fs::write(&file, "{\n \"schema_version\": 1,\n oops\n}").unwrap();
    let output = Command::new(BIN).arg("replay").arg(&file).output().unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("broken.json") && stderr.contains("line 3"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_config_names_the_flag_and_line() {
    let dir = temp_dir("config");
    let file = dir.join("run.json");
    std::fs::write(&file, "{\n  \"tasks\": 4,\n  \"tau\": ,\n}").unwrap();
    let output = Command::new(BIN)
        .arg("--config")
        .arg(&file)
        .arg("--headless")
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("--config") && stderr.contains("line 3"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn headless_writes_progress_the_final_snapshot_and_a_summary() {
    let dir = temp_dir("headless");
    let output = Command::new(BIN)
        .args([
            "--headless",
            "--tasks",
            "2",
            "--samples",
            "30",
            "--seed",
            "1",
        ])
        .arg("--out-dir")
        .arg(&dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("policy iteration 10/10"), "{stderr}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("final balanced steps"), "{stdout}");
    let snapshot =
        snapshot::load(&dir.join("bmtl-snapshot-run1-seed1-N30-extended-k10.json")).unwrap();
    assert_eq!(snapshot.state, RunState::Done);
    assert_eq!(snapshot.balanced_steps.len(), 10);
    std::fs::remove_dir_all(&dir).unwrap();
}
