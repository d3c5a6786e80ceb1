//! What a plot is made of: the palette, line styles, series (the truth's
//! among them), shaded spans, and rings (covariance ellipses).

use plotters::prelude::*;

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
    /// The legend's text.
    pub label: &'a str,
    /// The points (x, y).
    pub points: Vec<(f64, f64)>,
    /// The colour.
    pub color: RGBColor,
    /// Stroke width, px.
    pub width: u32,
    /// Solid or dashed.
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
    /// The legend's text.
    pub label: &'a str,
    /// The spans shaded, on the x axis.
    pub spans: &'a [(f64, f64)],
}

/// Closed curves drawn thin (covariance ellipses), with one legend entry.
pub struct Rings<'a> {
    /// The legend's text.
    pub label: &'a str,
    /// The colour.
    pub color: RGBColor,
    /// Each ring's points.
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
