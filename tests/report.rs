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
