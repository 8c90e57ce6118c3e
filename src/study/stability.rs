//! `eisph stability PROFILE`: a grid of Δt factors C (Δt = dp/(C u_max)) against Reynolds
//! numbers, one `eisph run` each, every run classified from its own exit code and
//! `metrics.json`: stable (it reached the end time), unstable (the blow-up error: a
//! non-finite velocity, |u| above `time.max_velocity`, or max |u| grown past
//! `time.max_speed_growth` in one step), solver failure (GMRES did not
//! converge or gave a non-finite pressure), or error (anything else). Writes
//! `stability.json`, `stability.md` and the map `stability.svg`.
//!
//! Every run goes to the same horizon, stated in the map: `flow_times` × L_ref/u_ref (the
//! domain's first length over the reference speed), whatever the profile's end time, with
//! no step limit, so that an unstable cell has the steps to show itself (an instability at
//! C = 2 on the 2D Taylor–Green flow at Re 1000 grows for ~140 steps, t ≈ 0.6 at dp 0.04,
//! before it is caught). With several operator sets (`operators.gradient_correction`) the
//! map has one panel each, side by side.

use super::launch::{self, Launch};
use crate::error::RunError;
use crate::output::rundir::{write_atomic, write_json_atomic};
use crate::profile::{GradientCorrection, Profile};
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Stable,
    /// Reached the horizon, but with a velocity error (against the exact solution) past
    /// the map's bound: not a stable result.
    Inaccurate,
    Unstable,
    SolverFailure,
    Error,
}

#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub operators: GradientCorrection,
    pub dt_factor: f64,
    pub reynolds: f64,
    pub outcome: Outcome,
    /// Steps run (completed runs) or the step a failed run stopped at.
    pub steps: Option<u64>,
    /// Mean GMRES iterations a step of a completed run.
    pub mean_iterations: Option<f64>,
    /// The relative L2 velocity error at the horizon, for a case with an exact solution.
    pub velocity_l2: Option<f64>,
    pub message: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Map {
    pub profile: String,
    pub partitions: usize,
    /// Whether the profile pins the pressure (an all-Neumann PPE is singular unpinned).
    pub pinned: bool,
    pub h_over_dp: f64,
    /// Every run's end time (L_ref/u_ref) and the flow times it is.
    pub end_time: f64,
    pub flow_times: f64,
    /// The velocity error (relative L2 at the horizon) past which a cell that reached it
    /// is inaccurate.
    pub error_bound: f64,
    pub cells: Vec<Cell>,
}

/// The end time of `flow_times` flow times L_ref/u_ref of the profile's flow.
pub fn horizon(p: &Profile, flow_times: f64) -> f64 {
    flow_times * p.domain.length[0] / p.u_ref()
}

/// Classify a finished run from its exit status and its metrics' error text.
pub fn classify(success: bool, error: Option<&str>) -> Outcome {
    match (success, error) {
        (true, _) => Outcome::Stable,
        (false, Some(e)) if e.contains("blow-up") => Outcome::Unstable,
        (false, Some(e)) if e.contains("did not converge") || e.contains("non-finite pressure") => {
            Outcome::SolverFailure
        }
        (false, _) => Outcome::Error,
    }
}

/// The grid of one study: C values, Reynolds numbers, operator sets, horizon.
pub struct Grid<'a> {
    pub dt_factors: &'a [f64],
    pub reynolds: &'a [f64],
    pub operators: &'a [GradientCorrection],
    pub flow_times: f64,
    /// A cell with an exact solution whose relative L2 velocity error at the horizon
    /// passes this is inaccurate, not stable.
    pub error_bound: f64,
}

/// The default [`Grid::error_bound`]: 10 %.
pub const ERROR_BOUND: f64 = 0.1;

