//! Render tests of the whole screen at fixed sizes (ratatui's `TestBackend`), both
//! scenarios, before and after the keys that change what is shown.
use super::*;
use crate::dashboard::config::Scenario;
use crate::dashboard::snapshot::RunState;
use crate::dashboard::snapshot::tests::sample;
use crate::dashboard::snapshot::{
    self, ClassMse, HistoryEntry, Improvement, LogKind, MethodScores, Snapshot, TaskRecord,
    TraceEntry,
};
use crate::ui::app::{Message, Mode};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::buffer::Buffer;

mod new_tasks;
mod transitions;

fn render(app: &App, width: u16, height: u16) -> Buffer {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|frame| draw(frame, app)).unwrap();
    terminal.backend().buffer().clone()
}

/// The buffer as lines of text (trailing blanks trimmed).
pub(crate) fn text(buffer: &Buffer) -> Vec<String> {
    (0..buffer.area.height)
        .map(|y| {
            (0..buffer.area.width)
                .map(|x| buffer[(x, y)].symbol().to_string())
                .collect::<String>()
                .trim_end()
                .to_string()
        })
        .collect()
}

/// A snapshot of `tasks` tasks of `scenario` with three policy iterations of data; task
/// m is of true class m % 2 and found (raw) class 1 − m % 2, so the matching matters.
pub(crate) fn busy_snapshot(scenario: Scenario, tasks: usize) -> Snapshot {
    let mut snapshot = sample();
    snapshot.config.scenario = scenario;
    let template = snapshot.tasks[0].clone();
    snapshot.tasks = (0..tasks)
        .map(|m| TaskRecord {
            true_class: m % 2,
            params: template.params.filter(|_| scenario == Scenario::Pendulum),
            ..template.clone()
        })
        .collect();
    for k in 1..=3 {
        snapshot.balanced_steps.push(MethodScores {
            iteration: k,
            stl: 100.0 * k as f64,
            scmtl: 150.0 * k as f64,
            mcmtl: 200.0 * k as f64,
            lspi: Some(120.0 * k as f64),
        });
        snapshot.mse_improvement.push(Improvement {
            iteration: k,
            scmtl: 0.1 * k as f64,
            mcmtl: 0.2 * k as f64,
        });
    }
    for sweep in 2..=40 {
        snapshot.gibbs_trace.push(TraceEntry {
            sweep,
            policy_iteration: 1 + sweep / 20,
            outer: 1 + sweep / 10,
            classes: 1 + sweep % 2,
            log_joint: -100.0 + sweep as f64,
        });
    }
    if scenario == Scenario::Transitions {
        transitions::as_file_run(&mut snapshot);
    }
    if scenario == Scenario::Regression {
        snapshot.class_mse.push(ClassMse {
            class: 0,
            tasks: 2,
            stl: 0.5,
            scmtl: 0.25,
            mcmtl: 0.125,
        });
    }
    let assignment: Vec<usize> = (0..tasks).map(|m| 1 - m % 2).collect();
    snapshot::tests::assign(&mut snapshot, &assignment);
    snapshot.progress.gibbs_sweep = 40;
    snapshot.progress.mcmtl_iteration = 2;
    snapshot::tests::log(&mut snapshot, LogKind::ClassBorn { class: 0, size: 1 });
    snapshot::tests::log(
        &mut snapshot,
        LogKind::Command {
            command: Some(crate::dashboard::protocol::Command::SetTau(3.0)),
            outcome: "τ 2 → 3".into(),
        },
    );
    snapshot
}

#[test]
fn the_header_shows_m_before_the_tasks_are_drawn() {
    // A restart's first snapshot has no tasks yet; M is the run's setting.
    let mut app = App::new(Mode::Live);
    let mut s = sample();
    s.tasks.clear();
    s.config.tasks = 40;
    app.update(Message::Snapshot(Box::new(s)));
    let screen = text(&render(&app, 120, 36)).join("\n");
    assert!(screen.contains("· M 40"), "{screen}");
}

#[test]
fn the_header_shows_the_pooling_strength_by_its_name() {
    // γ under `scmtl`, κ under `pooled`; nothing without pooling.
    let screen = |class_means: crate::model::ClassMeans, strength: Option<f64>| {
        let mut app = App::new(Mode::Live);
        let mut s = sample();
        s.config.model.class_means = class_means;
        s.pooling_strength = strength;
        app.update(Message::Snapshot(Box::new(s)));
        text(&render(&app, 120, 36))[1].clone()
    };
    use crate::model::ClassMeans::{Independent, Pooled, Scmtl};
    assert!(screen(Scmtl, Some(2.5e5)).contains(" · γ 2.5e5"));
    assert!(screen(Pooled, Some(1.375)).contains(" · κ 1.375"));
    assert!(screen(Pooled, Some(0.0)).contains(" · κ 0"));
    let bare = screen(Independent, None);
    assert!(!bare.contains('κ') && !bare.contains('γ'), "{bare}");
}

