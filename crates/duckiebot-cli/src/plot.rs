//! SVG pictures (plotters): trajectories with equal aspect, quantities
//! against time. Readable by rule: a fixed colour-blind-safe palette
//! (Okabe & Ito) with line styles that differ too, tick labels with as many
//! decimals as the axis's range needs (never "−0.0"), fonts of 12.9 px and
//! more on a 720 px picture, the legend in a strip of its own below the
//! data, units on every axis.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// Okabe & Ito's qualitative palette, distinct for colour-blind readers:
/// blue, vermillion, bluish green, orange, reddish purple, sky blue, black.
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(230, 159, 0),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

/// How a line is drawn.
#[derive(Clone, Copy, PartialEq, Eq, Debug, Default)]
pub enum Dash {
    #[default]
    Solid,
    Dashed,
    Dotted,
}

/// One line of a plot.
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub color: RGBColor,
    /// Stroke width, px.
    pub width: u32,
    pub dash: Dash,
}

impl<'a> Series<'a> {
    /// The `k`-th series of a picture: the palette's `k`-th colour, and
    /// solid, dashed and dotted lines in turn.
    pub fn nth(k: usize, label: &'a str, points: Vec<(f64, f64)>) -> Self {
        Self {
            label,
            points,
            color: PALETTE[k % PALETTE.len()],
            width: 2,
            dash: [Dash::Solid, Dash::Dashed, Dash::Dotted][k % 3],
        }
    }
}

impl<'a> Series<'a> {
    /// The truth: wide and light grey, under the lines drawn over it.
    pub fn truth(label: &'a str, points: Vec<(f64, f64)>) -> Self {
        Self {
            label,
            points,
            color: RGBColor(170, 170, 170),
            width: 6,
            dash: Dash::Solid,
        }
    }
}

/// Stretches of time shaded on a time plot, with their legend label.
pub struct Shade<'a> {
    pub label: &'a str,
    pub spans: &'a [(f64, f64)],
}

/// Labels for ticks over `range`: the decimals its size needs (a range of
/// 0.1 gets two, of 100 none), and no "−0".
pub fn tick_formatter(range: &Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let span = (range.end - range.start).abs().max(1e-12);
    // plotters puts about ten ticks on an axis.
    let decimals = (-(span / 10.0).log10().floor()).clamp(0.0, 9.0) as usize;
    move |v: &f64| {
        let s = format!("{:.*}", decimals, v);
        // "-0.00" and its kin are zero.
        if s.trim_start_matches('-')
            .bytes()
            .all(|b| b == b'0' || b == b'.')
        {
            s.trim_start_matches('-').to_owned()
        } else {
            s
        }
    }
}

/// Closed curves drawn thin (covariance ellipses), with one legend entry.
pub struct Rings<'a> {
    pub label: &'a str,
    pub color: RGBColor,
    pub rings: Vec<Vec<(f64, f64)>>,
}

/// The ellipse of `k`σ of a 2×2 covariance (m²) about (x, y): 48 points.
pub fn ellipse(x: f64, y: f64, cov: [[f64; 2]; 2], k: f64) -> Vec<(f64, f64)> {
    let (a, b, c) = (cov[0][0], cov[0][1], cov[1][1]);
    let mean = 0.5 * (a + c);
    let half = (0.25 * (a - c) * (a - c) + b * b).sqrt();
    let (l1, l2) = ((mean + half).max(0.0), (mean - half).max(0.0));
    let angle = 0.5 * (2.0 * b).atan2(a - c);
    let (s, co) = angle.sin_cos();
    (0..=48)
        .map(|i| {
            let t = i as f64 / 48.0 * std::f64::consts::TAU;
            let (u, v) = (k * l1.sqrt() * t.cos(), k * l2.sqrt() * t.sin());
            (x + co * u - s * v, y + s * u + co * v)
        })
        .collect()
}

/// What frames the lines of a chart.
struct Frame<'a> {
    title: &'a str,
    size: (u32, u32),
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &'a str,
    y_desc: &'a str,
    /// Mark the start (circle) and end (cross) of every series.
    mark_ends: bool,
    shade: Option<Shade<'a>>,
    rings: Option<Rings<'a>>,
}

/// Height of the legend strip for `n` entries, px (three to a row).
fn legend_height(n: usize) -> u32 {
    (n.div_ceil(3) as u32) * 24 + 12
}

/// Text for an SVG: XML forbids control characters, so each becomes U+FFFD.
fn svg_text(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { '\u{fffd}' } else { c })
        .collect()
}

