//! MSE-improvement panel, in percent as everywhere (`(MSE_STL − MSE) / MSE_STL`,
//! docs/model.md §7, §8): for the pendulum SCMTL and MCMTL over STL per policy iteration;
//! for the regression scenario, one fit, a bar per method and true class (classes
//! without tasks left out), no policy-iteration axis. A transitions file's tasks have no
//! reference Q-function (it would take their simulator), so the panel says so instead.

use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::Style;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Chart, Paragraph};

use crate::dashboard::config::Scenario;
use crate::dashboard::runs::percent;
use crate::dashboard::snapshot::Snapshot;
use crate::rl::Method;
use crate::ui::app::App;
use crate::ui::panels::chart::{
    METHOD_NAMES, Scale, drawable, iteration_scale, line, render_empty, with_legend, y_labels,
};

/// Why a transitions file has no MSE (the panel then names the file's feature map).
pub const NO_REFERENCE: &str =
    "no MSE on file tasks: it needs their true Q-functions, which take a simulator";

/// Renders the panel into `area`.
pub fn render(frame: &mut Frame, area: Rect, app: &App) {
    if area.height == 0 {
        return;
    }
    let regression = app
        .snapshot
        .as_ref()
        .is_some_and(|s| s.config.scenario == Scenario::Regression);
    let titles = if regression {
        (" MSE improvement vs STL per class ", " MSE vs STL ")
    } else {
        (" MSE improvement vs STL (%) ", " MSE vs STL (%) ")
    };
    let file = app
        .snapshot
        .as_ref()
        .is_some_and(|s| s.config.source.is_some());
    // A file's tasks have no MSE lines to tell apart.
    let methods: &[Method] = if file {
        &[]
    } else {
        &[Method::Scmtl, Method::Mcmtl]
    };
    let legend: Vec<(&str, Style)> = methods
        .iter()
        .map(|m| (METHOD_NAMES[m.index()], app.theme.method(m.index())))
        .collect();
    let inner = with_legend(frame, area, titles, &legend);
    let Some(s) = &app.snapshot else {
        render_empty(frame, inner, app);
        return;
    };
    if let Some(f) = &s.config.source {
        let text = vec![
            Line::raw(NO_REFERENCE),
            Line::raw(""),
            Line::raw(format!(
                "A {} · k {} · d {} · γ {}",
                f.actions, f.state_dim, f.dim, f.gamma
            )),
            Line::raw(feature_line(&f.features, inner.width)),
        ];
        frame.render_widget(
            Paragraph::new(text).wrap(ratatui::widgets::Wrap { trim: true }),
            inner,
        );
        return;
    }
    if regression {
        render_bars(frame, inner, app, s);
    } else {
        render_lines(frame, inner, app, s);
    }
}

/// `φ <feature map>`; a features file's path gives way to its file name where the whole
/// line would not fit in `width` columns (a path broken across lines reads badly).
fn feature_line(features: &str, width: u16) -> String {
    let whole = format!("φ {features}");
    if whole.chars().count() <= usize::from(width) {
        return whole;
    }
    let (path, rest) = match features.split_once(" (") {
        Some((path, rest)) => (path, format!(" ({rest}")),
        None => (features, String::new()),
    };
    let name = std::path::Path::new(path)
        .file_name()
        .map_or(path.to_string(), |n| n.to_string_lossy().into_owned());
    format!("φ {name}{rest}")
}

/// The pendulum's lines, one point per policy iteration.
fn render_lines(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    if s.mse_improvement.is_empty() {
        render_empty(frame, area, app);
        return;
    }
    let series: Vec<Vec<(f64, f64)>> = [
        |i: &crate::dashboard::snapshot::Improvement| i.scmtl,
        |i: &crate::dashboard::snapshot::Improvement| i.mcmtl,
    ]
    .iter()
    .map(|value| {
        drawable(
            s.mse_improvement
                .iter()
                .map(|i| (i.iteration as f64, 100.0 * value(i))),
        )
    })
    .collect();
    let plot_rows = area.height.saturating_sub(2);
    let y = Scale::of(
        series.iter().flatten().map(|p| p.1).chain([0.0]),
        y_labels(plot_rows),
        false,
    );
    let x = iteration_scale(s, area.width);
    let datasets = series
        .iter()
        .zip([Method::Scmtl, Method::Mcmtl])
        .map(|(data, method)| line(data, app.theme.method(method.index())))
        .collect();
    frame.render_widget(
        Chart::new(datasets)
            .legend_position(None)
            .x_axis(x.axis("policy iteration"))
            .y_axis(y.axis("")),
        area,
    );
}

/// The regression's bars: for each true class with tasks, a row per method, the bar's
/// length the improvement's share of the largest one (a loss drawn in `░`).
fn render_bars(frame: &mut Frame, area: Rect, app: &App, s: &Snapshot) {
    let classes: Vec<_> = s.class_mse.iter().filter(|c| c.tasks > 0).collect();
    if classes.is_empty() {
        render_empty(frame, area, app);
        return;
    }
    let rows: Vec<(usize, Method, f64)> = classes
        .iter()
        .flat_map(|c| {
            [(Method::Scmtl, c.scmtl), (Method::Mcmtl, c.mcmtl)]
                .map(|(m, mse)| (c.class, m, (c.stl - mse) / c.stl))
        })
        .collect();
    let largest = rows
        .iter()
        .map(|r| r.2.abs())
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    // "c1 MC " before the bar, " +44.1 %" after it.
    let room = usize::from(area.width).saturating_sub(6 + 9);
    let lines: Vec<Line> = rows
        .iter()
        .map(|&(class, method, value)| {
            let share = if largest > 0.0 && value.is_finite() {
                value.abs() / largest
            } else {
                0.0
            };
            let length = (share * room as f64).round() as usize;
            let bar = if value < 0.0 { "░" } else { "█" }.repeat(length);
            let class_name = if method == Method::Scmtl {
                format!("c{:<2}", class + 1)
            } else {
                "   ".into()
            };
            Line::from(vec![
                Span::styled(class_name, app.theme.class(class)),
                Span::raw(format!("{:<3}", short(method))),
                Span::styled(bar, app.theme.method(method.index())),
                Span::raw(format!(" {}", percent(value))),
            ])
        })
        .collect();
    frame.render_widget(Paragraph::new(lines), area);
}

/// `SC` or `MC`.
fn short(method: Method) -> &'static str {
    let name = METHOD_NAMES[method.index()];
    name.strip_suffix("MTL").unwrap_or(name)
}

#[cfg(test)]
mod tests {
    use super::feature_line;

    #[test]
    fn a_features_path_gives_way_to_its_file_name_when_the_line_is_too_wide() {
        let features = "assets/lagoudakis-parr-features.json (9 centres)";
        assert_eq!(feature_line(features, 80), format!("φ {features}"));
        assert_eq!(
            feature_line(features, 34),
            "φ lagoudakis-parr-features.json (9 centres)"
        );
        assert_eq!(
            feature_line("rbf G 3 (81 centres)", 10),
            "φ rbf G 3 (81 centres)"
        );
    }
}
