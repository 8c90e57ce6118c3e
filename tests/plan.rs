//! `eisph plan`: on a small Taylor–Green case the chosen setting meets its target when
//! run (by `--run`, and by the written profile); a wall-time budget from the same sweep picks a setting predicted within it; a
//! target nothing can meet is a clear message (exit 2), not a guess.

mod common;

use std::path::Path;

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn the_plan_meets_its_target_and_says_when_none_can() {
    let tmp = tempfile::tempdir().unwrap();
    let profile = common::repo().join("profiles/validation/tgv2d-plan.json");
    let mut v = json(&profile);
    v["name"] = "plan-tg".into();
    v["time"]["end_time"] = 0.05.into();
    let p = tmp.path().join("plan-tg.json");
    std::fs::write(&p, v.to_string()).unwrap();
    let p = p.to_str().unwrap();
    let out = tmp.path().join("plan");
    let target = 2e-3;
    let o = common::run(
        &[
            "plan",
            p,
            "--target",
            &format!("error={target}"),
            "--dp",
            "0.1,0.0625,0.05",
            "--operators",
            "lattice,fourth_order",
            "--tolerance",
            "1e-10,auto",
            "--run",
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let text = common::text(&o);
    assert!(
        text.contains("# Plan for plan-tg: relative L2 error ≤ 2e-3"),
        "{text}"
    );
    // --run ran the chosen setting, which met the target.
    assert!(text.contains("met the target"), "{text}");
    let ran = json(&out.join("run-1/sweep.json"));
    let e = ran["points"][0]["velocity_error"].as_f64().unwrap();
    assert!(e <= target, "run-1: {e}");
    let plan = json(&out.join("plan.json"));
    let k = plan["chosen"].as_u64().expect("a setting is chosen") as usize;
    let chosen = &plan["candidates"][k];
    let predicted = chosen["predicted_error"].as_f64().unwrap();
    assert!(predicted <= target, "{chosen}");
    // The chosen profile, run: its error meets the target.
    let planned = out.join("plan-tg-plan.json");
    let q = json(&planned);
    assert_eq!(q["particles"]["dp"].as_f64(), chosen["dp"].as_f64());
    assert_eq!(q["operators"]["gradient_correction"], chosen["operators"]);
    let run = tmp.path().join("chosen");
    let o = common::run(
        &[
            "run",
            planned.to_str().unwrap(),
            "--backend",
            "cpu",
            "--out",
            run.to_str().unwrap(),
            "--quiet",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let m = json(&run.join("metrics.json"));
    let err = m["errors"]["velocity_l2"].as_f64().unwrap();
    assert!(
        err <= target,
        "the chosen setting misses its target: {err} > {target}"
    );

    // A budget from the same sweep: the most accurate setting predicted within it.
    let budget = tmp.path().join("budget");
    let o = common::run(
        &[
            "plan",
            p,
            "--target",
            "wall=3",
            "--from",
            out.join("sweep").to_str().unwrap(),
            "--out",
            budget.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    let b = json(&budget.join("plan.json"));
    let c = &b["candidates"][b["chosen"].as_u64().unwrap() as usize];
    assert!(c["predicted_wall_seconds"].as_f64().unwrap() <= 3.0, "{c}");

    // Nothing reaches 1e-12 within eight times the swept spacings: exit 2, said so.
    let o = common::run(
        &[
            "plan",
            p,
            "--target",
            "error=1e-12",
            "--from",
            out.join("sweep").to_str().unwrap(),
            "--out",
            tmp.path().join("none").to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", common::text(&o));
    let t = common::text(&o);
    assert!(
        t.contains("--target: no setting meets") && t.contains("finer than its finest"),
        "{t}"
    );
    assert!(
        !tmp.path().join("none/plan-tg-plan.json").exists(),
        "no profile is written"
    );

    // A bad target names the option.
    let o = common::run(&["plan", p, "--target", "speed=3"], tmp.path());
    assert_eq!(o.status.code(), Some(2));
    assert!(
        common::text(&o).contains("--target"),
        "{}",
        common::text(&o)
    );
}
