//! Tests of `app.rs`.

use super::*;
use crate::dashboard::snapshot::Update;
use crate::dashboard::snapshot::tests::sample;
use crossterm::event::{KeyCode, KeyModifiers};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// 500 `+-` pairs while paused, against a worker that lags behind the keys by a random
/// number of commands and whose snapshots reach the UI later still (fixed seed): every
/// request is one factor from the one before it, and the run ends at the start τ
/// exactly.
#[test]
fn fast_tau_keys_apply_to_the_current_value_exactly_once() {
    let mut worker = sample();
    worker.state = RunState::Paused;
    let start = worker.config.tau;
    let mut app = App::new(Mode::Live);
    app.update(Message::Snapshot(Box::new(worker.clone())));
    let mut queued: VecDeque<Command> = VecDeque::new();
    let mut published: VecDeque<Snapshot> = VecDeque::new();
    let mut requests = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let handle = |worker: &mut Snapshot, command: Command| {
        let Command::SetTau(tau) = command else {
            panic!("only τ was asked for: {command:?}");
        };
        worker.apply(Update::Received);
        worker.apply(Update::Tau(tau));
    };
    for _ in 0..500 {
        for c in ['+', '-'] {
            if let Effect::Send(command) = app.update(key(c)) {
                requests.push(command.clone());
                queued.push_back(command);
            }
            for _ in 0..rng.random_range(0..3) {
                if let Some(command) = queued.pop_front() {
                    handle(&mut worker, command);
                    published.push_back(worker.clone());
                }
            }
            for _ in 0..rng.random_range(0..3) {
                if let Some(s) = published.pop_front() {
                    app.update(Message::Snapshot(Box::new(s)));
                }
            }
        }
    }
    while let Some(command) = queued.pop_front() {
        handle(&mut worker, command);
    }
    app.update(Message::Snapshot(Box::new(worker.clone())));
    assert_eq!(requests.len(), 1000);
    let up = start * TAU_FACTOR;
    for (i, r) in requests.iter().enumerate() {
        let expected = if i % 2 == 0 { up } else { start };
        assert_eq!(r, &Command::SetTau(expected), "request {i}");
    }
    assert_eq!(worker.config.tau, start);
    assert_eq!(app.tau_requested, None, "caught up");
    assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(up)));
}

fn key(c: char) -> Message {
    Message::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE))
}

#[test]
fn a_second_equal_event_still_replaces_the_footer() {
    let mut app = live();
    let mut snapshot = sample();
    snapshot.state = RunState::Done;
    let export = || Update::Command {
        command: Command::Export,
        outcome: "exported to x.json".into(),
    };
    snapshot.apply(export());
    app.update(Message::Snapshot(Box::new(snapshot.clone())));
    assert_eq!(app.message, "exported to x.json");
    app.update(key('e'));
    assert!(app.message.starts_with("exporting"), "{}", app.message);
    snapshot.apply(export());
    app.update(Message::Snapshot(Box::new(snapshot)));
    assert_eq!(app.message, "exported to x.json");
}

#[test]
fn a_failed_run_in_replay_offers_no_restart() {
    let mut snapshot = sample();
    snapshot.state = RunState::Error;
    snapshot.error = Some("numerical error: x".into());
    let mut replay = App::new(Mode::Replay("f.json".into()));
    replay.update(Message::Snapshot(Box::new(snapshot.clone())));
    assert_eq!(replay.message, "error: numerical error: x (q quits)");
    let mut live = App::new(Mode::Live);
    live.update(Message::Snapshot(Box::new(snapshot)));
    assert!(live.message.contains("r restarts"), "{}", live.message);
}

fn live() -> App {
    let mut app = App::new(Mode::Live);
    app.update(Message::Snapshot(Box::new(sample())));
    app
}

#[test]
fn space_toggles_pause_and_resume() {
    let mut app = live();
    assert_eq!(app.update(key(' ')), Effect::Send(Command::Pause));
    assert!(app.pause_requested);
    assert_eq!(app.update(key(' ')), Effect::Send(Command::Resume));
    assert!(!app.pause_requested);
}

