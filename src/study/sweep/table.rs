//! A sweep's tables: sweep.csv and sweep.md.

use super::data::Sweep;
use crate::profile::Tolerance;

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
    let mixed = s.mixed_partitions();
    let ranks = if mixed {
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
            if mixed {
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
