//! Render tests of the new-task panel at 80×24 and 120×36.

use super::*;
use crate::dashboard::snapshot::new_tasks::tests::with_new_tasks;
use crate::inference::Method;

/// A live pendulum app at `size` on [`busy_snapshot`] with `edit` applied.
fn app_with(size: (u16, u16), edit: impl FnOnce(&mut Snapshot)) -> App {
    let mut s = busy_snapshot(Scenario::Pendulum, 12);
    edit(&mut s);
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(size.0, size.1));
    app.update(Message::Snapshot(Box::new(s)));
    app
}

#[test]
fn the_new_tasks_take_the_mse_charts_place_at_both_sizes() {
    for (width, height) in [(80, 24), (120, 36)] {
        let app = app_with((width, height), with_new_tasks);
        let screen = text(&render(&app, width, height)).join("\n");
        for expected in [
            "New task 2 · class 1 · N_new 50",
            "P c1 0.92 · c2 0.05 · new 0.03",
            "steps STL … · MC-tr …",
            "MCMTL's classes of training step 3",
            "#1 c2: c2 0.93 · 812 / 2950 steps",
            "Balanced steps",
        ] {
            assert!(
                screen.contains(expected),
                "{width}×{height}: missing {expected:?} in\n{screen}"
            );
        }
        assert!(!screen.contains("MSE improvement"), "{screen}");
        let without = app_with((width, height), |_| {});
        let screen = text(&render(&without, width, height)).join("\n");
        assert!(
            screen.contains("MSE") && !screen.contains("New task"),
            "{screen}"
        );
    }
}

#[test]
fn a_new_task_without_a_transfer_says_why() {
    let waiting = |method: Method| {
        app_with((80, 24), |s| {
            with_new_tasks(s);
            let latest = s.new_tasks.last_mut().unwrap();
            latest.transfer = None;
            latest.method = method;
        })
    };
    let screen = text(&render(&waiting(Method::Stl), 80, 24)).join("\n");
    assert!(screen.contains("STL has nothing to transfer"), "{screen}");
    let screen = text(&render(&waiting(Method::Mcmtl), 80, 24)).join("\n");
    assert!(
        screen.contains("waiting for MCMTL's first classes"),
        "{screen}"
    );
}

#[test]
fn new_task_keys_send_the_request_with_n_new() {
    let mut app = app_with((80, 24), |_| {});
    app.new_samples = 70;
    let request = |class| {
        crate::dashboard::protocol::Command::NewTask(crate::dashboard::protocol::NewTaskRequest {
            class,
            samples: 70,
        })
    };
    assert_eq!(
        app.update(key('n')),
        crate::ui::app::Effect::Send(request(None))
    );
    assert_eq!(
        app.message,
        "drawing a new task of a random class, N_new = 70…"
    );
    assert_eq!(
        app.update(key('2')),
        crate::ui::app::Effect::Send(request(Some(1)))
    );
    assert!(app.works(crate::ui::keys::Action::NewTask(None)));
    let mut replay = App::new(Mode::Replay("x.json".into()));
    replay.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Pendulum,
        2,
    ))));
    assert_eq!(replay.update(key('n')), crate::ui::app::Effect::None);
    assert!(!replay.works(crate::ui::keys::Action::NewTask(None)));
}
