//! `eisph stability`: a small grid where the method is stable at low Re and small Δt and
//! blows up at high Re with a large Δt; each run classified from its own outcome, every run
//! to the map's horizon (the profile's end time replaced), one panel per operator set.

mod common;

#[test]
fn stability_map_classifies_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "stab".into();
        v["particles"]["dp"] = 0.04.into();
        v["time"]["end_time"] = 0.1.into();
        v["time"]["viscous_dt_factor"] = 10.0.into();
    });
    let path = tmp.path().join("stab.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let out = tmp.path().join("map");
    let o = common::run(
        &[
            "stability",
            path.to_str().unwrap(),
            "--dt-factors",
            "20,0.5",
            "--reynolds",
            "10,1000",
            "--operators",
            "none,lattice",
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stability.json")).unwrap())
            .unwrap();
    // The default horizon, two flow times L/u_ref = 1, not the profile's end time.
    assert_eq!(m["end_time"], 2.0);
    assert_eq!(m["cells"].as_array().unwrap().len(), 8);
    let at = |ops: &str, c: f64, re: f64| {
        m["cells"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["operators"] == ops && x["dt_factor"] == c && x["reynolds"] == re)
            .unwrap()
            .clone()
    };
    for ops in ["none", "lattice"] {
        // Re 1000 at C = 20 reaches t = 2 (its slow instability shows only past t = 2.9,
        // docs/performance.md): stable or, with its error past the bound, inaccurate.
        let good = at(ops, 20.0, 1000.0);
        let e = good["velocity_l2"].as_f64().unwrap_or(f64::NAN);
        let want = if e <= 0.1 { "stable" } else { "inaccurate" };
        assert_eq!(good["outcome"], want, "{good}");
        assert!(good["steps"].as_u64().is_some_and(|s| s > 0), "{good}");
        // Re 10 at C = 20 with ν Δt / dp² = 1.25, ten times the explicit viscous bound:
        // its speed rises from far below u_ref, which the map now calls unstable.
        let viscous = at(ops, 20.0, 10.0);
        assert_eq!(viscous["outcome"], "unstable", "{viscous}");
        assert!(
            viscous["message"]
                .as_str()
                .unwrap()
                .contains("max_speed_rise")
        );
    }
    let bad = at("none", 0.5, 1000.0);
    assert_eq!(bad["outcome"], "unstable", "{bad}");
    assert!(bad["message"].as_str().unwrap().contains("blow-up"));
    assert!(
        bad["steps"].as_u64().is_some_and(|s| s > 0),
        "the step it blew up at"
    );
    let md = std::fs::read_to_string(out.join("stability.md")).unwrap();
    assert!(md.contains("| 1000 |"), "{md}");
    assert!(
        md.contains("gradient_correction = \"none\" (the paper's operators)"),
        "{md}"
    );
    assert!(md.contains("gradient_correction = \"lattice\""), "{md}");
    assert!(
        std::fs::read_to_string(out.join("stability.svg"))
            .unwrap()
            .contains("<svg")
    );
}
