//! HTML pages: one self-contained page each (inline SVG, no network), the
//! demo's and `report`'s, from the same pieces.

use duckiebot::RobotParams;
use duckiebot::calibration::{Calibration, Param};

pub(crate) use duckiebot_report::html::{html_text, page_head, table};

/// What the demo's calibration loop found, to show.
pub struct CalibrationPage<'a> {
    /// The simulated (imperfect) robot.
    pub truth: &'a RobotParams,
    /// The nominal robot the odometry believes.
    pub believed: &'a RobotParams,
    /// UMBmark's result.
    pub umbmark: &'a Calibration,
    /// Least squares' result.
    pub least_squares: &'a Calibration,
    /// UMBmark's E_max,syst before and after, m.
    pub umbmark_error: (f64, f64),
    /// Odometry on the square per parameter set: label, final and RMS
    /// error, m.
    pub odometry: &'a [(&'a str, f64, f64)],
    /// The square's trajectories.
    pub square_svg: &'a str,
    /// The dynamic model's square: its trajectories with single-channel
    /// and with quadrature encoders.
    pub chain_svg: &'a str,
    /// The demo's table of every path, method and pairing: path, distance,
    /// method, pairing, final, RMS and largest error.
    pub methods: &'a [Vec<String>],
    /// The dynamic model's runs: scenario, encoders, distance, errors.
    pub dynamic: &'a [Vec<String>],
}

impl CalibrationPage<'_> {
    /// The page.
    pub fn html(&self) -> String {
        let param_row = |name: &str, p: &RobotParams| {
            format!(
                "<tr><td>{name}</td><td>{:.6}</td><td>{:.6}</td><td>{:.5}</td></tr>",
                p.wheel_radius_left,
                p.wheel_radius_right,
                p.baseline()
            )
        };
        let mut html = page_head("duckiebot demo");
        html += &format!(
            "<h1>duckiebot demo: calibration</h1><p>The simulated robot: {}. Its odometry believes the nominal {}.</p>",
            html_text(&self.truth.name),
            html_text(&self.believed.name)
        );
        html += "<h2>Parameters</h2><table><tr><th></th><th>R<sub>l</sub> (m)</th><th>R<sub>r</sub> (m)</th><th>baseline (m)</th></tr>";
        html += &param_row("true", self.truth);
        html += &param_row("nominal (before)", self.believed);
        html += &param_row("after UMBmark", &self.umbmark.params);
        html += &param_row("after least squares", &self.least_squares.params);
        html += "</table><p>Least-squares standard errors: ";
        for e in &self.least_squares.estimates {
            if let Some(s) = e.stderr {
                let unit = if e.unit == "1" { "" } else { e.unit };
                html += &format!("{} ± {:.2e} {unit}; ", e.key(), s);
            }
        }
        html += &format!(
            "</p><h2>UMBmark</h2><p>E<sub>max,syst</sub> {:.1} mm before, {:.1} mm after (5 clockwise and 5 counter-clockwise 4 m squares, driven by the robot's own odometry). E<sub>d</sub> = {:.5}, E<sub>b</sub> = {:.5}.</p>",
            self.umbmark_error.0 * 1e3,
            self.umbmark_error.1 * 1e3,
            self.umbmark.get(Param::Ed).map_or(f64::NAN, |e| e.value),
            self.umbmark.get(Param::Eb).map_or(f64::NAN, |e| e.value)
        );
        html += "<h2>Odometry on the square</h2><table><tr><th>parameters</th><th>final error (mm)</th><th>RMS error (mm)</th></tr>";
        for (label, last, rms) in self.odometry {
            html += &format!(
                "<tr><td>{label}</td><td>{:.1}</td><td>{:.1}</td></tr>",
                last * 1e3,
                rms * 1e3
            );
        }
        html += "</table>";
        html += self.square_svg;
        html += "<h2>Every odometry method on the built-in paths</h2><p>Encoders at 30 Hz per wheel, never together; each method with both pairings of the two wheels' events (MODEL.md §3, §4).</p>";
        html += &table(
            &[
                "path",
                "distance (m)",
                "method",
                "pairing",
                "final (mm)",
                "RMS (mm)",
                "max (mm)",
            ],
            self.methods,
        );
        html += "<h2>The dynamic model</h2><p>The default robot on the dynamic model (duty → voltage → current → torque → chassis), its encoder odometry against the truth. Single-channel encoders count by the sign of the last command: a wheel still coasting forward after a reversal is counted backwards; quadrature encoders see its direction. The square shows it: at each corner the wheels reverse while they still roll, and the single-channel odometry ends half a metre off (below); the quadrature one within millimetres.</p>";
        html += &table(
            &[
                "scenario",
                "encoders",
                "distance (m)",
                "final (mm)",
                "RMS (mm)",
                "max (mm)",
            ],
            self.dynamic,
        );
        html += self.chain_svg;
        html += "</body></html>\n";
        html
    }
}
