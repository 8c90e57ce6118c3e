//! The multi-process design under `mpirun`: N partitions give the N = 1 answer, the halo
//! is never read before it is copied, and a failing thread or rank ends the whole job.

mod common;

use std::time::{Duration, Instant};

/// Run `v` (with fields written) on each N and compare with N = 1 after the same steps
/// (at least `steps`).
fn agree(v: serde_json::Value, ns: &[usize], steps: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let mut v = v;
    v["output"] = serde_json::json!({ "fields": true, "lines": false });
    let (o, dir1) = common::run_profile_n(tmp.path(), &v, 1, &[]);
    assert!(o.status.success(), "N = 1: {}", common::text(&o));
    let m1: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir1.join("metrics.json")).unwrap()).unwrap();
    assert!(
        m1["steps"].as_u64().unwrap() >= steps,
        "N = 1 steps: {}",
        m1["steps"]
    );
    let one = common::read_fields(&dir1);
    let mut iters = vec![(1, m1["solver_iterations"].clone())];
    for &n in ns {
        let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &[]);
        assert!(o.status.success(), "N = {n}: {}", common::text(&o));
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(m["partitions"], n);
        assert_eq!(m["steps"], m1["steps"], "N = {n} steps");
        let (du, dp) = common::field_diff(&common::read_fields(&dir), &one);
        eprintln!(
            "{}: N = {n}: velocity {du:.2e}, pressure {dp:.2e}",
            v["name"]
        );
        assert!(
            du <= 1e-9 && dp <= 1e-9,
            "N = {n}: velocity {du:e}, pressure {dp:e}"
        );
        iters.push((n, m["solver_iterations"].clone()));
    }
    eprintln!("{} solver iterations by N: {iters:?}", v["name"]);
}

#[test]
fn taylor_green_2d_partitions_agree_with_one() {
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-eq".into();
        v["time"]["end_time"] = 0.02.into(); // 20 steps of dp/(20 u_max)
    });
    agree(v, &[2, 3, 4], 20);
}

#[test]
fn cavity_2d_partitions_agree_with_one() {
    let v = common::profile_with("ldc2d", |v| {
        v["name"] = "ldc2d-eq".into();
        v["particles"]["dp"] = 0.03125.into();
        v["time"]["end_time"] = (20.0 * 0.03125 / 10.0).into();
        v["time"]["steady_tolerance"] = serde_json::Value::Null;
    });
    agree(v, &[2, 3, 4], 20);
}

/// The corners' singularity subtracted: each partition adds the same u_s where it is
/// needed (the walls, the convection) and the fields written are whole.
#[test]
fn cavity_2d_with_its_corners_subtracted_partitions_agree_with_one() {
    let v = common::profile_with("ldc2d", |v| {
        v["name"] = "ldc2d-corners-eq".into();
        v["case"]["corners"] = "subtracted".into();
        v["particles"]["dp"] = 0.03125.into();
        v["time"]["end_time"] = (20.0 * 0.03125 / 10.0).into();
        v["time"]["steady_tolerance"] = serde_json::Value::Null;
    });
    agree(v, &[2, 3], 20);
}

#[test]
fn taylor_green_3d_partitions_agree_with_one() {
    let v = common::profile_with("tgv3d", |v| {
        v["name"] = "tgv3d-eq".into();
        v["particles"]["dp"] = 0.0625.into();
        v["time"]["end_time"] = (20.0 * 0.0625 / (20.0 * 1.5)).into();
    });
    agree(v, &[2, 3, 4], 20);
}

