//! The real dashboard under a pseudo-terminal (util-linux `script`) and signals: every
//! terminating signal it can catch must leave the alternate screen and give the terminal
//! back in canonical mode with echo (which `stty -a`, run by the same shell afterwards,
//! shows); Ctrl-Z and SIGTSTP must suspend it like any full-screen tool and SIGCONT bring it
//! back redrawn; and a soak of random key bursts (fixed seed) with `q` mid-burst, resizes
//! and signals must end cleanly. The conditions waited for are states (a process stopped,
//! a word drawn, an exit status), never durations; the timeouts only stop a hung test.

use std::io::Write;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::{Script, script_available, wait_until};

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

/// How long a test waits for a state before it calls the dashboard hung.
const PATIENCE: Duration = Duration::from_secs(30);

/// The dashboard under a pty started by `script`, with what its shell printed about it.
struct Dashboard {
    script: Script,
    stdin: std::process::ChildStdin,
    /// The dashboard's process id.
    pid: String,
    /// The pty's device, e.g. `/dev/pts/3`.
    tty: String,
    _out_dir: tempfile::TempDir,
}

impl Dashboard {
    /// Starts `bmtl-tui ARGS --out-dir <temp>` at 100×30 and waits for its panels; `None`
    /// without `script`. After it exits, the shell prints `STATUS=<code>=` and `stty -a`.
    fn start(args: &str) -> Option<Dashboard> {
        if !script_available() {
            return None;
        }
        let out_dir = tempfile::tempdir().unwrap();
        // `sh -c 'echo …$$; exec …'`: the dashboard keeps the pid the inner shell prints.
        let inner = format!(
            "stty cols 100 rows 30 sane; sh -c 'echo PID=$$=; echo TTY=$(tty)=; \
             exec {BIN} {args} --out-dir {}'; echo STATUS=$?=; stty -a",
            out_dir.path().display()
        );
        let mut script = Script::spawn(&inner);
        let stdin = script.child.stdin.take().unwrap();
        let output = Arc::clone(&script.output);
        let seen = |text: &str| output.lock().unwrap().contains(text);
        assert!(
            wait_until(PATIENCE, || seen("Gibbs") && seen("RUNNING")),
            "panels not drawn: {}",
            output.lock().unwrap()
        );
        let (pid, tty) = {
            let text = output.lock().unwrap();
            (between(&text, "PID=", "="), between(&text, "TTY=", "="))
        };
        Some(Dashboard {
            script,
            stdin,
            pid,
            tty,
            _out_dir: out_dir,
        })
    }

    fn output(&self) -> String {
        self.script.output.lock().unwrap().clone()
    }

    fn forget_output(&self) {
        self.script.output.lock().unwrap().clear();
    }

    fn keys(&mut self, keys: &[u8]) {
        self.stdin.write_all(keys).unwrap();
        self.stdin.flush().unwrap();
    }

    fn signal(&self, pid: &str, signal: &str) {
        let sent = Command::new("kill")
            .args([&format!("-{signal}"), pid])
            .status()
            .unwrap();
        assert!(sent.success(), "kill -{signal} {pid}");
    }

    /// The dashboard's scheduler state (`T` stopped, `S` sleeping, `R` running, …).
    fn state(&self) -> Option<char> {
        let stat = std::fs::read_to_string(format!("/proc/{}/stat", self.pid)).ok()?;
        // "pid (comm) S …": the state follows the command name's closing parenthesis.
        stat[stat.rfind(')')? + 1..].trim_start().chars().next()
    }

    /// The pty's settings as `stty -a` words (`icanon` or `-icanon`, …).
    fn tty_flags(&self) -> Vec<String> {
        let out = Command::new("stty")
            .args(["-a", "-F", &self.tty])
            .output()
            .unwrap();
        String::from_utf8_lossy(&out.stdout)
            .split_whitespace()
            .map(str::to_string)
            .collect()
    }

    /// Resizes the pty; the kernel sends the dashboard SIGWINCH.
    fn resize(&self, cols: u16, rows: u16) {
        let done = Command::new("stty")
            .args([
                "-F",
                &self.tty,
                "cols",
                &cols.to_string(),
                "rows",
                &rows.to_string(),
            ])
            .status()
            .unwrap();
        assert!(done.success());
    }

    /// Suspends with `how` (a Ctrl-Z key or `kill -TSTP`), checks the terminal is the
    /// shell's, continues and checks the dashboard is back in raw mode and redrawn.
    fn suspend_and_continue(&mut self, by_key: bool) {
        self.forget_output();
        if by_key {
            self.keys(b"\x1a");
        } else {
            self.signal(&self.pid, "TSTP");
        }
        assert!(
            wait_until(PATIENCE, || self.state() == Some('T')),
            "not stopped: {:?}",
            self.state()
        );
        let flags = self.tty_flags();
        for flag in ["icanon", "echo"] {
            assert!(
                flags.iter().any(|f| f == flag),
                "stopped with -{flag}: {flags:?}"
            );
        }
        assert!(
            wait_until(PATIENCE, || self.output().contains("\x1b[?1049l")),
            "the alternate screen was not left on suspension"
        );
        self.forget_output();
        // `script` stops itself when its child stops: continue both.
        self.signal(&self.pid, "CONT");
        self.signal(&self.script.child.id().to_string(), "CONT");
        assert!(
            wait_until(PATIENCE, || {
                let text = self.output();
                text.contains("\x1b[?1049h") && text.contains("Gibbs")
            }),
            "not redrawn after SIGCONT: {:?}",
            self.output()
        );
        assert!(wait_until(PATIENCE, || self.state() != Some('T')));
        let flags = self.tty_flags();
        assert!(
            flags.iter().any(|f| f == "-icanon"),
            "raw mode not re-entered: {flags:?}"
        );
    }

