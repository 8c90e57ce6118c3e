//! `eisph stability`: a small grid where the method is stable at low Re and small Δt and
//! blows up at high Re with a large Δt; each run classified from its own outcome.

mod common;

#[test]
fn stability_map_classifies_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "stab".into();
        v["particles"]["dp"] = 0.04.into();
        v["time"]["end_time"] = 3.0.into();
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
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stability.json")).unwrap())
            .unwrap();
    let at = |c: f64, re: f64| {
        m["cells"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["dt_factor"] == c && x["reynolds"] == re)
            .unwrap()
            .clone()
    };
    assert_eq!(at(20.0, 10.0)["outcome"], "stable");
    let bad = at(0.5, 1000.0);
    assert_eq!(bad["outcome"], "unstable", "{bad}");
    assert!(bad["message"].as_str().unwrap().contains("blow-up"));
    assert!(
        bad["steps"].as_u64().is_some_and(|s| s > 0),
        "the step it blew up at"
    );
    assert!(
        std::fs::read_to_string(out.join("stability.md"))
            .unwrap()
            .contains("| 1000 |")
    );
    assert!(
        std::fs::read_to_string(out.join("stability.svg"))
            .unwrap()
            .contains("<svg")
    );
}
