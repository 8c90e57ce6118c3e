//! `eisph report`: Taylor–Green runs at two spacings, with the paper's operators and the
//! lattice-consistent ones, give one report with every run, their Table 2 and memory, the
//! observed orders of each operator set apart, and the convergence charts.

mod common;

#[test]
fn report_of_two_spacings() {
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs = Vec::new();
    for (ops, dp) in [
        ("none", 0.04),
        ("none", 0.02),
        ("lattice", 0.04),
        ("lattice", 0.02),
    ] {
        let v = common::profile_with("tgv2d", |v| {
            v["name"] = if ops == "none" {
                format!("rep-{dp}")
            } else {
                format!("rep-{ops}-{dp}")
            }
            .into();
            v["operators"] = serde_json::json!({ "gradient_correction": ops });
            v["particles"]["dp"] = dp.into();
            v["time"]["end_time"] = 0.05.into();
            v["output"] = serde_json::json!({ "lines": true });
        });
        let (o, dir) = common::run_profile_n(tmp.path(), &v, 1, &[]);
        assert!(o.status.success(), "{}", common::text(&o));
        dirs.push(dir);
    }
    let out = tmp.path().join("rep");
    let mut args = vec!["report".to_string()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), out.display().to_string()]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = common::run(&a, tmp.path());
    assert!(o.status.success(), "{}", common::text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for want in [
        "| rep-0.04 |",
        "| rep-0.02 |",
        "## Convergence: taylor_green-2d, h-dp 1.414\n",
        "## Convergence: taylor_green-2d, h-dp 1.414, lattice\n",
        "| rep-lattice-0.02 |",
        "## Line profiles: taylor_green-2d Re 1000",
        "line-taylor_green-2d_Re_1000-y0.5-speed.svg",
        "| Solve PPE (%) |",
        "Create Particles",
    ] {
        assert!(md.contains(want), "no {want:?} in the report:\n{md}");
    }
    // The order rows, one a set: velocity error falls at about second order or faster
    // between the two spacings (an order from a mixed series would be infinite).
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| 0.02 |")).collect();
    assert_eq!(rows.len(), 2, "{md}");
    for row in rows {
        let order: f64 = row.split('|').nth(3).unwrap().trim().parse().unwrap();
        assert!(order > 1.5 && order < 6.0, "{row}");
    }
    assert!(
        std::fs::read_to_string(out.join("convergence-taylor_green-2d__h-dp_1.414.svg"))
            .unwrap()
            .contains("<svg")
    );
    // The line chart: both runs and the exact profile, as SVG and PNG.
    let svg = std::fs::read_to_string(out.join("line-taylor_green-2d_Re_1000-y0.5-p.svg")).unwrap();
    assert!(svg.contains("exact") && svg.contains("dp 0.04") && svg.contains("dp 0.02"));
    assert!(
        svg.contains("dp 0.02, h/dp 1.414, lattice"),
        "the lattice runs named"
    );
    assert!(
        out.join("line-taylor_green-2d_Re_1000-y0.5-p.png")
            .is_file()
    );
    assert!(out.join("memory-0.svg").exists());
}

/// `eisph report ARGS` in `cwd`, ended after 120 s: a report that stalls (an empty chart
/// range once did) fails the test instead of hanging it.
fn report(args: &[String], cwd: &std::path::Path) -> std::process::Output {
    let mut a = vec![
        "120".to_string(),
        common::eisph().display().to_string(),
        "report".into(),
    ];
    a.extend(args.iter().cloned());
    std::process::Command::new("timeout")
        .args(&a)
        .current_dir(cwd)
        .output()
        .expect("timeout starts")
}

/// The report over run directories into `cwd/rep`, which must succeed: its directory and
/// report.md.
fn report_of(dirs: &[String], cwd: &std::path::Path) -> (std::path::PathBuf, String) {
    let out = cwd.join("rep");
    let mut args = dirs.to_vec();
    args.extend(["--out".into(), out.display().to_string()]);
    let o = report(&args, cwd);
    assert!(o.status.success(), "{}", common::text(&o));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    (out, md)
}