#[test]
fn tau_is_written_short_and_small_tau_stays_readable() {
    assert_eq!(tau_text(2.0), "2");
    assert_eq!(tau_text(4.5), "4.5");
    assert_eq!(tau_text(2.0 / 1.5), "1.333");
    assert_eq!(tau_text(100.0), "100");
    assert_eq!(tau_text(5e-4), "0.001");
    assert_eq!(tau_text(1e-3 / 3.0), "3.33e-4");
    assert_eq!(tau_text(1e-6), "1.00e-6");
    let mut app = live();
    let mut small = sample();
    small.config.tau = 1.2e-6;
    app.update(Message::Snapshot(Box::new(small)));
    assert_eq!(app.update(key('-')), Effect::None);
    assert_eq!(app.message, "τ must stay in 1e-6..=1e6 (now 1.20e-6)");
    assert_eq!(
        app.update(key('+')),
        Effect::Send(Command::SetTau(1.2e-6 * TAU_FACTOR))
    );
    assert_eq!(app.message, "τ → 1.80e-6 at the next sweep");
}

#[test]
fn tau_keys_compound_before_the_worker_confirms() {
    let mut app = live();
    assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(3.0)));
    assert_eq!(app.update(key('+')), Effect::Send(Command::SetTau(4.5)));
    assert_eq!(app.update(key('-')), Effect::Send(Command::SetTau(3.0)));
    assert!(app.message.contains("τ → 3 at"), "{}", app.message);
    let mut confirmed = sample();
    confirmed.config.tau = 3.0;
    // The worker has handled all three commands.
    confirmed.commands_received = 3;
    app.update(Message::Snapshot(Box::new(confirmed)));
    assert_eq!(app.tau_requested, None);
}

#[test]
fn samples_keys_step_by_50_with_a_minimum_of_10() {
    let mut app = live();
    assert_eq!(app.update(key(']')), Effect::Send(Command::SetSamples(350)));
    let mut small = sample();
    small.config.samples_per_task = 40;
    app.update(Message::Snapshot(Box::new(small)));
    app.samples_requested = None;
    assert_eq!(app.update(key('[')), Effect::Send(Command::SetSamples(10)));
    assert_eq!(app.update(key('[')), Effect::None);
    assert!(app.message.contains("now 10"));
}

#[test]
fn quit_export_restart_and_views() {
    let mut app = live();
    assert_eq!(app.update(key('e')), Effect::Send(Command::Export));
    assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
    app.update(key('t'));
    assert_eq!(app.trace_view, TraceView::Recent);
    assert_eq!(app.update(key('b')), Effect::None);
    assert_eq!(app.view.steps, crate::ui::view::StepsView::ByN);
    app.update(key('?'));
    assert!(app.show_help);
    assert_eq!(app.update(key('q')), Effect::Send(Command::Quit));
    assert!(app.quit);
}

#[test]
fn new_events_and_errors_reach_the_footer() {
    let mut app = App::new(Mode::Live);
    app.update(Message::Snapshot(Box::new(sample())));
    assert_eq!(app.message, "τ 2 → 3");
    let mut failed = sample();
    failed.state = RunState::Error;
    failed.error = Some("numerical error: Λ is not SPD".into());
    app.pause_requested = true;
    app.update(Message::Snapshot(Box::new(failed)));
    assert!(app.message.starts_with("error: numerical error"));
    assert!(!app.pause_requested);
    assert_eq!(app.update(key(' ')), Effect::None);
}

#[test]
fn pace_keys_walk_the_ladder_and_step_needs_a_pause() {
    let mut app = live();
    assert_eq!(
        app.update(key('<')),
        Effect::Send(Command::SetPace(Pace::PerSecond(100)))
    );
    assert_eq!(
        app.update(key('<')),
        Effect::Send(Command::SetPace(Pace::PerSecond(20)))
    );
    assert_eq!(app.update(key('<')), Effect::None);
    assert!(
        app.message.contains("stays at 20 sweeps/s"),
        "{}",
        app.message
    );
    app.pace = Pace::PerSecond(2000);
    assert_eq!(
        app.update(key('>')),
        Effect::Send(Command::SetPace(Pace::Full))
    );
    assert_eq!(app.update(key('.')), Effect::None, "not paused");
    let mut paused = sample();
    paused.state = RunState::Paused;
    app.update(Message::Snapshot(Box::new(paused)));
    assert_eq!(app.update(key('.')), Effect::Send(Command::Step));
}

