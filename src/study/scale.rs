//! `eisph scale strong|weak PROFILE --partitions 1,2,4`: a scaling series through
//! `mpirun`, with the paper's speed-up and efficiency (eq. 21–22), S_N = T_1 P_N / (T_N P_1)
//! and E_N = S_N / N, T the main loop's time per step and P the particle count; and the
//! solver iterations against N (Fig. 14). Strong: the profile as it is. Weak: the domain
//! (and so the particle count) grows N-fold along x, the decomposition axis (the analytic
//! Taylor–Green and Antuono flows are periodic in x with period 1, so they stay exact).
//!
//! `--nodes 1,2` runs each N also on that many pretend nodes (`EISPH_PRETEND_NODES`: the
//! same host split into contiguous groups of ranks, each with its node leader, the
//! halos and commands between them over MPI), beside one node: what a job on several
//! nodes costs, measured on one machine (the transport is shared memory then, so the
//! figures are the software's cost, not a network's).

use super::launch::{self, Launch};
use crate::error::RunError;
use crate::output::rundir::{write_atomic, write_json_atomic};
use crate::profile::Profile;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kind {
    Strong,
    Weak,
}

/// One point of the series.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub partitions: usize,
    /// The (pretend) nodes the run was split into.
    pub nodes: usize,
    /// The halos between nodes per step: bytes sent by all workers, and the longest wait
    /// of one worker (s).
    pub between_nodes_bytes_per_step: f64,
    pub between_nodes_wait_per_step: f64,
    pub particles: u64,
    pub steps: u64,
    pub seconds_per_step: f64,
    pub speedup: f64,
    pub efficiency: f64,
    pub mean_iterations: f64,
    pub imbalance: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Series {
    pub kind: String,
    pub profile: String,
    pub fixed_iterations: Option<u32>,
    pub backend: String,
    pub points: Vec<Point>,
}

/// The profile of partition count `n` in a series.
pub fn profile_for(p: &Profile, kind: Kind, n: usize, fixed: Option<u32>) -> Profile {
    let mut q = p.clone();
    q.name = format!(
        "{}-{}-np{n}",
        p.name,
        if kind == Kind::Strong {
            "strong"
        } else {
            "weak"
        }
    );
    q.partitions = None;
    q.output.lines = false;
    q.output.progress = crate::profile::ProgressMode::Never;
    if fixed.is_some() {
        q.solver.fixed_iterations = fixed;
    }
    if kind == Kind::Weak {
        q.domain.length[0] *= n as f64;
    }
    q
}

/// Run the series (each N on each of `nodes` pretend node counts up to N); writes
/// scale.json, scale.md and scale.svg into `out`.
#[allow(clippy::too_many_arguments)]
pub fn run(
    p: &Profile,
    kind: Kind,
    ns: &[usize],
    nodes: &[usize],
    fixed: Option<u32>,
    backend: crate::backend::BackendChoice,
    oversubscribe: bool,
    out: &Path,
) -> Result<Series, RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let mut points: Vec<Point> = Vec::new();
    let runs = ns
        .iter()
        .flat_map(|&n| nodes.iter().filter(move |&&k| k <= n).map(move |&k| (n, k)));
    for (n, k) in runs {
        let q = profile_for(p, kind, n, fixed);
        let mut l = Launch {
            oversubscribe,
            always_mpirun: true,
            ..Launch::new(n, backend)
        };
        let tag = if k > 1 {
            l.env
                .push((crate::parallel::nodes::PRETEND_NODES.into(), k.to_string()));
            format!("np{n}-nodes{k}")
        } else {
            format!("np{n}")
        };
        let f = launch::run(&q, out, Some(&tag), &l)?;
        if !f.success {
            return Err(RunError::Internal(format!(
                "the N = {n} run failed: {}",
                f.error().unwrap_or_default()
            )));
        }
        let Some(m) = f.completed() else {
            return Err(RunError::Internal(format!(
                "N = {n}: no completed metrics.json in {}",
                f.dir.display()
            )));
        };
        let steps = m.steps.max(1);
        let between = &m.between_nodes;
        // Speed-up and efficiency are filled in below, against the first point.
        points.push(Point {
            partitions: n,
            nodes: m.nodes,
            between_nodes_bytes_per_step: between.iter().map(|b| b.bytes_sent_per_step).sum(),
            between_nodes_wait_per_step: between
                .iter()
                .map(|b| b.wait_seconds_per_step)
                .fold(0.0, f64::max),
            particles: m.particles.total as u64,
            steps,
            seconds_per_step: m.main_loop_seconds / steps as f64,
            speedup: 0.0,
            efficiency: 0.0,
            mean_iterations: m.mean_iterations().unwrap_or(0.0),
            imbalance: m.partition_imbalance,
        });
    }
    let Some(first) = points.first() else {
        return Err(RunError::Usage(
            "--nodes: no count ≤ the partition counts, so nothing to run".into(),
        ));
    };
    let (n1, p1, t1) = (
        first.partitions as f64,
        first.particles as f64,
        first.seconds_per_step,
    );
    for q in &mut points {
        // Relative to the first point (N_1 = 1 in the paper).
        let s = t1 * q.particles as f64 / (q.seconds_per_step * p1);
        q.speedup = s * n1;
        q.efficiency = s * n1 / q.partitions as f64;
    }
    let series = Series {
        kind: format!("{kind:?}").to_lowercase(),
        profile: p.name.clone(),
        fixed_iterations: fixed,
        backend: backend.name().to_string(),
        points,
    };
    write_json_atomic(&out.join("scale.json"), &series)?;
    write_atomic(&out.join("scale.md"), markdown(&series).as_bytes())?;
    write_atomic(&out.join("scale.svg"), svg(&series).as_bytes())?;
    Ok(series)
}

