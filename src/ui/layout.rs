//! Where each panel goes: pure geometry from the terminal's size, the panels the user has
//! shown ([`Shown`]) and the few numbers of a snapshot that shape the screen
//! ([`Content`]). A leaf: the app uses it for the scroll page sizes, the panels for
//! drawing, and it knows neither.
//!
//! A wide terminal ([`is_wide`]) shows a side column (the clusters or the runs table)
//! beside the charts and the event log below them. A smaller one shows the charts alone,
//! every chart with at least [`MIN_PLOT_ROWS`] rows of plot at 80×24; a side panel or the
//! log, when asked for, takes the charts' place instead of squeezing them.

use ratatui::layout::{Constraint, Layout, Rect};

/// Smallest usable terminal width.
pub const MIN_WIDTH: u16 = 80;
/// Smallest usable terminal height.
pub const MIN_HEIGHT: u16 = 24;
/// Narrowest terminal with the side column and the charts side by side.
pub const WIDE_WIDTH: u16 = 110;
/// Lowest terminal with the side column and the charts side by side.
pub const WIDE_HEIGHT: u16 = 32;
/// Rows of plot every chart keeps at [`MIN_WIDTH`] × [`MIN_HEIGHT`].
pub const MIN_PLOT_ROWS: u16 = 6;
/// Rows a chart panel needs around its plot: two borders, the legend, the x labels.
pub const CHART_FRAME_ROWS: u16 = 4;

/// Rows of the header (two lines, no border).
const HEADER_ROWS: u16 = 2;
/// Rows of the footer (the keys, the message).
const FOOTER_ROWS: u16 = 2;
/// Narrowest side column showing the clusters (the one of 120×36).
const CLUSTERS_WIDTH: u16 = 48;
/// Widest side column showing the clusters.
const CLUSTERS_MAX_WIDTH: u16 = 72;

/// Width of the side column showing the clusters on a terminal `width` wide: a third of
/// it, within [`CLUSTERS_WIDTH`]..=[`CLUSTERS_MAX_WIDTH`], so that a wide terminal gives
/// the task table its parameters' names and the heat map room for more tasks.
pub fn clusters_width(width: u16) -> u16 {
    (width / 3).clamp(CLUSTERS_WIDTH, CLUSTERS_MAX_WIDTH)
}
/// Width of the side column showing the runs table.
const RUNS_WIDTH: u16 = 68;

/// What the side column shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The contingency table, the task table and the co-clustering heat map.
    Clusters,
    /// The runs of the session side by side.
    Runs,
}

/// The panels shown besides the charts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shown {
    /// The side panel, if any.
    pub side: Option<Side>,
    /// Whether the event log is shown.
    pub log: bool,
}

impl Shown {
    /// What a terminal of `(width, height)` shows before the user chooses: everything
    /// when wide, the charts alone otherwise.
    pub fn default_for(size: (u16, u16)) -> Self {
        let wide = is_wide(size);
        Shown {
            side: wide.then_some(Side::Clusters),
            log: wide,
        }
    }
}

/// Whether a terminal of `(width, height)` shows the side column beside the charts.
pub fn is_wide((width, height): (u16, u16)) -> bool {
    width >= WIDE_WIDTH && height >= WIDE_HEIGHT
}

/// What of the data shapes the layout.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Content {
    /// Number of true classes with tasks (rows of the contingency table); 0 before any data.
    pub true_classes: usize,
    /// Tasks of the co-clustering map; 0 when there is none yet.
    pub heat_map_tasks: usize,
    /// Tasks per line of the heat map: 2 in colour (half blocks), 1 in plain text.
    pub tasks_per_line: usize,
    /// Whether the run has new tasks: their panel takes the MSE chart's place.
    pub new_tasks: bool,
}