#[test]
fn restarts_while_paused_say_that_the_pause_ends() {
    let mut app = live();
    assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
    assert_eq!(app.message, "restarting with the next seed…");
    let mut paused = sample();
    paused.state = RunState::Paused;
    app.update(Message::Snapshot(Box::new(paused)));
    assert_eq!(app.update(key('r')), Effect::Send(Command::Restart));
    assert_eq!(
        app.message,
        "restarting with the next seed, the pause ends…"
    );
    assert!(matches!(
        app.update(key(']')),
        Effect::Send(Command::SetSamples(_))
    ));
    assert!(
        app.message
            .ends_with("restarting policy iteration, the pause ends"),
        "{}",
        app.message
    );
    assert_eq!(app.update(key('m')), Effect::Send(Command::ToggleModel));
    assert_eq!(
        app.message,
        "restarting with the other model, the pause ends…"
    );
    let mut app = live();
    app.update(key(' '));
    assert!(app.pause_requested);
    app.update(key('r'));
    assert!(!app.pause_requested);
    assert_eq!(
        app.message,
        "restarting with the next seed, the pause ends…"
    );
}

fn press(code: KeyCode) -> Message {
    Message::Key(KeyEvent::new(code, KeyModifiers::NONE))
}

#[test]
fn scroll_keys_move_the_focused_panel_within_its_rows() {
    let mut snapshot = sample();
    let task = snapshot.tasks[0].clone();
    snapshot.tasks = vec![task; 100];
    let mut app = live();
    app.update(Message::Resize(80, 24));
    app.update(Message::Snapshot(Box::new(snapshot)));
    assert_eq!(app.viewport().task_rows, 0, "folded away at 80×24");
    app.update(key('c'));
    let page = app.viewport().task_rows;
    assert!(page >= 5, "{page}");
    app.update(press(KeyCode::Down));
    assert_eq!(app.task_scroll, 1);
    app.update(press(KeyCode::PageDown));
    assert_eq!(app.task_scroll, 1 + page);
    app.update(press(KeyCode::End));
    assert_eq!(
        app.task_scroll,
        100 - page,
        "the last page ends at the last task"
    );
    app.update(press(KeyCode::Down));
    assert_eq!(app.task_scroll, 100 - page);
    app.update(press(KeyCode::PageUp));
    assert_eq!(app.task_scroll, 100 - 2 * page);
    app.update(press(KeyCode::Home));
    assert_eq!(app.task_scroll, 0);
    app.update(press(KeyCode::Up));
    assert_eq!(app.task_scroll, 0);
    // A bigger terminal shows more rows: the offset shrinks to fit.
    app.task_scroll = 100 - page;
    app.update(Message::Resize(160, 48));
    let bigger = app.viewport().task_rows;
    assert!(bigger > page);
    assert_eq!(app.task_scroll, 100 - bigger);
    // With the log beside the tasks, Tab moves the scroll keys to it.
    app.update(key('l'));
    app.update(press(KeyCode::Tab));
    assert_eq!(app.focus, Focus::Log);
    app.update(press(KeyCode::Home));
    assert_eq!(app.task_scroll, 100 - bigger, "the log scrolls now");
}

#[test]
fn p_writes_pictures_once_there_is_a_snapshot() {
    let mut empty = App::new(Mode::Live);
    assert_eq!(empty.update(key('p')), Effect::None);
    assert_eq!(empty.message, "no charts yet");
    assert_eq!(live().update(key('p')), Effect::WriteFigures);
    let mut replay = App::new(Mode::Replay("x.json".into()));
    replay.update(Message::Snapshot(Box::new(sample())));
    assert_eq!(replay.update(key('p')), Effect::WriteFigures);
}

#[test]
fn replay_ignores_commands() {
    let mut app = App::new(Mode::Replay("x.json".into()));
    app.update(Message::Snapshot(Box::new(sample())));
    assert_eq!(app.update(key(' ')), Effect::None);
    assert!(app.message.contains("read-only"));
    assert_eq!(app.update(key('q')), Effect::None);
    assert!(app.quit);
}