pub fn markdown(s: &Series) -> String {
    let mut o = format!(
        "{} scaling of {} ({} backend{}): S_N = T_1 P_N / (T_N P_1), E_N = S_N / N (eq. 21–22)\n\n",
        s.kind,
        s.profile,
        s.backend,
        s.fixed_iterations
            .map_or(String::new(), |k| format!(", {k} fixed iterations"))
    );
    let mut t = crate::table::Table::new([
        "N",
        "nodes",
        "halo between nodes (B/step)",
        "its wait (ms/step)",
        "particles",
        "s/step",
        "S_N",
        "E_N",
        "GMRES its/step",
        "imbalance",
    ]);
    for p in &s.points {
        t.row([
            p.partitions.to_string(),
            p.nodes.to_string(),
            if p.nodes > 1 {
                format!("{:.0}", p.between_nodes_bytes_per_step)
            } else {
                "–".into()
            },
            if p.nodes > 1 {
                format!("{:.3}", 1e3 * p.between_nodes_wait_per_step)
            } else {
                "–".into()
            },
            p.particles.to_string(),
            format!("{:.4}", p.seconds_per_step),
            format!("{:.3}", p.speedup),
            format!("{:.3}", p.efficiency),
            format!("{:.2}", p.mean_iterations),
            format!("{:.3}", p.imbalance),
        ]);
    }
    o.push_str(&t.render());
    o
}

/// E_N against N, with the ideal line (as the paper's Fig. 15–16).
pub fn svg(s: &Series) -> String {
    use plotters::prelude::*;
    crate::plot::register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (720, 480)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let nmax = s.points.iter().map(|p| p.partitions).max().unwrap_or(1) as f64;
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(
                format!("{} scaling efficiency, {}", s.kind, s.profile),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.5f64..nmax + 0.5, 0.0f64..1.2)
        else {
            return String::new();
        };
        let _ = chart
            .configure_mesh()
            .x_desc("partitions N")
            .y_desc("efficiency E_N")
            .draw();
        let ideal = BLACK.mix(0.5);
        if let Ok(a) =
            chart.draw_series(LineSeries::new(vec![(0.5, 1.0), (nmax + 0.5, 1.0)], ideal))
        {
            a.label("ideal")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], ideal));
        }
        let mut counts: Vec<usize> = s.points.iter().map(|p| p.nodes).collect();
        counts.sort_unstable();
        counts.dedup();
        for (i, &k) in counts.iter().enumerate() {
            let c = Palette99::pick(i).to_rgba();
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.nodes == k)
                .map(|p| (p.partitions as f64, p.efficiency))
                .collect();
            let label = if k == 1 {
                "measured, one node".to_string()
            } else {
                format!("measured, {k} pretend nodes")
            };
            if let Ok(a) = chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))) {
                a.label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
            }
            let _ = chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())));
        }
        let _ = crate::plot::legend(&mut chart, SeriesLabelPosition::LowerLeft);
        let _ = root.present();
    }
    out
}
