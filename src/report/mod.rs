//! `eisph report RUN_DIR… [--out DIR]`: one `report.md` over the runs given, readable
//! without any other tool — each run's summary, errors, Table 2 and memory checkpoints,
//! and, where runs of one case differ only in spacing, the errors against dp with the
//! observed orders and a log–log chart (`convergence.svg`). Every figure is read from the
//! run directories; nothing is computed that the runs did not measure, except the orders.

pub mod estimate;
pub mod lines;

use crate::error::RunError;
use crate::output::MetricsFile;
use crate::output::rundir::write_atomic;
use std::fmt::Write;
use std::path::{Path, PathBuf};

struct Run {
    dir: PathBuf,
    /// profile.json as written.
    profile: serde_json::Value,
    name: String,
    dp: f64,
    h_over_dp: f64,
    reynolds: f64,
    case: String,
    /// ", lattice" for runs with `operators.gradient_correction = lattice`, empty for the
    /// paper's operators: series of the two sets are kept apart.
    operators: String,
    metrics: MetricsFile,
    /// A cavity run without a reference comparison in its metrics: the comparison made
    /// here from its saved lines (`output::lines::compare_saved`).
    from_lines: Vec<crate::output::lines::Compared>,
}

fn read_json(p: &Path) -> Result<serde_json::Value, RunError> {
    let text = std::fs::read_to_string(p).map_err(|e| RunError::io(p, e))?;
    serde_json::from_str(&text)
        .map_err(|e| RunError::Usage(format!("{}: not JSON: {e}", p.display())))
}

fn load(dir: &Path) -> Result<Run, RunError> {
    let profile = read_json(&dir.join("profile.json"))?;
    let mpath = dir.join("metrics.json");
    let metrics: MetricsFile = serde_json::from_value(read_json(&mpath)?).map_err(|e| {
        RunError::Usage(format!(
            "{}: not an eisph metrics.json: {e}",
            mpath.display()
        ))
    })?;
    let no_reference = metrics.finished().is_none_or(|m| !m.compared());
    let from_lines = match crate::output::references::CavityProblem::of_json(&profile) {
        Some(c) if no_reference => crate::output::lines::compare_saved(&dir.join("lines"), &c)?,
        _ => Vec::new(),
    };
    Ok(Run {
        profile: profile.clone(),
        from_lines,
        dir: dir.to_path_buf(),
        name: profile["name"].as_str().unwrap_or("?").to_string(),
        dp: profile["particles"]["dp"].as_f64().unwrap_or(f64::NAN),
        h_over_dp: profile["particles"]["h_over_dp"]
            .as_f64()
            .unwrap_or(f64::NAN),
        reynolds: profile["fluid"]["reynolds"].as_f64().unwrap_or(f64::NAN),
        operators: match profile["operators"]["gradient_correction"].as_str() {
            None | Some("none") => String::new(),
            Some(o) => format!(", {o}"),
        },
        case: format!(
            "{}-{}d",
            profile["case"]["type"].as_str().unwrap_or("?"),
            profile["dimensions"].as_u64().unwrap_or(0)
        ),
        metrics,
    })
}