fn line_chart(frame: Frame<'_>, series: &[Series<'_>]) -> Result<String, String> {
    let title = svg_text(frame.title);
    let frame = Frame {
        title: &title,
        ..frame
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, frame.size).into_drawing_area();
        draw(&root, frame, series).map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn style(s: &Series<'_>) -> ShapeStyle {
    s.color.stroke_width(s.width)
}

fn draw(
    root: &DrawingArea<SVGBackend<'_>, Shift>,
    frame: Frame<'_>,
    series: &[Series<'_>],
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    root.fill(&WHITE)?;
    let entries = series.len()
        + usize::from(frame.shade.as_ref().is_some_and(|s| !s.spans.is_empty()))
        + usize::from(frame.rings.as_ref().is_some_and(|r| !r.rings.is_empty()))
        + if frame.mark_ends { 2 } else { 0 };
    let (plot, legend) = root.split_vertically(frame.size.1 - legend_height(entries));
    let (x_fmt, y_fmt) = (tick_formatter(&frame.x), tick_formatter(&frame.y));
    let mut chart = ChartBuilder::on(&plot)
        .caption(frame.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(frame.x.clone(), frame.y.clone())?;
    chart
        .configure_mesh()
        .x_desc(frame.x_desc)
        .y_desc(frame.y_desc)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.08))
        .draw()?;
    let shade_color = RGBColor(240, 228, 66).mix(0.35);
    if let Some(shade) = &frame.shade {
        let (y0, y1) = (frame.y.start, frame.y.end);
        chart.draw_series(
            shade
                .spans
                .iter()
                .map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], shade_color.filled())),
        )?;
    }
    for s in series {
        let st = style(s);
        let points = s.points.iter().copied();
        match s.dash {
            Dash::Solid => {
                chart.draw_series(LineSeries::new(points, st))?;
            }
            Dash::Dashed => {
                chart.draw_series(DashedLineSeries::new(points, 10, 6, st))?;
            }
            Dash::Dotted => {
                chart.draw_series(DashedLineSeries::new(points, 2, 5, st))?;
            }
        }
        if frame.mark_ends
            && let (Some(&start), Some(&end)) = (s.points.first(), s.points.last())
        {
            let mark = s.color.stroke_width(2);
            chart.draw_series([Circle::new(start, 6, mark)])?;
            chart.draw_series([Cross::new(end, 7, mark)])?;
        }
    }
    if let Some(r) = &frame.rings {
        for ring in &r.rings {
            chart.draw_series(LineSeries::new(
                ring.iter().copied(),
                r.color.stroke_width(1),
            ))?;
        }
    }
    // The legend, below the data: three entries to a row.
    let mut entries: Vec<(&str, Mark)> = series
        .iter()
        .map(|s| (s.label, Mark::Line(style(s), s.dash)))
        .collect();
    if let Some(shade) = frame.shade.as_ref().filter(|s| !s.spans.is_empty()) {
        entries.push((shade.label, Mark::Shade(shade_color)));
    }
    if let Some(r) = frame.rings.as_ref().filter(|r| !r.rings.is_empty()) {
        entries.push((r.label, Mark::Line(r.color.stroke_width(1), Dash::Solid)));
    }
    if frame.mark_ends {
        entries.extend([("start", Mark::Start), ("end", Mark::End)]);
    }
    let column = (frame.size.0 as i32 - 32) / 3;
    for (k, (label, mark)) in entries.into_iter().enumerate() {
        let (x, y) = (16 + (k as i32 % 3) * column, 16 + (k as i32 / 3) * 24);
        draw_mark(&legend, mark, (x, y))?;
        legend.draw(&Text::new(
            label.to_owned(),
            (x + 36, y - 8),
            ("sans-serif", 16).into_font().color(&BLACK),
        ))?;
    }
    root.present()
}

/// What a legend entry shows.
#[derive(Clone, Copy)]
enum Mark {
    Line(ShapeStyle, Dash),
    Shade(RGBAColor),
    Start,
    End,
}

