//! What a plan writes: plan.md (the chosen setting, the next two, every group's fit and
//! reason), plan.json and the chosen profile.

use super::choose::{Plan, Target, profile_of};
use crate::error::RunError;
use crate::output::rundir::{write_atomic, write_json_atomic};
use crate::profile::Profile;
use std::fmt::Write;
use std::path::Path;

/// What the target asks, in words.
pub fn describe(t: &Target, error_kind: &str) -> String {
    match t {
        Target::Error(e) => format!("{error_kind} ≤ {e:e}"),
        Target::Gci { output, value } => format!("GCI of `{output}` ≤ {value:e}"),
        Target::WallSeconds(w) => format!("the most accurate within {w} s of wall time"),
        Target::MemoryGib(g) => format!("the most accurate within {g} GiB of peak memory"),
    }
}

/// plan.md: the target, the chosen setting and the next two, every group's fit.
pub fn markdown(plan: &Plan, error_kind: &str, written: Option<&Path>) -> String {
    let mut s = format!(
        "# Plan for {}: {}\n\n",
        plan.profile,
        describe(&plan.target, error_kind)
    );
    match (plan.chosen, written) {
        (Some(_), Some(w)) => {
            let _ = writeln!(s, "Chosen profile: `{}`.\n", w.display());
        }
        _ => s.push_str(
            "No setting meets the target within the limits (see each group's reason).\n\n",
        ),
    }
    let mut t = crate::table::Table::new([
        "rank",
        "operators",
        "scheme",
        "C",
        "tol",
        "h/dp",
        "backend",
        "N",
        "dp",
        "predicted error",
        "predicted wall (s)",
        "predicted peak (MiB)",
        "error fit c·dp^p",
        "cost per particle-step (µs)",
        "steps ∝ dp^e",
        "finest swept dp",
        "note",
    ]);
    for (k, c) in plan.candidates.iter().enumerate() {
        let f = |v: f64, d: usize| {
            if v.is_finite() {
                format!("{v:.d$}")
            } else {
                "–".into()
            }
        };
        let e = |v: f64| {
            if v.is_finite() {
                format!("{v:.2e}")
            } else {
                "–".into()
            }
        };
        t.row([
            if c.refused.is_none() {
                (k + 1).to_string()
            } else {
                "–".into()
            },
            crate::study::sweep::operators_label(&c.operators, c.wall_closure.as_deref()),
            c.scheme.clone(),
            c.dt_factor.map_or("–".into(), |v| v.to_string()),
            c.tolerance.clone(),
            format!("{:.4}", c.h_over_dp),
            c.backend.clone(),
            c.partitions.to_string(),
            if c.dp.is_finite() {
                format!("1/{:.0}", 1.0 / c.dp)
            } else {
                "–".into()
            },
            e(c.predicted_error),
            f(c.predicted_wall_seconds, 1),
            c.predicted_memory_bytes
                .map_or("–".into(), |m| f(m / 1048576.0, 0)),
            format!("{} dp^{}", e(c.error_fit.0), f(c.error_fit.1, 2)),
            c.cost.map_or("–".into(), |k| {
                let n = k.finest_particles;
                f(
                    1e6 * k.per_particle_step.0 * n.powf(k.per_particle_step.1),
                    3,
                )
            }),
            c.cost.map_or("–".into(), |k| f(k.steps.1, 2)),
            c.finest_swept_dp.to_string(),
            c.refused.clone().unwrap_or_default(),
        ]);
    }
    s.push_str(&t.render());
    s
}

/// Write plan.json, plan.md and, where a setting was chosen, the chosen profile.
pub fn write(
    p: &Profile,
    plan: &Plan,
    error_kind: &str,
    out: &Path,
    profile_out: &Path,
) -> Result<Option<Profile>, RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::io(out, e))?;
    let chosen = match plan.chosen {
        Some(k) => {
            let q = profile_of(p, &plan.candidates[k])?;
            write_json_atomic(profile_out, &q)?;
            Some(q)
        }
        None => None,
    };
    write_json_atomic(&out.join("plan.json"), plan)?;
    let md = markdown(plan, error_kind, chosen.as_ref().map(|_| profile_out));
    write_atomic(&out.join("plan.md"), md.as_bytes())?;
    Ok(chosen)
}