/// Write the report; returns its path.
pub fn run(dirs: &[PathBuf], out: &Path) -> Result<PathBuf, RunError> {
    if dirs.is_empty() {
        return Err(RunError::Usage(
            "report: give at least one run directory".into(),
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let runs: Vec<Run> = dirs.iter().map(|d| load(d)).collect::<Result<_, _>>()?;
    let mut s = String::from("# eisph report\n\n## Runs\n\n");
    let mut t = crate::table::Table::new([
        "run",
        "case",
        "dp",
        "particles",
        "partitions",
        "backend",
        "steps",
        "wall (s)",
        "GMRES its (mean / max)",
        "velocity L2",
        "pressure L2",
        "status",
    ]);
    for r in &runs {
        let status = serde_json::to_value(r.metrics.status())
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        let head = [r.name.clone(), r.case.clone(), r.dp.to_string()];
        let Some(m) = r.metrics.finished() else {
            // A run that is still running or failed: no figures, its status and step.
            let step = r
                .metrics
                .failed_at_step()
                .map_or("–".into(), |k| k.to_string());
            let dash = || "–".to_string();
            t.row(head.into_iter().chain([
                dash(),
                dash(),
                dash(),
                step,
                dash(),
                dash(),
                dash(),
                dash(),
                status,
            ]));
            continue;
        };
        let max = m.solver_iterations.iter().copied().max().unwrap_or(0);
        let e = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3e}"));
        t.row(head.into_iter().chain([
            m.particles.total.to_string(),
            m.partitions.to_string(),
            m.backend.clone(),
            m.steps.to_string(),
            format!("{:.2}", m.wall_seconds),
            format!("{:.2} / {max}", m.mean_iterations().unwrap_or(0.0)),
            e(m.errors.as_ref().map(|e| e.velocity_l2)),
            e(m.errors.as_ref().map(|e| e.pressure_l2)),
            status,
        ]));
    }
    s.push_str(&t.render());
    convergence(&runs, &mut s, out)?;
    estimate::section(
        &runs.iter().filter_map(run_outputs).collect::<Vec<_>>(),
        &mut s,
        out,
    )?;
    lines::line_charts(
        &runs
            .iter()
            .map(|r| lines::RunLines {
                dir: r.dir.clone(),
                label: format!("dp {}, h/dp {:.3}{}", r.dp, r.h_over_dp, r.operators),
                // One chart a flow: runs of one case and Reynolds number (the reference
                // data of a cavity depend on Re).
                group: format!("{} Re {}", r.case, r.reynolds),
                dp: r.dp,
            })
            .collect::<Vec<_>>(),
        &mut s,
        out,
    )?;
    for (k, r) in runs.iter().enumerate() {
        let _ = writeln!(s, "\n## {} (`{}`)\n", r.name, r.dir.display());
        let (recorded, from_lines) = match r.metrics.finished() {
            Some(m) if m.compared() => (
                m.reference
                    .iter()
                    .chain(&m.references_beside)
                    .cloned()
                    .collect(),
                false,
            ),
            _ => (
                r.from_lines
                    .iter()
                    .map(crate::output::ReferenceComparison::from_compared)
                    .collect::<Vec<_>>(),
                true,
            ),
        };
        for refc in &recorded {
            let _ = writeln!(
                s,
                "{} {}{}:\n",
                if refc.differs.is_some() {
                    "Beside"
                } else {
                    "Against"
                },
                refc.source,
                if from_lines {
                    " (from the saved lines)"
                } else {
                    ""
                }
            );
            if let Some(why) = &refc.differs {
                let _ = writeln!(s, "(Another problem: {why}.)\n");
            }
            for line in refc.summary() {
                let _ = writeln!(s, "- {line}");
            }
            s.push('\n');
        }
        if let Ok(t) = std::fs::read_to_string(r.dir.join("timing.md")) {
            let _ = writeln!(s, "Table 2 (share of each thread's main loop):\n\n{t}");
        }
        if let Ok(m) = std::fs::read_to_string(r.dir.join("memory.md")) {
            let _ = writeln!(s, "Memory at the Fig. 13 checkpoints:\n\n{m}");
        }
        let svg = r.dir.join("memory.svg");
        if svg.exists() {
            let name = format!("memory-{k}.svg");
            std::fs::copy(&svg, out.join(&name)).map_err(|e| RunError::io(&svg, e))?;
            let _ = writeln!(s, "![memory of {}]({name})\n", r.name);
        }
    }
    let path = out.join("report.md");
    write_atomic(&path, s.as_bytes())?;
    Ok(path)
}

/// What the error estimates need of a finished run: its outputs (older runs of a cavity:
/// the extrema from its saved comparison), their truth where known, and its line files.
fn run_outputs(r: &Run) -> Option<estimate::RunOutputs> {
    let m = r.metrics.finished()?;
    let mut outputs = m.outputs.clone();
    let mut truth = m.outputs_exact.clone().unwrap_or_default();
    let saved: Vec<crate::output::ReferenceComparison> = r
        .from_lines
        .iter()
        .map(crate::output::ReferenceComparison::from_compared)
        .collect();
    let best = m
        .reference
        .as_ref()
        .or(saved.iter().find(|c| c.differs.is_none()));
    if let Some(b) = best {
        for (k, x) in &b.extrema {
            outputs.entry(k.clone()).or_insert(x.computed);
            truth.insert(k.clone(), x.reference);
        }
    }
    let mut lines = Vec::new();
    let dir = r.dir.join("lines");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|f| f.ends_with(".csv") && !f.starts_with("extrema_"))
        .collect();
    files.sort();
    for f in files {
        let Some(header) = csv::Reader::from_path(dir.join(&f)).ok().and_then(|mut c| {
            Some(
                c.headers()
                    .ok()?
                    .iter()
                    .map(str::to_string)
                    .collect::<Vec<_>>(),
            )
        }) else {
            continue;
        };
        let has = |c: &str| header.iter().any(|h| h == c);
        if has("computed") && header.len() == 3 {
            // <line>_<source>.csv: the truth only for the most accurate reference.
            let key = &header[2];
            if best.is_some_and(|b| b.source == crate::output::references::citation(key)) {
                lines.push(estimate::LineSource {
                    file: f,
                    value: "computed".into(),
                    truth: Some(key.clone()),
                });
            }
        } else {
            for q in ["u", "v", "w"].into_iter().filter(|q| has(q)) {
                let exact = format!("{q}_exact");
                lines.push(estimate::LineSource {
                    file: f.clone(),
                    value: q.into(),
                    truth: has(&exact).then_some(exact),
                });
            }
        }
    }
    Some(estimate::RunOutputs {
        dir: r.dir.clone(),
        dp: r.dp,
        family: estimate::family_of(&r.profile),
        outputs,
        truth,
        lines,
    })
}

/// The analytic errors of a finished run.
fn errors(r: &Run) -> Option<&crate::output::Errors> {
    r.metrics.finished()?.errors.as_ref()
}

/// Runs of one case with analytic errors, by spacing: the errors, observed orders and a
/// log–log chart.
fn convergence(runs: &[Run], s: &mut String, out: &Path) -> Result<(), RunError> {
    // Runs of one case, one h/dp and one operator set: a series in dp.
    let mut groups: std::collections::BTreeMap<String, Vec<&Run>> = Default::default();
    for r in runs {
        if errors(r).is_some() && r.dp.is_finite() {
            let key = format!("{}, h-dp {:.3}{}", r.case, r.h_over_dp, r.operators);
            groups.entry(key).or_default().push(r);
        }
    }
    for (case, mut g) in groups {
        if g.len() < 2 {
            continue;
        }
        g.sort_by(|a, b| b.dp.total_cmp(&a.dp));
        let _ = writeln!(s, "\n## Convergence: {case}\n");
        let mut t =
            crate::table::Table::new(["dp", "velocity L2", "order", "pressure L2", "order"]);
        let err = |r: &Run, k: &str| {
            errors(r).map_or(f64::NAN, |e| {
                if k == "velocity_l2" {
                    e.velocity_l2
                } else {
                    e.pressure_l2
                }
            })
        };
        let mut pts = (Vec::new(), Vec::new());
        for (i, r) in g.iter().enumerate() {
            let (eu, ep) = (err(r, "velocity_l2"), err(r, "pressure_l2"));
            pts.0.push((r.dp, eu));
            pts.1.push((r.dp, ep));
            let order = |k: &str, e: f64| {
                if i == 0 {
                    "–".to_string()
                } else {
                    let prev = g[i - 1];
                    format!("{:.2}", (err(prev, k) / e).ln() / (prev.dp / r.dp).ln())
                }
            };
            t.row([
                r.dp.to_string(),
                format!("{eu:.3e}"),
                order("velocity_l2", eu),
                format!("{ep:.3e}"),
                order("pressure_l2", ep),
            ]);
        }
        s.push_str(&t.render());
        let name = format!("convergence-{}.svg", crate::plot::file_stem(&case));
        write_atomic(&out.join(&name), chart(&case, &pts.0, &pts.1).as_bytes())?;
        let _ = writeln!(s, "\n![convergence of {case}]({name})");
    }
    Ok(())
}

fn chart(case: &str, u: &[(f64, f64)], p: &[(f64, f64)]) -> String {
    use plotters::prelude::*;
    crate::plot::register_font();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (720, 500)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let all: Vec<(f64, f64)> = u.iter().chain(p).copied().filter(|x| x.1 > 0.0).collect();
        let (x0, x1) = all
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), x| (a.min(x.0), b.max(x.0)));
        let (y0, y1) = all
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), x| (a.min(x.1), b.max(x.1)));
        let Ok(mut c) = ChartBuilder::on(&root)
            .caption(format!("L2 error against dp, {case}"), ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                (x0 / 1.5..x1 * 1.5).log_scale(),
                (y0 / 3.0..y1 * 3.0).log_scale(),
            )
        else {
            return String::new();
        };
        let _ = c
            .configure_mesh()
            .x_desc("particle spacing dp (L_ref)")
            .y_desc("relative L2 error")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw();
        for (data, color, label) in [(u, BLUE, "velocity"), (p, RED, "pressure")] {
            if let Ok(a) = c.draw_series(LineSeries::new(data.to_vec(), color.stroke_width(2))) {
                a.label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
            }
            let _ = c.draw_series(data.iter().map(|&q| Circle::new(q, 4, color.filled())));
        }
        // A second-order guide through the finest velocity point.
        if let Some(&(dx, ey)) = u.last() {
            let guide: Vec<(f64, f64)> = [x0, x1]
                .iter()
                .map(|&x| (x, ey * (x / dx).powi(2)))
                .collect();
            let g = BLACK.mix(0.4);
            if let Ok(a) = c.draw_series(LineSeries::new(guide, g)) {
                a.label("order 2")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], g));
            }
        }
        let _ = crate::plot::legend(&mut c, SeriesLabelPosition::LowerRight);
        let _ = root.present();
    }
    out
}
