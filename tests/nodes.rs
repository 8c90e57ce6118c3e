//! A job on several nodes, proven on one machine: `EISPH_PRETEND_NODES=k` splits the ranks
//! into k pretend nodes, each with its leader, its workers and its solver ranks, and what
//! crosses between nodes goes over MPI as it would between hosts. The same answers as one
//! node, resume across node counts bit for bit, signals and failures of a rank on another
//! node.

mod common;

use common::metrics;
use eisph::output::checkpoint::Checkpoint;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn pretend(k: usize) -> impl FnOnce(&mut Command) {
    move |c: &mut Command| {
        c.env("EISPH_PRETEND_NODES", k.to_string());
    }
}

/// `v` on (ranks, nodes) = (4, 2) and (3, 3) against one rank: the fields within 1e-9
/// (as N partitions on one node are), the nodes and what crossed between them reported,
/// Table 2's columns grouped by node.
fn agree_across_nodes(v: serde_json::Value, steps: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let mut v = v;
    v["output"] = serde_json::json!({ "fields": true, "lines": false });
    let (o, dir1) = common::run_profile_n(tmp.path(), &v, 1, &[]);
    assert!(o.status.success(), "N = 1: {}", common::text(&o));
    let m1 = metrics(&dir1);
    assert!(m1["steps"].as_u64().unwrap() >= steps);
    assert_eq!(m1["nodes"], 1);
    let one = common::read_fields(&dir1);
    for (n, k) in [(4, 2), (3, 3)] {
        let (o, dir) = common::run_profile_with(tmp.path(), &v, n, &[], pretend(k));
        let t = common::text(&o);
        assert!(o.status.success(), "N = {n} on {k} nodes: {t}");
        assert!(t.contains(&format!("on {k} nodes (node 0: rank")), "{t}");
        let m = metrics(&dir);
        assert_eq!(
            (m["partitions"].as_u64(), m["nodes"].as_u64()),
            (Some(n as u64), Some(k as u64))
        );
        assert_eq!(m["steps"], m1["steps"]);
        let (du, dp) = common::field_diff(&common::read_fields(&dir), &one);
        eprintln!(
            "{}: N = {n} on {k} nodes: velocity {du:.2e}, pressure {dp:.2e}",
            v["name"]
        );
        assert!(
            du <= 1e-9 && dp <= 1e-9,
            "N = {n}, {k} nodes: {du:e}, {dp:e}"
        );
        // Every partition beside a node boundary sent halos over MPI, each step: ranks 1
        // and 2 of (4, 2), every rank of (3, 3).
        let between = m["between_nodes"].as_array().unwrap();
        assert_eq!(between.len(), if k == 2 { 2 } else { 3 }, "{between:?}");
        for b in between {
            assert!(b["bytes_sent_per_step"].as_f64().unwrap() > 0.0, "{b}");
        }
        let table: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("timing.json")).unwrap())
                .unwrap();
        let cols: Vec<&str> = table["columns"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["thread"].as_str().unwrap())
            .collect();
        // The last node's leader holds the last partition (pretend nodes: the first n % k
        // nodes one rank larger).
        let last = format!("Node {}: Process {} ST{}", k - 1, n - n / k, n - 1);
        assert!(cols.contains(&"Node 0: Process 0 MT"), "{cols:?}");
        assert!(cols.contains(&last.as_str()), "{last} in {cols:?}");
        // Halos from another node are never read before they are copied either: every
        // halo filled with NaN before each transfer, the same fields to the bit.
        let mut w = v.clone();
        w["name"] = format!("{}-poisoned", v["name"].as_str().unwrap()).into();
        let (o, poisoned) =
            common::run_profile_with(tmp.path(), &w, n, &["--poison-halo"], pretend(k));
        assert!(o.status.success(), "poisoned: {}", common::text(&o));
        assert_eq!(
            common::read_fields(&poisoned),
            common::read_fields(&dir),
            "N = {n} on {k} nodes: poisoned halos changed the result"
        );
    }
}

#[test]
fn pretend_nodes_agree_with_one_rank_on_the_taylor_green_flow() {
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-nodes".into();
        v["time"]["end_time"] = 0.02.into(); // 20 steps
    });
    agree_across_nodes(v, 20);
}

#[test]
fn pretend_nodes_agree_with_one_rank_on_the_cavity() {
    let v = common::profile_with("ldc2d", |v| {
        v["name"] = "ldc2d-nodes".into();
        v["particles"]["dp"] = 0.03125.into();
        v["time"]["end_time"] = (20.0 * 0.03125 / 10.0).into();
        v["time"]["steady_tolerance"] = serde_json::Value::Null;
    });
    agree_across_nodes(v, 20);
}

#[test]
fn a_pretend_node_count_is_checked() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-bad-nodes".into();
        v["particles"]["dp"] = 0.05.into();
        v["time"]["end_time"] = 0.01.into();
    });
    for k in ["x", "3", "0"] {
        let (o, dir) = common::run_profile_with(tmp.path(), &v, 2, &[], |c| {
            c.env("EISPH_PRETEND_NODES", k);
        });
        let t = common::text(&o);
        assert_eq!(o.status.code(), Some(2), "{t}");
        assert!(
            t.contains("EISPH_PRETEND_NODES: a count of pretend nodes from 1 to the job's 2"),
            "{t}"
        );
        assert!(!dir.join("metrics.json").exists(), "{t}");
    }
}

