//! Render tests of the transitions scenario: the header names the file, the task table its
//! tasks, the policy change replaces the balanced steps, the MSE panel says why it has
//! none; without a `class` column no ARI and the found classes only.
use super::*;
use crate::dashboard::config::{FileTask, TransitionsSource};
use crate::dashboard::snapshot::PolicyChange;

/// Makes [`busy_snapshot`]'s run a transitions file's: tasks named `task-m` with 50 + m
/// transitions, labels `left` / `right`, two steps of policy change.
pub(super) fn as_file_run(snapshot: &mut Snapshot) {
    snapshot.balanced_steps.clear();
    snapshot.mse_improvement.clear();
    snapshot.config.samples_per_task = 55;
    snapshot.config.source = Some(Box::new(TransitionsSource {
        file: "/tmp/t.csv".into(),
        features: "rbf grid 3".into(),
        actions: 3,
        state_dim: 2,
        dim: 30,
        gamma: 0.9,
        class_labels: Some(vec!["left".into(), "right".into()]),
        tasks: (0..snapshot.tasks.len())
            .map(|m| FileTask {
                name: format!("task-{m}"),
                transitions: 50 + m,
            })
            .collect(),
    }));
    for k in 2..=3 {
        snapshot.policy_change.push(PolicyChange {
            iteration: k,
            stl: 0.5 / k as f64,
            scmtl: 0.4 / k as f64,
            mcmtl: 0.3 / k as f64,
        });
    }
}

#[test]
fn a_transitions_run_shows_its_file_tasks_and_policy_change() {
    for (width, height) in [(80, 24), (120, 36)] {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(width, height));
        app.update(Message::Snapshot(Box::new(busy_snapshot(
            Scenario::Transitions,
            12,
        ))));
        if width < 110 {
            app.update(key('c'));
        }
        let lines = text(&render(&app, width, height));
        let screen = lines.join("\n");
        for expected in ["transitions ", "t.csv", "task-3", "c2 (right)", "ARI 1.00"] {
            assert!(
                screen.contains(expected),
                "{width}×{height}: {expected:?} in\n{screen}"
            );
        }
        // N 55 caps task 11's 61 transitions; task 2 has 52.
        let used = |name: &str| {
            let row = lines.iter().find(|l| l.contains(name)).unwrap();
            // The task table's cells: the first panel of the line.
            let table = row.split('│').nth(1).unwrap();
            table.split_whitespace().last().unwrap().to_string()
        };
        assert_eq!(used("task-11 "), "55", "{screen}");
        assert_eq!(used("task-2 "), "52", "{screen}");
        assert!(!screen.contains("pole"), "no pendulum parameters: {screen}");
    }
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(120, 36));
    app.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Transitions,
        4,
    ))));
    let screen = text(&render(&app, 120, 36)).join("\n");
    for expected in [" changed (%) ", "no MSE on file tasks", "MCMTL"] {
        assert!(screen.contains(expected), "{expected:?} in\n{screen}");
    }
    assert!(!screen.contains("Balanced steps"), "{screen}");
}

#[test]
fn without_a_class_column_only_the_found_classes_are_shown() {
    let mut s = busy_snapshot(Scenario::Transitions, 6);
    if let Some(source) = s.config.source.as_mut() {
        source.class_labels = None;
    }
    for t in &mut s.tasks {
        t.true_class = 0;
    }
    // Re-assign under the run's settings: no true classes, no ARI.
    snapshot::tests::assign(&mut s, &[0, 0, 1, 1, 1, 2]);
    assert_eq!(s.ari, None);
    for (width, height) in [(80, 24), (120, 36)] {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(width, height));
        app.update(Message::Snapshot(Box::new(s.clone())));
        if width < 110 {
            app.update(key('c'));
        }
        let lines = text(&render(&app, width, height));
        let screen = lines.join("\n");
        assert!(screen.contains("no class column"), "{screen}");
        assert!(!screen.contains("ARI 1.00"), "{screen}");
        let counts = lines
            .iter()
            .find(|l| l.contains("tasks "))
            .unwrap_or_else(|| panic!("no found-class row in\n{screen}"));
        assert!(counts.contains("2   3   1"), "{counts}");
    }
}
