//! `eisph sweep PROFILE --dp … --h-over-dp … --tolerance … [--operators …] [--backend …]`:
//! one run per
//! combination, each point's error against its wall time and against its peak memory, and
//! the Pareto front of each pair (the points no other point beats on both): `sweep.csv`,
//! `sweep.json`, `sweep.md` and the chart `sweep.svg` / `sweep.png`.
//!
//! The error is the relative L2 error against the analytic solution where the case has
//! one (Taylor–Green, Antuono, manufactured), else the largest |u − reference| over the
//! lines and extrema of the most accurate reference (cavity: Botella & Peyret at Re 1000,
//! Marchi et al. at Re 100). Peak memory is the job's host peak (the sum over ranks of each process's
//! high-water mark) for CPU points and the device's peak in use for CUDA points.

use super::launch::{self, Launch};
use crate::error::RunError;
use crate::output::rundir::{write_atomic, write_json_atomic};
use crate::plot::{self as chart, Chart};
use crate::profile::{GradientCorrection, Profile, TimeScheme, Tolerance, WallClosure};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The grid of a sweep.
#[derive(Debug, Clone)]
pub struct Grid {
    pub dp: Vec<f64>,
    pub h_over_dp: Vec<f64>,
    pub tolerance: Vec<Tolerance>,
    /// `operators.gradient_correction` of the runs.
    pub operators: Vec<GradientCorrection>,
    /// `operators.wall_closure` of the runs.
    pub wall_closure: Vec<WallClosure>,
    /// `time.scheme` of the runs.
    pub scheme: Vec<TimeScheme>,
    /// `time.dt_factor` C of the runs.
    pub dt_factor: Vec<f64>,
    pub backend: Vec<crate::backend::BackendChoice>,
    /// Partitions (MPI ranks) of the runs, each count a run of its own.
    pub partitions: Vec<usize>,
}

/// One run of the sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub dp: f64,
    pub h_over_dp: f64,
    /// `solver.tolerance`: a number or "auto".
    pub tolerance: Tolerance,
    /// The relative tolerance the run's solves were held to (what "auto" resolved to).
    #[serde(default)]
    pub tolerance_used: Option<f64>,
    /// `operators.gradient_correction`: "none" (the paper's operators) or "lattice".
    #[serde(default = "paper_operators")]
    pub operators: String,
    /// `operators.wall_closure` (older sweeps: absent, the profile's).
    #[serde(default)]
    pub wall_closure: Option<String>,
    /// `time.scheme` (older sweeps: absent, "euler").
    #[serde(default = "euler")]
    pub scheme: String,
    /// `time.dt_factor` C (older sweeps: absent, the profile's).
    #[serde(default)]
    pub dt_factor: Option<f64>,
    /// What ran: `cpu`, `cuda` (the SPH steps on a GPU, the solve on the host) or
    /// `cuda-device` (the solve in GPU memory too).
    pub backend: String,
    /// Partitions (MPI ranks) of the run (older sweeps: absent, the sweep's).
    #[serde(default)]
    pub partitions: Option<usize>,
    /// "completed" or "failed".
    pub status: String,
    pub error: Option<String>,
    pub particles: Option<u64>,
    pub steps: Option<u64>,
    /// Whole run, set-up included (s).
    pub wall_seconds: Option<f64>,
    pub main_loop_seconds: Option<f64>,
    pub mean_iterations: Option<f64>,
    /// Sum over ranks of the process high-water marks (bytes).
    pub peak_host_bytes: Option<u64>,
    /// Device memory in use at its highest checkpoint (bytes); CUDA points only.
    pub peak_device_bytes: Option<u64>,
    /// The memory the chart uses: device for CUDA points, host otherwise (bytes).
    pub peak_memory_bytes: Option<u64>,
    pub velocity_error: Option<f64>,
    pub pressure_error: Option<f64>,
    /// The run's scalar outputs (metrics.json `outputs`; older sweeps: empty).
    #[serde(default)]
    pub outputs: std::collections::BTreeMap<String, f64>,
    /// On the Pareto front of (wall time, velocity error) / (peak memory, velocity error).
    pub front_time: bool,
    pub front_memory: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sweep {
    pub profile: String,
    /// What velocity_error means for this case.
    pub error_kind: String,
    /// The partitions of its first points (and of every point of a sweep whose points
    /// do not say theirs).
    pub partitions: usize,
    pub points: Vec<Point>,
}

