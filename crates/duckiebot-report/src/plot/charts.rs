//! The two kinds of picture: trajectories (equal aspect, ends marked) and
//! quantities against time (spans shaded).

use super::draw::{Frame, legend_height, line_chart};
use super::series::{Rings, Series, Shade};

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
    use crate::plot::series::Dash;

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
