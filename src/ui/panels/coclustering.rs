//! Co-clustering panel: the task × task heat map of `P_ij` from the last MCMTL fit's kept
//! draws (docs/model.md §10.5), tasks ordered by the point partition, shades from black
//! (`P = 0`) to white (`P = 1`). Two task rows share one terminal row (`▀`: the upper
//! half is row i, the lower row i + 1), so M tasks need ⌈M/2⌉ lines and 2M columns. The
//! bar on the left gives each row's class under its matched label, in the class colours
//! of every other view. Without colour (`NO_COLOR`) a task takes a line, P is drawn as
//! ` ░▒▓█` and the bar as the label's number.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::ui::app::App;

/// Task indices sorted by their class in the point partition, then by index.
pub fn order(partition: &[usize]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..partition.len()).collect();
    order.sort_by_key(|&t| (partition[t], t));
    order
}

/// The grey of a probability: the 24-step ramp of the 256-colour palette (232 black … 255
/// white).
pub fn shade(p: f64) -> Color {
    Color::Indexed(232 + (p.clamp(0.0, 1.0) * 23.0).round() as u8)
}

/// The shade character of a probability, for plain text: ` ░▒▓█` from 0 to 1.
pub fn shade_char(p: f64) -> char {
    [' ', '░', '▒', '▓', '█'][(p.clamp(0.0, 1.0) * 4.0).round() as usize]
}

/// Renders the heat map into `area` (nothing when the snapshot has no matrix yet).
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let Some(snapshot) = &app.snapshot else {
        return;
    };
    let p = &snapshot.co_clustering;
    if p.is_empty() || area.height < 3 || snapshot.partition.len() != p.len() {
        return;
    }
    let order = order(&snapshot.partition);
    let labels = snapshot.partition_labels();
    let label = |i: usize| {
        let raw = snapshot.partition[order[i]];
        labels.get(raw).copied().unwrap_or(raw)
    };
    let value = |i: usize, j: usize| p[order[i]][order[j]];
    let m = order.len();
    let title = " Co-clustering P_ij (by partition) ";
    if !app.theme.colour {
        let lines: Vec<Line> = (0..m)
            .map(|i| {
                let mut text = format!("{}", (label(i) + 1) % 10);
                text.extend((0..m).flat_map(|j| [shade_char(value(i, j)); 2]));
                Line::raw(text)
            })
            .collect();
        frame.render_widget(
            Paragraph::new(lines).block(Block::bordered().title(title)),
            area,
        );
        return;
    }
    let lines: Vec<Line> = (0..m)
        .step_by(2)
        .map(|i| {
            let mut spans = vec![Span::styled("▌", app.theme.class(label(i)))];
            for j in 0..m {
                let upper = shade(value(i, j));
                let lower = if i + 1 < m {
                    shade(value(i + 1, j))
                } else {
                    Color::Reset
                };
                spans.push(Span::styled("▀▀", Style::new().fg(upper).bg(lower)));
            }
            Line::from(spans)
        })
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::snapshot::Snapshot;
    use crate::dashboard::snapshot::tests::sample;
    use crate::ui::app::{Message, Mode};
    use crate::ui::theme::Theme;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn empty() -> Snapshot {
        let mut s = sample();
        s.co_clustering.clear();
        s.partition.clear();
        s
    }

    /// Three tasks, true classes 1 0 1; partition 0 1 0 (raw), so raw class 0 is matched
    /// to c2 and raw class 1 to c1.
    fn snapshot() -> Snapshot {
        let mut s = empty();
        let task = s.tasks[0].clone();
        s.tasks = [1, 0, 1]
            .map(|true_class| crate::dashboard::snapshot::TaskRecord {
                true_class,
                ..task.clone()
            })
            .to_vec();
        s.partition = vec![0, 1, 0];
        s.co_clustering = vec![
            vec![1.0, 0.0, 0.75],
            vec![0.0, 1.0, 0.25],
            vec![0.75, 0.25, 1.0],
        ];
        s
    }

    #[test]
    fn tasks_are_ordered_by_class_and_shades_span_the_grey_ramp() {
        assert_eq!(order(&[1, 0, 1, 0]), [1, 3, 0, 2]);
        assert_eq!(shade(0.0), Color::Indexed(232));
        assert_eq!(shade(1.0), Color::Indexed(255));
        assert_eq!(shade(0.5), Color::Indexed(244));
        use crate::ui::layout::heat_map_height;
        let area = Rect::new(0, 0, 48, 20);
        let m = snapshot().co_clustering.len();
        assert_eq!(heat_map_height(m, 2, area), 4);
        assert_eq!(heat_map_height(m, 2, Rect::new(0, 0, 8, 20)), 0);
        assert_eq!(heat_map_height(m, 2, Rect::new(0, 0, 48, 7)), 0);
        assert_eq!(heat_map_height(empty().co_clustering.len(), 2, area), 0);
        assert_eq!(shade_char(0.0), ' ');
        assert_eq!(shade_char(0.6), '▒');
        assert_eq!(shade_char(1.0), '█');
    }

    #[test]
    fn cells_are_shaded_by_probability_in_partition_order() {
        let mut app = App::new(Mode::Live);
        app.update(Message::Snapshot(Box::new(snapshot())));
        let mut terminal = Terminal::new(TestBackend::new(12, 4)).unwrap();
        terminal.draw(|f| render(f, f.area(), &app)).unwrap();
        let buffer = terminal.backend().buffer();
        let class_colour = |label| Theme::default().class(label).fg.unwrap();
        // Order: tasks 0, 2 (class 0), then 1. Line 1 holds rows 0 and 2 of P; line 2 row 1.
        let cell = |x: u16, y: u16| &buffer[(x, y)];
        assert_eq!(cell(1, 1).symbol(), "▌");
        // The bar gives matched labels: raw class 0 (tasks 0, 2) is c2, raw 1 is c1.
        assert_eq!(cell(1, 1).fg, class_colour(1));
        assert_eq!(cell(1, 2).fg, class_colour(0));
        // Column of task 2 (second), first line: P_02 above, P_22 below.
        assert_eq!(cell(4, 1).fg, shade(0.75));
        assert_eq!(cell(4, 1).bg, shade(1.0));
        // Column of task 1 (third): P_01 above, P_21 below; second line: P_11.
        assert_eq!(cell(6, 1).fg, shade(0.0));
        assert_eq!(cell(6, 1).bg, shade(0.25));
        assert_eq!(cell(6, 2).fg, shade(1.0));
        assert_eq!(cell(6, 2).bg, Color::Reset);
        // Without colour: one line per task, shade characters, the label's number.
        app.theme = Theme { colour: false };
        let mut terminal = Terminal::new(TestBackend::new(12, 5)).unwrap();
        terminal.draw(|f| render(f, f.area(), &app)).unwrap();
        let lines = crate::ui::panels::tests::text(terminal.backend().buffer());
        assert_eq!(lines[1], "│2██▓▓     │");
        assert_eq!(lines[2], "│2▓▓██░░   │");
        assert_eq!(lines[3], "│1  ░░██   │");
        assert!(
            terminal
                .backend()
                .buffer()
                .content
                .iter()
                .all(|c| c.fg == Color::Reset)
        );
    }
}