/// A live app on [`busy_snapshot`] of two pendulum tasks, at 120×36 (wide: clusters and
/// log beside the charts).
pub(crate) fn busy_app() -> App {
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(120, 36));
    app.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Pendulum,
        2,
    ))));
    app
}

/// The cell column of the first `needle` in `line` (the buffer counts characters).
fn column(line: &str, needle: &str) -> u16 {
    line[..line.find(needle).unwrap()].chars().count() as u16
}

fn key(c: char) -> Message {
    Message::Key(crossterm::event::KeyEvent::new(
        crossterm::event::KeyCode::Char(c),
        crossterm::event::KeyModifiers::NONE,
    ))
}

/// The three sizes a user tries: 80×24, 120×36, 200×60.
const SIZES: [(u16, u16); 3] = [(80, 24), (120, 36), (200, 60)];

#[test]
fn every_panel_at_every_size_for_both_scenarios() {
    for scenario in [
        Scenario::Pendulum,
        Scenario::Regression,
        Scenario::Transitions,
    ] {
        for (width, height) in SIZES {
            let mut app = App::new(Mode::Live);
            app.update(Message::Resize(width, height));
            app.update(Message::Snapshot(Box::new(busy_snapshot(scenario, 12))));
            let screen = text(&render(&app, width, height)).join("\n");
            let scenario_words = match scenario {
                Scenario::Pendulum => ["pendulum", "policy it", "lspi"],
                Scenario::Regression => ["regression", "one fit", "MSE per true class"],
                Scenario::Transitions => ["transitions ", "policy it", "hange"],
            };
            for expected in scenario_words.into_iter().chain([
                "RUNNING",
                "outer 2/10",
                "sweep 40",
                "K 2",
                "ARI 1.00",
                "Gibbs trace",
                "MSE",
                "? help  q quit",
            ]) {
                assert!(
                    screen.contains(expected),
                    "{width}×{height}: missing {expected:?} in\n{screen}"
                );
            }
            if scenario == Scenario::Regression {
                assert!(!screen.contains("policy it"), "{screen}");
            }
            // The clusters and the log: beside the charts when wide, behind c and l else.
            let wide = width >= 110;
            assert_eq!(screen.contains(" Tasks "), wide, "{width}×{height}");
            assert_eq!(screen.contains("Events, newest first"), wide, "{screen}");
            app.update(key('c'));
            let screen = text(&render(&app, width, height)).join("\n");
            assert_eq!(screen.contains(" Tasks "), !wide, "{screen}");
            if !wide {
                app.update(key('l'));
            }
            let screen = text(&render(&app, width, height)).join("\n");
            assert!(screen.contains("c1 born (1 task)"), "{screen}");
            // The newest log line comes first.
            let newest = screen.find("τ 2 → 3").unwrap();
            assert!(newest < screen.find("c1 born").unwrap(), "{screen}");
        }
    }
}

/// The rows between the legend and the x labels of the chart whose title contains `title`.
fn plot_rows(lines: &[String], title: &str) -> usize {
    let top = lines
        .iter()
        .position(|l| l.contains(title))
        .unwrap_or_else(|| panic!("no {title:?} in\n{}", lines.join("\n")));
    let column = lines[top][..lines[top].find(title).unwrap()]
        .chars()
        .count();
    let bottom = (top + 1..lines.len())
        .find(|&y| lines[y].chars().nth(column.saturating_sub(2)) == Some('└'))
        .unwrap();
    // Borders aside: the legend row and the x-label row.
    bottom - top - 1 - 2
}

#[test]
fn at_80_by_24_every_chart_keeps_six_rows_of_plot() {
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(80, 24));
    app.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Pendulum,
        12,
    ))));
    let lines = text(&render(&app, 80, 24));
    for title in ["Gibbs trace", "MSE", "Balanced steps"] {
        assert!(
            plot_rows(&lines, title) >= 6,
            "{title}:\n{}",
            lines.join("\n")
        );
    }
    // The footer's keys start with help and quit and fit the width.
    let keys = &lines[22];
    assert!(
        keys.starts_with("? help  q quit  c clusters  h runs  l log"),
        "{keys}"
    );
    assert!(keys.chars().count() <= 80);
}