impl Point {
    /// The operator set, with the wall closure where it is not the mirror.
    pub fn operators_label(&self) -> String {
        match self.wall_closure.as_deref() {
            None | Some("mirror") => self.operators.clone(),
            Some(w) => format!("{}, {w} walls", self.operators),
        }
    }

    /// The partitions the point ran on.
    pub fn partitions_in(&self, s: &Sweep) -> usize {
        self.partitions.unwrap_or(s.partitions)
    }
}

fn paper_operators() -> String {
    "none".into()
}

fn euler() -> String {
    "euler".into()
}

/// Which of the points (x, y), both to be small, no other point beats: another point
/// dominates one when it is no worse in both and better in one. NaN points are never on it.
pub fn pareto(pts: &[(f64, f64)]) -> Vec<bool> {
    pts.iter()
        .map(|&(x, y)| {
            x.is_finite()
                && y.is_finite()
                && !pts
                    .iter()
                    .any(|&(a, b)| a <= x && b <= y && (a < x || b < y))
        })
        .collect()
}

fn error_kind(p: &Profile) -> &'static str {
    use crate::profile::Case;
    match p.case {
        Case::TaylorGreen { .. } | Case::Antuono { .. } | Case::Manufactured { .. } => {
            "relative L2 error"
        }
        Case::LidDrivenCavity { .. } => {
            "max |u − reference| over the lines and extrema of the most accurate reference (u_ref)"
        }
    }
}