/// With every halo filled with NaN before each transfer, N = 3 still gives the N = 1
/// answer bit for bit: no row read its halo before the copy.
#[test]
fn halo_is_never_read_before_it_is_copied() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-poison".into();
        v["time"]["end_time"] = 0.01.into();
        v["output"] = serde_json::json!({ "fields": true, "lines": false });
    });
    let (o, plain) = common::run_profile_n(tmp.path(), &v, 3, &[]);
    assert!(o.status.success(), "{}", common::text(&o));
    let mut w = v.clone();
    w["name"] = "tgv2d-poison-on".into();
    let (o, poisoned) = common::run_profile_n(tmp.path(), &w, 3, &["--poison-halo"]);
    assert!(o.status.success(), "{}", common::text(&o));
    assert_eq!(
        common::read_fields(&plain),
        common::read_fields(&poisoned),
        "poisoned halos changed the result"
    );
}

fn assert_job_fails(n: usize, inject: &str, expect: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-fail".into();
    });
    let t0 = Instant::now();
    let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &["--inject-failure", inject]);
    let took = t0.elapsed();
    let out = common::text(&o);
    assert!(!o.status.success(), "{inject}: the job succeeded: {out}");
    assert!(took < Duration::from_secs(10), "{inject}: took {took:?}");
    assert!(out.contains(expect), "{inject}: no {expect:?} in: {out}");
    // What was written before the failure is still there.
    assert!(dir.join("profile.json").exists());
}

#[test]
fn a_failing_worker_thread_ends_the_job() {
    assert_job_fails(2, "worker:1:5", "worker ST1: step 5: injected failure");
    assert_job_fails(1, "worker:0:3", "worker ST0: step 3: injected failure");
}

#[test]
fn a_failing_solver_rank_ends_the_job() {
    assert_job_fails(2, "rank:1:5", "rank 1, step 5: injected failure");
    assert_job_fails(3, "rank:2:2", "rank 2, step 2: injected failure");
    assert_job_fails(3, "rank:0:4", "rank 0, step 4: injected failure");
}

#[test]
fn a_partition_count_other_than_the_ranks_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-np".into();
        v["partitions"] = 2.into();
    });
    let (o, _) = common::run_profile_n(tmp.path(), &v, 1, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", common::text(&o));
    assert!(common::text(&o).contains("partitions"));
    let (o, _) = common::run_profile_n(tmp.path(), &v, 3, &[]);
    assert_ne!(o.status.code(), Some(0));
    assert!(common::text(&o).contains("the profile asks for 2 partitions but 3 MPI ranks"));
}

/// The exported PPE freed before the AMG set-up (the paper's Fig. 13 order, the default)
/// or after it: the same fields to the bit, N = 1 and 3; in the default order every rank's
/// "Set Up Solver" reading comes after the workers' "Free Original PPE".
#[test]
fn free_order_changes_memory_not_answers() {
    let tmp = tempfile::tempdir().unwrap();
    for n in [1, 3] {
        let mut fields = Vec::new();
        for order in ["before_setup", "after_setup"] {
            let v = common::profile_with("tgv2d", |v| {
                v["name"] = format!("tgv2d-free-{order}").into();
                v["time"]["end_time"] = 0.004.into();
                v["solver"]["free_exported"] = order.into();
                v["output"] = serde_json::json!({ "fields": true, "lines": false });
            });
            let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &[]);
            assert!(o.status.success(), "{order} N = {n}: {}", common::text(&o));
            fields.push(common::read_fields(&dir));
            let mem: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("memory.json")).unwrap())
                    .unwrap();
            if order == "before_setup" {
                // Rank 0's readings in the order taken: the last worker's free before MT's
                // set-up.
                let r0: Vec<String> = mem["ranks"][0]["readings"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x["checkpoint"].as_str().unwrap().to_string())
                    .collect();
                let last_free = r0.iter().rposition(|c| c == "Free Original PPE").unwrap();
                let set_up = r0.iter().position(|c| c == "Set Up Solver").unwrap();
                assert!(last_free < set_up, "N = {n}: readings {r0:?}");
            }
        }
        assert_eq!(
            fields[0], fields[1],
            "N = {n}: the free order changed the fields"
        );
    }
}
