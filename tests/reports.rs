//! What a run writes for the measurement reports: the paper's Table 2 (timing.json,
//! timing.md) and the Fig. 13 memory checkpoints (memory.json), on a 2-partition CPU run.

mod common;

/// The tests here time runs: one at a time, so that neither steals the other's cores.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn json(dir: &std::path::Path, f: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap()
}

#[test]
fn two_partition_run_writes_table_2_and_memory_checkpoints() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-table2".into();
        // Large enough that the solve dwarfs the per-step wake-ups (22,801 particles).
        v["particles"]["dp"] = 0.00625.into();
        v["time"]["end_time"] = 0.025.into();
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
        eprintln!("worker {k} waits {wait:.4} s during the solve; rank 1 solves {solve:.4} s");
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
    // The main loop's end: each worker and MT on rank 0, the solver on rank 1.
    assert_eq!(seen(0, "End Main Loop"), 3);
    assert_eq!(seen(1, "End Main Loop"), 1);
    for r in ranks {
        let peak = r["peak_rss_bytes"].as_u64().unwrap();
        for x in r["readings"].as_array().unwrap() {
            assert!(x["rss_bytes"].as_u64().unwrap() <= peak);
        }
    }
}

/// VTK: a .vtu per partition and a .pvtu per output time, binary; read back, the final
/// pieces hold the run's final fields (fields.csv) and each particle's partition.
#[test]
fn vtk_pieces_read_back_as_the_final_fields() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-vtk".into();
        v["time"]["end_time"] = 0.01.into(); // 10 steps
        v["output"] =
            serde_json::json!({ "lines": false, "fields": true, "vtk_interval_steps": 5 });
    });
    let (o, dir) = common::run_profile_n(tmp.path(), &v, 2, &[]);
    assert!(o.status.success(), "{}", common::text(&o));
    for step in [0, 5, 10] {
        let pvtu = std::fs::read_to_string(dir.join(format!("vtk/step{step:07}.pvtu"))).unwrap();
        assert_eq!(pvtu.matches("<Piece Source=").count(), 2, "step {step}");
    }
    let pvd = std::fs::read_to_string(dir.join("eisph.pvd")).unwrap();
    assert_eq!(pvd.matches("<DataSet").count(), 3);
    let (u, p) = common::read_fields(&dir);
    let mut at = 0;
    for k in 0..2 {
        let b = std::fs::read(dir.join(format!("vtk/step0000010_p{k}.vtu"))).unwrap();
        let piece = eisph::output::vtk::read_vtu(&b).unwrap();
        assert!(piece.partition.iter().all(|&x| x == k));
        for (i, vel) in piece.velocity.iter().enumerate() {
            assert_eq!(vel[0], u[0][at + i]);
            assert_eq!(vel[1], u[1][at + i]);
            assert_eq!(vel[2], 0.0);
            assert_eq!(piece.pressure[i], p[at + i]);
        }
        at += piece.pressure.len();
    }
    assert_eq!(at, p.len(), "the pieces cover every particle once");
}

/// `--trace`: a Chrome/Perfetto trace with every rank as a process and every thread named,
/// holding the stage spans of the workers and the solver rank.
#[test]
fn trace_file_names_every_thread() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-trace".into();
        v["time"]["end_time"] = 0.005.into();
        v["output"] = serde_json::json!({ "lines": false });
    });
    let trace = tmp.path().join("trace.json");
    let (o, _) = common::run_profile_n(tmp.path(), &v, 2, &["--trace", trace.to_str().unwrap()]);
    assert!(o.status.success(), "{}", common::text(&o));
    let t = json(tmp.path(), "trace.json");
    let ev = t["traceEvents"].as_array().unwrap();
    let names: Vec<&str> = ev
        .iter()
        .filter(|e| e["ph"] == "M")
        .map(|e| e["args"]["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "Process 0 MT",
            "Process 0 ST0",
            "Process 0 ST1",
            "Process 1 MT"
        ]
    );
    let count = |pid: i64, name: &str| {
        ev.iter()
            .filter(|e| e["ph"] == "X" && e["pid"] == pid && e["name"] == name)
            .count()
    };
    assert_eq!(
        count(0, "Intermediate Velocity"),
        2 * 5,
        "two workers, five steps"
    );
    assert_eq!(count(1, "Solve PPE"), 5);
}

/// `solver.amg.print_statistics`: hypre's set-up statistics (rows and nonzeros of every
/// level, the complexities) on standard output, once; nothing of them without it.
#[test]
fn amg_statistics_are_printed_when_asked() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    for on in [true, false] {
        let v = common::profile_with("tgv2d", |v| {
            v["name"] = format!("tgv2d-stats-{on}").into();
            v["time"]["end_time"] = 0.002.into();
            v["solver"]["amg"]["print_statistics"] = on.into();
        });
        let (o, _) = common::run_profile_n(tmp.path(), &v, 1, &[]);
        assert!(o.status.success(), "{}", common::text(&o));
        let out = String::from_utf8_lossy(&o.stdout);
        let n = out.matches("Operator Matrix Information").count();
        assert_eq!(n, usize::from(on), "print_statistics = {on}: {out}");
        if on {
            assert!(out.contains("operator = "), "no complexity in: {out}");
        }
    }
}

/// `solver.amg.trunc_factor` reaches hypre: dropping the small interpolation entries makes a
/// sparser hierarchy (a lower operator complexity in hypre's statistics).
#[test]
fn interpolation_truncation_thins_the_hierarchy() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let tmp = tempfile::tempdir().unwrap();
    let complexity = |trunc: f64| {
        let v = common::profile_with("tgv2d", |v| {
            v["name"] = format!("tgv2d-trunc-{trunc}").into();
            v["time"]["end_time"] = 0.002.into();
            v["solver"]["amg"]["print_statistics"] = true.into();
            v["solver"]["amg"]["interpolation"] = "extended_i".into();
            v["solver"]["amg"]["max_interp_elements"] = 0.into();
            v["solver"]["amg"]["trunc_factor"] = trunc.into();
        });
        let (o, _) = common::run_profile_n(tmp.path(), &v, 1, &[]);
        assert!(o.status.success(), "{}", common::text(&o));
        let out = String::from_utf8_lossy(&o.stdout).to_string();
        let x = out
            .split("operator = ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|t| t.parse::<f64>().ok());
        x.unwrap_or_else(|| panic!("no operator complexity in: {out}"))
    };
    let (full, cut) = (complexity(0.0), complexity(0.5));
    assert!(cut < full - 1e-3, "trunc 0.5: {cut}, none: {full}");
}
