//! The terminal guard: raw mode + alternate screen while the dashboard runs, restored on
//! drop, through a panic hook when the UI thread panics, and on SIGTERM, SIGINT, SIGHUP and
//! SIGQUIT (signal-hook), after which the process exits with 128 + the signal's number.

use std::io::{self, Stdout};
use std::sync::{Once, OnceLock};

use crossterm::cursor::{Hide, Show};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};
use signal_hook::iterator::Signals;

/// Owns the terminal while the dashboard is up; dropping it restores the terminal.
pub struct TerminalGuard {
    terminal: Terminal<CrosstermBackend<Stdout>>,
}

impl TerminalGuard {
    /// Enters raw mode and the alternate screen, and installs the restoring panic hook.
    pub fn enter() -> io::Result<Self> {
        install_panic_hook();
        install_signal_handler()?;
        enable_raw_mode()?;
        let guard_result = execute!(io::stdout(), EnterAlternateScreen, Hide)
            .and_then(|()| Terminal::new(CrosstermBackend::new(io::stdout())));
        match guard_result {
            Ok(terminal) => Ok(TerminalGuard { terminal }),
            Err(e) => {
                restore();
                Err(e)
            }
        }
    }

    /// The ratatui terminal.
    pub fn terminal(&mut self) -> &mut Terminal<CrosstermBackend<Stdout>> {
        &mut self.terminal
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        restore();
    }
}

/// Leaves the alternate screen and raw mode; harmless when not in them.
fn restore() {
    // Best effort: on the way out there is nobody left to report a failure to.
    let _ = disable_raw_mode();
    let _ = execute!(io::stdout(), LeaveAlternateScreen, Show);
}

/// Restores the terminal before the default hook prints a panic of the thread that
/// installed it (the UI thread). Other threads' panics are not printed over the screen:
/// the worker reports its own as an ERROR snapshot.
fn install_panic_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let ui_thread = std::thread::current().id();
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if std::thread::current().id() == ui_thread {
                restore();
                previous(info);
            }
        }));
    });
}

/// The signals that end the process and would leave the terminal raw: each restores it, then
/// exits as a shell reports a death by that signal (128 + its number).
const RESTORING_SIGNALS: [i32; 4] = [SIGTERM, SIGINT, SIGHUP, SIGQUIT];

/// Starts (once) a thread that waits for [`RESTORING_SIGNALS`].
fn install_signal_handler() -> io::Result<()> {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    if INSTALLED.get().is_some() {
        return Ok(());
    }
    let mut signals = Signals::new(RESTORING_SIGNALS)?;
    std::thread::Builder::new()
        .name("bmtl-signals".into())
        .spawn(move || {
            if let Some(signal) = signals.forever().next() {
                restore();
                std::process::exit(128 + signal);
            }
        })?;
    let _ = INSTALLED.set(());
    Ok(())
}
