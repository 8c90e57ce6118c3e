//! Cost against size, from a sweep's points: the main loop's particle-steps a second, the
//! GMRES iterations a step and the peak memory a particle against the particle count, one
//! series per line of the speed–accuracy chart (h/dp, tolerance, backend, operators).
//! `eisph sweep` and `eisph redraw` write it as `cost.md`, `cost.svg` and `cost.png`: the
//! cost should grow with the work, so particle-steps a second and iterations stay flat
//! once the device is full.

use super::sweep::{Point, Sweep, fixed_cell, sci_cell};
use crate::plot::{self as chart, Chart};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A sweep seen as cost against size.
pub struct Cost<'a>(pub &'a Sweep);

/// Particle-steps a second of the main loop.
fn rate(p: &Point) -> Option<f64> {
    let n = p.particles? as f64;
    let (t, k) = (p.main_loop_seconds?, p.steps? as f64);
    (t > 0.0).then(|| n * k / t)
}

/// Peak memory a particle (bytes).
fn bytes(p: &Point) -> Option<f64> {
    Some(p.peak_memory_bytes? as f64 / p.particles? as f64)
}

/// The table: one row a completed point, ordered as the sweep's series.
pub fn markdown(s: &Sweep) -> String {
    let mut t = crate::table::Table::new([
        "series",
        "particles",
        "steps",
        "particle-steps/s",
        "GMRES its/step",
        "peak bytes/particle",
    ]);
    for (key, pts) in s.groups() {
        for p in pts {
            t.row([
                key.clone(),
                p.particles.map_or("–".into(), |n| n.to_string()),
                p.steps.map_or("–".into(), |n| n.to_string()),
                sci_cell(rate(p)),
                fixed_cell(p.mean_iterations, 1),
                fixed_cell(bytes(p), 1),
            ]);
        }
    }
    format!(
        "Cost against size: {} ({} partition{}; peak memory: host for CPU runs, device for \
         GPU runs)\n\n{}",
        s.profile,
        s.partitions,
        if s.partitions == 1 { "" } else { "s" },
        t.render()
    )
}

/// `cost.md`, `cost.svg` and `cost.png` in `dir`.
pub fn write(s: &Sweep, dir: &Path) -> Result<(), String> {
    let path = dir.join("cost.md");
    crate::files::write_atomic(&path, markdown(s).as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    chart::write(&Cost(s), dir, "cost")
}

impl Cost<'_> {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title: &str,
        y_desc: &str,
        y: fn(&Point) -> Option<f64>,
        legend: bool,
    ) -> Result<(), String> {
        let groups = self.0.groups();
        let pts: Vec<(f64, f64)> = groups
            .iter()
            .flat_map(|(_, v)| v.iter())
            .filter_map(|p| Some((p.particles? as f64, y(p)?)))
            .filter(|&(x, v)| x > 0.0 && v > 0.0 && v.is_finite())
            .collect();
        let (x0, x1) = pts
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), q| (a.min(q.0), b.max(q.0)));
        let (y0, y1) = pts
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), q| (a.min(q.1), b.max(q.1)));
        let (x0, x1, y0, y1) = if pts.is_empty() {
            (1.0, 10.0, 1.0, 10.0)
        } else {
            (x0, x1, y0, y1)
        };
        let mut ch = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .margin_right(24)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(
                chart::log_range(x0, x1).log_scale(),
                chart::log_range(y0, y1).log_scale(),
            )
            .map_err(|e| e.to_string())?;
        ch.configure_mesh()
            .x_desc("particles")
            .y_desc(y_desc)
            .x_labels(12)
            .y_labels(12)
            .x_label_formatter(&|v| chart::tick(*v))
            .y_label_formatter(&|v| chart::tick(*v))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (key, v)) in groups.iter().enumerate() {
            let c = chart::PALETTE[k % chart::PALETTE.len()];
            let mut line: Vec<(f64, f64)> = v
                .iter()
                .filter_map(|p| Some((p.particles? as f64, y(p)?)))
                .filter(|&(_, v)| v > 0.0 && v.is_finite())
                .collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            let a = ch
                .draw_series(LineSeries::new(line.clone(), c.stroke_width(1)))
                .map_err(|e| e.to_string())?;
            if legend {
                a.label(key.as_str()).legend(move |(x, y)| {
                    EmptyElement::at((x + 9, y))
                        + PathElement::new(vec![(-9, 0), (9, 0)], c)
                        + Circle::new((0, 0), 4, c.filled())
                });
            }
            ch.draw_series(line.iter().map(|&q| Circle::new(q, 4, c.filled())))
                .map_err(|e| e.to_string())?;
        }
        if legend {
            chart::legend(&mut ch, SeriesLabelPosition::LowerRight)?;
        }
        Ok(())
    }
}

impl Chart for Cost<'_> {
    fn size(&self) -> (u32, u32) {
        (1800, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root
            .titled(
                &format!("Cost against size: {}", self.0.profile),
                ("sans-serif", 22),
            )
            .map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 3));
        self.panel(
            &panels[0],
            "Main loop",
            "particle-steps per second",
            rate,
            true,
        )?;
        self.panel(
            &panels[1],
            "GMRES iterations a step",
            "iterations",
            |p| p.mean_iterations,
            false,
        )?;
        self.panel(
            &panels[2],
            "Peak memory a particle",
            "bytes per particle",
            bytes,
            false,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(particles: u64, steps: u64, seconds: f64, its: f64, peak: u64) -> Point {
        let mut p: Point = serde_json::from_value(serde_json::json!({
            "dp": 0.01, "h_over_dp": 1.5, "tolerance": 1e-6, "operators": "lattice",
            "backend": "cpu", "status": "completed", "error": null,
            "particles": particles, "steps": steps, "wall_seconds": seconds,
            "main_loop_seconds": seconds, "mean_iterations": its,
            "peak_host_bytes": peak, "peak_device_bytes": null, "peak_memory_bytes": peak,
            "velocity_error": 1e-3, "pressure_error": 1e-2,
            "front_time": false, "front_memory": false
        }))
        .unwrap();
        p.dp = 1.0 / (particles as f64).sqrt();
        p
    }

    /// The rates and bytes a particle are the points' own, every completed point has a
    /// row, and the chart draws.
    #[test]
    fn the_table_and_the_chart_hold_every_point() {
        let s = Sweep {
            profile: "t".into(),
            error_kind: "relative L2 error".into(),
            partitions: 1,
            points: vec![
                point(1000, 100, 0.5, 2.0, 30_000_000),
                point(4000, 200, 4.0, 2.0, 40_000_000),
            ],
        };
        assert_eq!(rate(&s.points[0]), Some(2e5));
        assert_eq!(bytes(&s.points[1]), Some(1e4));
        let md = markdown(&s);
        assert!(
            md.contains("| 1000 | 100 | 2.000e5 | 2.0 | 30000.0 |"),
            "{md}"
        );
        assert!(md.contains("| 4000 | 200 | 2.000e5 |"), "{md}");
        let svg = chart::svg(&Cost(&s)).unwrap();
        assert!(svg.contains("particle-steps per second"), "{svg:.200}");
    }
}
