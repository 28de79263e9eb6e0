//! The UI thread's loop: blocks in one `select!` over input events, worker snapshots, the
//! terminal's return from a suspension, the next frame's timer while a redraw is pending and
//! a size check every 250 ms; redraws only on change, at most 20 fps, and the whole screen
//! after a resize.

use std::io;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, after, never, select, tick};
use crossterm::event::{Event, KeyEventKind};
use ratatui::Terminal;
use ratatui::backend::{Backend, ClearType};
use ratatui::layout::Rect;

use crate::dashboard::figures;
use crate::dashboard::snapshot::Snapshot;
use crate::dashboard::worker::WorkerHandle;
use crate::ui::app::{App, Effect, Message};
use crate::ui::panels;
use crate::ui::terminal::{screen_lock, suspend};

/// Shortest time between two frames (20 fps).
const FRAME: Duration = Duration::from_millis(50);

/// How often the loop compares the terminal's size with the last one it drew for. A resize
/// can arrive without its event: crossterm's reader returns the first event of a poll and
/// drops the others, so a SIGWINCH that comes with a key is lost, and the dashboard would
/// keep its old layout until the next key.
const SIZE_CHECK: Duration = Duration::from_millis(250);

/// Reads terminal events on a thread of its own into a channel (the thread ends with the
/// process or when the receiver is gone).
pub fn spawn_input_reader() -> io::Result<Receiver<Event>> {
    let (tx, rx) = crossbeam_channel::unbounded();
    std::thread::Builder::new()
        .name("bmtl-input".into())
        .spawn(move || {
            while let Ok(event) = crossterm::event::read() {
                if tx.send(event).is_err() {
                    break;
                }
            }
        })?;
    Ok(rx)
}

/// Runs the dashboard until the user quits or `input` closes. `worker` is `None` in replay;
/// each message on `resumed` (back from a suspension) redraws the whole screen.
pub fn run<B: Backend>(
    terminal: &mut Terminal<B>,
    app: &mut App,
    input: &Receiver<Event>,
    resumed: &Receiver<()>,
    worker: Option<&WorkerHandle>,
) -> io::Result<()> {
    let mut snapshots: Receiver<Box<Snapshot>> =
        worker.map_or_else(never, |w| w.snapshots().clone());
    let size = terminal
        .size()
        .map_err(|e| io::Error::other(e.to_string()))?;
    app.update(Message::Resize(size.width, size.height));
    let mut frames = Frames {
        dirty: true,
        last_frame: None,
    };
    // One ticker for the whole run: a timer made afresh each turn would never fire while
    // snapshots arrive faster than it.
    let size_check = tick(SIZE_CHECK);
    while !app.quit {
        let frame_timer = frames.draw_if_due(terminal, app)?.map_or_else(never, after);
        let message = select! {
            recv(input) -> event => match event {
                Ok(event) => input_message(event),
                Err(_) => break,
            },
            recv(snapshots) -> snapshot => match snapshot {
                Ok(snapshot) => Some(Message::Snapshot(snapshot)),
                Err(_) => {
                    snapshots = never();
                    Some(Message::WorkerStopped)
                }
            },
            recv(resumed) -> _ => {
                clear_screen(terminal)?;
                frames.last_frame = None;
                Some(Message::Redraw)
            },
            recv(frame_timer) -> _ => None,
            recv(size_check) -> _ => resized(terminal, app)?,
        };
        if let Some(message) = message {
            frames.dirty = true;
            handle(terminal, app, worker, message)?;
        }
    }
    Ok(())
}

/// Whether a redraw is pending, and when the last frame was drawn.
struct Frames {
    dirty: bool,
    last_frame: Option<Instant>,
}

impl Frames {
    /// Draws a pending frame if the last one is at least [`FRAME`] old; otherwise returns
    /// how long until it may be drawn (`None`: nothing to wait for).
    fn draw_if_due<B: Backend>(
        &mut self,
        terminal: &mut Terminal<B>,
        app: &App,
    ) -> io::Result<Option<Duration>> {
        if !self.dirty {
            return Ok(None);
        }
        let since = self.last_frame.map_or(FRAME, |t| t.elapsed());
        if since < FRAME {
            return Ok(Some(FRAME - since));
        }
        let _screen = screen_lock();
        terminal
            .draw(|frame| panels::draw(frame, app))
            .map_err(|e| io::Error::other(e.to_string()))?;
        self.last_frame = Some(Instant::now());
        self.dirty = false;
        Ok(None)
    }
}

/// The message of a terminal event: key presses and resizes; other events are none.
fn input_message(event: Event) -> Option<Message> {
    match event {
        Event::Key(key) if key.kind == KeyEventKind::Press => Some(Message::Key(key)),
        Event::Resize(width, height) => Some(Message::Resize(width, height)),
        _ => None,
    }
}

