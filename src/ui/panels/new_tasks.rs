//! The new tasks (`n`, `1`, `2`; docs/model.md §10.14), in the MSE chart's place once
//! there are any: the latest in full — its true class and N_new in the title, its class
//! probabilities under the transfer (the training classes by the clusters' labels, then a
//! new class), the balanced steps of its final policies alone (STL) and transferred, and
//! the training step whose classes it was last transferred from — then one line for each
//! earlier one, newest first.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};

use crate::dashboard::snapshot::new_tasks::probabilities_text;
use crate::dashboard::snapshot::{NewTaskRecord, NewTaskTransfer};
use crate::inference::Method;
use crate::ui::app::App;
use crate::ui::panels::block;
use crate::ui::theme::Accent;

/// Renders the panel into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let Some(s) = app.snapshot.as_ref().filter(|_| area.height > 0) else {
        return;
    };
    let Some(latest) = s.new_tasks.last() else {
        return;
    };
    let long = format!(
        " New task {} · class {} · N_new {} ",
        latest.number,
        latest.true_class + 1,
        latest.samples
    );
    let title = if long.chars().count() + 2 <= usize::from(area.width) {
        long
    } else {
        format!(" New task {} ", latest.number)
    };
    let quiet = app.theme.accent(Accent::Quiet);
    let mut lines = detail(latest, app.theme.accent(Accent::Result), quiet);
    let earlier: Vec<Line> = s
        .new_tasks
        .iter()
        .rev()
        .skip(1)
        .map(|t| Line::styled(summary(t), quiet))
        .collect();
    if !earlier.is_empty() {
        lines.push(Line::raw(""));
        lines.extend(earlier);
    }
    frame.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: true })
            .block(block(app, title, false)),
        area,
    );
}

/// The latest task's lines: probabilities, balanced steps, where the transfer came from.
fn detail(task: &NewTaskRecord, result: Style, quiet: Style) -> Vec<Line<'static>> {
    let pending = || "…".to_string();
    let stl = task.stl.map_or_else(pending, |v| format!("{v:.0}"));
    let Some(transfer) = &task.transfer else {
        let why = if task.method == Method::Stl {
            "STL has nothing to transfer".to_string()
        } else {
            format!("waiting for {}'s first classes", task.method)
        };
        return vec![
            Line::styled(why, quiet),
            Line::from(vec![Span::raw("steps STL "), Span::styled(stl, result)]),
        ];
    };
    let transferred = transfer
        .balanced_steps
        .map_or_else(pending, |v| format!("{v:.0}"));
    vec![
        Line::raw(format!(
            "P {}",
            probabilities_text(&transfer.classes, transfer.new_class)
        )),
        Line::from(vec![
            Span::raw("steps STL "),
            Span::styled(stl, result),
            Span::raw(format!(" · {}-tr ", short(task.method))),
            Span::styled(transferred, result),
        ]),
        Line::styled(
            format!(
                "{}'s classes of training step {}",
                task.method, transfer.step
            ),
            quiet,
        ),
    ]
}

/// `#2 c1: c1 0.99 · 300 / 2800 steps`: an earlier task's true class, its most probable
/// class and its balanced steps alone / transferred.
fn summary(task: &NewTaskRecord) -> String {
    let steps = |v: Option<f64>| v.map_or("…".to_string(), |v| format!("{v:.0}"));
    let head = format!("#{} c{}:", task.number, task.true_class + 1);
    match &task.transfer {
        Some(t) => format!(
            "{head} {} · {} / {} steps",
            most_probable(t),
            steps(task.stl),
            steps(t.balanced_steps)
        ),
        None => format!("{head} STL {} steps", steps(task.stl)),
    }
}

/// `c1 0.99`, or `new 0.60` when a new class is the most probable.
fn most_probable(t: &NewTaskTransfer) -> String {
    let best = t
        .classes
        .iter()
        .max_by(|a, b| a.probability.total_cmp(&b.probability));
    match best {
        Some(c) if c.probability >= t.new_class => format!("c{} {:.2}", c.label + 1, c.probability),
        _ => format!("new {:.2}", t.new_class),
    }
}

/// The method's name in the panel's narrow lines: `SC`, `MC`.
fn short(method: Method) -> &'static str {
    match method {
        Method::Stl => "STL",
        Method::Scmtl => "SC",
        Method::Mcmtl => "MC",
    }
}
