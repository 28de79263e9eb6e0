//! Helpers of the pseudo-terminal tests: a shell command run under util-linux `script`
//! (which gives it a pty) with its output collected by a reader thread, and polling.

use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Polls `done` every 20 ms until it holds or `timeout` passes.
pub fn wait_until(timeout: Duration, mut done: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        if done() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    done()
}

/// Whether util-linux `script` is installed (says so on stderr when it is not).
pub fn script_available() -> bool {
    let found = Command::new("script").arg("--version").output().is_ok();
    if !found {
        eprintln!("skipped: util-linux `script` is not installed");
    }
    found
}

/// A shell command under a pty: the `script` process (its stdin still piped) and
/// everything the pty showed so far.
pub struct Script {
    pub child: Child,
    pub output: Arc<Mutex<String>>,
    reader: Option<JoinHandle<()>>,
}

impl Script {
    /// Runs `inner` with `sh` under `script` (TERM xterm-256color).
    pub fn spawn(inner: &str) -> Script {
        let mut child = Command::new("script")
            .args(["-qfec", inner, "/dev/null"])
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
        Script {
            child,
            output,
            reader: Some(reader),
        }
    }

    /// Waits for the reader to see the end of the output (call once the process ended).
    pub fn join_reader(&mut self) {
        if let Some(reader) = self.reader.take() {
            reader.join().unwrap();
        }
    }
}
