//! End-to-end tests of the real `bmtl-tui` binary: one run under a pseudo-terminal (made by
//! util-linux `script`, part of every Debian base system) that sees the panels, presses
//! space, `+`, `e` and `q` and checks the exported snapshot and the exit code; and the
//! clear refusal to start the dashboard without a terminal.

use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bmtl::experiment::dashboard::protocol::Command as WorkerCommand;
use bmtl::experiment::dashboard::snapshot::{self, RunState};

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bmtl-e2e-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Polls `done` every 20 ms until it holds or `timeout` passes.
fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    done()
}

#[test]
fn dashboard_under_a_pty_pauses_sets_tau_exports_and_quits() {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: util-linux `script` is not installed");
        return;
    }
    let dir = temp_dir("pty");
    let inner = format!(
        "stty cols 100 rows 30 && exec {BIN} --tasks 2 --samples 40 --seed 3 --out-dir {}",
        dir.display()
    );
    let mut child = Command::new("script")
        .args(["-qfec", &inner, "/dev/null"])
        .env("TERM", "xterm-256color")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let output = Arc::new(Mutex::new(String::new()));
    let mut stdout = child.stdout.take().unwrap();
    let sink = Arc::clone(&output);
    let reader = std::thread::spawn(move || {
        let mut buffer = [0u8; 4096];
        while let Ok(n) = stdout.read(&mut buffer) {
            if n == 0 {
                break;
            }
            sink.lock()
                .unwrap()
                .push_str(&String::from_utf8_lossy(&buffer[..n]));
        }
    });
    let seen = |text: &str| output.lock().unwrap().contains(text);
    assert!(
        // ratatui moves the cursor over blank cells, so look for single words.
        wait_until(Duration::from_secs(30), || [
            "Cluster",
            "Gibbs",
            "Balanced",
            "improvement",
            "RUNNING"
        ]
        .iter()
        .all(|word| seen(word))),
        "panels not drawn: {}",
        output.lock().unwrap()
    );
    let mut stdin = child.stdin.take().unwrap();
    for key in [" ", "+"] {
        stdin.write_all(key.as_bytes()).unwrap();
        stdin.flush().unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    stdin.write_all(b"e").unwrap();
    stdin.flush().unwrap();
    let exported = || {
        std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|x| x == "json"))
    };
    assert!(
        wait_until(Duration::from_secs(20), || exported().is_some()),
        "no snapshot exported"
    );
    stdin.write_all(b"q").unwrap();
    stdin.flush().unwrap();
    let status = {
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                panic!("bmtl-tui did not quit on q");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    reader.join().unwrap();
    assert!(status.success(), "exit status {status:?}");
    let path = exported().unwrap();
    let name = path.file_name().unwrap().to_string_lossy().to_string();
    assert!(name.starts_with("bmtl-snapshot-3-"), "{name}");
    let snapshot = snapshot::load(&path).unwrap();
    assert_eq!(snapshot.seed, 3);
    assert_eq!(snapshot.state, RunState::Paused);
    assert_eq!(snapshot.config.tau, 3.0);
    let commands: Vec<_> = snapshot.events.iter().map(|e| e.command.clone()).collect();
    assert_eq!(commands, [WorkerCommand::Pause, WorkerCommand::SetTau(3.0)]);
    assert!(!name.starts_with('.'), "no temporary file left: {name}");
    let left = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(left, 1, "only the snapshot in the output directory");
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
    let snapshot = snapshot::load(&dir.join("bmtl-snapshot-1-10.json")).unwrap();
    assert_eq!(snapshot.state, RunState::Done);
    assert_eq!(snapshot.balanced_steps.len(), 10);
    std::fs::remove_dir_all(&dir).unwrap();
}
