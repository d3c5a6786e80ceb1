//! Drawing a chart: its frame, the axes' tick labels, the lines, shades and
//! rings, and the legend strip below the data.

use super::series::{Dash, Rings, Series, Shade};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;

/// Labels for ticks over `range`: the decimals its size needs (a range of
/// 0.1 gets two, of 100 none), and no "−0".
fn tick_formatter(range: &Range<f64>) -> impl Fn(&f64) -> String + use<> {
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

/// What frames the lines of a chart.
pub(super) struct Frame<'a> {
    pub(super) title: &'a str,
    pub(super) size: (u32, u32),
    pub(super) x: Range<f64>,
    pub(super) y: Range<f64>,
    pub(super) x_desc: &'a str,
    pub(super) y_desc: &'a str,
    /// Mark the start (circle) and end (cross) of every series.
    pub(super) mark_ends: bool,
    pub(super) shade: Option<Shade<'a>>,
    pub(super) rings: Option<Rings<'a>>,
}

/// Height of the legend strip for `n` entries, px (three to a row).
pub(super) fn legend_height(n: usize) -> u32 {
    (n.div_ceil(3) as u32) * 24 + 12
}

/// Text for an SVG: XML forbids control characters, so each becomes U+FFFD.
fn svg_text(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { '\u{fffd}' } else { c })
        .collect()
}

pub(super) fn line_chart(frame: Frame<'_>, series: &[Series<'_>]) -> Result<String, String> {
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
}
