//! Class 7: a full disk and signals: nothing already written is lost.

use super::*;

/// Start a long run of `n` ranks, wait for its first checkpoint, send `signals` to the
/// process `target` picks (rank 0 or another), and return the run's end and directory.
pub(super) fn signalled(
    tmp: &Path,
    name: &str,
    n: usize,
    signals: &[i32],
    rank: usize,
) -> (Exec, PathBuf) {
    let (c, dir) = long_job(tmp, name, n, &[]);
    let (child, out) = start(c);
    let t0 = Instant::now();
    await_checkpoint(&dir);
    let pid = if n == 1 {
        child.id() as i32
    } else {
        rank_pid(child.id(), rank).unwrap_or(child.id() as i32)
    };
    for &s in signals {
        // SAFETY: signals a process of the job this test started.
        unsafe { libc::kill(pid, s) };
        std::thread::sleep(Duration::from_millis(2));
    }
    (finish(child, &out, t0, Duration::from_secs(90)), dir)
}

pub(super) fn class_disk_and_signals(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // A full disk, played by a file-size limit (writes past it fail with EFBIG).
    let mut v = small("full");
    v["particles"]["dp"] = 0.02.into();
    v["output"]["fields"] = true.into();
    let path = write_profile(tmp, &v);
    let dir = tmp.join("runs/full");
    let c = eisph_cmd(
        1,
        &[
            "run",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
            "--inject-failure",
            "disk:200000",
        ],
        tmp,
    );
    let e = exec(c, Duration::from_secs(60));
    let mut r = expect_error(&e, 1, "fields.csv");
    let leftovers: Vec<String> = walk(&dir)
        .into_iter()
        .filter(|p| p.ends_with(".tmp"))
        .collect();
    if r.0 == ClearError && (metrics(&dir)["status"] != "failed" || !leftovers.is_empty()) {
        r = (
            SilentWrong,
            format!(
                "status {}, left {leftovers:?}; {}",
                metrics(&dir)["status"],
                r.1
            ),
        );
    }
    out.push(check("a disk that fills while fields.csv is written", r));
    // A temporary file a killed run left behind is swept.
    let sdir = completed_run(tmp, "stale");
    let stale = sdir.join(".checkpoint.bin.99999.tmp");
    std::fs::write(&stale, vec![0u8; 1 << 20]).unwrap();
    edit_json(&sdir.join("profile.json"), |p| {
        p["time"]["end_time"] = 0.06.into()
    });
    let e = resume(tmp, &sdir);
    out.push(check(
        "a stale temporary file at resume",
        (
            if e.code == Some(0) && !stale.exists() {
                Handled
            } else {
                SilentWrong
            },
            e.text,
        ),
    ));
    // Signals: SIGINT and SIGHUP as SIGTERM, N = 1; SIGTERM to a solver rank, N = 2.
    for (what, n, sigs, rank) in [
        ("SIGINT", 1, vec![libc::SIGINT], 0),
        ("SIGHUP", 1, vec![libc::SIGHUP], 0),
        ("SIGTERM to solver rank 1", 2, vec![libc::SIGTERM], 1),
    ] {
        let name = format!("sig{}", what.split_whitespace().count() + sigs[0] as usize);
        let (e, dir) = signalled(tmp, &name, n, &sigs, rank);
        let m = metrics(&dir);
        let ck = eisph::output::checkpoint::Checkpoint::load(&dir.join("checkpoint.bin"));
        let stopped = e.code == Some(1)
            && m["status"] == "terminated"
            && ck
                .as_ref()
                .is_ok_and(|c| c.step == m["steps"].as_u64().unwrap_or(0));
        let r = if e.timed_out {
            Hang
        } else if !stopped {
            DataLost
        } else {
            let e2 = exec(
                eisph_cmd(
                    n,
                    &["run", "--resume", dir.to_str().unwrap(), "--quiet"],
                    tmp,
                ),
                Duration::from_secs(120),
            );
            let m = metrics(&dir);
            if e2.code == Some(0) && m["status"] == "completed" && m["end_time"] == 3.0 {
                Handled
            } else {
                SilentWrong
            }
        };
        out.push(check(
            format!("{what}: checkpoint, stop, resume to the end"),
            (r, e.text),
        ));
    }
    // A second signal ends the run at once, and says so in metrics.json, naming the
    // checkpoint that is on disk; where the run's final record was written before the
    // second signal's could be, that record stands, its steps those of the checkpoint.
    let (e, dir) = signalled(tmp, "sigtwice", 1, &[libc::SIGINT, libc::SIGINT], 0);
    let m = metrics(&dir);
    let text = m["error"].as_str().unwrap_or("");
    let held = eisph::output::checkpoint::peek_step(&dir.join("checkpoint.bin"));
    let named = text
        .split("checkpoint.bin holds step ")
        .nth(1)
        .and_then(|t| t.split(';').next())
        .and_then(|k| k.parse::<u64>().ok());
    out.push(check(
        "two SIGINTs: the second ends the run at once, recorded with its checkpoint",
        (
            if e.timed_out {
                Hang
            } else if e.code != Some(1) {
                UnclearError
            } else if m["status"] == "terminated"
                && ((text.contains("a second signal ended the process at once")
                    && named.is_some()
                    && named == held)
                    || (!text.contains("a second signal")
                        && held.is_some()
                        && m["steps"].as_u64() == held))
            {
                Handled
            } else {
                DataLost
            },
            format!(
                "{} | metrics {} {text} | checkpoint.bin {held:?}",
                e.text, m["status"]
            ),
        ),
    ));
    out
}

fn walk(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(walk(&p));
            } else {
                v.push(p.display().to_string());
            }
        }
    }
    v
}