/// Run the grid with `partitions` ranks a run (through mpirun for more than one).
pub fn run(
    p: &Profile,
    grid: &Grid,
    partitions: usize,
    backend: crate::backend::BackendChoice,
    out: &Path,
) -> Result<Map, RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let end_time = horizon(p, grid.flow_times);
    let mut cells = Vec::new();
    for &ops in grid.operators {
        for &re in grid.reynolds {
            for &c in grid.dt_factors {
                let mut cell = run_cell(p, ops, re, c, end_time, partitions, backend, out)?;
                if cell.outcome == Outcome::Stable
                    && cell
                        .velocity_l2
                        .is_some_and(|e| e.is_nan() || e > grid.error_bound)
                {
                    cell.outcome = Outcome::Inaccurate;
                }
                cells.push(cell);
            }
        }
    }
    let map = Map {
        profile: p.name.clone(),
        partitions,
        pinned: p.pressure.pin.is_some(),
        h_over_dp: p.particles.h_over_dp,
        end_time,
        flow_times: grid.flow_times,
        error_bound: grid.error_bound,
        cells,
    };
    write_json_atomic(&out.join("stability.json"), &map)?;
    write_atomic(&out.join("stability.md"), markdown(&map, grid).as_bytes())?;
    write_atomic(&out.join("stability.svg"), svg(&map, grid).as_bytes())?;
    Ok(map)
}

#[allow(clippy::too_many_arguments)]
fn run_cell(
    p: &Profile,
    ops: GradientCorrection,
    re: f64,
    c: f64,
    end_time: f64,
    partitions: usize,
    backend: crate::backend::BackendChoice,
    out: &Path,
) -> Result<Cell, RunError> {
    let mut q = p.clone();
    q.name = if ops == p.operators.gradient_correction {
        format!("{}-C{c}-Re{re}", p.name)
    } else {
        format!("{}-{}-C{c}-Re{re}", p.name, ops.name())
    };
    q.operators.gradient_correction = ops;
    q.time.end_time = end_time;
    q.time.max_steps = Some(u64::MAX);
    q.time.steady_tolerance = None;
    q.time.dt_factor = c;
    q.fluid.reynolds = re;
    q.output.lines = false;
    q.output.progress = crate::profile::ProgressMode::Never;
    let mut l = Launch::new(partitions, backend);
    l.oversubscribe = true;
    let f = launch::run(&q, out, None, &l)?;
    let error = f.error();
    let m = f.metrics.as_ref();
    Ok(Cell {
        operators: ops,
        dt_factor: c,
        reynolds: re,
        outcome: classify(f.success, error.as_deref()),
        steps: m.and_then(|m| match f.completed() {
            Some(done) => Some(done.steps),
            None => m.failed_at_step(),
        }),
        mean_iterations: f.mean_iterations(),
        velocity_l2: f
            .completed()
            .and_then(|m| m.errors.as_ref())
            .map(|e| e.velocity_l2),
        message: error,
    })
}

fn word(o: Outcome) -> &'static str {
    match o {
        Outcome::Stable => "stable",
        Outcome::Inaccurate => "inaccurate",
        Outcome::Unstable => "unstable",
        Outcome::SolverFailure => "solver failure",
        Outcome::Error => "error",
    }
}

pub fn markdown(m: &Map, grid: &Grid) -> String {
    let mut s = format!(
        "Stability of {} (N = {}, h/dp = {:.4}{}; every run to t = {} ({} flow times L/u_ref); \
         rows Re, columns C in Δt = dp/(C u_max))\n",
        m.profile,
        m.partitions,
        m.h_over_dp,
        if m.pinned {
            ""
        } else {
            ", pressure not pinned"
        },
        m.end_time,
        m.flow_times,
    );
    for &ops in grid.operators {
        s.push_str(&format!(
            "\noperators.gradient_correction = \"{}\"{}\n\n",
            ops.name(),
            if ops == GradientCorrection::None {
                " (the paper's operators)"
            } else {
                ""
            }
        ));
        let mut t = crate::table::Table::new(
            std::iter::once("Re \\ C".to_string())
                .chain(grid.dt_factors.iter().map(|c| c.to_string())),
        );
        for &re in grid.reynolds {
            t.row(
                std::iter::once(re.to_string()).chain(grid.dt_factors.iter().map(|&c| {
                    m.cells
                        .iter()
                        .find(|x| x.operators == ops && x.reynolds == re && x.dt_factor == c)
                        .map_or("–".to_string(), |x| {
                            let l2 = x
                                .velocity_l2
                                .map_or(String::new(), |e| format!(", L2 {e:.1e}"));
                            match (x.outcome, x.mean_iterations) {
                                (Outcome::Stable, Some(i)) => format!("stable ({i:.1} its{l2})"),
                                (Outcome::Inaccurate, _) => format!(
                                    "inaccurate ({}{l2})",
                                    x.steps.map_or(String::new(), |k| format!("{k} steps"))
                                ),
                                (o, _) => match x.steps {
                                    Some(k) if o != Outcome::Stable => {
                                        format!("{} (step {k})", word(o))
                                    }
                                    _ => word(o).to_string(),
                                },
                            }
                        })
                })),
            );
        }
        s.push_str(&t.render());
    }
    s
}

