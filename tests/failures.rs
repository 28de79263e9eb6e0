//! End-to-end tests of how the real `bmtl-tui` fails: closed or full output streams (`fit`
//! and `reproduce`), endless or binary input, flag errors, an unwritable `--out-dir`, targets
//! too large for the factorisations. Each case ends at once with its
//! documented exit code and, where stderr works, a one-line `error: <field>: <problem>`.

use std::fs::File;
use std::io::Write;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

const TASKS: &str = r#"{"noise": "white", "tasks": [
  {"features": [[1, 0], [1, 1], [1, 2]], "targets": [0.1, 1.0, 2.1]},
  {"features": [[1, 0.5], [1, 1.5]], "targets": [0.4, 1.6]}]}"#;

/// Waits for `child` at most `timeout`; kills it (by its own handle) and fails if it runs on.
fn finish(mut child: Child, timeout: Duration) -> Output {
    let deadline = Instant::now() + timeout;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("bmtl-tui still running after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// Runs `command` with `stdout` and stderr piped, to its end (at most 20 s).
fn run_to_end(command: &mut Command, stdout: impl Into<Stdio>) -> Output {
    let child = command
        .stdout(stdout)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    finish(child, Duration::from_secs(20))
}

fn fit_command(extra: &[&str]) -> Command {
    let mut command = Command::new(BIN);
    command
        .args(["fit", "--gibbs-per-task", "2", "--outer", "2"])
        .args(extra);
    command
}

fn data_file(name: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, TASKS).unwrap();
    let path = path.to_string_lossy().into_owned();
    (dir, path)
}

/// The smallest headless run: three regression tasks of ten samples, one policy iteration;
/// its final snapshot is `bmtl-snapshot-run1-seed0-N10-paper-k1.json`.
fn headless_command(out_dir: &std::path::Path) -> Command {
    let mut command = Command::new(BIN);
    command
        .args([
            "--headless",
            "--scenario",
            "regression",
            "--tasks",
            "3",
            "--samples",
            "10",
        ])
        .arg("--out-dir")
        .arg(out_dir)
        .stdin(Stdio::null());
    command
}

/// The commands whose stdout the tests close or fill: a `fit`, a headless run and the
/// smallest `reproduce` run (E1 at one grid point, one run).
fn printing_commands(data: &str, out_dir: &std::path::Path) -> [Command; 3] {
    let mut reproduce = Command::new(BIN);
    reproduce.args([
        "reproduce",
        "regression",
        "--experiment",
        "e1",
        "--runs",
        "1",
        "--grid-n",
        "20",
        "--grid-m",
        "20",
    ]);
    [
        fit_command(&["--data", data]),
        headless_command(out_dir),
        reproduce,
    ]
}

#[test]
fn a_closed_stdout_ends_quietly() {
    let (dir, data) = data_file("t.json");
    for mut command in printing_commands(&data, dir.path()) {
        let mut child = command
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let out = finish(child, Duration::from_secs(20));
        assert_eq!(out.status.code(), Some(0), "{command:?}");
        // Headless progress goes to stderr; no error does.
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !stderr.contains("error") && !stderr.contains("panicked"),
            "{command:?}: {stderr}"
        );
    }
}

#[test]
fn a_full_stdout_is_a_runtime_failure() {
    let (dir, data) = data_file("t.json");
    for mut command in printing_commands(&data, dir.path()) {
        let out = run_to_end(&mut command, File::create("/dev/full").unwrap());
        assert_eq!(out.status.code(), Some(1), "{command:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
        assert_eq!(errors.len(), 1, "{stderr}");
        assert!(errors[0].starts_with("error: stdout: "), "{stderr}");
    }
}

#[test]
fn a_failed_final_export_still_prints_the_summary() {
    // --out-dir takes new files, but a directory holds the final snapshot's name.
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir
        .path()
        .join("bmtl-snapshot-run1-seed0-N10-paper-k1.json");
    std::fs::create_dir(&blocker).unwrap();
    std::fs::write(blocker.join("x"), b"x").unwrap();
    let out = run_to_end(&mut headless_command(dir.path()), Stdio::piped());
    assert_eq!(out.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.starts_with("regression · seed 0 · M 3 · N 10") && stdout.contains("DONE"),
        "{stdout}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("error: exporting the final snapshot: "),
        "{stderr}"
    );
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "no temporary file is left: {left:?}");
}