/// Run the grid; writes the files into `out`.
pub fn run(p: &Profile, g: &Grid, out: &Path) -> Result<Sweep, RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let mut combos = Vec::new();
    for (b, &n) in g
        .backend
        .iter()
        .flat_map(|b| g.partitions.iter().map(move |n| (b, n)))
    {
        for &ops in &g.operators {
            for &wc in &g.wall_closure {
                for &scheme in &g.scheme {
                    for &c in &g.dt_factor {
                        for &tol in &g.tolerance {
                            for &h in &g.h_over_dp {
                                for &dp in &g.dp {
                                    combos.push((*b, n, ops, wc, scheme, c, tol, h, dp));
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    let bar = indicatif::ProgressBar::new(combos.len() as u64).with_style(
        indicatif::ProgressStyle::with_template("sweep {pos}/{len} [{elapsed}] {msg}")
            .expect("a valid template"),
    );
    // The tables are written at the start and again after every point, so a sweep cut
    // short (a time limit, a killed job) keeps what it measured; the chart is drawn once,
    // at the end.
    let mut s = Sweep {
        profile: p.name.clone(),
        error_kind: error_kind(p).into(),
        partitions: g.partitions.first().copied().unwrap_or(1),
        points: Vec::new(),
    };
    write_tables(&s, out)?;
    for (backend, n, ops, wc, scheme, c, tol, h, dp) in combos {
        let mut q = p.clone();
        let mut tag = if ops == p.operators.gradient_correction {
            String::new()
        } else {
            format!("-{}", ops.name())
        };
        if wc != p.operators.wall_closure {
            tag.push_str(&format!("-{}", wc.name()));
        }
        if scheme != p.time.scheme {
            tag.push_str(&format!("-{}", scheme.name()));
        }
        if c != p.time.dt_factor {
            tag.push_str(&format!("-c{c}"));
        }
        if n > 1 {
            tag.push_str(&format!("-np{n}"));
        }
        q.time.scheme = scheme;
        q.time.dt_factor = c;
        q.name = format!("{}-dp{dp}-h{h:.4}-tol{tol}{tag}-{}", p.name, backend.name());
        q.operators.gradient_correction = ops;
        q.operators.wall_closure = wc;
        q.particles.dp = dp;
        q.particles.h_over_dp = h;
        q.solver.tolerance = tol;
        q.partitions = None;
        q.output.progress = crate::profile::ProgressMode::Never;
        bar.set_message(q.name.clone());
        let l = Launch::new(n, backend);
        let f = launch::run(&q, out, None, &l)?;
        // The point is labelled by what ran: the backend, and "-device" where hypre solved
        // in GPU memory.
        let label = match f.ran_on() {
            Some((b, at)) if at == "device" => format!("{b}-device"),
            Some((b, _)) => b,
            None => backend.name().to_string(),
        };
        bar.inc(1);
        let done = f.completed();
        let velocity_error = done.and_then(|m| {
            m.errors
                .as_ref()
                .map(|e| e.velocity_l2)
                .or_else(|| Some(m.reference.as_ref()?.worst()))
        });
        let peak_device_bytes = f.peak_device_bytes();
        let peak_host_bytes = f.peak_host_bytes();
        s.points.push(Point {
            dp,
            h_over_dp: h,
            tolerance: tol,
            tolerance_used: done.and_then(|m| m.solver_tolerance),
            operators: ops.name().into(),
            wall_closure: Some(wc.name().into()),
            scheme: scheme.name().into(),
            dt_factor: Some(c),
            status: if f.success { "completed" } else { "failed" }.into(),
            error: f.error(),
            particles: done.map(|m| m.particles.total as u64),
            steps: done.map(|m| m.steps),
            wall_seconds: done.map(|m| m.wall_seconds),
            main_loop_seconds: done.map(|m| m.main_loop_seconds),
            mean_iterations: f.mean_iterations(),
            peak_memory_bytes: if label == "cpu" {
                peak_host_bytes
            } else {
                peak_device_bytes.or(peak_host_bytes)
            },
            backend: label,
            partitions: Some(n),
            peak_host_bytes,
            peak_device_bytes,
            velocity_error,
            pressure_error: done.and_then(|m| m.errors.as_ref()).map(|e| e.pressure_l2),
            outputs: done.map(|m| m.outputs.clone()).unwrap_or_default(),
            front_time: false,
            front_memory: false,
        });
        mark_fronts(&mut s.points);
        write_tables(&s, out)?;
    }
    bar.finish_and_clear();
    chart::write(&s, out, "sweep").map_err(RunError::Internal)?;
    Ok(s)
}

/// Read `dir/sweep.json` and write its table, CSV and chart again (after a change to the
/// chart, say), running nothing. The points of each sweep in `merge` (same profile: CPU
/// points from one run of the sweep, GPU points or other partition counts from another,
/// say) join this one's first, each with its partitions, and the fronts are marked over
/// all of them.
pub fn redraw(dir: &Path, merge: &[std::path::PathBuf]) -> Result<Sweep, RunError> {
    let mut s = read(dir)?;
    for m in merge {
        let o = read(m)?;
        if o.profile != s.profile {
            return Err(RunError::Usage(format!(
                "--merge {}: a sweep of {}, not of {}",
                m.display(),
                o.profile,
                s.profile
            )));
        }
        s.merge(o);
    }
    mark_fronts(&mut s.points);
    write_all(&s, dir)?;
    Ok(s)
}

pub fn read(dir: &Path) -> Result<Sweep, RunError> {
    let path = dir.join("sweep.json");
    let text = std::fs::read_to_string(&path).map_err(|e| RunError::io(&path, e))?;
    serde_json::from_str(&text)
        .map_err(|e| RunError::Usage(format!("{}: not a sweep: {e}", path.display())))
}

/// Write a sweep made of several (the planner's, with its calibration runs) into `out`:
/// its fronts marked over all the points, its tables and chart.
pub fn write_merged(s: &Sweep, out: &Path) -> Result<(), RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let mut s = s.clone();
    mark_fronts(&mut s.points);
    write_all(&s, out)
}

fn write_all(s: &Sweep, out: &Path) -> Result<(), RunError> {
    write_tables(s, out)?;
    chart::write(s, out, "sweep").map_err(RunError::Internal)
}

/// `sweep.json`, `sweep.csv` and `sweep.md`: everything but the chart.
fn write_tables(s: &Sweep, out: &Path) -> Result<(), RunError> {
    write_json_atomic(&out.join("sweep.json"), s)?;
    write_atomic(&out.join("sweep.csv"), csv(s).as_bytes())?;
    write_atomic(&out.join("sweep.md"), markdown(s).as_bytes())
}

fn mark_fronts(points: &mut [Point]) {
    let nan = f64::NAN;
    let e: Vec<f64> = points
        .iter()
        .map(|p| p.velocity_error.unwrap_or(nan))
        .collect();
    let t: Vec<(f64, f64)> = points
        .iter()
        .zip(&e)
        .map(|(p, &e)| (p.wall_seconds.unwrap_or(nan), e))
        .collect();
    let m: Vec<(f64, f64)> = points
        .iter()
        .zip(&e)
        .map(|(p, &e)| (p.peak_memory_bytes.map_or(nan, |b| b as f64), e))
        .collect();
    for ((p, ft), fm) in points.iter_mut().zip(pareto(&t)).zip(pareto(&m)) {
        p.front_time = ft;
        p.front_memory = fm;
    }
}

fn opt<T: ToString>(x: &Option<T>) -> String {
    x.as_ref().map_or(String::new(), T::to_string)
}

pub fn csv(s: &Sweep) -> String {
    let mut o = String::from(
        "dp,h_over_dp,tolerance,backend,status,particles,steps,wall_seconds,main_loop_seconds,\
         mean_iterations,peak_host_bytes,peak_device_bytes,peak_memory_bytes,velocity_error,\
         pressure_error,front_time,front_memory,operators,tolerance_used,scheme,dt_factor,\
         partitions,wall_closure\n",
    );
    for p in &s.points {
        let row = [
            p.dp.to_string(),
            p.h_over_dp.to_string(),
            p.tolerance.to_string(),
            p.backend.clone(),
            p.status.clone(),
            opt(&p.particles),
            opt(&p.steps),
            opt(&p.wall_seconds),
            opt(&p.main_loop_seconds),
            opt(&p.mean_iterations),
            opt(&p.peak_host_bytes),
            opt(&p.peak_device_bytes),
            opt(&p.peak_memory_bytes),
            opt(&p.velocity_error),
            opt(&p.pressure_error),
            p.front_time.to_string(),
            p.front_memory.to_string(),
            p.operators.clone(),
            opt(&p.tolerance_used),
            p.scheme.clone(),
            opt(&p.dt_factor),
            p.partitions_in(s).to_string(),
            p.wall_closure.clone().unwrap_or_default(),
        ];
        o.push_str(&row.join(","));
        o.push('\n');
    }
    o
}

/// A table cell: `x` with `d` decimals, or "–" where there is none.
pub fn fixed_cell(x: Option<f64>, d: usize) -> String {
    x.map_or("–".into(), |v| format!("{v:.d$}"))
}

/// A table cell: `x` with four significant digits, or "–" where there is none.
pub fn sci_cell(x: Option<f64>) -> String {
    x.map_or("–".into(), |v| format!("{v:.3e}"))
}

pub fn markdown(s: &Sweep) -> String {
    let ranks = if s.mixed_partitions() {
        "N: partitions".to_string()
    } else {
        format!(
            "{} partition{}",
            s.partitions,
            if s.partitions == 1 { "" } else { "s" }
        )
    };
    let mut o = format!(
        "Sweep of {} ({ranks}): error = {}; * marks the Pareto front (time / memory)\n\n",
        s.profile, s.error_kind
    );
    let mut t = crate::table::Table::new([
        "dp",
        "h/dp",
        "tol",
        "operators",
        "scheme",
        "C",
        "backend",
        "particles",
        "wall (s)",
        "peak (MiB)",
        "GMRES its",
        "velocity error",
        "pressure error",
        "front",
    ]);
    for p in &s.points {
        let mark = match (p.front_time, p.front_memory) {
            (true, true) => "* / *",
            (true, false) => "* / ",
            (false, true) => " / *",
            (false, false) => "",
        };
        let (f, e) = (fixed_cell, sci_cell);
        t.row([
            p.dp.to_string(),
            format!("{:.4}", p.h_over_dp),
            match (p.tolerance, p.tolerance_used) {
                (Tolerance::Auto, Some(t)) => format!("auto ({t:.1e})"),
                (t, _) => t.to_string(),
            },
            p.operators_label(),
            p.scheme.clone(),
            p.dt_factor.map_or("–".into(), |c| c.to_string()),
            if s.mixed_partitions() {
                format!("{}, N = {}", p.backend, p.partitions_in(s))
            } else {
                p.backend.clone()
            },
            p.particles.map_or("–".into(), |x| x.to_string()),
            f(p.wall_seconds, 2),
            f(p.peak_memory_bytes.map(|b| b as f64 / 1048576.0), 1),
            f(p.mean_iterations, 1),
            e(p.velocity_error),
            e(p.pressure_error),
            if p.status == "completed" {
                mark.to_string()
            } else {
                format!("failed: {}", p.error.clone().unwrap_or_default())
            },
        ]);
    }
    o.push_str(&t.render());
    o
}

impl Sweep {
    /// Take `o`'s points after this sweep's, each with the partitions it ran on.
    pub fn merge(&mut self, o: Sweep) {
        let n = o.partitions;
        self.points.extend(o.points.into_iter().map(|mut p| {
            p.partitions.get_or_insert(n);
            p
        }));
    }

    /// Whether its points ran on more than one partition count.
    pub fn mixed_partitions(&self) -> bool {
        let mut n = self.points.iter().map(|p| p.partitions_in(self));
        n.next().is_some_and(|first| n.any(|k| k != first))
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_front_is_the_undominated_points() {
        let pts = [
            (1.0, 0.1),  // front: fastest
            (2.0, 0.05), // front
            (3.0, 0.06), // dominated by (2, 0.05)
            (4.0, 0.01), // front: most accurate
            (4.0, 0.02), // dominated by (4, 0.01): equal time, worse error
            (f64::NAN, 0.001),
        ];
        assert_eq!(pareto(&pts), [true, true, false, true, false, false]);
        // Two identical points: neither beats the other.
        assert_eq!(pareto(&[(1.0, 1.0), (1.0, 1.0)]), [true, true]);
    }

    fn point(backend: &str, wall: f64, err: f64) -> Point {
        Point {
            dp: 0.01,
            h_over_dp: 1.5,
            tolerance: Tolerance::Relative(1e-6),
            tolerance_used: Some(1e-6),
            operators: "none".into(),
            wall_closure: None,
            scheme: "euler".into(),
            dt_factor: None,
            outputs: Default::default(),
            backend: backend.into(),
            partitions: None,
            status: "completed".into(),
            error: None,
            particles: Some(100),
            steps: Some(10),
            wall_seconds: Some(wall),
            main_loop_seconds: Some(wall),
            mean_iterations: Some(2.0),
            peak_host_bytes: Some(1 << 20),
            peak_device_bytes: None,
            peak_memory_bytes: Some(1 << 20),
            velocity_error: Some(err),
            pressure_error: Some(err),
            front_time: false,
            front_memory: false,
        }
    }

    /// Merged sweeps keep every point and mark the fronts over all of them: a GPU point
    /// that is faster at the same error takes the CPU point off the time front.
    #[test]
    fn merged_sweeps_share_one_front() {
        let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
        let sweep = |points| Sweep {
            profile: "tgv2d".into(),
            error_kind: "relative L2 error".into(),
            partitions: 1,
            points,
        };
        write_all(&sweep(vec![point("cpu", 10.0, 1e-3)]), dirs[0].path()).unwrap();
        write_all(&sweep(vec![point("cuda-hypre", 1.0, 1e-3)]), dirs[1].path()).unwrap();
        let alone = redraw(dirs[0].path(), &[]).unwrap();
        assert!(alone.points[0].front_time);
        let s = redraw(dirs[0].path(), &[dirs[1].path().to_path_buf()]).unwrap();
        assert_eq!(s.points.len(), 2);
        assert!(!s.points[0].front_time && s.points[1].front_time);
        // What was merged is on disk: a redraw alone finds both points.
        assert_eq!(redraw(dirs[0].path(), &[]).unwrap().points.len(), 2);
        let mut other = sweep(vec![point("cpu", 1.0, 1e-3)]);
        other.profile = "ldc2d".into();
        write_all(&other, dirs[1].path()).unwrap();
        let e = redraw(dirs[0].path(), &[dirs[1].path().to_path_buf()]).unwrap_err();
        assert!(e.to_string().contains("a sweep of ldc2d"), "{e}");
    }

    /// A sweep on two partitions merged into one on one: each point keeps the count it
    /// ran on (the older sweep's points, which do not say theirs, take its count), and the
    /// table names the count of each.
    #[test]
    fn merged_partition_counts_stay_with_their_points() {
        let dirs = [tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap()];
        let one = Sweep {
            profile: "tgv2d".into(),
            error_kind: "relative L2 error".into(),
            partitions: 1,
            points: vec![point("cpu", 10.0, 1e-3)],
        };
        let two = Sweep {
            partitions: 2,
            points: vec![point("cpu", 6.0, 1e-3)],
            ..one.clone()
        };
        write_all(&one, dirs[0].path()).unwrap();
        write_all(&two, dirs[1].path()).unwrap();
        let s = redraw(dirs[0].path(), &[dirs[1].path().to_path_buf()]).unwrap();
        let n: Vec<usize> = s.points.iter().map(|p| p.partitions_in(&s)).collect();
        assert_eq!(n, [1, 2]);
        assert!(s.mixed_partitions() && !one.mixed_partitions());
        let md = markdown(&s);
        assert!(
            md.contains("cpu, N = 1") && md.contains("cpu, N = 2"),
            "{md}"
        );
        assert!(csv(&s).lines().nth(2).unwrap().ends_with(",2"));
        // Read back, the counts are the points' own.
        let again = read(dirs[0].path()).unwrap();
        assert_eq!(again.points[1].partitions, Some(2));
    }
}
