//! `eisph scale`: a strong and a weak series through mpirun, with S_N and E_N computed
//! from the runs' own metrics, and the table and chart written.

mod common;

fn series(kind: &str, nodes: &str) -> serde_json::Value {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "sc".into();
        v["time"]["end_time"] = 0.01.into();
    });
    let path = tmp.path().join("sc.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let out = tmp.path().join("series");
    let o = common::run(
        &[
            "scale",
            kind,
            path.to_str().unwrap(),
            "--partitions",
            "1,2",
            "--nodes",
            nodes,
            "--fixed-iterations",
            "8",
            "--oversubscribe",
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let md = std::fs::read_to_string(out.join("scale.md")).unwrap();
    assert!(md.contains("| 2 |"), "{md}");
    assert!(
        std::fs::read_to_string(out.join("scale.svg"))
            .unwrap()
            .contains("<svg")
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("scale.json")).unwrap()).unwrap()
}

#[test]
fn strong_and_weak_series() {
    let s = series("strong", "1");
    let pts = s["points"].as_array().unwrap();
    assert_eq!(pts.len(), 2);
    assert_eq!(
        pts[0]["particles"], pts[1]["particles"],
        "strong: same problem"
    );
    assert_eq!(pts[0]["efficiency"], 1.0);
    for p in pts {
        assert_eq!(p["mean_iterations"], 8.0, "fixed iterations");
        let e = p["efficiency"].as_f64().unwrap();
        let sp = p["speedup"].as_f64().unwrap();
        let n = p["partitions"].as_f64().unwrap();
        assert!(e > 0.0 && (sp / n - e).abs() < 1e-12);
    }
    let w = series("weak", "1");
    let pts = w["points"].as_array().unwrap();
    let (p1, p2) = (
        pts[0]["particles"].as_u64().unwrap(),
        pts[1]["particles"].as_u64().unwrap(),
    );
    // Twice the fluid; the dummy layers at the ends do not double.
    assert!(
        p2 > p1 * 18 / 10,
        "weak: the problem grows with N ({p1} -> {p2})"
    );
}

/// `--nodes 1,2`: N = 2 also as two pretend nodes, with what crossed between them; N = 1
/// has one node only.
#[test]
fn a_series_on_pretend_nodes() {
    let s = series("strong", "1,2");
    let pts = s["points"].as_array().unwrap();
    let runs: Vec<(u64, u64)> = pts
        .iter()
        .map(|p| {
            (
                p["partitions"].as_u64().unwrap(),
                p["nodes"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(runs, vec![(1, 1), (2, 1), (2, 2)]);
    for p in pts {
        let bytes = p["between_nodes_bytes_per_step"].as_f64().unwrap();
        assert_eq!(bytes > 0.0, p["nodes"] == 2, "{p}");
        assert_eq!(p["mean_iterations"], 8.0);
    }
}
