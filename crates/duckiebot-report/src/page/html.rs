//! The report's HTML page: the summary, the calibration, the pictures, the
//! message timing and the slip stretches.

use super::page::{Page, Pictures};
use crate::html::{html_text, page_head, table};
use duckiebot_io::OdometrySummary;

impl Page<'_> {
    /// The page, the pictures inline.
    pub(crate) fn html(&self, pictures: &Pictures) -> String {
        let svg = |name: &str| {
            pictures
                .iter()
                .find(|p| p.0 == name)
                .map_or(String::new(), |p| p.1.clone())
        };
        let mut h = page_head("duckiebot report");
        h += &format!(
            "<h1>duckiebot report: {}</h1>",
            html_text(&self.log.display().to_string())
        );
        // Summary.
        let (_, ws) = self.wheels;
        h += "<h2 id=\"summary\">Summary</h2><table><tr><th>method</th><th>rows</th><th>duration (s)</th><th>distance (m)</th><th>final x (m)</th><th>final y (m)</th><th>final θ (rad)</th><th>final error (mm)</th><th>RMS error (mm)</th><th>max error (mm)</th></tr>";
        let mut row = |label: &str, s: &OdometrySummary| {
            let p = s.final_pose;
            // (No estimate inside the truth's span: nothing compared.)
            let e = s.error.filter(|e| e.compared > 0).map_or(
                ["–".to_owned(), "–".to_owned(), "–".to_owned()],
                |e| [e.final_error, e.rms_error, e.max_error].map(|v| format!("{:.1}", v * 1e3)),
            );
            h += &format!(
                "<tr><td>{label}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                s.rows,
                s.t_last.seconds_since(s.t_first),
                s.distance,
                p.x + 0.0,
                p.y + 0.0,
                p.theta + 0.0,
                e[0],
                e[1],
                e[2]
            );
        };
        row(crate::analysis::wheel_label(self.method), ws);
        if let Some(Ok((_, (_, cs)))) = &self.calibration {
            row("wheel odometry, calibrated (in-sample)", cs);
        }
        if let Some((_, gs, _)) = self.gyro {
            row("gyro-aided (ekf)", gs);
        }
        h += "</table>";
        if let Some(Ok(_)) = &self.calibration {
            h += "<p>The calibrated row is <em>in-sample</em>: the calibration was fitted to this same run and truth, so its errors are the least it could do here. To judge it, give the calibrated robot (<code>calibrate … --out cal.toml</code>) and another run: <code>report OTHER --truth … --robot cal.toml</code>.</p>";
        }
        let p = self.params;
        h += &format!(
            "<p>Robot: {} — R<sub>l</sub> {} m, R<sub>r</sub> {} m, baseline {} m, {} ticks per revolution.</p>",
            html_text(&p.name),
            p.wheel_radius_left,
            p.wheel_radius_right,
            p.baseline(),
            p.ticks_per_revolution
        );
        if let Some(Err(why)) = &self.calibration {
            h += &format!(
                "<h2 id=\"calibration\">Calibration</h2><p>Least squares against the truth (MODEL.md §9.2) failed: {}</p>",
                html_text(why)
            );
        }
        if let Some(Ok((c, _))) = &self.calibration {
            h += "<h2 id=\"calibration\">Calibration</h2><p>Least squares against the truth (MODEL.md §9.2); the robot before is the one given, after is the calibrated one (its odometry is in the summary and the pictures).</p>";
            let before = |k: duckiebot::calibration::Param| match k {
                duckiebot::calibration::Param::WheelRadiusLeft => Some(p.wheel_radius_left),
                duckiebot::calibration::Param::WheelRadiusRight => Some(p.wheel_radius_right),
                duckiebot::calibration::Param::Baseline => Some(p.baseline()),
                duckiebot::calibration::Param::WheelRatio => {
                    Some(p.wheel_radius_right / p.wheel_radius_left)
                }
                _ => None,
            };
            let rows: Vec<Vec<String>> = c
                .estimates
                .iter()
                .map(|e| {
                    vec![
                        e.key().to_string(),
                        before(e.param).map_or("–".into(), |b| format!("{b:.6}")),
                        format!("{:.6}", e.value),
                        e.stderr.map_or("–".into(), |s| format!("{s:.2e}")),
                        e.unit.to_string(),
                    ]
                })
                .collect();
            h += &table(&["parameter", "before", "after", "± (1σ)", "unit"], &rows);
            for n in &c.notes {
                h += &format!("<p>{}</p>", html_text(n));
            }
        }
        h += "<h2 id=\"trajectory\">Trajectory</h2>";
        h += &svg("trajectory.svg");
        if self.truth.is_some() {
            h += "<h2 id=\"errors\">Errors against the truth</h2>";
            h += &svg("error.svg");
            h += &svg("heading_error.svg");
        }
        h += "<h2 id=\"heading\">Heading</h2>";
        h += &svg("heading.svg");
        h += "<h2 id=\"wheels\">Wheel speeds</h2>";
        h += &svg("wheels.svg");
        h += "<h2 id=\"timing\">Message timing</h2><table><tr><th>stream</th><th>messages</th><th>rate (1/s)</th><th>gaps &gt; 0.25 s</th><th>longest gap (s)</th><th>duplicates</th><th>back-steps</th></tr>";
        for s in self.streams {
            h += &format!(
                "<tr><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
                html_text(&s.name),
                s.stats.count,
                s.stats.rate(),
                s.stats.gaps,
                s.stats.longest_step,
                s.stats.duplicates,
                s.stats.back_steps
            );
        }
        h += "</table>";
        let offset_opt = html_text(&self.naming.name(duckiebot::Opt::TimeOffset));
        // The rule `odometry --truth` keeps, in the same words.
        let side = |o: f64| if o < 0.0 { "behind" } else { "ahead of" };
        match &self.offset {
            Some(Ok(o)) if self.offset_given => {
                h += &format!(
                    "<p>The truth's clock is {:.3} s {} the encoders' (given with <code>{offset_opt}</code>); the errors above compare the truth moved onto the encoders' clock by it.</p>",
                    o.abs(),
                    side(*o)
                )
            }
            Some(Ok(o)) => {
                h += &format!(
                    "<p>The truth's clock is {:.3} s {} the encoders' (found by cross-correlating their speeds, as <code>odometry --truth</code> finds it; the least-squares calibration refines it for itself); the errors above compare the truth moved onto the encoders' clock by it (give <code>{offset_opt}</code> to set it).</p>",
                    o.abs(),
                    side(*o)
                )
            }
            Some(Err(e)) => {
                h += &format!(
                    "<p>The clock offset to the truth was not found, so the errors above compare the stamps as they are: {}.</p>",
                    html_text(e)
                )
            }
            None => {}
        }
        h += &svg("timing.svg");
        if let Some((_, _, g)) = self.gyro {
            h += &format!(
                "<h2 id=\"slip\">Slip</h2><p>{} stretches where the gyro and the wheels disagree beyond their noise (shaded on every time plot); the gyro's bias at the end {:.5} ± {:.5} rad/s.</p>",
                g.slips.len() as u64 + g.more_slips,
                g.bias.0,
                g.bias.1
            );
            let rows: Vec<Vec<String>> = g
                .slips
                .iter()
                .take(200)
                .map(|&(a, b, turn)| {
                    vec![
                        format!("{:.3}", self.secs(a)),
                        format!("{:.3}", self.secs(b)),
                        format!("{turn:+.3}"),
                    ]
                })
                .collect();
            if !rows.is_empty() {
                h += &table(
                    &["from (s)", "to (s)", "turn the wheels missed (rad)"],
                    &rows,
                );
            }
        }
        h += "</body></html>\n";
        h
    }
}