/// Clears the screen after a suspension and makes ratatui forget what it thinks is on it.
fn clear_screen<B: Backend>(terminal: &mut Terminal<B>) -> io::Result<()> {
    // The screen was the shell's meanwhile. Not `Terminal::clear`, which asks the terminal
    // for the cursor position: the input thread would take the answer and the query time out.
    let _screen = screen_lock();
    terminal
        .backend_mut()
        .clear_region(ClearType::All)
        .map_err(|e| io::Error::other(e.to_string()))?;
    terminal.swap_buffers();
    terminal.swap_buffers();
    Ok(())
}

/// Passes `message` to the app and carries out its effect; a resize first resizes the
/// terminal.
fn handle<B: Backend>(
    terminal: &mut Terminal<B>,
    app: &mut App,
    worker: Option<&WorkerHandle>,
    message: Message,
) -> io::Result<()> {
    if let Message::Resize(width, height) = message {
        // Whatever ratatui believes is on the screen, the next frame redraws all of it.
        let _screen = screen_lock();
        terminal
            .resize(Rect::new(0, 0, width, height))
            .map_err(|e| io::Error::other(e.to_string()))?;
    }
    match app.update(message) {
        Effect::Send(command) => {
            if let Some(worker) = worker
                && !worker.send(command)
            {
                app.message = "the worker has stopped".into();
            }
        }
        Effect::WriteFigures => write_figures(app),
        Effect::Suspend => suspend(),
        Effect::None => {}
    }
    Ok(())
}

/// A resize message when the terminal's size differs from the one the app last heard of.
fn resized<B: Backend>(terminal: &Terminal<B>, app: &App) -> io::Result<Option<Message>> {
    let size = terminal
        .size()
        .map_err(|e| io::Error::other(e.to_string()))?;
    Ok((app.size != (size.width, size.height)).then_some(Message::Resize(size.width, size.height)))
}

/// Writes the current snapshot's charts (`p`) and says so in the footer; a failure is only
/// reported, the run goes on.
fn write_figures(app: &mut App) {
    let Some(snapshot) = &app.snapshot else {
        return;
    };
    app.message = match figures::export_figures(snapshot, &app.figures_dir) {
        // The PNG is the SVG's name with another extension: named once, the message fits
        // the footer.
        Ok([svg, _]) => format!("pictures written: {} and .png", svg.display()),
        Err(e) => format!("pictures failed: {e}"),
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::snapshot::tests::sample;
    use crate::ui::app::Mode;
    use crate::ui::panels::tests::text;
    use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
    use ratatui::backend::TestBackend;

    #[test]
    fn scripted_keys_drive_a_replay_and_quit() {
        let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
        let mut app = App::new(Mode::Replay("x.json".into()));
        app.update(Message::Snapshot(Box::new(sample())));
        let (tx, rx) = crossbeam_channel::unbounded();
        let press = |c| Event::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE));
        for c in ['t', ' '] {
            tx.send(press(c)).unwrap();
        }
        let quitter = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            tx.send(press('q')).unwrap();
        });
        let started = Instant::now();
        run(&mut terminal, &mut app, &rx, &never(), None).unwrap();
        quitter.join().unwrap();
        assert!(app.quit);
        assert!(started.elapsed() < Duration::from_millis(500));
        let screen = text(terminal.backend().buffer()).join("\n");
        assert!(screen.contains("(recent, t switches)"), "{screen}");
        assert!(screen.contains("replay is read-only"), "{screen}");
    }

    #[test]
    fn the_pictures_message_names_the_files_once() {
        let temp = crate::testing::temp_dir();
        let mut app = App::new(Mode::Live);
        app.figures_dir = temp.path().to_path_buf();
        app.update(Message::Snapshot(Box::new(sample())));
        write_figures(&mut app);
        let svg = temp.path().join(format!(
            "{}.svg",
            figures::file_stem(app.snapshot.as_ref().unwrap())
        ));
        assert!(svg.exists() && svg.with_extension("png").exists());
        assert_eq!(
            app.message,
            format!("pictures written: {} and .png", svg.display())
        );
    }

    #[test]
    fn a_size_the_app_has_not_heard_of_is_a_resize() {
        // The size check catches a resize whose event was lost.
        let terminal = Terminal::new(TestBackend::new(120, 40)).unwrap();
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(100, 30));
        assert!(matches!(
            resized(&terminal, &app).unwrap(),
            Some(Message::Resize(120, 40))
        ));
        app.update(Message::Resize(120, 40));
        assert!(resized(&terminal, &app).unwrap().is_none());
    }

    #[test]
    fn closed_input_ends_the_loop() {
        let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
        let mut app = App::new(Mode::Live);
        let (tx, rx) = crossbeam_channel::unbounded::<Event>();
        drop(tx);
        run(&mut terminal, &mut app, &rx, &never(), None).unwrap();
        assert!(!app.quit);
    }
}
