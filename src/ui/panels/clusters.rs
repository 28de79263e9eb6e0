//! The clusters: the found × true contingency table (K and ARI in its title) and the task
//! table — every task with its found class under its matched label (coloured by it), its
//! true class and its parameters (a transitions file's tasks: their name, true label and
//! transitions used); the task table scrolls. Without true classes (a transitions file
//! with no `class` column) the table has one row: the tasks of each found class.

use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, Paragraph, Row, Table};

use crate::dashboard::config::{Scenario, TransitionsSource};
use crate::dashboard::snapshot::Snapshot;
use crate::ui::app::{App, Focus};
use crate::ui::panels::{block, has_focus, position};

/// Width of one count column of the contingency table.
const COUNT_WIDTH: usize = 4;

/// Renders the contingency table: one row per true class that has tasks, one column per
/// found class (by matched label), so a perfect recovery is a diagonal.
pub fn render_contingency(frame: &mut Frame, area: Rect, app: &App) {
    let Some(s) = app.snapshot.as_ref().filter(|_| area.height > 0) else {
        return;
    };
    let theme = app.theme;
    let truth = s.config.has_true_classes();
    let title = if truth {
        let ari = s.ari.map_or("–".to_string(), |a| format!("{a:.2}"));
        format!(" K {} · ARI {ari} · true ↓ × found → ", s.class_count())
    } else {
        format!(" K {} · no class column · found → ", s.class_count())
    };
    let panel = Block::bordered().title(title);
    let inner = panel.inner(area);
    frame.render_widget(panel, area);
    let found = s.matched_contingency();
    let fits = (inner.width as usize).saturating_sub(5) / COUNT_WIDTH;
    let shown = &found[..found.len().min(fits)];
    let bold = Style::new().add_modifier(Modifier::BOLD);
    let corner = if truth { "true" } else { "" };
    let mut header = vec![Span::styled(format!("{corner:<5}"), bold)];
    header.extend(shown.iter().map(|(label, _)| {
        Span::styled(
            format!("{:>COUNT_WIDTH$}", format!("c{}", label + 1)),
            theme.class(*label).add_modifier(Modifier::BOLD),
        )
    }));
    if found.len() > shown.len() {
        header.push(Span::raw(format!(" +{}", found.len() - shown.len())));
    }
    let mut lines = vec![Line::from(header)];
    for t in s.true_classes() {
        let mut row = vec![if truth {
            Span::styled(format!("{:<5}", format!("c{}", t + 1)), theme.class(t))
        } else {
            Span::styled(format!("{:<5}", "tasks"), bold)
        }];
        row.extend(shown.iter().map(|(label, counts)| {
            let n = counts.get(t).copied().unwrap_or(0);
            let text = if n == 0 {
                format!("{:>COUNT_WIDTH$}", "·")
            } else {
                format!("{n:>COUNT_WIDTH$}")
            };
            let style = if truth && *label == t && n > 0 {
                theme.class(t).add_modifier(Modifier::BOLD)
            } else {
                Style::new()
            };
            Span::styled(text, style)
        }));
        lines.push(Line::from(row));
    }
    frame.render_widget(Paragraph::new(lines), inner);
}

/// The task table's headers of the pendulum's parameters (docs/model.md §8): pole mass,
/// pole length, cart mass and noise, and their columns' widths (a value such as `10.09`
/// and a space).
const PARAMS: [(&str, u16); 4] = [("m", 5), ("l", 5), ("M_c", 6), ("η", 6)];
/// The same headers named, each as wide as its name, where the table is [`NAMED_WIDTH`]
/// wide.
const NAMED_PARAMS: [(&str, u16); 4] = [
    ("pole mass m", 11),
    ("pole length l", 13),
    ("cart mass M_c", 13),
    ("noise η", 7),
];
/// Inner width the named headers need: the columns spaced by one.
const NAMED_WIDTH: u16 = 4 + 5 + 4 + 11 + 13 + 13 + 7 + 6;