    /// Waits for the shell to finish and returns the output since it was last forgotten:
    /// its end is `STATUS=<code>=` and `stty -a` after the dashboard ended.
    fn finish(mut self) -> String {
        let script = &mut self.script;
        assert!(
            wait_until(PATIENCE, || script.child.try_wait().unwrap().is_some()),
            "the shell did not finish: {}",
            script.output.lock().unwrap()
        );
        script.join_reader();
        self.output()
    }
}

/// The text between `start` and the next `end` after it.
fn between(text: &str, start: &str, end: &str) -> String {
    let from = text.find(start).unwrap() + start.len();
    let to = from + text[from..].find(end).unwrap();
    text[from..to].to_string()
}

/// Checks the end of a dashboard's output (see [`Dashboard::finish`]): `STATUS=<status>=`,
/// then a terminal in canonical mode with echo, and the alternate screen left after it was
/// last entered.
fn assert_restored(text: &str, status: i32, what: &str) {
    let at = text
        .find("STATUS=")
        .unwrap_or_else(|| panic!("{what}: no exit status"));
    let (screen, after) = text.split_at(at);
    assert!(
        after.starts_with(&format!("STATUS={status}=")),
        "{what}: {after}"
    );
    let stty: Vec<&str> = after.split_whitespace().collect();
    for flag in ["icanon", "echo", "icrnl", "opost"] {
        assert!(stty.contains(&flag), "{what} left -{flag}: {after}");
    }
    let left = screen.rfind("\x1b[?1049l");
    assert!(
        left.is_some(),
        "{what}: the alternate screen was never left"
    );
    assert!(
        left > screen.rfind("\x1b[?1049h"),
        "{what}: still on the alternate screen"
    );
}

#[test]
fn every_terminating_signal_restores_the_terminal() {
    for (signal, number) in [
        ("TERM", 15),
        ("INT", 2),
        ("HUP", 1),
        ("QUIT", 3),
        ("USR1", 10),
        ("USR2", 12),
        ("ALRM", 14),
    ] {
        let Some(dashboard) = Dashboard::start("--tasks 2 --samples 40") else {
            return;
        };
        dashboard.signal(&dashboard.pid, signal);
        let text = dashboard.finish();
        assert_restored(&text, 128 + number, &format!("SIG{signal}"));
    }
}

#[test]
fn ctrl_z_and_sigtstp_suspend_and_sigcont_resumes() {
    let Some(mut dashboard) = Dashboard::start("--tasks 2 --samples 40 --pace 20") else {
        return;
    };
    dashboard.suspend_and_continue(true);
    dashboard.suspend_and_continue(false);
    dashboard.keys(b"q");
    let text = dashboard.finish();
    assert_restored(&text, 0, "q after two suspensions");
}

/// The keys of the soak: every command, focus and help, an unbound key; not `q`, which the
/// soak places itself, nor escape sequences, whose lone ESC (quit) a split read could show.
const SOAK_KEYS: &[u8] = b" +-=][<>.ermt?\tx";

/// Bursts of random keys (seed `seed`) with resizes and suspensions between them; the last
/// burst has `q` in its middle. Returns what the shell printed after the dashboard ended.
fn soak(seed: u64, args: &str) -> Option<String> {
    let mut dashboard = Dashboard::start(args)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for burst in 0..6 {
        let keys: Vec<u8> = (0..rng.random_range(5..40))
            .map(|_| SOAK_KEYS[rng.random_range(0..SOAK_KEYS.len())])
            .collect();
        dashboard.keys(&keys);
        match burst % 3 {
            0 => dashboard.resize(rng.random_range(60..160), rng.random_range(15..50)),
            1 => dashboard.suspend_and_continue(rng.random_bool(0.5)),
            _ => dashboard.signal(&dashboard.pid, "WINCH"),
        }
        // A size no random resize gives (so the kernel signals a change), and a state the
        // dashboard must reach: drawn again.
        dashboard.forget_output();
        dashboard.resize(100, 51 + burst % 2);
        assert!(
            wait_until(PATIENCE, || dashboard.output().contains("Gibbs")),
            "burst {burst}: not drawn after the resize"
        );
    }
    let mut last: Vec<u8> = (0..20)
        .map(|_| SOAK_KEYS[rng.random_range(0..SOAK_KEYS.len())])
        .collect();
    let middle = last.len() / 2;
    last.insert(middle, b'q');
    dashboard.keys(&last);
    Some(dashboard.finish())
}

#[test]
fn random_key_bursts_with_q_mid_burst_resizes_and_signals_end_cleanly() {
    for seed in [1, 2] {
        let Some(text) = soak(seed, "--tasks 3 --samples 40 --pace 2000") else {
            return;
        };
        assert_restored(&text, 0, &format!("soak seed {seed}"));
    }
}

#[test]
fn forty_restarts_then_q_exits_without_running_them() {
    // The worker spends seconds on each restart's setup at this size; quitting must not
    // wait for the queue (nor for the step in progress).
    let Some(mut dashboard) = Dashboard::start("--tasks 100 --samples 20000") else {
        return;
    };
    dashboard.keys(&[b']'; 40]);
    dashboard.keys(b"q");
    let text = dashboard.finish();
    assert_restored(&text, 0, "40 × ] then q");
}