/// A long Taylor–Green run with a checkpoint every 50 steps.
fn long_profile(dir: &Path, name: &str) -> PathBuf {
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = name.into();
        v["time"]["end_time"] = 0.6.into(); // 600 steps
        v["output"] = serde_json::json!({
            "lines": false, "fields": true, "checkpoint_interval_steps": 50
        });
    });
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

fn wait_for_checkpoint(dir: &Path) {
    let t0 = Instant::now();
    while std::fs::read(dir.join("checkpoint.bin"))
        .ok()
        .is_none_or(|b| Checkpoint::from_bytes(&b).is_err())
    {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Start `profile` on 4 ranks as `nodes` nodes into `out`, and send `signal` to `rank`
/// once its first checkpoint is written; the job's output.
fn signal_rank(profile: &Path, out: &Path, nodes: usize, rank: usize, signal: i32) -> String {
    let args = [
        "run",
        profile.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    let mut c = common::command(4, &args);
    pretend(nodes)(&mut c);
    let child = c
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap();
    wait_for_checkpoint(out);
    let pid = common::rank_pid(child.id(), rank).expect("the rank's process");
    // SAFETY: signals a process of the job this test started.
    unsafe { libc::kill(pid, signal) };
    let t0 = Instant::now();
    let o = child.wait_with_output().unwrap();
    assert!(
        t0.elapsed() < Duration::from_secs(20),
        "the job took {:?} to end",
        t0.elapsed()
    );
    assert!(!o.status.success(), "the run finished before the signal");
    common::text(&o)
}

fn resume(dir: &Path, nodes: usize) {
    let mut c = common::command(4, &["run", "--resume", dir.to_str().unwrap(), "--quiet"]);
    pretend(nodes)(&mut c);
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "resume on {nodes} node(s): {}",
        common::text(&o)
    );
}

/// SIGTERM to a rank of the second node (its leader, or a solver rank) reaches rank 0 over
/// MPI: the job checkpoints and stops. The checkpoint resumes on the other node count, and
/// the run ends bit for bit as the one left alone.
#[test]
fn a_signal_on_the_second_node_checkpoints_and_resume_crosses_node_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let p = long_profile(tmp.path(), "tgv2d-node-signals");
    let whole = tmp.path().join("whole");
    let mut c = common::command(
        4,
        &[
            "run",
            p.to_str().unwrap(),
            "--out",
            whole.to_str().unwrap(),
            "--quiet",
        ],
    );
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", common::text(&o));
    // (written on nodes, signalled rank, resumed on nodes)
    for (written, rank, resumed) in [(2, 3, 1), (2, 2, 2), (1, 3, 2)] {
        let cut = tmp.path().join(format!("cut-{written}-{rank}"));
        let t = signal_rank(&p, &cut, written, rank, libc::SIGTERM);
        assert!(t.contains("stopped by a signal"), "{t}");
        let m = metrics(&cut);
        assert_eq!(m["status"], "terminated", "{t}");
        let c = Checkpoint::load(&cut.join("checkpoint.bin")).unwrap();
        assert_eq!(m["steps"], c.step, "the signal's own checkpoint");
        resume(&cut, resumed);
        assert_eq!(
            common::read_fields(&whole),
            common::read_fields(&cut),
            "written on {written} node(s), rank {rank} signalled, resumed on {resumed} from step {}",
            c.step
        );
        assert_eq!(metrics(&whole)["dt"], metrics(&cut)["dt"]);
    }
}

/// SIGKILL of a solver rank on the second node ends the job promptly, the rank named.
#[test]
fn a_killed_rank_on_the_second_node_ends_the_job_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let p = long_profile(tmp.path(), "tgv2d-node-kill");
    let cut = tmp.path().join("cut");
    let t = signal_rank(&p, &cut, 2, 3, libc::SIGKILL);
    assert!(
        t.contains("process rank 3") && t.contains("signal 9"),
        "{t}"
    );
    // The periodic checkpoint stands.
    assert!(Checkpoint::load(&cut.join("checkpoint.bin")).is_ok());
}

/// A failure of a worker, a solver rank or a node leader on the second node ends the job
/// with the rank, its node and the step named, in the output and in metrics.json.
#[test]
fn a_failure_on_the_second_node_ends_the_job_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-node-fail".into();
    });
    for (inject, said) in [
        (
            "worker:3:5",
            "worker ST3: on node 1 (rank 2's process): step 5: injected failure",
        ),
        (
            "rank:3:5",
            "rank 3 (node 1): rank 3, step 5: injected failure",
        ),
        (
            "rank:2:4",
            "rank 2 (the leader of node 1): rank 2, step 4: injected failure",
        ),
    ] {
        let t0 = Instant::now();
        let (o, dir) =
            common::run_profile_with(tmp.path(), &v, 4, &["--inject-failure", inject], pretend(2));
        let t = common::text(&o);
        assert!(!o.status.success(), "{inject}: {t}");
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "{inject}: {:?}",
            t0.elapsed()
        );
        assert!(t.contains(said), "{inject}: {t}");
        let m = metrics(&dir);
        assert_eq!(m["status"], "failed", "{inject}");
        assert!(m["error"].as_str().unwrap().contains(said), "{inject}: {m}");
        assert!(m["failed_at_step"].is_u64(), "{inject}: {m}");
    }
}