/// The rows of a report's estimates table: output name → cells.
fn estimate_rows(md: &str) -> std::collections::BTreeMap<String, Vec<String>> {
    md.split("## Error estimates")
        .nth(1)
        .unwrap_or("")
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| output"))
        .take_while(|l| !l.is_empty())
        .map(|l| {
            let c: Vec<String> = l.split('|').map(|c| c.trim().to_string()).collect();
            (c[1].clone(), c[2..c.len() - 1].to_vec())
        })
        .collect()
}

/// Three Taylor–Green spacings: the report's estimates of the kinetic energy and of a
/// probe's velocity, each beside its true error from the exact solution, and the line
/// profiles' pointwise GCI files.
#[test]
fn error_estimates_of_three_spacings() {
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs: Vec<String> = Vec::new();
    for dp in [0.04, 0.02, 0.01] {
        let v = common::profile_with("tgv2d", |v| {
            v["name"] = format!("est-{dp}").into();
            v["particles"]["dp"] = dp.into();
            v["time"]["end_time"] = 0.1.into();
            v["output"] = serde_json::json!({ "probes": [[0.1, 0.3]] });
        });
        let (o, dir) = common::run_profile_n(tmp.path(), &v, 1, &[]);
        assert!(o.status.success(), "{}", common::text(&o));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                .unwrap();
        for k in ["kinetic_energy", "u(0.1,0.3)", "v(0.1,0.3)"] {
            assert!(
                m["outputs"][k].is_f64() && m["outputs_exact"][k].is_f64(),
                "{k}: {m}"
            );
        }
        dirs.push(dir.display().to_string());
    }
    let (out, md) = report_of(&dirs, tmp.path());
    assert!(
        md.contains("## Error estimates: taylor_green 2D, Re 1000, operators lattice"),
        "{md}"
    );
    let rows = estimate_rows(&md);
    // output | finest | extrapolated | estimated | GCI | F_s | order | convergence |
    // asymptotic | true error | within GCI
    let ke = &rows["kinetic_energy"];
    assert_eq!(ke[4], "1.25", "three spacings: F_s 1.25 ({ke:?})");
    let (gci, truth): (f64, f64) = (ke[3].parse().unwrap(), ke[8].parse().unwrap());
    assert!(
        truth > 0.0 && truth <= gci,
        "the GCI brackets the true error: {ke:?}"
    );
    assert!(rows.contains_key("u(0.1,0.3)") && rows.contains_key("line y0.5: u (max over points)"));
    let csv = std::fs::read_to_string(out.join("gci-1-y0.5-u.csv")).unwrap();
    assert!(csv.starts_with("coordinate,finest,gci,true_error\n") && csv.lines().count() == 27);
}

/// Cavity runs at three spacings: the report ends (its extrema tables are not drawn as
/// profiles) and estimates the centre-line extrema beside Marchi et al.'s values.
#[test]
fn error_estimates_of_a_cavity() {
    let tmp = tempfile::tempdir().unwrap();
    let mut dirs: Vec<String> = Vec::new();
    for n in [16, 24, 32] {
        let v = common::profile_with("ldc2d", |v| {
            v["name"] = format!("est-ldc-{n}").into();
            v["particles"]["dp"] = (1.0 / n as f64).into();
            v["solver"]["tolerance"] = 1e-8.into();
            v["time"]["steady_tolerance"] = 1e-3.into();
        });
        let (o, dir) = common::run_profile_n(tmp.path(), &v, 1, &[]);
        assert!(o.status.success(), "{}", common::text(&o));
        dirs.push(dir.display().to_string());
    }
    let (out, md) = report_of(&dirs, tmp.path());
    assert!(
        md.contains("## Error estimates: lid_driven_cavity 2D, Re 100"),
        "{md}"
    );
    let rows = estimate_rows(&md);
    for k in ["u_min", "v_max", "v_min"] {
        let r = &rows[k];
        let truth: f64 = r[8]
            .parse()
            .unwrap_or_else(|_| panic!("{k}: no true error {r:?}"));
        assert!(truth > 0.0 && truth < 0.05, "{k}: {r:?}");
    }
    assert!(
        out.join("line-lid_driven_cavity-2d_Re_100-u_x0.5-u.svg")
            .exists()
    );
}