#[test]
fn the_footer_offers_the_keys_that_work_now() {
    let mut app = busy_app();
    let mut done = busy_snapshot(Scenario::Pendulum, 2);
    done.state = RunState::Done;
    app.update(Message::Snapshot(Box::new(done)));
    let lines = text(&render(&app, 200, 60));
    let keys = &lines[58];
    assert!(keys.starts_with("? help  q quit  c clusters"), "{keys}");
    assert!(keys.contains("b vs N  n new task  ] N+50"), "{keys}");
    assert!(!keys.contains("pause") && !keys.contains("step"), "{keys}");
    assert!(!lines[59].contains("running"), "{}", lines[59]);
    assert!(lines[59].starts_with("done:"), "{}", lines[59]);
}

#[test]
fn found_classes_read_as_their_matched_true_classes() {
    let lines = text(&render(&busy_app(), 120, 36));
    // Task 0: true c1, found raw class 1 (c2 by first appearance), matched to c1.
    let row = lines.iter().find(|l| l.starts_with("│  0 ")).unwrap();
    assert!(
        row.starts_with("│  0  c1    c1   1.00  0.50  6.00   12.00"),
        "{row}"
    );
    let row = lines.iter().find(|l| l.starts_with("│  1 ")).unwrap();
    assert!(row.starts_with("│  1  c2    c2 "), "{row}");
    // The contingency table is a diagonal: true c1 has 1 under c1 and · under c2.
    let table = lines.iter().find(|l| l.starts_with("│c1 ")).unwrap();
    assert!(table.starts_with("│c1      1   ·"), "{table}");
}

#[test]
fn a_hundred_tasks_scroll_at_80_by_24() {
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(80, 24));
    app.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Pendulum,
        100,
    ))));
    app.update(key('c'));
    let page = app.viewport().task_rows;
    let screen = text(&render(&app, 80, 24)).join("\n");
    // Rows are numbered like the task ids, from 0.
    assert!(
        screen.contains(&format!("Tasks 0–{} of 100", page - 1)),
        "{screen}"
    );
    app.update(Message::Key(crossterm::event::KeyEvent::new(
        crossterm::event::KeyCode::End,
        crossterm::event::KeyModifiers::NONE,
    )));
    let lines = text(&render(&app, 80, 24));
    let screen = lines.join("\n");
    assert!(
        screen.contains(&format!("Tasks {}–99 of 100", 100 - page)),
        "{screen}"
    );
    assert!(lines.iter().any(|l| l.starts_with("│ 99 ")), "{screen}");
    assert!(!lines.iter().any(|l| l.starts_with("│  0 ")), "{screen}");
}

#[test]
fn legends_sit_on_the_top_border_beside_the_title() {
    let mut app = busy_app();
    app.update(Message::Resize(200, 60));
    let lines = text(&render(&app, 200, 60));
    let title = lines
        .iter()
        .find(|l| l.contains("MSE improvement vs STL"))
        .unwrap();
    assert!(title.contains("━ SCMTL ━ MCMTL"), "{title}");
    assert!(title.contains("━ STL ━ SCMTL ━ MCMTL ━ lspi"), "{title}");
    let trace = lines.iter().find(|l| l.contains("Gibbs trace")).unwrap();
    assert!(
        trace.contains("━ log joint ━ K ┊ EM ┊ new iteration"),
        "{trace}"
    );
    // At 80×24 the titles and then the names shorten rather than take a row.
    app.update(Message::Resize(80, 24));
    let lines = text(&render(&app, 80, 24));
    let charts = lines.iter().find(|l| l.contains("MSE vs STL (%)")).unwrap();
    assert!(charts.contains("━ SCMTL ━ MCMTL"), "{charts}");
    assert!(charts.contains("Balanced steps ─"), "{charts}");
    assert!(charts.contains("STL SC MC lspi"), "{charts}");
}

#[test]
fn too_small_terminal_shows_only_a_message() {
    let lines = text(&render(&busy_app(), 60, 20));
    assert_eq!(
        lines[0],
        "terminal too small: 60×20, bmtl-tui needs at least 80×24"
    );
    assert!(lines[1..].iter().all(|l| l.is_empty()));
}

#[test]
fn class_cells_are_coloured_by_matched_label() {
    let buffer = render(&busy_app(), 120, 36);
    let lines = text(&buffer);
    let (y, row) = lines
        .iter()
        .enumerate()
        .find(|(_, l)| l.starts_with("│  1 "))
        .unwrap();
    let x = column(row, "c2");
    let c2 = crate::ui::theme::Theme::default().class(1).fg.unwrap();
    assert_eq!(buffer[(x, y as u16)].fg, c2);
    // The true-class cell beside it has the same colour.
    let rest = &row[row.find("c2").unwrap() + 2..];
    let x_true = x + 2 + column(rest, "c2");
    assert_eq!(buffer[(x_true, y as u16)].fg, c2);
}

