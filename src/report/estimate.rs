//! The error estimates of `eisph report`: for each family of runs that differ only in
//! spacing (the same profile but for `name`, `particles.dp`, `partitions` and `output`),
//! Richardson extrapolation and the GCI ([`crate::richardson`]) of every scalar output
//! the runs share (metrics.json `outputs`: kinetic energy, probe velocities, a cavity's
//! extrema) and of the line profiles; the true error beside each where it is known (an
//! exact solution, or the cavity's reference tables), with whether the GCI brackets it.
//!
//! The formal order is 4 for `operators.gradient_correction = "fourth_order"` and 2 for
//! the others (the walls and the paper's operators are second order at best).

use crate::error::RunError;
use crate::output::rundir::write_atomic;
use crate::richardson::{self, Estimate, Level};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What the estimates need of a finished run.
pub struct RunOutputs {
    pub dir: PathBuf,
    pub dp: f64,
    /// The profile without what may differ within a family.
    pub family: serde_json::Value,
    pub outputs: BTreeMap<String, f64>,
    /// Where each output's true value is known: the exact solution's, or a reference's.
    pub truth: BTreeMap<String, f64>,
    /// The line files whose profiles are estimated, and how to read them.
    pub lines: Vec<LineSource>,
}

/// A profile saved by a run: its file, the coordinate column and the value column, and
/// the column of the truth at the same points, if any.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct LineSource {
    pub file: String,
    pub value: String,
    pub truth: Option<String>,
}

/// The family key of a profile (JSON as in `profile.json`).
pub fn family_of(profile: &serde_json::Value) -> serde_json::Value {
    let mut f = profile.clone();
    if let Some(o) = f.as_object_mut() {
        for k in ["name", "partitions", "output"] {
            o.remove(k);
        }
        if let Some(p) = o.get_mut("particles").and_then(|p| p.as_object_mut()) {
            p.remove("dp");
        }
    }
    f
}

/// A short label of a family: case, dimension, Re, operators and closure.
fn label(f: &serde_json::Value) -> String {
    let s = |v: &serde_json::Value| v.as_str().map(str::to_string);
    format!(
        "{} {}D, Re {}, operators {}, walls {}, {}",
        s(&f["case"]["type"]).unwrap_or_else(|| "?".into()),
        f["dimensions"].as_u64().unwrap_or(0),
        f["fluid"]["reynolds"].as_f64().unwrap_or(f64::NAN),
        s(&f["operators"]["gradient_correction"]).unwrap_or_else(|| "none".into()),
        s(&f["operators"]["wall_closure"]).unwrap_or_else(|| "mirror".into()),
        s(&f["time"]["scheme"]).unwrap_or_else(|| "euler".into()),
    )
}

fn formal_order(f: &serde_json::Value) -> f64 {
    match f["operators"]["gradient_correction"].as_str() {
        Some("fourth_order") => 4.0,
        _ => 2.0,
    }
}

/// Read one column pair of a CSV (coordinate first), sorted by coordinate.
fn read_line(path: &Path, value: &str) -> Option<Vec<(f64, f64)>> {
    let mut r = csv::Reader::from_path(path).ok()?;
    let header: Vec<String> = r.headers().ok()?.iter().map(str::to_string).collect();
    let k = header.iter().position(|h| h == value)?;
    let mut rows: Vec<(f64, f64)> = r
        .records()
        .map_while(Result::ok)
        .filter_map(|rec| Some((rec.get(0)?.parse().ok()?, rec.get(k)?.parse().ok()?)))
        .collect();
    // By coordinate (the reference tables run either way): [`at`] interpolates in order.
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    (!rows.is_empty()).then_some(rows)
}

/// Linear interpolation in sorted samples.
fn at(samples: &[(f64, f64)], c: f64) -> f64 {
    let k = samples
        .partition_point(|s| s.0 <= c)
        .clamp(1, samples.len().max(2) - 1);
    let ((x0, v0), (x1, v1)) = (samples[k - 1], samples[k]);
    if x1 == x0 {
        return v0;
    }
    v0 + (v1 - v0) * (c - x0) / (x1 - x0)
}

fn sci(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3e}")
    } else {
        "–".into()
    }
}

