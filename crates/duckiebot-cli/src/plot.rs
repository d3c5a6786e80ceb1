//! SVG pictures (plotters): trajectories with equal aspect, errors against
//! time.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// One line of a plot.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Stroke width, px.
    pub width: u32,
}

/// Axis labels without "-0.0".
fn tick(v: &f64) -> String {
    format!("{:.1}", v + 0.0)
}

/// What frames the lines of a chart.
struct Frame<'a> {
    title: &'a str,
    size: (u32, u32),
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &'a str,
    y_desc: &'a str,
    legend: SeriesLabelPosition,
    /// Mark the start (circle) and end (cross) of the first series.
    mark_ends: bool,
}

fn line_chart(frame: Frame<'_>, series: &[Series<'_>]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, frame.size).into_drawing_area();
        draw(&root, frame, series).map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn draw(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    frame: Frame<'_>,
    series: &[Series<'_>],
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(frame.title, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(frame.x, frame.y)?;
    chart
        .configure_mesh()
        .x_desc(frame.x_desc)
        .y_desc(frame.y_desc)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for s in series {
        let style = s.color.stroke_width(s.width);
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), style))?
            .label(s.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    let ends = series.first().map(|s| (s.points.first(), s.points.last()));
    if let (true, Some((Some(&start), Some(&end)))) = (frame.mark_ends, ends) {
        let mark = BLACK.stroke_width(2);
        chart
            .draw_series([Circle::new(start, 6, mark)])?
            .label("start")
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, mark));
        chart
            .draw_series([Cross::new(end, 6, mark)])?
            .label("end")
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, mark));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(frame.legend)
        .draw()?;
    root.present()
}

/// The paths of `series` (x, y in metres) on one chart, x and y on the
/// same scale, start and end of the first marked. Returns the SVG text.
pub fn trajectories(title: &str, series: &[Series<'_>]) -> Result<String, String> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in series.iter().flat_map(|s| s.points.iter()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal aspect: a square data window on a square plotting area.
    let half = 0.62 * (x1 - x0).max(y1 - y0).max(0.1);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let frame = Frame {
        title,
        size: (720, 760),
        x: (cx - half)..(cx + half),
        y: (cy - half)..(cy + half),
        x_desc: "x (m)",
        y_desc: "y (m)",
        legend: SeriesLabelPosition::UpperRight,
        mark_ends: true,
    };
    line_chart(frame, series)
}

/// Lines of `series` against time: x in seconds, y ≥ 0 in `y_desc` units.
pub fn against_time(title: &str, y_desc: &str, series: &[Series<'_>]) -> Result<String, String> {
    let points = || series.iter().flat_map(|s| s.points.iter());
    let t1 = points().map(|p| p.0).fold(0.0f64, f64::max).max(1e-3);
    let y1 = points().map(|p| p.1).fold(0.0f64, f64::max).max(1e-3) * 1.1;
    let frame = Frame {
        title,
        size: (800, 420),
        x: 0.0..t1,
        y: 0.0..y1,
        x_desc: "t (s)",
        y_desc,
        legend: SeriesLabelPosition::UpperLeft,
        mark_ends: false,
    };
    line_chart(frame, series)
}