/// Renders the task table from [`App::task_scroll`], with the rows shown in the title.
pub fn render_tasks(frame: &mut Frame, area: Rect, app: &App) {
    let focused = has_focus(app, Focus::Tasks);
    if area.height == 0 {
        return;
    }
    let Some(s) = &app.snapshot else {
        frame.render_widget(block(app, " Tasks ", focused), area);
        return;
    };
    let shown = area.height.saturating_sub(3) as usize;
    let offset = app.task_scroll.min(s.tasks.len().saturating_sub(shown));
    let title = format!(
        " Tasks {} · ↑↓ PgUp PgDn Home End ",
        position(offset, shown, s.tasks.len(), 0)
    );
    if let Some(source) = &s.config.source {
        render_file_tasks(frame, area, app, s, source, (offset, shown), title);
        return;
    }
    let named = area.width.saturating_sub(2) >= NAMED_WIDTH;
    let params = if named { NAMED_PARAMS } else { PARAMS };
    let header = match s.config.scenario {
        Scenario::Pendulum => Row::new(
            ["task", "class", "true"]
                .into_iter()
                .chain(params.map(|p| p.0)),
        ),
        Scenario::Regression | Scenario::Transitions => Row::new(["task", "class", "true"]),
    }
    .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = s
        .tasks
        .iter()
        .enumerate()
        .skip(offset)
        .take(shown)
        .map(|(m, t)| {
            let class = found_cell(app, s, t.class);
            let mut cells = vec![
                Cell::from(format!("{m:>3}")),
                class,
                Cell::from(format!("c{}", t.true_class + 1)).style(app.theme.class(t.true_class)),
            ];
            if let Some(p) = &t.params {
                cells.extend(
                    [p.pole_mass, p.pole_length, p.cart_mass, p.noise]
                        .map(|v| Cell::from(format!("{v:.2}"))),
                );
            }
            Row::new(cells)
        });
    let widths = [4, 5, 4]
        .into_iter()
        .chain(params.map(|p| p.1))
        .map(Constraint::Length);
    frame.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(block(app, title, focused)),
        area,
    );
}

/// The task table of a transitions file: each task's name, found class, true class (`c1`
/// and the file's label) and the transitions the run uses of it.
fn render_file_tasks(
    frame: &mut Frame,
    area: Rect,
    app: &App,
    s: &Snapshot,
    source: &TransitionsSource,
    (offset, shown): (usize, usize),
    title: String,
) {
    let focused = has_focus(app, Focus::Tasks);
    let labels = source.class_labels.as_deref();
    let header = Row::new([
        "task",
        "class",
        if labels.is_some() { "true" } else { "" },
        "    n",
    ])
    .style(Style::new().add_modifier(Modifier::BOLD));
    let rows = s
        .tasks
        .iter()
        .zip(&source.tasks)
        .skip(offset)
        .take(shown)
        .map(|(t, file)| {
            let class = found_cell(app, s, t.class);
            let truth = match labels {
                Some(labels) => Cell::from(format!(
                    "c{} ({})",
                    t.true_class + 1,
                    labels.get(t.true_class).map_or("", String::as_str)
                ))
                .style(app.theme.class(t.true_class)),
                None => Cell::from(""),
            };
            let used = file.transitions.min(s.config.samples_per_task);
            Row::new([
                Cell::from(file.name.clone()),
                class,
                truth,
                Cell::from(format!("{used:>5}")),
            ])
        });
    // The names as wide as the longest, leaving the other columns their room.
    let longest = source.tasks.iter().map(|t| t.name.chars().count()).max();
    let room = area.width.saturating_sub(2 + 5 + 10 + 5 + 3);
    let widths = [
        Constraint::Length((longest.unwrap_or(4).max(4) as u16).min(room)),
        Constraint::Length(5),
        Constraint::Length(if labels.is_some() { 10 } else { 0 }),
        Constraint::Length(5),
    ];
    frame.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(block(app, title, focused)),
        area,
    );
}

/// A task's found class under its matched label, in its colour; `–` before the first sweep.
fn found_cell<'a>(app: &App, s: &Snapshot, class: Option<usize>) -> Cell<'a> {
    match class {
        Some(c) => {
            let label = s.label_of(c);
            Cell::from(format!("c{}", label + 1)).style(app.theme.class(label))
        }
        None => Cell::from("–"),
    }
}