/// A legend entry's sample, 28 px wide from (x, y).
fn draw_mark(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    mark: Mark,
    (x, y): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<std::io::Error>> {
    let black = BLACK.stroke_width(2);
    match mark {
        Mark::Line(st, dash) => {
            let pieces: Vec<(i32, i32)> = match dash {
                Dash::Solid => vec![(0, 28)],
                Dash::Dashed => vec![(0, 10), (16, 26)],
                Dash::Dotted => (0..28).step_by(7).map(|a| (a, a + 2)).collect(),
            };
            for (a, b) in pieces {
                area.draw(&PathElement::new(vec![(x + a, y), (x + b, y)], st))?;
            }
            Ok(())
        }
        Mark::Shade(c) => area.draw(&Rectangle::new([(x, y - 7), (x + 28, y + 7)], c.filled())),
        Mark::Start => area.draw(&Circle::new((x + 14, y), 6, black)),
        Mark::End => area.draw(&Cross::new((x + 14, y), 7, black)),
    }
}

/// The paths of `series` (x, y in metres) on one chart, x and y on the
/// same scale, start and end of each marked. Returns the SVG text.
pub fn trajectories(title: &str, series: &[Series<'_>]) -> Result<String, String> {
    trajectories_with(title, series, None)
}

/// [`trajectories`] with `rings` (covariance ellipses) drawn over them.
pub fn trajectories_with(
    title: &str,
    series: &[Series<'_>],
    rings: Option<Rings<'_>>,
) -> Result<String, String> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in series.iter().flat_map(|s| s.points.iter()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal aspect: a square data window on a square plotting area.
    let half = 0.55 * (x1 - x0).max(y1 - y0).max(0.1);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let frame = Frame {
        title,
        size: (720, 740 + legend_height(series.len() + 3)),
        x: (cx - half)..(cx + half),
        y: (cy - half)..(cy + half),
        x_desc: "x (m)",
        y_desc: "y (m)",
        mark_ends: true,
        shade: None,
        rings,
    };
    line_chart(frame, series)
}

/// Lines of `series` against time (s), y in `y_desc` (with its unit), the
/// spans of `shade` shaded. The y range covers the data (and 0 when
/// `from_zero`).
pub fn against_time(title: &str, y_desc: &str, series: &[Series<'_>]) -> Result<String, String> {
    time_plot(title, y_desc, series, None, true)
}

/// See [`against_time`].
pub fn time_plot(
    title: &str,
    y_desc: &str,
    series: &[Series<'_>],
    shade: Option<Shade<'_>>,
    from_zero: bool,
) -> Result<String, String> {
    let points = || series.iter().flat_map(|s| s.points.iter());
    let (mut t0, mut t1) = (f64::MAX, f64::MIN);
    let (mut y0, mut y1) = if from_zero {
        (0.0, 0.0)
    } else {
        (f64::MAX, f64::MIN)
    };
    for &(t, y) in points() {
        (t0, t1, y0, y1) = (t0.min(t), t1.max(t), y0.min(y), y1.max(y));
    }
    if t0 > t1 {
        (t0, t1) = (0.0, 1.0);
    }
    if y0 > y1 {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = 0.08 * (y1 - y0).max(1e-3);
    let frame = Frame {
        title,
        size: (800, 420 + legend_height(series.len() + 1)),
        x: t0..(t1.max(t0 + 1e-3)),
        y: (if from_zero && y0 >= 0.0 {
            0.0
        } else {
            y0 - pad
        })..(y1 + pad),
        x_desc: "t (s)",
        y_desc,
        mark_ends: false,
        shade,
        rings: None,
    };
    line_chart(frame, series)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tick labels with the decimals the axis needs, never "-0".
    #[test]
    fn tick_labels_have_the_decimals_the_range_needs_and_no_minus_zero() {
        let f = tick_formatter(&(-0.05..0.1));
        assert_eq!(
            (f(&-0.0), f(&-0.001), f(&0.05)),
            ("0.00".into(), "0.00".into(), "0.05".into())
        );
        let f = tick_formatter(&(0.0..1.1));
        assert_eq!((f(&0.5), f(&-0.04)), ("0.5".into(), "0.0".into()));
        let f = tick_formatter(&(0.0..103.0));
        assert_eq!((f(&50.0), f(&-0.2)), ("50".into(), "0".into()));
    }

    /// A picture has its title, both axes' labels with units and every
    /// series' legend entry, a dashed series drawn dashed, in fonts of 12 px
    /// or more (plotters writes 0.806 of the size asked).
    #[test]
    fn a_picture_labels_its_axes_and_series_legibly() {
        let series = [
            Series::nth(0, "left wheel", vec![(0.0, 1.0), (1.0, 2.0)]),
            Series::nth(1, "right wheel", vec![(0.0, -1.0), (1.0, 0.5)]),
        ];
        let spans = [(0.2, 0.4)];
        let shade = Shade {
            label: "slip",
            spans: &spans,
        };
        let svg = time_plot("speeds", "φ̇ (rad/s)", &series, Some(shade), false).unwrap();
        for text in [
            "speeds",
            "t (s)",
            "φ̇ (rad/s)",
            "left wheel",
            "right wheel",
            "slip",
        ] {
            assert!(svg.contains(text), "no {text}");
        }
        // The dashed line is dozens of dashes where a solid one is one line.
        let solid = [
            Series::nth(0, "left wheel", vec![(0.0, 1.0), (1.0, 2.0)]),
            Series {
                dash: Dash::Solid,
                ..Series::nth(1, "right wheel", vec![(0.0, -1.0), (1.0, 0.5)])
            },
        ];
        let plain = time_plot("speeds", "φ̇ (rad/s)", &solid, None, false).unwrap();
        let (dashed, lines) = (
            svg.matches("<polyline").count(),
            plain.matches("<polyline").count(),
        );
        assert!(
            dashed >= lines + 20,
            "{dashed} polylines against {lines}: not dashed"
        );
        for size in svg.split("font-size=\"").skip(1) {
            let px: f64 = size.split('"').next().unwrap().parse().unwrap();
            assert!(px >= 12.0, "font of {px} px");
        }
    }
}