/// One estimated row: name, estimate, true error of the finest run (if known).
struct Row {
    name: String,
    e: Estimate,
    true_error: Option<f64>,
}

/// The section, appended to `s`; CSV files of each family's rows and of each line's
/// pointwise GCI go into `out`.
pub fn section(runs: &[RunOutputs], s: &mut String, out: &Path) -> Result<(), RunError> {
    let mut families: Vec<(serde_json::Value, Vec<&RunOutputs>)> = Vec::new();
    for r in runs.iter().filter(|r| r.dp.is_finite()) {
        match families.iter_mut().find(|(f, _)| *f == r.family) {
            Some((_, g)) => g.push(r),
            None => families.push((r.family.clone(), vec![r])),
        }
    }
    let mut n = 0;
    for (family, mut g) in families {
        g.sort_by(|a, b| a.dp.total_cmp(&b.dp));
        g.dedup_by(|a, b| (a.dp - b.dp).abs() <= 1e-12 * b.dp);
        if g.len() < 2 {
            continue;
        }
        n += 1;
        let formal = formal_order(&family);
        let name = label(&family);
        let mut rows = Vec::new();
        let names: Vec<&String> = g[0]
            .outputs
            .keys()
            .filter(|k| g.iter().all(|r| r.outputs.contains_key(*k)))
            .collect();
        for k in names {
            let levels: Vec<Level> = g
                .iter()
                .map(|r| Level {
                    h: r.dp,
                    f: r.outputs[k],
                })
                .collect();
            if let Ok(e) = richardson::estimate(&levels, formal) {
                let true_error = g[0].truth.get(k).map(|t| (e.value - t).abs());
                rows.push(Row {
                    name: k.clone(),
                    e,
                    true_error,
                });
            }
        }
        let mut point_files = Vec::new();
        for src in g[0]
            .lines
            .iter()
            .filter(|l| g.iter().all(|r| r.lines.contains(l)))
        {
            let Some(read) = g
                .iter()
                .map(|r| read_line(&r.dir.join("lines").join(&src.file), &src.value))
                .collect::<Option<Vec<_>>>()
            else {
                continue;
            };
            // The coarsest run's coordinates; every run interpolated onto them.
            let coords: Vec<f64> = read[read.len() - 1].iter().map(|p| p.0).collect();
            let values: Vec<Vec<f64>> = read
                .iter()
                .map(|samples| coords.iter().map(|&c| at(samples, c)).collect())
                .collect();
            let hs: Vec<f64> = g.iter().map(|r| r.dp).collect();
            let Ok((e, each)) = richardson::profile_estimate(&hs, &values, formal) else {
                continue;
            };
            let truth = src.truth.as_ref().and_then(|t| {
                let v = read_line(&g[0].dir.join("lines").join(&src.file), t)?;
                Some(coords.iter().map(|&c| at(&v, c)).collect::<Vec<f64>>())
            });
            let mut csv = String::from("coordinate,finest,gci,true_error\n");
            let mut worst: Option<f64> = None;
            let mut outside = 0;
            for (k, &c) in coords.iter().enumerate() {
                let te = truth.as_ref().map(|t| (values[0][k] - t[k]).abs());
                if let Some(te) = te {
                    worst = Some(worst.map_or(te, |w: f64| w.max(te)));
                    outside += usize::from(te > each[k]);
                }
                let _ = writeln!(
                    csv,
                    "{c:.10},{:.12e},{:.6e},{}",
                    values[0][k],
                    each[k],
                    te.map_or(String::new(), |v| format!("{v:.6e}"))
                );
            }
            let stem = src.file.trim_end_matches(".csv");
            let file = format!("gci-{n}-{stem}-{}.csv", src.value);
            write_atomic(&out.join(&file), csv.as_bytes())?;
            point_files.push((file, truth.is_some().then_some((outside, coords.len()))));
            rows.push(Row {
                name: format!("line {stem}: {} (max over points)", src.value),
                e,
                true_error: worst,
            });
        }
        let dps: Vec<String> = g.iter().map(|r| format!("{}", r.dp)).collect();
        let _ = writeln!(
            s,
            "\n## Error estimates: {name}\n\nRichardson extrapolation and the grid \
             convergence index (Celik et al. 2008) from dp = {}; formal order {formal}; the \
             finest run's value, its estimated error |f − f_ext| and its GCI (a 95 % band), \
             and where the truth is known its true error.\n",
            dps.join(", ")
        );
        let mut t = crate::table::Table::new([
            "output",
            "finest value",
            "extrapolated",
            "estimated error",
            "GCI",
            "F_s",
            "observed order",
            "convergence",
            "asymptotic",
            "true error",
            "within GCI",
        ]);
        let mut csv = String::from(
            "output,dp,value,extrapolated,estimated_error,gci,safety_factor,observed_order,order,convergence,asymptotic,true_error\n",
        );
        for r in &rows {
            let e = &r.e;
            let is_line = r.name.starts_with("line ");
            t.row([
                r.name.clone(),
                if is_line {
                    "–".into()
                } else {
                    format!("{:.8}", e.value)
                },
                if is_line {
                    "–".into()
                } else {
                    format!("{:.8}", e.extrapolated)
                },
                sci(e.error()),
                sci(e.gci),
                format!("{}", e.safety_factor),
                e.observed_order.map_or("–".into(), |p| format!("{p:.2}")),
                format!("{:?}", e.convergence).to_lowercase(),
                if e.asymptotic { "yes" } else { "no" }.into(),
                r.true_error.map_or("–".into(), sci),
                r.true_error.map_or("–".into(), |te| {
                    if te <= e.gci { "yes" } else { "no" }.into()
                }),
            ]);
            let _ = writeln!(
                csv,
                "\"{}\",{},{:.12e},{:.12e},{:.6e},{:.6e},{},{},{},{:?},{},{}",
                r.name,
                e.h,
                e.value,
                e.extrapolated,
                e.error(),
                e.gci,
                e.safety_factor,
                e.observed_order.map_or(String::new(), |p| p.to_string()),
                e.order,
                e.convergence,
                e.asymptotic,
                r.true_error.map_or(String::new(), |v| v.to_string())
            );
        }
        s.push_str(&t.render());
        let file = format!("estimates-{n}.csv");
        write_atomic(&out.join(&file), csv.as_bytes())?;
        let _ = writeln!(s, "\nAs CSV: [{file}]({file}).");
        for (f, bracket) in point_files {
            let _ = match bracket {
                Some((outside, all)) => writeln!(
                    s,
                    "- pointwise: [{f}]({f}), the true error outside the GCI at {outside} of \
                     {all} points"
                ),
                None => writeln!(s, "- pointwise: [{f}]({f})"),
            };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference tables run from the lid down: a line is read in coordinate order, so
    /// that interpolation between its points is right.
    #[test]
    fn lines_read_in_coordinate_order() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("u_x0.5_src.csv");
        std::fs::write(
            &f,
            "coordinate,computed,src\n1.0,1.0,1.0\n0.5,0.0,0.1\n0.0,0.0,0.0\n",
        )
        .unwrap();
        let v = read_line(&f, "computed").unwrap();
        assert_eq!(v, [(0.0, 0.0), (0.5, 0.0), (1.0, 1.0)]);
        assert!((at(&v, 0.75) - 0.5).abs() < 1e-15);
        assert_eq!(read_line(&f, "src").unwrap()[1], (0.5, 0.1));
    }

    /// A family is the profile but for name, dp, partitions and output.
    #[test]
    fn families_ignore_only_what_may_differ() {
        let a = serde_json::json!({"name": "a", "partitions": 2, "particles": {"dp": 0.1, "h_over_dp": 1.4},
            "output": {"probes": [[0.5, 0.5]]}, "operators": {"gradient_correction": "lattice"}});
        let mut b = a.clone();
        b["name"] = "b".into();
        b["particles"]["dp"] = 0.05.into();
        b["partitions"] = 1.into();
        assert_eq!(family_of(&a), family_of(&b));
        b["particles"]["h_over_dp"] = 2.0.into();
        assert_ne!(family_of(&a), family_of(&b));
        assert_eq!(formal_order(&family_of(&a)), 2.0);
    }
}
