//! Footer: the keys that work now (from the key table, `? help` and `q quit` first, as
//! many as the width holds) and the last message.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::text::Line;
use ratatui::widgets::Paragraph;

use crate::ui::app::App;
use crate::ui::keys::hint_bar;
use crate::ui::theme::Accent;

/// Renders the footer into `area` (2 rows).
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    let alarm = app.message.starts_with("error") || app.message.contains("failed");
    let style = app.theme.accent(if alarm {
        Accent::Alarm
    } else {
        Accent::Message
    });
    let keys = hint_bar(|action| app.works(action), usize::from(area.width));
    frame.render_widget(
        Paragraph::new(vec![
            Line::styled(keys, app.theme.accent(Accent::Quiet)),
            Line::styled(app.message.clone(), style),
        ]),
        area,
    );
}