/// Where each panel goes; a panel not shown has an empty rectangle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Areas {
    /// State, settings, progress.
    pub header: Rect,
    /// Keys and message.
    pub footer: Rect,
    /// Found × true contingency table.
    pub contingency: Rect,
    /// Task table.
    pub tasks: Rect,
    /// Co-clustering heat map (zero height when it does not fit).
    pub coclustering: Rect,
    /// The runs table.
    pub runs: Rect,
    /// Gibbs trace.
    pub trace: Rect,
    /// MSE chart.
    pub mse: Rect,
    /// The new tasks, in the MSE chart's place when there are any.
    pub new_tasks: Rect,
    /// Balanced-steps chart (or MSE per class).
    pub steps: Rect,
    /// Event log.
    pub log: Rect,
}

/// Lines the heat map of `tasks` tasks takes at the foot of `column` (borders included): 0
/// when there is none, or when it would need more than half of the height or the whole
/// width.
pub fn heat_map_height(tasks: usize, tasks_per_line: usize, column: Rect) -> u16 {
    let (lines, columns) = (tasks.div_ceil(tasks_per_line.max(1)) + 2, 2 * tasks + 3);
    if tasks == 0 || lines > usize::from(column.height / 2) || columns > usize::from(column.width) {
        0
    } else {
        lines as u16
    }
}

/// The layout of a screen of size `area` (at least [`MIN_WIDTH`] × [`MIN_HEIGHT`]).
pub fn areas(area: Rect, content: Content, shown: Shown) -> Areas {
    let [header, body, footer] = Layout::vertical([
        Constraint::Length(HEADER_ROWS),
        Constraint::Min(0),
        Constraint::Length(FOOTER_ROWS),
    ])
    .areas(area);
    let mut a = Areas {
        header,
        footer,
        ..Areas::default()
    };
    if is_wide((area.width, area.height)) {
        let width = match shown.side {
            Some(Side::Clusters) => clusters_width(area.width),
            Some(Side::Runs) => RUNS_WIDTH,
            None => 0,
        };
        let [side, right] =
            Layout::horizontal([Constraint::Length(width), Constraint::Min(0)]).areas(body);
        place_side(&mut a, side, shown.side, content);
        // About 3/11 of the column for the log (at least 5 rows), the rest for the charts.
        let log_height = if shown.log {
            (right.height * 3 / 11).max(5)
        } else {
            0
        };
        let [charts, log] =
            Layout::vertical([Constraint::Min(0), Constraint::Length(log_height)]).areas(right);
        a.log = log;
        place_charts(&mut a, charts, content);
    } else if shown.side.is_some() {
        place_side(&mut a, body, shown.side, content);
    } else if shown.log {
        a.log = body;
    } else {
        place_charts(&mut a, body, content);
    }
    a
}

