//! The dashboard's screen, one file per panel; [`draw`] lays them out (fits 100×30; below
//! 80×24 only a "terminal too small" message is drawn).

mod clusters;
mod footer;
mod header;
mod help;
mod mse;
mod steps;
mod trace;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};

use crate::experiment::dashboard::snapshot::RunState;
use crate::ui::app::{App, Mode};
use crate::ui::keys;

/// Smallest usable terminal width.
pub const MIN_WIDTH: u16 = 80;
/// Smallest usable terminal height.
pub const MIN_HEIGHT: u16 = 24;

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
    let [header_area, body, footer_area] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(10),
        Constraint::Length(2),
    ])
    .areas(area);
    header::render(frame, header_area, app);
    footer::render(frame, footer_area, app);
    let [left, right] =
        Layout::horizontal([Constraint::Length(48), Constraint::Min(30)]).areas(body);
    clusters::render(frame, left, app);
    let [top, bottom] =
        Layout::vertical([Constraint::Percentage(45), Constraint::Percentage(55)]).areas(right);
    trace::render(frame, top, app);
    let [mse_area, steps_area] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(bottom);
    mse::render(frame, mse_area, app);
    steps::render(frame, steps_area, app);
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

/// `[first, last]` of an x series, widened by one when it has a single point.
fn x_range(values: impl Iterator<Item = f64>) -> [f64; 2] {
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
    use crate::experiment::dashboard::snapshot::tests::sample;
    use crate::experiment::dashboard::snapshot::{Improvement, MethodScores, TraceEntry};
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

    /// A live app on a snapshot with three policy iterations of data.
    pub(crate) fn busy_app() -> App {
        let mut snapshot = sample();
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
                policy_iteration: 1,
                outer: 1,
                classes: 1 + sweep % 2,
                log_joint: -100.0 + sweep as f64,
            });
        }
        snapshot.set_assignment(&[0, 1]);
        snapshot.progress.gibbs_sweep = 40;
        snapshot.progress.mcmtl_iteration = 2;
        let mut app = App::new(Mode::Live);
        app.update(Message::Snapshot(Box::new(snapshot)));
        app
    }

    #[test]
    fn full_screen_at_100_by_30_shows_every_panel() {
        let lines = text(&render(&busy_app(), 100, 30));
        let screen = lines.join("\n");
        for expected in [
            "pendulum",
            "seed 0",
            "RUNNING",
            "policy iteration 1/10",
            "MCMTL 2/10",
            "sweep 40",
            "τ 2.000",
            "N 300",
            "M 2",
            "Cluster assignments",
            "K 2",
            "ARI 1.00",
            "Gibbs trace",
            "MSE improvement",
            "Balanced steps",
            "space pause",
            "τ 2 → 3",
        ] {
            assert!(
                screen.contains(expected),
                "missing {expected:?} in\n{screen}"
            );
        }
        assert!(
            lines[6].starts_with("│  0  c1    c1   1.00  0.50  6.00   12.00"),
            "{}",
            lines[6]
        );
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
    fn class_cells_are_coloured() {
        let buffer = render(&busy_app(), 100, 30);
        let lines = text(&buffer);
        let (y, row) = lines
            .iter()
            .enumerate()
            .find(|(_, l)| l.starts_with("│  1 "))
            .unwrap();
        let x = row.find("c2").unwrap();
        // Columns count characters, not bytes: the table is ASCII after the border.
        let x = row[..x].chars().count() as u16;
        assert_eq!(buffer[(x, y as u16)].fg, crate::ui::theme::class_colour(1));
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
        failed.state = crate::experiment::dashboard::snapshot::RunState::Error;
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
        let mut snapshot = sample();
        snapshot.config.scenario = crate::experiment::dashboard::config::Scenario::Regression;
        for task in &mut snapshot.tasks {
            task.params = None;
        }
        snapshot
            .class_mse
            .push(crate::experiment::dashboard::snapshot::ClassMse {
                class: 0,
                tasks: 2,
                stl: 0.5,
                scmtl: 0.25,
                mcmtl: 0.125,
            });
        let mut app = App::new(Mode::Live);
        app.update(Message::Snapshot(Box::new(snapshot)));
        let screen = text(&render(&app, 100, 30)).join("\n");
        assert!(screen.contains("MSE per true class"), "{screen}");
        assert!(
            screen.contains("0.500") && screen.contains("0.125"),
            "{screen}"
        );
        assert!(!screen.contains("Balanced steps"), "{screen}");
    }

    #[test]
    fn empty_app_renders_waiting_panels() {
        let screen = text(&render(&App::new(Mode::Live), 80, 24)).join("\n");
        assert!(
            screen.contains("waiting for the first snapshot"),
            "{screen}"
        );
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
