//! SVG pictures (plotters): trajectories with equal aspect, quantities
//! against time. Readable by rule: a fixed colour-blind-safe palette
//! (Okabe & Ito) with line styles that differ too, tick labels with as many
//! decimals as the axis's range needs (never "−0.0"), fonts of 12.9 px and
//! more on a 720 px picture, the legend in a strip of its own below the
//! data, units on every axis.

mod charts;
mod draw;
mod series;

pub use charts::{against_time, time_plot, trajectories, trajectories_with};
pub use series::{PALETTE, Rings, Series, Shade, ellipse};