#[test]
fn huge_targets_fail_with_a_rescaling_hint() {
    // Four tasks with weights near (1e9, 5e8): the class covariance loses positive
    // definiteness to round-off under STL and MCMTL.
    let tasks: Vec<String> = (0..4)
        .map(|m| {
            let xs: Vec<f64> = (0..9).map(|j| -1.0 + 0.25 * f64::from(j)).collect();
            let targets: Vec<String> = xs
                .iter()
                .zip(0..)
                .map(|(x, j)| {
                    let wobble = 1e6 * f64::from(3 * j + m).sin();
                    format!("{}", 1e9 * (1.0 + 0.1 * f64::from(m)) + 5e8 * x + wobble)
                })
                .collect();
            let features: Vec<String> = xs.iter().map(|x| format!("[1, {x}]")).collect();
            format!(
                r#"{{"features": [{}], "targets": [{}]}}"#,
                features.join(", "),
                targets.join(", ")
            )
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.json");
    let text = format!(r#"{{"noise": "white", "tasks": [{}]}}"#, tasks.join(", "));
    std::fs::write(&path, text).unwrap();
    let data = path.to_string_lossy().into_owned();
    for method in ["stl", "mcmtl"] {
        let out = run_to_end(
            &mut fit_command(&["--data", &data, "--method", method]),
            Stdio::piped(),
        );
        assert_eq!(out.status.code(), Some(1), "{method}");
        assert!(out.stdout.is_empty(), "{method}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains("not symmetric positive definite")
                && stderr.contains("rescaling the targets"),
            "{method}: {stderr}"
        );
    }
}

#[test]
fn an_input_error_keeps_exit_2_when_stderr_is_full() {
    let child = fit_command(&["--data", "/nonexistent/tasks.json"])
        .stdout(Stdio::piped())
        .stderr(File::create("/dev/full").unwrap())
        .spawn()
        .unwrap();
    let out = finish(child, Duration::from_secs(20));
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let child = Command::new(BIN)
        .args(["--tasks", "x"])
        .stderr(File::create("/dev/full").unwrap())
        .spawn()
        .unwrap();
    assert_eq!(
        finish(child, Duration::from_secs(20)).status.code(),
        Some(2)
    );
}

#[test]
fn endless_or_binary_input_is_refused_at_its_first_bytes() {
    for (source, why) in [
        ("/dev/zero", "byte 0 (0x00) is a control byte"),
        // Its first bytes may be white space or `{` (about 2 % of runs), so the offset varies.
        ("/dev/urandom", "byte "),
    ] {
        let out = run_to_end(&mut fit_command(&["--data", source]), Stdio::piped());
        assert_eq!(out.status.code(), Some(2), "{source}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.starts_with(&format!("error: --data {source}: ")) && stderr.contains(why),
            "{stderr}"
        );
    }
    // `yes | bmtl-tui fit --data -`: an endless stream of valid bytes.
    let mut child = fit_command(&["--data", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || while stdin.write_all(b"y\n").is_ok() {});
    let out = finish(child, Duration::from_secs(10));
    feeder.join().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("byte 0 (0x79)"), "{stderr}");
    let child = Command::new(BIN)
        .args(["replay", "/dev/zero"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = finish(child, Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(2));
}

/// `fit --data DATA` with `BMTL_MAX_INPUT_BYTES=limit`, to its end.
fn fit_with_input_limit(data: &str, limit: &str) -> std::process::Output {
    run_to_end(
        fit_command(&["--data", data]).env("BMTL_MAX_INPUT_BYTES", limit),
        Stdio::piped(),
    )
}

#[test]
fn the_input_limit_is_documented_and_overridable() {
    let (_dir, data) = data_file("t.json");
    let out = fit_with_input_limit(&data, "100");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("input limit of 100 bytes") && stderr.contains("BMTL_MAX_INPUT_BYTES"),
        "{stderr}"
    );
    let out = fit_with_input_limit(&data, "lots");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with("error: BMTL_MAX_INPUT_BYTES: "),
        "{stderr}"
    );
}

#[test]
fn flag_errors_are_one_line_naming_the_flag() {
    for (args, flag) in [
        (&["--tasks", "x"][..], "--tasks: "),
        (&["fit", "--data", "-", "--tau", "-1"][..], "--tau: "),
        (
            &["fit", "--data", "-", "--method", "bogus"][..],
            "--method: ",
        ),
        (&["--no-such-flag"][..], "--no-such-flag: "),
        (&["fit"][..], "--data: is required"),
        (
            &["fit", "--data", "-", "--init", "x"][..],
            "(allowed: singletons, one, sequential)",
        ),
        (
            &["--new-samples", "5"][..],
            "--new-samples: invalid value '5': 5 is outside the allowed range 10..=100000",
        ),
        (
            &["--transfer-from", "lspi"][..],
            "(allowed: stl, scmtl, mcmtl)",
        ),
    ] {
        let out = Command::new(BIN)
            .args(args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(flag),
            "{args:?}: {stderr}"
        );
    }
    let help = Command::new(BIN).arg("--help").output().unwrap();
    assert_eq!(help.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&help.stdout).contains("--tasks"));
}

#[test]
fn an_unwritable_out_dir_is_refused_before_the_run() {
    // /proc takes no new files, even for root.
    let out = Command::new(BIN)
        .args([
            "--headless",
            "--tasks",
            "2",
            "--samples",
            "10",
            "--out-dir",
            "/proc",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with("error: --out-dir /proc: not writable"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());
}

#[test]
fn replay_without_a_terminal_does_not_suggest_headless() {
    let dir = tempfile::tempdir().unwrap();
    let out = headless_command(dir.path()).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let snapshot = dir
        .path()
        .join("bmtl-snapshot-run1-seed0-N10-paper-k1.json");
    let out = Command::new(BIN)
        .arg("replay")
        .arg(&snapshot)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("needs a terminal"), "{stderr}");
    assert!(!stderr.contains("--headless"), "{stderr}");
}