/// The map: C on a log axis, Re on a log axis, one coloured mark per run.
pub fn svg(m: &Map, grid: &Grid) -> String {
    use plotters::prelude::*;
    crate::plot::register_font();
    let k = grid.operators.len().max(1);
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (720 * k as u32, 500)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let (c0, c1) = m.cells.iter().fold((f64::MAX, 0.0f64), |(a, b), x| {
            (a.min(x.dt_factor), b.max(x.dt_factor))
        });
        let (r0, r1) = m.cells.iter().fold((f64::MAX, 0.0f64), |(a, b), x| {
            (a.min(x.reynolds), b.max(x.reynolds))
        });
        for (panel, &ops) in root.split_evenly((1, k)).iter().zip(grid.operators) {
            let Ok(mut ch) = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{}, gradient_correction {} (N = {}, h/dp = {:.3}, t = {})",
                        m.profile,
                        ops.name(),
                        m.partitions,
                        m.h_over_dp,
                        m.end_time
                    ),
                    ("sans-serif", 18),
                )
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    // Room on the right for the legend.
                    (c0 / 1.6..c1 * 6.0).log_scale(),
                    (r0 / 2.0..r1 * 2.0).log_scale(),
                )
            else {
                return String::new();
            };
            let _ = ch
                .configure_mesh()
                .x_desc("C in Δt = dp / (C u_max)")
                .y_desc("Reynolds number")
                .draw();
            for (o, color) in [
                (Outcome::Stable, GREEN),
                (Outcome::Inaccurate, RGBColor(230, 140, 0)),
                (Outcome::Unstable, RED),
                (Outcome::SolverFailure, MAGENTA),
                (Outcome::Error, BLACK),
            ] {
                let pts: Vec<(f64, f64)> = m
                    .cells
                    .iter()
                    .filter(|x| x.operators == ops && x.outcome == o)
                    .map(|x| (x.dt_factor, x.reynolds))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                if let Ok(a) =
                    ch.draw_series(pts.iter().map(|&q| Circle::new(q, 7, color.filled())))
                {
                    a.label(word(o))
                        .legend(move |(x, y)| Circle::new((x + 8, y), 5, color.filled()));
                }
            }
            let _ = crate::plot::legend(&mut ch, SeriesLabelPosition::UpperRight);
        }
        let _ = root.present();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_from_the_error_text() {
        assert_eq!(classify(true, None), Outcome::Stable);
        assert_eq!(
            classify(
                false,
                Some("step 12, t = 0.1: blow-up: max |u| = 1e3 (bound 100)")
            ),
            Outcome::Unstable
        );
        assert_eq!(
            classify(
                false,
                Some("rank 0, step 3: the PPE solve did not converge: ...")
            ),
            Outcome::SolverFailure
        );
        assert_eq!(classify(false, Some("disk full")), Outcome::Error);
    }

    #[test]
    fn the_table_gives_the_step_an_unstable_run_stopped_at() {
        let cell = |c: f64, outcome, steps, its| Cell {
            operators: GradientCorrection::None,
            dt_factor: c,
            reynolds: 10.0,
            outcome,
            steps,
            mean_iterations: its,
            velocity_l2: None,
            message: None,
        };
        let m = Map {
            profile: "p".into(),
            partitions: 1,
            pinned: true,
            h_over_dp: 1.5,
            end_time: 2.0,
            flow_times: 2.0,
            error_bound: ERROR_BOUND,
            cells: vec![
                cell(20.0, Outcome::Stable, Some(100), Some(6.04)),
                cell(5.0, Outcome::Unstable, Some(23), None),
                cell(1.0, Outcome::Error, None, None),
            ],
        };
        let grid = Grid {
            dt_factors: &[20.0, 5.0, 1.0],
            reynolds: &[10.0],
            operators: &[GradientCorrection::None],
            flow_times: 2.0,
            error_bound: ERROR_BOUND,
        };
        let t = markdown(&m, &grid);
        assert!(
            t.contains("every run to t = 2 (2 flow times L/u_ref)"),
            "{t}"
        );
        assert!(
            t.contains("| 10 | stable (6.0 its) | unstable (step 23) | error |"),
            "{t}"
        );
    }
}
