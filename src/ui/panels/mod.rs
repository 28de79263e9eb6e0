//! The dashboard's screen, one file per panel; [`draw`] lays them out from 80×24 up
//! (below it only a "terminal too small" message is drawn). Left: the found × true
//! contingency table with K and ARI, the task table, the co-clustering heat map. Right: the Gibbs trace, the MSE and
//! balanced-steps charts, the event log.

mod clusters;
mod coclustering;
mod events;
mod footer;
mod header;
mod help;
mod mse;
mod steps;
mod trace;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};

use crate::dashboard::snapshot::{DRAWABLE_MAX, RunState};
use crate::ui::app::{App, Focus, Mode};
use crate::ui::keys;
use crate::ui::layout::{MIN_HEIGHT, MIN_WIDTH, areas};

/// A panel's frame; the one the scroll keys move has a highlighted border.
fn block<'a>(title: impl Into<Line<'a>>, focused: bool) -> Block<'a> {
    let block = Block::bordered().title(title);
    if focused {
        block.border_style(Style::new().fg(Color::Yellow))
    } else {
        block
    }
}

/// `long` if it fits on the top border of a panel `width` wide, else `short`.
fn fit_title(width: u16, long: &'static str, short: &'static str) -> &'static str {
    if long.chars().count() + 2 <= width as usize {
        long
    } else {
        short
    }
}

/// Whether `panel` has the scroll focus.
fn has_focus(app: &App, panel: Focus) -> bool {
    app.focus == panel
}

/// `a–b/n` (rows a to b of n shown), or `all n` when all fit.
fn position(offset: usize, shown: usize, total: usize) -> String {
    if total <= shown {
        format!("all {total}")
    } else {
        let last = (offset + shown).min(total);
        format!("{}–{last}/{total}", offset + 1)
    }
}

/// Draws `block` with a legend row (coloured names) at the top of its inside and returns the
/// rest of the inside, where the chart goes: the legend never covers data.
fn with_legend(frame: &mut Frame, area: Rect, block: Block, entries: &[(&str, Color)]) -> Rect {
    let inner = block.inner(area);
    frame.render_widget(block, area);
    let [legend, chart] =
        Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(inner);
    let full: usize = entries
        .iter()
        .map(|(name, _)| name.chars().count() + 3)
        .sum();
    let narrow = full > legend.width as usize;
    let spans: Vec<Span> = entries
        .iter()
        .flat_map(|(name, colour)| {
            let style = Style::new().fg(*colour).add_modifier(Modifier::BOLD);
            if narrow {
                // SCMTL → SC, MCMTL → MC: the colours carry the rest.
                let short = name.strip_suffix("MTL").unwrap_or(name);
                vec![Span::styled(short.to_string(), style), Span::raw(" ")]
            } else if name.starts_with('┊') {
                // A marker's name already shows its line.
                vec![Span::styled(name.to_string(), style), Span::raw(" ")]
            } else {
                vec![
                    Span::styled("━ ", Style::new().fg(*colour)),
                    Span::styled(name.to_string(), style),
                    Span::raw(" "),
                ]
            }
        })
        .collect();
    frame.render_widget(Paragraph::new(Line::from(spans)), legend);
    chart
}

/// Draws the whole screen from the app state.
pub fn draw(frame: &mut Frame, app: &App) {
    let area = frame.area();
    if area.width < MIN_WIDTH || area.height < MIN_HEIGHT {
        let text = format!(
            "terminal too small: {}×{}, bmtl-tui needs at least {MIN_WIDTH}×{MIN_HEIGHT}",
            area.width, area.height
        );
        frame.render_widget(Paragraph::new(text).wrap(Wrap { trim: true }), area);
        return;
    }
    let a = areas(area, app.content());
    header::render(frame, a.header, app);
    footer::render(frame, a.footer, app);
    clusters::render_contingency(frame, a.contingency, app);
    clusters::render_tasks(frame, a.tasks, app);
    if let Some(snapshot) = &app.snapshot {
        coclustering::render(frame, a.coclustering, snapshot);
    }
    trace::render(frame, a.trace, app);
    mse::render(frame, a.mse, app);
    steps::render(frame, a.steps, app);
    events::render(frame, a.log, app);
    if let Some(snapshot) = &app.snapshot
        && snapshot.state == RunState::Error
    {
        let message = snapshot.error.as_deref().unwrap_or("unknown error");
        let keys = match app.mode {
            Mode::Live => "r restarts with the next seed, q quits",
            Mode::Replay(_) => "a replay of a failed run: q quits",
        };
        let popup = centered(area, 70, 7);
        frame.render_widget(Clear, popup);
        frame.render_widget(
            Paragraph::new(format!("{message}\n\n{keys}"))
                .wrap(Wrap { trim: true })
                .block(
                    Block::bordered()
                        .title(" ERROR ")
                        .border_style(Style::new().fg(Color::Red)),
                ),
            popup,
        );
    }
    if app.show_help {
        help::render(frame, centered(area, 76, keys::BINDINGS.len() as u16 + 2));
    }
}

