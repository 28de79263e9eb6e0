//! The dashboard's screen, one file per panel; [`draw`] lays them out from 80×24 up
//! (below it only a "terminal too small" message is drawn) as [`crate::ui::layout`] says:
//! the header, the Gibbs trace, the MSE (or, once there are any, the new tasks) and
//! balanced-steps charts, and — beside them on a
//! wide terminal, in their place on request on a small one — the clusters (the found ×
//! true contingency table, the task table, the co-clustering heat map), the runs table
//! and the event log; the footer last.

mod chart;
mod clusters;
mod coclustering;
mod events;
mod footer;
mod header;
mod help;
mod mse;
mod new_tasks;
mod runs;
mod steps;
mod trace;

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::text::Line;
use ratatui::widgets::{Block, Clear, Paragraph, Wrap};

use crate::dashboard::snapshot::RunState;
use crate::ui::app::{App, Focus, Mode};
use crate::ui::layout::{MIN_HEIGHT, MIN_WIDTH, Side, areas};
use crate::ui::theme::Accent;

/// A panel's frame; the one the scroll keys move has a highlighted border.
fn block<'a>(app: &App, title: impl Into<Line<'a>>, focused: bool) -> Block<'a> {
    let block = Block::bordered().title(title);
    if focused {
        block.border_style(app.theme.accent(Accent::Focus))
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

/// Whether `panel` is highlighted as the one the scroll keys move: only when both
/// scrollable panels are on the screen.
fn has_focus(app: &App, panel: Focus) -> bool {
    let shown = app.shown();
    shown.log && shown.side == Some(Side::Clusters) && app.scroll_focus() == panel
}

/// `rows a–b of n` in the numbering the rows carry (`first` is the first row's number:
/// 0 for tasks, whose ids count from 0), or `all n` when all fit.
fn position(offset: usize, shown: usize, total: usize, first: usize) -> String {
    if total <= shown {
        format!("all {total}")
    } else {
        let last = (offset + shown).min(total);
        format!("{}–{} of {total}", offset + first, last - 1 + first)
    }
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
    let a = areas(area, app.content(), app.shown());
    header::render(frame, a.header, app);
    footer::render(frame, a.footer, app);
    clusters::render_contingency(frame, a.contingency, app);
    clusters::render_tasks(frame, a.tasks, app);
    coclustering::render(frame, a.coclustering, app);
    runs::render(frame, a.runs, app);
    trace::render(frame, a.trace, app);
    mse::render(frame, a.mse, app);
    new_tasks::render(frame, a.new_tasks, app);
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
                        .border_style(app.theme.accent(Accent::Alarm)),
                ),
            popup,
        );
    }
    if app.show_help {
        help::render(frame, area);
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

#[cfg(test)]
pub(crate) mod tests;
