//! Co-clustering panel: the task × task heat map of `P_ij` from the last MCMTL fit's kept
//! draws (docs/model.md §10.5), tasks ordered by the point partition, shades from black
//! (`P = 0`) to white (`P = 1`). Two task rows share one terminal row (`▀`: the upper
//! half is row i, the lower row i + 1), so M tasks need ⌈M/2⌉ lines and 2M columns.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Paragraph};

use crate::dashboard::snapshot::Snapshot;
use crate::ui::theme::class_colour;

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

/// Renders the heat map into `area` (nothing when the snapshot has no matrix yet).
pub fn render(frame: &mut Frame, area: Rect, snapshot: &Snapshot) {
    let p = &snapshot.co_clustering;
    if p.is_empty() || area.height < 3 {
        return;
    }
    let order = order(&snapshot.partition);
    let value = |i: usize, j: usize| p[order[i]][order[j]];
    let m = order.len();
    let lines: Vec<Line> = (0..m)
        .step_by(2)
        .map(|i| {
            let class = snapshot.partition[order[i]];
            let mut spans = vec![Span::styled("▌", Style::new().fg(class_colour(class)))];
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
    let title = " Co-clustering P_ij (by partition) ";
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::config::RunConfig;
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    fn empty() -> Snapshot {
        let (config, seed) = RunConfig::default().validate().unwrap();
        Snapshot::new(seed, config, Vec::new())
    }

    fn snapshot() -> Snapshot {
        let mut s = empty();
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
        assert_eq!(heat_map_height(m, area), 4);
        assert_eq!(heat_map_height(m, Rect::new(0, 0, 8, 20)), 0);
        assert_eq!(heat_map_height(m, Rect::new(0, 0, 48, 7)), 0);
        assert_eq!(heat_map_height(empty().co_clustering.len(), area), 0);
    }

    #[test]
    fn cells_are_shaded_by_probability_in_partition_order() {
        let s = snapshot();
        let mut terminal = Terminal::new(TestBackend::new(12, 4)).unwrap();
        terminal.draw(|f| render(f, f.area(), &s)).unwrap();
        let buffer = terminal.backend().buffer();
        // Order: tasks 0, 2 (class 0), then 1. Line 1 holds rows 0 and 2 of P; line 2 row 1.
        let cell = |x: u16, y: u16| &buffer[(x, y)];
        assert_eq!(cell(1, 1).symbol(), "▌");
        assert_eq!(cell(1, 1).fg, class_colour(0));
        assert_eq!(cell(1, 2).fg, class_colour(1));
        // Column of task 2 (second), first line: P_02 above, P_22 below.
        assert_eq!(cell(4, 1).fg, shade(0.75));
        assert_eq!(cell(4, 1).bg, shade(1.0));
        // Column of task 1 (third): P_01 above, P_21 below; second line: P_11.
        assert_eq!(cell(6, 1).fg, shade(0.0));
        assert_eq!(cell(6, 1).bg, shade(0.25));
        assert_eq!(cell(6, 2).fg, shade(1.0));
        assert_eq!(cell(6, 2).bg, Color::Reset);
    }
}