#[test]
fn help_and_error_overlays() {
    let mut app = busy_app();
    app.show_help = true;
    // The overlay fits 80×24: every row of the key table is on the screen.
    let screen = text(&render(&app, 80, 24)).join("\n");
    for (keys, help) in crate::ui::keys::help_rows() {
        assert!(screen.contains(&format!("{keys} ")), "{keys}\n{screen}");
        assert!(screen.contains(help), "{help}\n{screen}");
    }
    let mut failed = sample();
    failed.state = crate::dashboard::snapshot::RunState::Error;
    failed.error = Some("numerical error: Λ is not SPD".into());
    let mut app = App::new(Mode::Live);
    app.update(Message::Snapshot(Box::new(failed)));
    let screen = text(&render(&app, 100, 30)).join("\n");
    assert!(
        screen.contains("ERROR") && screen.contains("Λ is not SPD"),
        "{screen}"
    );
}

#[test]
fn regression_shows_mse_per_class_instead_of_balanced_steps() {
    let mut app = App::new(Mode::Live);
    app.update(Message::Snapshot(Box::new(busy_snapshot(
        Scenario::Regression,
        4,
    ))));
    let screen = text(&render(&app, 100, 30)).join("\n");
    assert!(screen.contains("MSE per true class"), "{screen}");
    assert!(
        screen.contains("0.500") && screen.contains("0.125"),
        "{screen}"
    );
    assert!(!screen.contains("Balanced steps"), "{screen}");
}

#[test]
fn the_regression_scenario_is_one_fit_in_bars_without_empty_classes() {
    let mut snapshot = busy_snapshot(Scenario::Regression, 4);
    snapshot.class_mse.push(ClassMse {
        class: 1,
        tasks: 0,
        stl: 0.0,
        scmtl: 0.0,
        mcmtl: 0.0,
    });
    snapshot.class_mse.push(ClassMse {
        class: 2,
        tasks: 2,
        stl: 0.4,
        scmtl: 0.5,
        mcmtl: 0.2,
    });
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(80, 24));
    app.update(Message::Snapshot(Box::new(snapshot)));
    let lines = text(&render(&app, 80, 24));
    let screen = lines.join("\n");
    assert!(!screen.contains("policy it"), "{screen}");
    // c1: SCMTL (0.5 − 0.25) / 0.5 = +50 %, MCMTL +75 %; c3: −25 % drawn as a loss, +50 %.
    let bar = |needle: &str| {
        lines
            .iter()
            .find(|l| l.contains(needle))
            .unwrap_or_else(|| panic!("no {needle:?}:\n{screen}"))
            .clone()
    };
    assert!(bar("+75.0 %").contains("█"), "{screen}");
    assert!(bar("-25.0 %").contains("░"), "{screen}");
    assert!(bar("c1 SC").contains("+50.0 %"), "{screen}");
    assert!(
        !screen.contains("c2 SC"),
        "an empty class is left out:\n{screen}"
    );
    assert!(!screen.contains("│c2 "), "{screen}");
}

#[test]
fn empty_app_renders_waiting_panels() {
    let screen = text(&render(&App::new(Mode::Live), 80, 24)).join("\n");
    assert!(
        screen.contains("waiting for the first snapshot"),
        "{screen}"
    );
    // A run's first snapshot: every chart says it waits, none draws points at zero.
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(80, 24));
    let mut fresh = sample();
    fresh.gibbs_trace.clear();
    app.update(Message::Snapshot(Box::new(fresh)));
    let screen = text(&render(&app, 80, 24)).join("\n");
    assert_eq!(screen.matches("waiting for data").count(), 3, "{screen}");
    // The balanced-steps legend names lspi before its first score, as after it.
    let legend = screen.lines().find(|l| l.contains("Balanced")).unwrap();
    assert!(legend.contains("lspi"), "{screen}");
}

