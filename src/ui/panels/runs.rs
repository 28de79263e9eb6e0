//! The runs table (`h`): every run of the session side by side — run, seed, N, τ, model,
//! the latest balanced steps of STL, SCMTL, MCMTL and lspi (the pendulum) or the MSE
//! improvements over STL (regression) or the share of greedy actions each of STL, SCMTL
//! and MCMTL changed in its latest step (transitions), K, ARI, and whether its snapshot was saved; the
//! current run in bold. Every restart, `m` and `]` / `[` add a row.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::widgets::{Block, Cell, Row, Table};

use crate::dashboard::config::{Scenario, tau_text};
use crate::dashboard::runs::RunRow;
use crate::ui::app::App;

/// The cells of one row after run, seed, N, τ and model: "–" where a score is still to
/// come, blank under the columns the scenario has none in (regression: STL and lspi).
fn scores(row: &RunRow) -> [String; 4] {
    let steps = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.0}"));
    match (row.scenario, &row.scores, row.improvement) {
        (Scenario::Pendulum, Some(s), _) => [
            steps(Some(s.stl)),
            steps(Some(s.scmtl)),
            steps(Some(s.mcmtl)),
            steps(s.lspi),
        ],
        (Scenario::Pendulum, None, _) => ["–", "–", "–", "–"].map(String::from),
        (Scenario::Regression, _, improvement) => {
            let short = |f: f64| format!("{:+.0}%", 100.0 * f);
            let (sc, mc) = improvement.map_or(("–".into(), "–".into()), |(sc, mc)| {
                (short(sc), short(mc))
            });
            [String::new(), sc, mc, String::new()]
        }
        (Scenario::Transitions, _, _) => {
            let changed = |i: usize| {
                row.policy_change
                    .as_ref()
                    .map_or("–".into(), |p| format!("{:.0}%", 100.0 * p.named()[i].1))
            };
            [changed(0), changed(1), changed(2), String::new()]
        }
    }
}

/// Renders the runs table into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    if area.height == 0 {
        return;
    }
    let current = app.snapshot.as_ref().map(|s| s.run);
    let score_names = match app.snapshot.as_ref().map(|s| s.config.scenario) {
        Some(Scenario::Regression) => ["", "SC %", "MC %", ""],
        Some(Scenario::Transitions) => ["STLΔ", "SCΔ", "MCΔ", ""],
        _ => ["STL", "SC", "MC", "lspi"],
    };
    let bold = Style::new().add_modifier(Modifier::BOLD);
    let mut header = vec!["run", "seed", "N", "τ", "model"];
    header.extend(score_names);
    header.extend(["K", "ARI", "saved"]);
    let rows = app.runs.rows.iter().map(|r| {
        let mut cells = vec![
            Cell::from(r.run.to_string()),
            Cell::from(r.seed.to_string()),
            Cell::from(r.samples.to_string()),
            Cell::from(tau_text(r.tau)),
            Cell::from(r.model.clone()),
        ];
        cells.extend(
            scores(r)
                .into_iter()
                .enumerate()
                .map(|(i, text)| Cell::from(text).style(app.theme.method(i))),
        );
        cells.extend([
            Cell::from(r.classes.to_string()),
            Cell::from(r.ari.map_or("–".into(), |a| format!("{a:.2}"))),
            Cell::from(if r.saved { "yes" } else { "no" }),
        ]);
        let row = Row::new(cells);
        if Some(r.run) == current {
            row.style(bold)
        } else {
            row
        }
    });
    let widths = [3, 4, 4, 5, 8, 5, 5, 5, 4, 2, 4, 5].map(Constraint::Length);
    let title = format!(
        " Runs ({}, {} not saved · e saves) · h hides ",
        app.runs.rows.len(),
        app.runs.unsaved().len()
    );
    frame.render_widget(
        Table::new(rows, widths)
            .header(Row::new(header).style(bold))
            .column_spacing(1)
            .block(Block::bordered().title(title)),
        area,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::snapshot::RunState;

    fn row(scenario: Scenario, improvement: Option<(f64, f64)>) -> RunRow {
        RunRow {
            run: 1,
            seed: 0,
            scenario,
            samples: 300,
            tau: 3.0,
            model: "paper".into(),
            scores: None,
            improvement,
            policy_change: None,
            classes: 2,
            ari: None,
            state: RunState::Running,
            saved: false,
            stopped: false,
        }
    }

    #[test]
    fn a_regression_row_fills_only_the_columns_it_has() {
        let waiting = scores(&row(Scenario::Regression, None));
        assert_eq!(waiting, ["", "–", "–", ""].map(String::from));
        let done = scores(&row(Scenario::Regression, Some((0.25, -0.5))));
        assert_eq!(done, ["", "+25%", "-50%", ""].map(String::from));
        let pendulum = scores(&row(Scenario::Pendulum, None));
        assert_eq!(pendulum, ["–"; 4].map(String::from));
    }
}
