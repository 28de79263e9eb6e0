//! The real dashboard under a pseudo-terminal (util-linux `script`) killed by SIGTERM, SIGINT,
//! SIGHUP or SIGQUIT: it must leave the alternate screen and give the terminal back in
//! canonical mode with echo, which `stty -a`, run by the same shell afterwards, shows.

use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

mod common;

use common::{Script, script_available, wait_until};

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

/// Runs the dashboard in a pty, sends it `signal` once it has drawn, and returns what the
/// pty showed (the dashboard, its exit status line, then `stty -a`).
fn killed_by(signal: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    // `sh -c 'echo …$$; exec …'`: the dashboard keeps the pid the inner shell prints.
    let inner = format!(
        "stty cols 100 rows 30 sane; sh -c 'echo PID=$$=; exec {BIN} --tasks 2 --samples 40 --out-dir {}'; \
         echo STATUS=$?=; stty -a",
        dir.path().display()
    );
    let mut script = Script::spawn(&inner);
    let output = Arc::clone(&script.output);
    let seen = |text: &str| output.lock().unwrap().contains(text);
    assert!(
        wait_until(Duration::from_secs(30), || seen("Tasks") && seen("RUNNING")),
        "panels not drawn: {}",
        output.lock().unwrap()
    );
    let pid = {
        let text = output.lock().unwrap();
        let start = text.find("PID=").unwrap() + 4;
        let end = start + text[start..].find('=').unwrap();
        text[start..end].to_string()
    };
    let killed = Command::new("kill")
        .args([&format!("-{signal}"), &pid])
        .status()
        .unwrap();
    assert!(killed.success());
    assert!(
        wait_until(Duration::from_secs(20), || script
            .child
            .try_wait()
            .unwrap()
            .is_some()),
        "the shell did not finish after SIG{signal}"
    );
    script.join_reader();
    output.lock().unwrap().clone()
}

#[test]
fn every_terminating_signal_restores_the_terminal() {
    if !script_available() {
        return;
    }
    for (signal, number) in [("TERM", 15), ("INT", 2), ("HUP", 1), ("QUIT", 3)] {
        let text = killed_by(signal);
        let after = &text[text.find("STATUS=").expect("no exit status")..];
        assert!(
            after.starts_with(&format!("STATUS={}=", 128 + number)),
            "SIG{signal}: {after}"
        );
        let stty: Vec<&str> = after.split_whitespace().collect();
        for flag in ["icanon", "echo", "icrnl", "opost"] {
            assert!(stty.contains(&flag), "SIG{signal} left -{flag}: {after}");
        }
        let left = text
            .rfind("\x1b[?1049l")
            .expect("alternate screen never left");
        assert!(
            left > text.rfind("\x1b[?1049h").unwrap(),
            "SIG{signal}: still on the alternate screen"
        );
    }
}
