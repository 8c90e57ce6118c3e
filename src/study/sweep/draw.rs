//! A sweep's chart: error against wall time and against peak memory, a line per group,
//! the Pareto front marked.

use super::data::{Point, Sweep};
use crate::plot::{self as chart, Chart};
use plotters::coord::Shift;
use plotters::prelude::*;

impl Sweep {
    /// The groups of points drawn as one series: same h/dp, tolerance, backend and operators.
    pub fn groups(&self) -> Vec<(String, Vec<&Point>)> {
        let mut g: Vec<(String, Vec<&Point>)> = Vec::new();
        let mixed = self.mixed_partitions();
        for p in self.points.iter().filter(|p| p.velocity_error.is_some()) {
            let key = format!(
                "h/dp {:.3}, tol {}, {}{}{}{}{}",
                p.h_over_dp,
                p.tolerance,
                p.backend,
                if mixed {
                    format!(" ×{}", p.partitions_in(self))
                } else {
                    String::new()
                },
                if p.operators == "none" && p.wall_closure.as_deref().is_none_or(|w| w == "mirror")
                {
                    String::new()
                } else {
                    format!(", {}", p.operators_label())
                },
                if p.scheme == "euler" {
                    String::new()
                } else {
                    format!(", {}", p.scheme)
                },
                p.dt_factor.map_or(String::new(), |c| format!(", C {c}"))
            );
            match g.iter_mut().find(|(k, _)| *k == key) {
                Some((_, v)) => v.push(p),
                None => g.push((key, vec![p])),
            }
        }
        for (_, v) in &mut g {
            v.sort_by(|a, b| b.dp.total_cmp(&a.dp));
        }
        g
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        memory: bool,
    ) -> Result<(), String> {
        let x = |p: &Point| {
            if memory {
                p.peak_memory_bytes.map(|b| b as f64 / 1048576.0)
            } else {
                p.wall_seconds
            }
        };
        let on_front = |p: &Point| if memory { p.front_memory } else { p.front_time };
        let done: Vec<&Point> = self
            .points
            .iter()
            .filter(|p| p.velocity_error.is_some() && x(p).is_some())
            .collect();
        let xs = done.iter().filter_map(|p| x(p));
        let (x0, x1) = xs.fold((f64::MAX, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let es = done.iter().filter_map(|p| p.velocity_error);
        let (e0, e1) = es.fold((f64::MAX, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        let mut ch = ChartBuilder::on(area)
            .caption(
                if memory {
                    "Error against peak memory"
                } else {
                    "Error against wall time"
                },
                ("sans-serif", 20),
            )
            .margin(12)
            .margin_right(28)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d(
                chart::log_range(x0, x1).log_scale(),
                chart::log_range(e0, e1).log_scale(),
            )
            .map_err(|e| e.to_string())?;
        ch.configure_mesh()
            .x_desc(if memory {
                "peak memory (MiB; host for CPU runs, device for GPU runs)"
            } else {
                "wall time (s)"
            })
            .y_desc(format!("velocity {}", self.error_kind))
            // Within a decade plotters labels the multiples too; over several, the decades.
            .x_labels(12)
            .y_labels(12)
            .x_label_formatter(&|v| chart::tick(*v))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(|e| e.to_string())?;
        for (k, (key, pts)) in self.groups().into_iter().enumerate() {
            let c = chart::PALETTE[k % chart::PALETTE.len()];
            let line: Vec<(f64, f64)> = pts
                .iter()
                .filter_map(|p| Some((x(p)?, p.velocity_error?)))
                .collect();
            let gpu = pts.first().is_some_and(|p| p.backend != "cpu");
            let a = ch
                .draw_series(LineSeries::new(line.clone(), c.stroke_width(1)))
                .map_err(|e| e.to_string())?;
            a.label(key).legend(move |(x, y)| {
                EmptyElement::at((x + 9, y))
                    + PathElement::new(vec![(-9, 0), (9, 0)], c)
                    + Circle::new((0, 0), 4, c.filled())
            });
            if gpu {
                ch.draw_series(
                    line.iter()
                        .map(|&q| TriangleMarker::new(q, 6, c.filled()).into_dyn()),
                )
                .map_err(|e| e.to_string())?;
            } else {
                ch.draw_series(line.iter().map(|&q| Circle::new(q, 4, c.filled())))
                    .map_err(|e| e.to_string())?;
            }
        }
        // The front: a dashed staircase through its points, and a ring round each.
        let mut front: Vec<(f64, f64)> = done
            .iter()
            .filter(|p| on_front(p))
            .filter_map(|p| Some((x(p)?, p.velocity_error?)))
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut stair = Vec::new();
        for w in front.windows(2) {
            stair.push(w[0]);
            stair.push((w[1].0, w[0].1));
        }
        if let Some(&l) = front.last() {
            stair.push(l);
        }
        ch.draw_series(DashedLineSeries::new(stair, 6, 4, BLACK.stroke_width(1)))
            .map_err(|e| e.to_string())?
            .label("Pareto front")
            .legend(|(x, y)| {
                EmptyElement::at((x + 9, y))
                    + PathElement::new(vec![(-9, 0), (9, 0)], BLACK)
                    + Circle::new((0, 0), 7, BLACK.stroke_width(1))
            });
        ch.draw_series(
            front
                .iter()
                .map(|&q| Circle::new(q, 8, BLACK.stroke_width(1))),
        )
        .map_err(|e| e.to_string())?;
        chart::legend(&mut ch, SeriesLabelPosition::UpperRight)?;
        Ok(())
    }
}

impl Chart for Sweep {
    fn size(&self) -> (u32, u32) {
        (1400, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let root = root
            .titled(
                &format!(
                    "Speed against accuracy: {} ({} runs; dp along each line)",
                    self.profile,
                    self.points.len()
                ),
                ("sans-serif", 22),
            )
            .map_err(|e| e.to_string())?;
        let panels = root.split_evenly((1, 2));
        self.panel(&panels[0], false)?;
        self.panel(&panels[1], true)
    }
}