/// A `width × height` rectangle centred in `area` (clipped to it).
fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let width = width.min(area.width);
    let height = height.min(area.height);
    Rect::new(
        area.x + (area.width - width) / 2,
        area.y + (area.height - height) / 2,
        width,
        height,
    )
}

/// The chart points ratatui can draw: non-finite ones dropped, the rest clamped to
/// ±[`DRAWABLE_MAX`] (ratatui's line drawing never ends on coordinates of order 1e307).
fn drawable(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    points
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| {
            (
                x.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
                y.clamp(-DRAWABLE_MAX, DRAWABLE_MAX),
            )
        })
        .collect()
}

/// `[min, max]` of the values, widened when flat so a chart always has a range.
fn bounds(values: impl Iterator<Item = f64>) -> [f64; 2] {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let pad = ((hi - lo) * 0.05).max(hi.abs().max(1.0) * 1e-3);
    if !(lo - pad).is_finite() || !(hi + pad).is_finite() {
        return [0.0, 1.0];
    }
    [lo - pad, hi + pad]
}

/// `[first, last]` of an x series (clamped like [`drawable`]), widened by one when it has
/// a single point.
fn x_range(values: impl Iterator<Item = f64>) -> [f64; 2] {
    let values = values.map(|v| v.clamp(-DRAWABLE_MAX, DRAWABLE_MAX));
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        [0.0, 1.0]
    } else if hi > lo {
        [lo, hi]
    } else {
        [lo, lo + 1.0]
    }
}

/// Y-axis labels: the two ends and the middle, compactly formatted.
fn labels(bounds: [f64; 2]) -> Vec<String> {
    let mid = 0.5 * (bounds[0] + bounds[1]);
    [bounds[0], mid, bounds[1]]
        .iter()
        .map(|&v| compact(v))
        .collect()
}

/// X-axis labels: the two ends only (x axes are narrow).
fn end_labels(bounds: [f64; 2]) -> Vec<String> {
    bounds.iter().map(|&v| compact(v)).collect()
}

