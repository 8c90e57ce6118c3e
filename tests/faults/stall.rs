//! Class 10: a solver rank that stops answering (SIGSTOP, a hung node). The job must end
//! promptly with the rank and the step named, the failure recorded in metrics.json, rank
//! 0 idle while it waits, and a signal heard while it waits.

use super::*;

/// CPU seconds process `pid` has used (utime + stime of /proc/PID/stat).
fn cpu_seconds(pid: i32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let f: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    // Fields 14 and 15 of stat (11 and 12 after the name and state).
    let ticks: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    // SAFETY: sysconf has no preconditions.
    ticks / unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64
}

/// Whether process `pid` is stopped (state T in /proc/PID/stat).
fn is_stopped(pid: i32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    stat.rsplit(')')
        .next()
        .and_then(|s| s.split_whitespace().next())
        == Some("T")
}

/// What a stalled job did: its end, how long after `t_act` it ended, rank 0's CPU use
/// (cores) over a second of the wait, and its run directory.
struct Stalled {
    exec: Exec,
    after_act: f64,
    rank0_cores: f64,
    dir: PathBuf,
}

/// Run a 2-rank job with `extra` arguments; once its first checkpoint is written, wait
/// `delay` and `act` on (rank 0's pid, rank 1's pid); then wait for the end.
fn stalled(tmp: &Path, name: &str, extra: &[&str], delay: f64, act: impl Fn(i32, i32)) -> Stalled {
    let stopped_itself = extra.iter().any(|a| a.starts_with("stall:"));
    let (mut c, dir) = long_job(tmp, name, 2, extra);
    // mpirun's default grace: with a grace of G s, mpirun's own ending of a failed job
    // (SIGTERM after G s, SIGKILL G s later) would add up to 2G to every figure here.
    c.env_remove("OMPI_MCA_odls_base_sigkill_timeout");
    let (child, out) = start(c);
    let t0 = Instant::now();
    await_checkpoint(&dir);
    let r0 = rank_pid(child.id(), 0).unwrap_or(-1);
    let r1 = rank_pid(child.id(), 1).unwrap_or(-1);
    if stopped_itself {
        // The injected stall: wait until rank 1 has stopped.
        while !is_stopped(r1) && t0.elapsed() < Duration::from_secs(90) {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    std::thread::sleep(Duration::from_secs_f64(delay));
    act(r0, r1);
    let t_act = Instant::now();
    let c0 = cpu_seconds(r0);
    std::thread::sleep(Duration::from_secs(1));
    let rank0_cores = cpu_seconds(r0) - c0;
    Stalled {
        exec: finish(child, &out, t_act, Duration::from_secs(60)),
        after_act: t_act.elapsed().as_secs_f64(),
        rank0_cores,
        dir,
    }
}

/// The outcome: a clear error within `within` seconds (the rank timeout is at least 50
/// of the slowest steps, which a loaded machine stretches) naming `named`, metrics.json
/// "failed" at a step, and (where `idle`) rank 0 at under a third of a core while it
/// waited.
fn judge(s: &Stalled, named: &[&str], within: f64, idle: bool) -> (Outcome, String) {
    let m = metrics(&s.dir);
    let mut r = expect_error(&s.exec, 1, named[0]);
    let detail = format!(
        "ended {:.1} s after, rank 0 at {:.2} cores while waiting, metrics {} at {}; {}",
        s.after_act, s.rank0_cores, m["status"], m["failed_at_step"], r.1
    );
    r.1 = detail.clone();
    if r.0 != ClearError {
        return r;
    }
    let named_all = named.iter().all(|n| s.exec.text.contains(n));
    if s.after_act > within {
        (Hang, detail)
    } else if !named_all || m["status"] != "failed" || !m["failed_at_step"].is_u64() {
        (UnclearError, detail)
    } else if idle && s.rank0_cores > 0.34 {
        (UnclearError, format!("rank 0 spins: {detail}"))
    } else {
        (ClearError, detail)
    }
}

pub(super) fn class_stalled_rank(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // Rank 1 stops itself when rung for step 30, before it takes the solve up.
    let s = stalled(
        tmp,
        "stall",
        &["--inject-failure", "stall:1:30", "--rank-timeout", "3"],
        0.0,
        |_, _| {},
    );
    out.push(check(
        "a solver rank stopped before a solve, --rank-timeout 3",
        judge(
            &s,
            &["solver rank 1", "step 30", "rank timeout"],
            20.0,
            true,
        ),
    ));
    // The same with the default timeout, and SIGTERM to rank 0 while it waits.
    let s = stalled(
        tmp,
        "stall-term",
        &["--inject-failure", "stall:1:30"],
        1.0,
        // SAFETY: signals rank 0 of the job this test started.
        |r0, _| unsafe {
            libc::kill(r0, libc::SIGTERM);
        },
    );
    out.push(check(
        "SIGTERM to rank 0 while a solver rank is stopped",
        judge(&s, &["solver rank 1", "signal"], 30.0, true),
    ));
    // A real SIGSTOP of rank 1 at whatever point of a step it lands (often inside the
    // solve, where rank 0 waits in hypre's collectives).
    let s = stalled(
        tmp,
        "sigstop",
        &["--rank-timeout", "3"],
        0.3,
        // SAFETY: stops rank 1 of the job this test started.
        |_, r1| unsafe {
            libc::kill(r1, libc::SIGSTOP);
        },
    );
    out.push(check(
        "SIGSTOP of a solver rank mid-run, --rank-timeout 3",
        judge(&s, &["rank", "1"], 20.0, false),
    ));
    out
}