/// A live app whose trace, balanced steps, MSE improvement and history all hold values
/// of order 1e307 renders within a few seconds (ratatui's charts used to loop for ever
/// on such values); the render runs on a thread so that a hang fails the test.
#[test]
fn extreme_finite_values_render_without_hanging() {
    let mut snapshot = busy_snapshot(Scenario::Pendulum, 4);
    for (i, e) in snapshot.gibbs_trace.iter_mut().enumerate() {
        e.log_joint = if i % 2 == 0 { 1e307 } else { -1e307 };
    }
    for b in &mut snapshot.balanced_steps {
        b.stl = 1e307;
        b.mcmtl = -1e307;
    }
    for i in &mut snapshot.mse_improvement {
        i.scmtl = 1e307;
        i.mcmtl = -1e307;
    }
    for n in [10, 20] {
        snapshot.history.push(HistoryEntry {
            samples_per_task: n,
            balanced_steps: MethodScores {
                iteration: 3,
                stl: 1e307,
                scmtl: -1e307,
                mcmtl: 5e306,
                lspi: None,
            },
            seed: 1,
            tau: 2.0,
            model: Default::default(),
            ari: None,
        });
    }
    let (done, finished) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(100, 30));
        app.update(Message::Snapshot(Box::new(snapshot)));
        let screen = text(&render(&app, 100, 30)).join("\n");
        done.send(screen).unwrap();
    });
    let screen = finished
        .recv_timeout(std::time::Duration::from_secs(20))
        .expect("rendering 1e307 values did not finish in 20 s");
    assert!(screen.contains("Gibbs trace"), "{screen}");
}

#[test]
fn the_contingency_table_leaves_out_true_classes_without_tasks() {
    let mut snapshot = busy_snapshot(Scenario::Regression, 4);
    // True classes c1 and c3; c2 has no task.
    for task in &mut snapshot.tasks {
        task.true_class *= 2;
    }
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(120, 36));
    app.update(Message::Snapshot(Box::new(snapshot)));
    let lines = text(&render(&app, 120, 36));
    let screen = lines.join("\n");
    assert!(lines.iter().any(|l| l.starts_with("│c1 ")), "{screen}");
    assert!(lines.iter().any(|l| l.starts_with("│c3 ")), "{screen}");
    assert!(!lines.iter().any(|l| l.starts_with("│c2 ")), "{screen}");
    // Borders, the header row and two classes: the task table starts right below.
    let tasks = lines.iter().position(|l| l.contains("Tasks")).unwrap();
    assert_eq!(tasks, 2 + 5, "{screen}");
}

#[test]
fn points_vs_n_sit_inside_the_plot_not_on_its_edges() {
    let mut snapshot = busy_snapshot(Scenario::Pendulum, 2);
    for (seed, n, stl) in [(0, 300, 800.0), (1, 300, 900.0), (0, 350, 1000.0)] {
        snapshot.history.push(HistoryEntry {
            samples_per_task: n,
            balanced_steps: MethodScores {
                iteration: 10,
                stl,
                scmtl: 2000.0,
                mcmtl: 2100.0,
                lspi: Some(1200.0),
            },
            seed,
            tau: 2.0,
            model: Default::default(),
            ari: Some(1.0),
        });
    }
    let mut app = App::new(Mode::Live);
    app.update(Message::Resize(120, 36));
    app.update(Message::Snapshot(Box::new(snapshot)));
    app.update(key('b'));
    let (width, height) = (60, 16);
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal
        .draw(|frame| steps::render(frame, frame.area(), &app))
        .unwrap();
    let lines = text(terminal.backend().buffer());
    let screen = lines.join("\n");
    assert!(screen.contains(" Final vs N "), "{screen}");
    // The x axis row and the y axis column meet at `└`; the plot lies above and right.
    let axis_row = lines.iter().position(|l| l.contains('└')).unwrap();
    let axis_column = column(&lines[axis_row], "└") as usize;
    let dots: Vec<usize> = lines[1..axis_row]
        .iter()
        .flat_map(|l| {
            l.chars()
                .enumerate()
                .filter(|&(x, c)| c == '•' && x > axis_column)
                .map(|(x, _)| x)
        })
        .collect();
    assert!(!dots.is_empty(), "{screen}");
    let (first, last) = (axis_column + 1, usize::from(width) - 2);
    assert!(
        dots.iter().all(|&x| x > first && x < last),
        "points on the plot's edges (columns {first} and {last}):\n{screen}"
    );
}

#[test]
fn a_wide_terminal_names_the_task_parameters() {
    for (width, height, named) in [(120, 36, false), (200, 60, true)] {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(width, height));
        app.update(Message::Snapshot(Box::new(busy_snapshot(
            Scenario::Pendulum,
            12,
        ))));
        let lines = text(&render(&app, width, height));
        let header = lines
            .iter()
            .find(|l| l.contains("│task class true"))
            .unwrap_or_else(|| panic!("{width}×{height}:\n{}", lines.join("\n")));
        let expected = if named {
            "pole mass m pole length l cart mass M_c noise η"
        } else {
            "m     l     M_c    η"
        };
        assert!(header.contains(expected), "{width}×{height}: {header}");
    }
}