/// The trace above, the MSE (or the new tasks) and balanced-steps charts side by side
/// below, halves of `area`.
fn place_charts(a: &mut Areas, area: Rect, content: Content) {
    let [trace, charts] =
        Layout::vertical([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
    let [mse, steps] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(charts);
    (a.trace, a.steps) = (trace, steps);
    if content.new_tasks {
        a.new_tasks = mse;
    } else {
        a.mse = mse;
    }
}

/// The side panel into `area`: the runs table, or the clusters stacked.
fn place_side(a: &mut Areas, area: Rect, side: Option<Side>, content: Content) {
    match side {
        Some(Side::Runs) => a.runs = area,
        Some(Side::Clusters) => {
            // Borders, a header row and one row per true class.
            let contingency_height = if content.true_classes > 0 {
                content.true_classes as u16 + 3
            } else {
                0
            };
            let heat_map = heat_map_height(content.heat_map_tasks, content.tasks_per_line, area);
            [a.contingency, a.tasks, a.coclustering] = Layout::vertical([
                Constraint::Length(contingency_height),
                Constraint::Min(5),
                Constraint::Length(heat_map),
            ])
            .areas(area);
        }
        None => {}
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
pub fn viewport((width, height): (u16, u16), content: Content, shown: Shown) -> Viewport {
    let a = areas(Rect::new(0, 0, width, height), content, shown);
    Viewport {
        // Borders and the header row.
        task_rows: a.tasks.height.saturating_sub(3) as usize,
        log_rows: a.log.height.saturating_sub(2) as usize,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONTENT: Content = Content {
        true_classes: 3,
        heat_map_tasks: 10,
        tasks_per_line: 2,
        new_tasks: false,
    };

    #[test]
    fn a_wide_screen_tiles_side_column_charts_and_log() {
        let shown = Shown::default_for((120, 36));
        let a = areas(Rect::new(0, 0, 120, 36), CONTENT, shown);
        assert_eq!(a.contingency.y, 2, "below the 2 header rows");
        assert_eq!(a.contingency.height, 6, "borders, header, 3 classes");
        assert_eq!(a.coclustering.height, 7, "5 lines of two tasks and borders");
        assert_eq!(a.tasks.height, 32 - 6 - 7, "the rest of the side column");
        assert_eq!(a.trace.x, CLUSTERS_WIDTH);
        assert_eq!(a.log.y + a.log.height, 34);
        assert_eq!(a.footer.y + a.footer.height, 36);
        let big = Content {
            heat_map_tasks: 100,
            ..CONTENT
        };
        assert_eq!(
            areas(Rect::new(0, 0, 120, 36), big, shown)
                .coclustering
                .height,
            0
        );
        let plain = Content {
            tasks_per_line: 1,
            ..CONTENT
        };
        assert_eq!(
            areas(Rect::new(0, 0, 120, 36), plain, shown)
                .coclustering
                .height,
            12
        );
    }

    #[test]
    fn the_clusters_column_grows_with_a_wide_terminal() {
        let at = |width, height| {
            let size = (width, height);
            areas(
                Rect::new(0, 0, width, height),
                CONTENT,
                Shown::default_for(size),
            )
        };
        assert_eq!(at(120, 36).tasks.width, 48);
        assert_eq!(at(160, 48).tasks.width, 53);
        assert_eq!(at(200, 60).tasks.width, 66);
        assert_eq!(at(300, 60).tasks.width, CLUSTERS_MAX_WIDTH);
        // A heat map of 26 tasks needs 55 columns: too wide at 120, shown at 200.
        let many = Content {
            heat_map_tasks: 26,
            ..CONTENT
        };
        let heat_map = |width, height| {
            let shown = Shown::default_for((width, height));
            areas(Rect::new(0, 0, width, height), many, shown).coclustering
        };
        assert_eq!(heat_map(120, 36).height, 0);
        assert_eq!(heat_map(200, 60).height, 13 + 2);
    }

    #[test]
    fn at_80_by_24_every_chart_keeps_six_rows_of_plot() {
        let shown = Shown::default_for((80, 24));
        assert_eq!(
            shown,
            Shown {
                side: None,
                log: false
            }
        );
        let a = areas(Rect::new(0, 0, 80, 24), CONTENT, shown);
        for chart in [a.trace, a.mse, a.steps] {
            assert!(
                chart.height >= MIN_PLOT_ROWS + CHART_FRAME_ROWS,
                "{chart:?}"
            );
        }
        assert_eq!(a.tasks.height, 0, "the clusters are folded away");
        let with_new = Content {
            new_tasks: true,
            ..CONTENT
        };
        let b = areas(Rect::new(0, 0, 80, 24), with_new, shown);
        assert_eq!((b.new_tasks, b.mse), (a.mse, Rect::default()));
        // Shown on request, the clusters take the charts' place.
        let clusters = Shown {
            side: Some(Side::Clusters),
            log: false,
        };
        let a = areas(Rect::new(0, 0, 80, 24), CONTENT, clusters);
        assert_eq!((a.trace.height, a.tasks.width), (0, 80));
        assert_eq!(
            viewport((80, 24), CONTENT, clusters).task_rows,
            20 - 6 - 7 - 3
        );
        let log = Shown {
            side: None,
            log: true,
        };
        assert_eq!(viewport((80, 24), CONTENT, log).log_rows, 18);
    }
}