/// A number in at most about seven characters; whole numbers without decimals, 1e6 and
/// beyond in exponent form.
fn compact(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 && v.abs() < 1e4 {
        format!("{v:.0}")
    } else if v.abs() >= 1e6 {
        format!("{v:.1e}")
    } else if v.abs() >= 1e4 {
        format!("{:.1}k", v / 1e3)
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::dashboard::config::Scenario;
    use crate::dashboard::snapshot::tests::sample;
    use crate::dashboard::snapshot::{
        self, ClassMse, HistoryEntry, Improvement, LogKind, MethodScores, Snapshot, TaskRecord,
        TraceEntry,
    };
    use crate::ui::app::{Message, Mode};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui::buffer::Buffer;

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

    /// A live app on [`busy_snapshot`] of two pendulum tasks, at 100×30.
    pub(crate) fn busy_app() -> App {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(100, 30));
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

    #[test]
    fn every_panel_at_every_size_for_both_scenarios() {
        for scenario in [Scenario::Pendulum, Scenario::Regression] {
            for (width, height) in [(80, 24), (100, 30), (160, 48)] {
                let mut app = App::new(Mode::Live);
                app.update(Message::Resize(width, height));
                app.update(Message::Snapshot(Box::new(busy_snapshot(scenario, 12))));
                let lines = text(&render(&app, width, height));
                let screen = lines.join("\n");
                let scenario_words = match scenario {
                    Scenario::Pendulum => ["pendulum", "policy iteration 1/10", "Bal"],
                    Scenario::Regression => ["regression", "one fit", "class"],
                };
                for expected in scenario_words.into_iter().chain([
                    "RUNNING",
                    "MCMTL outer 2/10",
                    "sweep 40",
                    "pace 500 sweeps/s",
                    "K 2 · ARI 1.00",
                    "Tasks",
                    "Gibbs trace",
                    "MSE",
                    "Events, newest first",
                    "τ 2 → 3",
                    "c1 born (1 task)",
                    "? help",
                ]) {
                    assert!(
                        screen.contains(expected),
                        "{width}×{height}: missing {expected:?} in\n{screen}"
                    );
                }
                if scenario == Scenario::Regression {
                    assert!(!screen.contains("policy iteration"), "{screen}");
                }
                // The newest log line comes first.
                let newest = screen.find("τ 2 → 3").unwrap();
                assert!(newest < screen.find("c1 born").unwrap(), "{screen}");
            }
        }
    }

    #[test]
    fn found_classes_read_as_their_matched_true_classes() {
        let lines = text(&render(&busy_app(), 100, 30));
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
        let page = app.viewport().task_rows;
        let screen = text(&render(&app, 80, 24)).join("\n");
        assert!(screen.contains(&format!("Tasks 1–{page}/100")), "{screen}");
        app.update(Message::Key(crossterm::event::KeyEvent::new(
            crossterm::event::KeyCode::End,
            crossterm::event::KeyModifiers::NONE,
        )));
        let lines = text(&render(&app, 80, 24));
        let screen = lines.join("\n");
        assert!(
            screen.contains(&format!("Tasks {}–100/100", 101 - page)),
            "{screen}"
        );
        assert!(lines.iter().any(|l| l.starts_with("│ 99 ")), "{screen}");
        assert!(!lines.iter().any(|l| l.starts_with("│  0 ")), "{screen}");
    }

    #[test]
    fn legends_sit_in_a_row_of_their_own() {
        let lines = text(&render(&busy_app(), 160, 48));
        let title = lines
            .iter()
            .position(|l| l.contains("MSE improvement vs STL"))
            .unwrap();
        assert!(
            lines[title + 1].contains("━ SCMTL ━ MCMTL"),
            "{}",
            lines[title + 1]
        );
        assert!(lines[title + 1].contains("━ STL ━ SCMTL ━ MCMTL"));
        let trace = lines
            .iter()
            .position(|l| l.contains("Gibbs trace"))
            .unwrap();
        assert!(lines[trace + 1].contains("┊ EM"), "{}", lines[trace + 1]);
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
        let buffer = render(&busy_app(), 100, 30);
        let lines = text(&buffer);
        let (y, row) = lines
            .iter()
            .enumerate()
            .find(|(_, l)| l.starts_with("│  1 "))
            .unwrap();
        let x = column(row, "c2");
        assert_eq!(buffer[(x, y as u16)].fg, crate::ui::theme::class_colour(1));
        // The true-class cell beside it has the same colour.
        let rest = &row[row.find("c2").unwrap() + 2..];
        let x_true = x + 2 + column(rest, "c2");
        assert_eq!(
            buffer[(x_true, y as u16)].fg,
            crate::ui::theme::class_colour(1)
        );
    }

    #[test]
    fn help_and_error_overlays() {
        let mut app = busy_app();
        app.show_help = true;
        let screen = text(&render(&app, 100, 30)).join("\n");
        assert!(
            screen.contains("multiply the DP concentration τ by 1.5"),
            "{screen}"
        );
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
    fn class_mse_numbers_fit_at_80_by_24() {
        let mut app = App::new(Mode::Live);
        app.update(Message::Resize(80, 24));
        app.update(Message::Snapshot(Box::new(busy_snapshot(
            Scenario::Regression,
            4,
        ))));
        let lines = text(&render(&app, 80, 24));
        let screen = lines.join("\n");
        // The contingency table's c1 row starts the line; the MSE table's is further right.
        let row = lines
            .iter()
            .filter_map(|l| l.rfind("│c1 ").filter(|&i| i > 0).map(|i| &l[i..]))
            .next()
            .unwrap_or_else(|| panic!("no c1 row in the MSE table:\n{screen}"));
        assert!(row.starts_with("│c1 .50 .25 .1"), "{screen}");
    }

    #[test]
    fn empty_app_renders_waiting_panels() {
        let screen = text(&render(&App::new(Mode::Live), 80, 24)).join("\n");
        assert!(
            screen.contains("waiting for the first snapshot"),
            "{screen}"
        );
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
    fn huge_values_get_short_labels_and_finite_ranges() {
        assert_eq!(compact(1e307), "1.0e307");
        assert_eq!(compact(-2.5e7), "-2.5e7");
        assert_eq!(compact(12_345.0), "12.3k");
        for [lo, hi] in [
            bounds([-1e308, 1e308].into_iter()),
            bounds([f64::MAX, 0.0].into_iter()),
        ] {
            assert!(lo.is_finite() && hi.is_finite() && lo < hi, "{lo} {hi}");
        }
    }
}
