//! What a run writes for the measurement reports: the paper's Table 2 (timing.json,
//! timing.md) and the Fig. 13 memory checkpoints (memory.json), on a 2-partition CPU run.

mod common;

fn json(dir: &std::path::Path, f: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap()
}

#[test]
fn two_partition_run_writes_table_2_and_memory_checkpoints() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-table2".into();
        v["particles"]["dp"] = 0.01.into();
        v["time"]["end_time"] = 0.05.into();
        v["output"] = serde_json::json!({ "lines": false });
    });
    let (o, dir) = common::run_profile_n(tmp.path(), &v, 2, &[]);
    assert!(o.status.success(), "{}", common::text(&o));
    let t = json(&dir, "timing.json");
    let cols = t["columns"].as_array().unwrap();
    let names: Vec<&str> = cols.iter().map(|c| c["thread"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        [
            "Process 0 MT",
            "Process 0 ST0",
            "Process 0 ST1",
            "Process 1 MT"
        ]
    );
    for c in cols {
        let sum: f64 = c["percent"]
            .as_object()
            .unwrap()
            .values()
            .map(|x| x.as_f64().unwrap())
            .sum();
        assert!((sum - 100.0).abs() <= 1.0, "{}: {sum}", c["thread"]);
        assert!(c["main_loop_seconds"].as_f64().unwrap() > 0.0);
    }
    let secs = |k: usize, s: &str| cols[k]["seconds"][s].as_f64().unwrap();
    // Workers compute the SPH steps, solvers solve; the workers' wait during the solve
    // is the solve's time on the solver rank.
    assert!(secs(1, "Intermediate Velocity") > 0.0 && secs(2, "Project Velocity") > 0.0);
    assert_eq!(secs(3, "Intermediate Velocity"), 0.0);
    let solve = secs(3, "Solve PPE");
    for k in [1, 2] {
        let wait = secs(k, "Synchronise (Post-Solve)");
        assert!(
            (wait - solve).abs() <= 0.1 * wait,
            "worker {k} waits {wait:.4} s, rank 1 solves {solve:.4} s"
        );
    }
    let md = std::fs::read_to_string(dir.join("timing.md")).unwrap();
    assert!(md.contains("| Main Loop (s) |") && md.contains("| Solve PPE (%) |"));

    let m = json(&dir, "memory.json");
    let ranks = m["ranks"].as_array().unwrap();
    assert_eq!(ranks.len(), 2);
    let seen = |r: usize, c: &str| {
        ranks[r]["readings"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["checkpoint"] == c)
            .count()
    };
    assert_eq!(seen(0, "Create Particles"), 1);
    for c in [
        "Create Neighbour List",
        "Build PPE",
        "Pass PPE to Solver",
        "Free Original PPE",
    ] {
        assert_eq!(seen(0, c), 2, "{c}: one per worker");
    }
    assert_eq!(seen(0, "Set Up Solver"), 1);
    assert_eq!(seen(1, "Set Up Solver"), 1);
    for r in ranks {
        let peak = r["peak_rss_bytes"].as_u64().unwrap();
        for x in r["readings"].as_array().unwrap() {
            assert!(x["rss_bytes"].as_u64().unwrap() <= peak);
        }
    }
}
