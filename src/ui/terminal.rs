//! The terminal guard: raw mode + alternate screen while the dashboard runs, restored on
//! drop, through a panic hook when the UI thread panics, and on every terminating signal
//! that can be caught ([`RESTORING_SIGNALS`], through signal-hook), after which the process
//! exits with 128 + the signal's number. SIGTSTP (Ctrl-Z, `kill -TSTP`) suspends like any
//! full-screen tool: the terminal is restored, the process stops, and on SIGCONT it enters
//! raw mode and the alternate screen again and the event loop redraws the whole screen.

use std::io::{self, Stdout};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard, Once, OnceLock};

use crossbeam_channel::{Receiver, Sender};
use crossterm::cursor::{Hide, Show};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use signal_hook::consts::signal::{
    SIGALRM, SIGCONT, SIGHUP, SIGINT, SIGIO, SIGPROF, SIGQUIT, SIGTERM, SIGTSTP, SIGUSR1, SIGUSR2,
    SIGVTALRM, SIGXCPU, SIGXFSZ,
};
use signal_hook::iterator::Signals;

/// Owns the terminal while the dashboard is up; dropping it restores the terminal.
pub struct TerminalGuard {
    terminal: Terminal<CrosstermBackend<Stdout>>,
    resumed: Receiver<()>,
}

impl TerminalGuard {
    /// Enters raw mode and the alternate screen, and installs the restoring panic hook and
    /// signal handler.
    pub fn enter() -> io::Result<Self> {
        install_panic_hook();
        let resumed = install_signal_handler()?;
        let entered =
            enter_screen().and_then(|()| Terminal::new(CrosstermBackend::new(io::stdout())));
        match entered {
            Ok(terminal) => {
                ACTIVE.store(true, Ordering::SeqCst);
                Ok(TerminalGuard { terminal, resumed })
            }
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

    /// A message after every return from a suspension: the screen must be drawn afresh.
    pub fn resumed(&self) -> &Receiver<()> {
        &self.resumed
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        let _lock = screen_lock();
        ACTIVE.store(false, Ordering::SeqCst);
        restore();
    }
}

/// Whether a [`TerminalGuard`] holds the terminal (a signal then restores it).
static ACTIVE: AtomicBool = AtomicBool::new(false);

/// Held while drawing and while the signal thread leaves or re-enters the screen, so that a
/// frame is never written over the shell's screen.
static SCREEN: Mutex<()> = Mutex::new(());

/// Locks [`SCREEN`]; a panic while it was held does not matter to a lock that guards no data.
pub fn screen_lock() -> MutexGuard<'static, ()> {
    SCREEN
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

fn enter_screen() -> io::Result<()> {
    enable_raw_mode()?;
    execute!(io::stdout(), EnterAlternateScreen, Hide)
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

/// The signals whose default action ends the process and that a handler can catch: each
/// restores the terminal, then exits as a shell reports a death by that signal (128 + its
/// number). Not here: SIGPIPE (ignored by Rust programs) and the faults (SIGSEGV, SIGBUS,
/// SIGILL, SIGFPE, SIGABRT, SIGSYS, SIGTRAP), which signal-hook refuses or which end the
/// process before another thread could run; SIGKILL cannot be caught.
pub const RESTORING_SIGNALS: [i32; 12] = [
    SIGTERM, SIGINT, SIGHUP, SIGQUIT, SIGUSR1, SIGUSR2, SIGALRM, SIGVTALRM, SIGPROF, SIGXCPU,
    SIGXFSZ, SIGIO,
];

/// Suspends the dashboard as Ctrl-Z does in a cooked terminal (raw mode reads Ctrl-Z as a
/// key): the signal thread restores the terminal and stops the process.
pub fn suspend() {
    // If raising fails the key does nothing; there is no one to tell but the screen.
    let _ = signal_hook::low_level::raise(SIGTSTP);
}

/// Starts (once) the thread that handles [`RESTORING_SIGNALS`], SIGTSTP and SIGCONT, and
/// returns the channel on which it reports a resumption.
fn install_signal_handler() -> io::Result<Receiver<()>> {
    static RESUMED: OnceLock<(Sender<()>, Receiver<()>)> = OnceLock::new();
    static INSTALLED: OnceLock<()> = OnceLock::new();
    let (tx, rx) = RESUMED.get_or_init(crossbeam_channel::unbounded);
    if INSTALLED.get().is_none() {
        let mut handled = RESTORING_SIGNALS.to_vec();
        handled.extend([SIGTSTP, SIGCONT]);
        let mut signals = Signals::new(handled)?;
        let tx = tx.clone();
        std::thread::Builder::new()
            .name("bmtl-signals".into())
            .spawn(move || {
                for signal in signals.forever() {
                    handle(signal, &tx);
                }
            })?;
        let _ = INSTALLED.set(());
    }
    Ok(rx.clone())
}

/// What the signal thread does with one signal.
fn handle(signal: i32, resumed: &Sender<()>) {
    let _lock = screen_lock();
    let active = ACTIVE.load(Ordering::SeqCst);
    match signal {
        SIGTSTP => {
            if active {
                restore();
            }
            // Stops the process here (SIGSTOP) until a SIGCONT.
            let _ = signal_hook::low_level::emulate_default_handler(SIGTSTP);
            resume(active, resumed);
        }
        // Also after a SIGSTOP, which cannot be caught: the shell may have reset the tty.
        SIGCONT => resume(active, resumed),
        _ => {
            restore();
            std::process::exit(128 + signal);
        }
    }
}

/// Enters the dashboard's screen again (when it is up) and asks for a full redraw.
fn resume(active: bool, resumed: &Sender<()>) {
    if active {
        // If this fails the next frame still draws; a resize or key recovers the rest.
        let _ = enter_screen();
        let _ = resumed.send(());
    }
}
