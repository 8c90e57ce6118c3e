//! `solver.tolerance = "auto"`: the run resolves it from the operators' truncation error,
//! records the number, and its errors stay within 1 % of a 1e-12 solve's in fewer
//! iterations, for the lattice set, the fourth-order set and a cavity.

mod common;

/// A run's metrics and its fields (velocity components, pressure).
type Run = (serde_json::Value, (Vec<Vec<f64>>, Vec<f64>));

/// Runs `v` with tolerance "auto" and 1e-12; returns (auto's run, the tight run) after
/// checking the tolerance the auto run recorded.
fn both(dir: &std::path::Path, v: &serde_json::Value) -> (Run, Run) {
    let mut runs = Vec::new();
    for tol in [serde_json::json!("auto"), serde_json::json!(1e-12)] {
        let mut w = v.clone();
        let name = format!(
            "{}-{}",
            v["name"].as_str().unwrap(),
            tol.as_str().unwrap_or("tight")
        );
        w["name"] = name.into();
        w["solver"]["tolerance"] = tol;
        w["output"] = serde_json::json!({ "fields": true, "lines": false });
        let m = common::run_profile(dir, &w);
        let fields = common::read_fields(&dir.join("runs").join(w["name"].as_str().unwrap()));
        runs.push((m, fields, w));
    }
    let (tight_m, tight_f, _) = runs.pop().unwrap();
    let (auto_m, auto_f, w) = runs.pop().unwrap();
    // The number the run held its solves to is the library's estimate for this profile.
    let p = eisph::profile::parse(&w.to_string()).unwrap();
    let want = eisph::ppe::auto_tolerance(&p).tolerance;
    let got = auto_m["solver_tolerance"].as_f64().unwrap();
    assert!(
        (got / want - 1.0).abs() < 1e-12,
        "recorded {got}, estimate {want}"
    );
    assert!(
        auto_m["solver_residual"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r.as_f64().unwrap() <= got)
    );
    assert_eq!(tight_m["solver_tolerance"].as_f64(), Some(1e-12));
    ((auto_m, auto_f), (tight_m, tight_f))
}

/// The errors of an analytic case within 1 % of the 1e-12 solve's, in at most `share` of
/// its iterations.
fn check_errors(v: &serde_json::Value, share: f64) {
    let tmp = tempfile::tempdir().unwrap();
    let ((a, _), (t, _)) = both(tmp.path(), v);
    for e in ["velocity_l2", "pressure_l2"] {
        let (x, y) = (
            a["errors"][e].as_f64().unwrap(),
            t["errors"][e].as_f64().unwrap(),
        );
        assert!(
            (x / y - 1.0).abs() < 0.01,
            "{}: {e} {x:e} against {y:e}",
            v["name"]
        );
    }
    let (ia, it) = (common::mean_iterations(&a), common::mean_iterations(&t));
    eprintln!(
        "{}: tolerance {}, {ia:.2} iterations a step against {it:.2}",
        v["name"], a["solver_tolerance"]
    );
    assert!(ia <= share * it, "{ia} iterations a step against {it}");
}

#[test]
fn auto_keeps_the_lattice_errors_in_fewer_iterations() {
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "auto-lattice".into();
        v["particles"]["dp"] = 0.01.into();
    });
    check_errors(&v, 0.6);
}

#[test]
fn auto_keeps_the_fourth_order_errors_in_fewer_iterations() {
    let v = common::profile_with("validation/tgv2d-t1-exact", |v| {
        v["name"] = "auto-fourth".into();
        v["particles"]["dp"] = 0.02.into();
        v["time"]["end_time"] = 0.2.into();
    });
    check_errors(&v, 0.75);
}

/// A cavity has no exact solution: the velocity field itself stays within 1e-4 of the
/// 1e-12 solve's (relative L2).
#[test]
fn auto_keeps_the_cavity_velocity() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("ldc2d", |v| {
        v["name"] = "auto-cavity".into();
        v["particles"]["dp"] = 0.03125.into();
        v["time"]["end_time"] = 2.0.into();
        v["time"]["steady_tolerance"] = serde_json::Value::Null;
    });
    let ((a, (ua, _)), (t, (ut, _))) = both(tmp.path(), &v);
    let du = ua
        .iter()
        .zip(&ut)
        .map(|(x, y)| common::rel_diff(x, y))
        .fold(0.0, f64::max);
    assert!(du < 1e-4, "velocity differs by {du:e}");
    let (ia, it) = (common::mean_iterations(&a), common::mean_iterations(&t));
    assert!(ia <= 0.75 * it, "{ia} iterations a step against {it}");
}
