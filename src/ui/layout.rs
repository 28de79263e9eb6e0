//! Where each panel goes: pure geometry from the terminal's size and the few numbers of a
//! snapshot that shape the screen ([`Content`]). A leaf: the app uses it for the scroll
//! page sizes, the panels for drawing, and it knows neither.

use ratatui::layout::{Constraint, Layout, Rect};

/// Smallest usable terminal width.
pub const MIN_WIDTH: u16 = 80;
/// Smallest usable terminal height.
pub const MIN_HEIGHT: u16 = 24;

/// Width of the left column (contingency and task tables).
const LEFT_WIDTH: u16 = 48;

/// What of the data shapes the layout.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Content {
    /// Number of true classes (rows of the contingency table); 0 before any data.
    pub true_classes: usize,
    /// Tasks of the co-clustering map; 0 when there is none yet.
    pub heat_map_tasks: usize,
}

/// Where each panel goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Areas {
    /// State, settings, progress.
    pub header: Rect,
    /// Message and key hints.
    pub footer: Rect,
    /// Found × true contingency table.
    pub contingency: Rect,
    /// Task table.
    pub tasks: Rect,
    /// Co-clustering heat map (zero height when it does not fit).
    pub coclustering: Rect,
    /// Gibbs trace.
    pub trace: Rect,
    /// MSE chart.
    pub mse: Rect,
    /// Balanced-steps chart (or per-class MSE).
    pub steps: Rect,
    /// Event log.
    pub log: Rect,
}

/// Lines the heat map of `tasks` tasks takes at the foot of `column` (borders included): 0
/// when there is none, or when it would need more than half of the height or the whole
/// width.
pub fn heat_map_height(tasks: usize, column: Rect) -> u16 {
    let (lines, columns) = (tasks.div_ceil(2) + 2, 2 * tasks + 3);
    if tasks == 0 || lines > usize::from(column.height / 2) || columns > usize::from(column.width) {
        0
    } else {
        lines as u16
    }
}

/// The layout of a screen of size `area` (at least [`MIN_WIDTH`] × [`MIN_HEIGHT`]).
pub fn areas(area: Rect, content: Content) -> Areas {
    let [header, body, footer] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(10),
        Constraint::Length(2),
    ])
    .areas(area);
    let [left, right] =
        Layout::horizontal([Constraint::Length(LEFT_WIDTH), Constraint::Min(30)]).areas(body);
    // Borders, a header row and one row per true class.
    let contingency_height = if content.true_classes > 0 {
        content.true_classes as u16 + 3
    } else {
        0
    };
    let [contingency, tasks, coclustering] = Layout::vertical([
        Constraint::Length(contingency_height),
        Constraint::Min(5),
        Constraint::Length(heat_map_height(content.heat_map_tasks, left)),
    ])
    .areas(left);
    // About 3/11 of the column for the log (at least 5 rows), the rest shared.
    let log_height = (right.height * 3 / 11).max(5);
    let trace_height = right.height.saturating_sub(log_height) / 2;
    let [trace, charts, log] = Layout::vertical([
        Constraint::Length(trace_height),
        Constraint::Min(5),
        Constraint::Length(log_height),
    ])
    .areas(right);
    let [mse, steps] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(charts);
    Areas {
        header,
        footer,
        contingency,
        tasks,
        coclustering,
        trace,
        mse,
        steps,
        log,
    }
}

/// How many rows the scrollable panels show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Viewport {
    /// Task rows of the task table.
    pub task_rows: usize,
    /// Lines of the event log.
    pub log_rows: usize,
}

/// The page sizes of the scrollable panels on a terminal of `(width, height)`, from the
/// same layout the panels are drawn in.
pub fn viewport((width, height): (u16, u16), content: Content) -> Viewport {
    let a = areas(Rect::new(0, 0, width, height), content);
    Viewport {
        // Borders and the header row.
        task_rows: a.tasks.height.saturating_sub(3) as usize,
        log_rows: a.log.height.saturating_sub(2) as usize,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_panels_tile_the_screen_and_the_heat_map_only_fits_when_small() {
        let content = Content {
            true_classes: 3,
            heat_map_tasks: 10,
        };
        let a = areas(Rect::new(0, 0, 120, 36), content);
        assert_eq!(a.contingency.y, 4, "below the 4 header rows");
        assert_eq!(a.contingency.height, 6, "borders, header, 3 classes");
        assert_eq!(a.tasks.height, 30 - 6 - 7, "the rest of the left column");
        assert_eq!(a.coclustering.height, 7, "5 lines of two tasks and borders");
        assert_eq!(a.footer.y + a.footer.height, 36);
        let big = Content {
            heat_map_tasks: 100,
            ..content
        };
        assert_eq!(areas(Rect::new(0, 0, 120, 36), big).coclustering.height, 0);
        let view = viewport((80, 24), Content::default());
        assert_eq!(view.task_rows, 18 - 3);
    }
}
