//! The fault-injection suite: eisph used as a careless or hostile user would use it, one
//! test per class of fault. Every scenario is run through the built binary and classified:
//!
//! - handled: the right result (a run that should go on did, correctly);
//! - clear error: exit 2 for the user's input (1 for a failed run) with an `eisph: error:`
//!   line that names the field or file at fault;
//! - unclear error: it stopped, but with the wrong exit code or without naming the cause;
//! - crash: a panic, an abort, a death by signal, or an MPI abort without eisph's message;
//! - hang: no end within the scenario's time limit;
//! - silent wrong: exit 0 (or a `completed`) where the input was wrong, or a wrong result;
//! - data lost: a file that should have survived did not.
//!
//! Each class's test fails unless all its scenarios are handled or clear errors.
//! `cargo test --release --test faults -- --ignored --nocapture` runs every scenario
//! and prints the table of the README's reliability section.

#[path = "faults/accepted.rs"]
mod accepted;
#[path = "faults/arithmetic.rs"]
mod arithmetic;
mod common;
#[path = "faults/disk.rs"]
mod disk;
#[path = "faults/force.rs"]
mod force;
#[path = "faults/records.rs"]
mod records;
#[path = "faults/refusals.rs"]
mod refusals;
#[path = "faults/signals.rs"]
mod signals;
#[path = "faults/stall.rs"]
mod stall;

use common::rank_pid;
use disk::signalled;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    Handled,
    ClearError,
    UnclearError,
    Crash,
    Hang,
    SilentWrong,
    DataLost,
}

use Outcome::*;

/// One scenario's result.
#[derive(Debug)]
struct Check {
    name: String,
    outcome: Outcome,
    detail: String,
}

/// What a command did.
struct Exec {
    code: Option<i32>,
    timed_out: bool,
    text: String,
}

/// Run `c` in its own process group; after `limit` the whole group is killed.
fn exec(mut c: Command, limit: Duration) -> Exec {
    c.env("RUST_LOG", "warn");
    let (child, out) = start(c);
    finish(child, &out, Instant::now(), limit)
}

/// Start `c` in its own process group, its stdout and stderr into a temporary file.
fn start(mut c: Command) -> (Child, tempfile::NamedTempFile) {
    let out = tempfile::NamedTempFile::new().unwrap();
    let f = out.reopen().unwrap();
    c.stdout(f.try_clone().unwrap()).stderr(f).process_group(0);
    (c.spawn().expect("starts"), out)
}

/// Wait for `child` ([`start`]) until `limit` after `since`; past it its whole process
/// group is continued (a stopped rank too must die) and killed. Its end and its output.
fn finish(
    mut child: Child,
    out: &tempfile::NamedTempFile,
    since: Instant,
    limit: Duration,
) -> Exec {
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if since.elapsed() > limit {
            timed_out = true;
            // SAFETY: signals the process group this test created.
            unsafe {
                libc::kill(-(child.id() as i32), libc::SIGCONT);
                libc::kill(-(child.id() as i32), libc::SIGKILL);
            }
            break child.wait().unwrap();
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Exec {
        code: status.code(),
        timed_out,
        text: std::fs::read_to_string(out.path()).unwrap_or_default(),
    }
}

/// Wait, 60 s at most, for the run in `dir` to write its first checkpoint.
fn await_checkpoint(dir: &Path) {
    let t0 = Instant::now();
    while !dir.join("checkpoint.bin").exists() && t0.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `check` and then `run` of the profile at `path` (with `extra` arguments), each to stop
/// with exit 2 and an error naming `named`: the checks "check {what}" and "run {what}".
fn refused_by_check_and_run(
    tmp: &Path,
    path: &Path,
    extra: &[&str],
    what: &str,
    named: &str,
) -> Vec<Check> {
    ["check", "run"]
        .into_iter()
        .map(|cmd| {
            let args: Vec<&str> = [cmd, path.to_str().unwrap()]
                .into_iter()
                .chain(extra.iter().copied())
                .collect();
            let e = exec(eisph_cmd(1, &args, tmp), Duration::from_secs(60));
            check(format!("{cmd} {what}"), expect_error(&e, 2, named))
        })
        .collect()
}

/// Each case's edit of [`small`] (named `prefix` and its index), refused by `check` and by
/// `run` with an error naming its field: the checks "check with {what}", "run with {what}".
fn refused_edits(tmp: &Path, prefix: &str, cases: &[(&str, &str, Edit)]) -> Vec<Check> {
    let mut out = Vec::new();
    for (k, (what, field, edit)) in cases.iter().enumerate() {
        let mut v = small(&format!("{prefix}{k}"));
        edit(&mut v);
        let path = write_profile(tmp, &v);
        out.extend(refused_by_check_and_run(
            tmp,
            &path,
            &[],
            &format!("with {what}"),
            field,
        ));
    }
    out
}

fn eisph_cmd(n: usize, args: &[&str], cwd: &Path) -> Command {
    let mut c = common::command(n, args);
    c.current_dir(cwd);
    c
}

/// The outcome of a command that must stop with exit `code` and an error naming `name`.
fn expect_error(e: &Exec, code: i32, name: &str) -> (Outcome, String) {
    let detail = e.text.chars().take(600).collect::<String>();
    let outcome = if e.timed_out {
        Hang
    } else if e.text.contains("panicked")
        || e.code.is_none()
        || e.code.is_some_and(|c| c > 2)
        || (e.text.contains("MPI_ABORT") && !e.text.contains("eisph: error:"))
    {
        Crash
    } else if e.code == Some(0) {
        SilentWrong
    } else if e.code == Some(code) && e.text.contains("eisph: error:") && e.text.contains(name) {
        ClearError
    } else {
        UnclearError
    };
    (outcome, detail)
}

fn check(name: impl Into<String>, (outcome, detail): (Outcome, String)) -> Check {
    Check {
        name: name.into(),
        outcome,
        detail,
    }
}

fn metrics(dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(dir.join("metrics.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// A small, fast profile: the 2D Taylor–Green flow on 576 particles, 20 steps.
fn small(name: &str) -> serde_json::Value {
    common::profile_with("tgv2d", |v| {
        v["name"] = name.into();
        v["particles"]["dp"] = 0.05.into();
        v["time"]["end_time"] = 0.05.into();
        v["output"] = serde_json::json!({"lines": false, "checkpoint_interval_steps": 5});
    })
}

fn write_profile(dir: &Path, v: &serde_json::Value) -> PathBuf {
    let p = dir.join(format!("{}.json", v["name"].as_str().unwrap()));
    std::fs::write(&p, serde_json::to_string_pretty(v).unwrap()).unwrap();
    p
}

/// Run `v` into `dir/runs/NAME` with `extra` arguments.
fn run(dir: &Path, v: &serde_json::Value, extra: &[&str]) -> (Exec, PathBuf) {
    run_n(dir, v, 1, extra)
}

/// [`run`] with `n` ranks.
fn run_n(dir: &Path, v: &serde_json::Value, n: usize, extra: &[&str]) -> (Exec, PathBuf) {
    let path = write_profile(dir, v);
    let out = dir.join("runs").join(v["name"].as_str().unwrap());
    let mut args = vec![
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    (
        exec(eisph_cmd(n, &args, dir), Duration::from_secs(120)),
        out,
    )
}

/// A completed small run with checkpoints, for the resume scenarios.
fn completed_run(tmp: &Path, name: &str) -> PathBuf {
    let (e, out) = run(tmp, &small(name), &[]);
    assert_eq!(e.code, Some(0), "{}", e.text);
    out
}

fn resume(dir: &Path, target: &Path) -> Exec {
    exec(
        eisph_cmd(
            1,
            &["run", "--resume", target.to_str().unwrap(), "--quiet"],
            dir,
        ),
        Duration::from_secs(120),
    )
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

/// The profile edits that change the problem, with the field each must be refused for.
type Edit = fn(&mut serde_json::Value);

fn class_resume(tmp: &Path) -> Vec<Check> {
    let edits: [(&str, &str, Edit); 12] = [
        ("a coarser dp", "particles.dp", |v| {
            v["particles"]["dp"] = 0.1.into()
        }),
        ("a finer dp", "particles.dp", |v| {
            v["particles"]["dp"] = 0.025.into()
        }),
        ("another h/dp", "particles.h_over_dp", |v| {
            v["particles"]["h_over_dp"] = 1.5.into()
        }),
        ("more dummy layers", "particles.dummy_layers", |v| {
            v["particles"]["dummy_layers"] = 4.into()
        }),
        ("another Reynolds number", "fluid.reynolds", |v| {
            v["fluid"]["reynolds"] = 100.0.into()
        }),
        ("another density", "fluid.density", |v| {
            v["fluid"]["density"] = 2.0.into()
        }),
        ("a body force", "fluid.body_force", |v| {
            v["fluid"]["body_force"] = serde_json::json!([0.0, -1.0])
        }),
        ("another wavenumber", "case.wavenumber", |v| {
            v["case"]["wavenumber"] = 12.566370614359172.into()
        }),
        ("a longer domain", "domain.length", |v| {
            v["domain"]["length"] = serde_json::json!([2.0, 1.0])
        }),
        ("a pinned pressure", "pressure.pin", |v| {
            v["pressure"]["pin"] = serde_json::json!([0.5, 0.5])
        }),
        (
            "the paper's operators",
            "operators.gradient_correction",
            |v| v["operators"]["gradient_correction"] = "paper".into(),
        ),
        (
            "an end time before the checkpoint's",
            "time.end_time",
            |v| v["time"]["end_time"] = 0.01.into(),
        ),
    ];
    let mut out = Vec::new();
    for (k, (what, field, edit)) in edits.iter().enumerate() {
        let dir = completed_run(tmp, &format!("resume{k}"));
        edit_json(&dir.join("profile.json"), edit);
        let e = resume(tmp, &dir);
        out.push(check(
            format!("resume after {what}"),
            expect_error(&e, 2, field),
        ));
    }
    // Fields that are safe to change: a longer run, a shorter Δt, a tighter solve.
    let dir = completed_run(tmp, "resume-safe");
    edit_json(&dir.join("profile.json"), |v| {
        v["time"]["end_time"] = 0.1.into();
        v["time"]["dt_factor"] = 40.0.into();
        v["solver"]["tolerance"] = 1e-10.into();
        v["name"] = "renamed".into();
    });
    let e = resume(tmp, &dir);
    let m = metrics(&dir);
    let ok = e.code == Some(0)
        && m["status"] == "completed"
        && m["resumed_from_step"] == 20
        && m["end_time"] == 0.1
        && m["steps"].as_u64().is_some_and(|s| s > 20);
    out.push(check(
        "resume with a later end time, a shorter Δt and a tighter solve",
        (if ok { Handled } else { SilentWrong }, e.text.clone()),
    ));
    out
}

fn class_checkpoint(tmp: &Path) -> Vec<Check> {
    let dir = completed_run(tmp, "ck");
    let file = dir.join("checkpoint.bin");
    let good = std::fs::read(&file).unwrap();
    let len = good.len();
    let flip = |at: usize, bit: u8| {
        let mut b = good.clone();
        b[at] ^= 1 << bit;
        b
    };
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        ("a flipped bit in the magic".into(), flip(3, 0)),
        ("a flipped bit in the step".into(), flip(8, 3)),
        ("a flipped bit in the step's top byte".into(), flip(15, 2)),
        ("a flipped bit in the time".into(), flip(20, 1)),
        ("a flipped bit in the wall time".into(), flip(26, 5)),
        ("a flipped bit in the lattice shape".into(), flip(44, 0)),
        (
            "the last byte's lowest bit flipped".into(),
            flip(len - 1, 0),
        ),
        ("half of the file".into(), good[..len / 2].to_vec()),
        ("a byte appended".into(), [&good[..], &[0u8]].concat()),
        ("an empty file".into(), Vec::new()),
        (
            "noise".into(),
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2654435761u32) >> 24) as u8)
                .collect(),
        ),
        (
            "an older format's header".into(),
            b"EISPHCK1\0\0\0\0\0\0\0\0".to_vec(),
        ),
    ];
    for frac in [0.2, 0.4, 0.6, 0.8, 0.95] {
        let at = (len as f64 * frac) as usize;
        cases.push((
            format!("a flipped bit at {:.0} % of the file", 100.0 * frac),
            flip(at, 6),
        ));
    }
    let mut out = Vec::new();
    for (what, bytes) in cases {
        std::fs::write(&file, &bytes).unwrap();
        let e = resume(tmp, &dir);
        let mut r = expect_error(&e, 2, "checkpoint.bin");
        // The completed run's result must survive a refused resume.
        if metrics(&dir)["status"] != "completed" {
            r.0 = DataLost;
        }
        out.push(check(format!("resume from {what}"), r));
    }
    std::fs::remove_file(&file).unwrap();
    let e = resume(tmp, &dir);
    out.push(check(
        "resume without a checkpoint",
        expect_error(&e, 2, "checkpoint.bin"),
    ));
    out
}

fn class_solver(tmp: &Path) -> Vec<Check> {
    let cases: [(&str, &str, serde_json::Value); 10] = [
        (
            "max_iterations",
            "solver.max_iterations",
            4294967295u64.into(),
        ),
        (
            "max_iterations",
            "solver.max_iterations",
            2147483648u64.into(),
        ),
        (
            "fixed_iterations",
            "solver.fixed_iterations",
            4294967295u64.into(),
        ),
        ("restart", "solver.restart", 1000000.into()),
        ("amg.sweeps", "solver.amg.sweeps", 1000000.into()),
        ("amg.max_levels", "solver.amg.max_levels", 1000000.into()),
        (
            "amg.max_interp_elements",
            "solver.amg.max_interp_elements",
            2000000000.into(),
        ),
        (
            "amg.aggressive_levels",
            "solver.amg.aggressive_levels",
            1000000.into(),
        ),
        ("amg.relax_order", "solver.amg.relax_order", 7.into()),
        (
            "galerkin_row_blocks",
            "solver.galerkin_row_blocks",
            4294967295u64.into(),
        ),
    ];
    let mut out = Vec::new();
    for (k, (field, named, value)) in cases.iter().enumerate() {
        let mut v = small(&format!("solver{k}"));
        let mut slot = &mut v["solver"];
        let parts: Vec<&str> = field.split('.').collect();
        for p in &parts[..parts.len() - 1] {
            slot = &mut slot[*p];
        }
        slot[parts[parts.len() - 1]] = value.clone();
        let path = write_profile(tmp, &v);
        for cmd in ["check", "run"] {
            let e = exec(
                eisph_cmd(
                    1,
                    &[cmd, path.to_str().unwrap(), "--quiet"][..if cmd == "check" { 2 } else { 3 }],
                    tmp,
                ),
                Duration::from_secs(60),
            );
            out.push(check(
                format!("{cmd} with solver.{field} = {value}"),
                expect_error(&e, 2, named),
            ));
        }
    }
    out
}

fn class_blow_up(tmp: &Path) -> Vec<Check> {
    let mut v = small("blowup");
    v["particles"]["dp"] = 0.04.into();
    v["fluid"]["reynolds"] = 100.0.into();
    v["time"]["end_time"] = 3.0.into();
    v["time"]["dt_factor"] = 0.5.into();
    v["time"]["viscous_dt_factor"] = 10.0.into();
    v["output"]["checkpoint_interval_steps"] = 4.into();
    let (e, dir) = run(tmp, &v, &[]);
    let mut out = Vec::new();
    let (mut r, detail) = expect_error(&e, 1, "last-good.bin");
    let kept = eisph::output::checkpoint::Checkpoint::load(&dir.join("last-good.bin"));
    let periodic = eisph::output::checkpoint::Checkpoint::load(&dir.join("checkpoint.bin"));
    let umax = kept.as_ref().map_or(f64::INFINITY, |c| {
        (0..c.p.len())
            .map(|i| c.u.iter().map(|a| a[i] * a[i]).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
    });
    if r == ClearError && !(umax <= 1.0 && periodic.as_ref().is_ok_and(|c| c.step % 4 == 0)) {
        r = SilentWrong;
    }
    out.push(check(
        "a blow-up (C = 0.5): caught near the flow's scale, the periodic checkpoint kept",
        (r, format!("kept max |u| {umax}; {detail}")),
    ));
    // The advice, followed literally.
    let to: Option<f64> = e
        .text
        .split("raise it (to ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok());
    let r = match to {
        Some(c) => {
            edit_json(&dir.join("profile.json"), |p| {
                p["time"]["dt_factor"] = c.into()
            });
            let e = resume(tmp, &dir.join("last-good.bin"));
            let m = metrics(&dir);
            if e.code == Some(0) && m["status"] == "completed" && m["end_time"] == 3.0 {
                (Handled, e.text)
            } else {
                (SilentWrong, e.text)
            }
        }
        None => (UnclearError, "no advice with a number".into()),
    };
    out.push(check("the blow-up's advice followed to the end", r));
    out
}

/// The command of a long run of `n` ranks (some thousand steps, with a checkpoint every
/// 5: a signal or a stop lands mid-run) with `extra` arguments, and its directory.
fn long_job(tmp: &Path, name: &str, n: usize, extra: &[&str]) -> (Command, PathBuf) {
    long_job_of(tmp, name, n, extra, 100.0)
}

/// [`long_job`] with Δt = dp/(C u_max) at C = `dt_factor` (the larger, the longer).
fn long_job_of(
    tmp: &Path,
    name: &str,
    n: usize,
    extra: &[&str],
    dt_factor: f64,
) -> (Command, PathBuf) {
    let mut v = small(name);
    v["fluid"]["reynolds"] = 100.0.into();
    v["time"]["end_time"] = 3.0.into();
    v["time"]["dt_factor"] = dt_factor.into();
    let path = write_profile(tmp, &v);
    let dir = tmp.join("runs").join(name);
    let mut args = vec![
        "run",
        path.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    (eisph_cmd(n, &args, tmp), dir)
}

fn class_metrics(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // After a stop and a resume: the whole run's steps, this segment's wall time and the
    // total, named apart.
    let (_, dir) = signalled(tmp, "segments", 1, &[libc::SIGTERM], 0);
    let first = metrics(&dir);
    let e = exec(
        eisph_cmd(
            1,
            &["run", "--resume", dir.to_str().unwrap(), "--quiet"],
            tmp,
        ),
        Duration::from_secs(120),
    );
    let m = metrics(&dir);
    let ok = e.code == Some(0)
        && m["steps"].as_u64() == m["dt"].as_array().map(|d| d.len() as u64)
        && m["steps"].as_u64() > first["steps"].as_u64()
        && m["resumed_from_step"] == first["steps"]
        && m["wall_seconds_total"].as_f64() > m["wall_seconds"].as_f64();
    out.push(check(
        "metrics after a resume: steps, resumed_from_step, wall_seconds and its total",
        (if ok { Handled } else { SilentWrong }, format!("{m}")),
    ));
    // The Antuono flow's pressure error with the means removed, the absolute one beside.
    let v = common::profile_with("tgv3d", |v| {
        v["name"] = "antuono".into();
        v["particles"]["dp"] = 0.1.into();
        v["time"]["end_time"] = 0.01.into();
        v["output"] = serde_json::json!({"lines": false});
    });
    let (e, dir) = run(tmp, &v, &[]);
    let m = metrics(&dir);
    let (rel, abs) = (
        m["errors"]["pressure_l2"].as_f64().unwrap_or(0.0),
        m["errors"]["pressure_l2_absolute"].as_f64().unwrap_or(0.0),
    );
    out.push(check(
        "the Antuono pressure error, means removed and absolute",
        (
            if e.code == Some(0) && rel > 1.2 * abs && abs > 0.0 {
                Handled
            } else {
                SilentWrong
            },
            format!("pressure_l2 {rel}, absolute {abs}"),
        ),
    ));
    out
}

/// Run a class and fail on any scenario that is not handled or a clear error.
fn assert_class(class: &str, f: fn(&Path) -> Vec<Check>) -> Vec<Check> {
    let tmp = tempfile::tempdir().unwrap();
    let checks = f(tmp.path());
    for c in &checks {
        println!("fault | {class} | {} | {:?}", c.name, c.outcome);
    }
    let bad: Vec<&Check> = checks
        .iter()
        .filter(|c| !matches!(c.outcome, Handled | ClearError))
        .collect();
    assert!(
        bad.is_empty(),
        "{class}: {}",
        bad.iter()
            .map(|c| format!("\n- {} → {:?}: {}", c.name, c.outcome, c.detail))
            .collect::<String>()
    );
    checks
}

/// A class of faults: its name and the function that runs its scenarios.
type Class = (&'static str, fn(&Path) -> Vec<Check>);

const CLASSES: [Class; 12] = [
    ("1 resume against another problem", class_resume),
    ("2 checkpoint integrity", class_checkpoint),
    ("3 --force, locks and status", force::class_force),
    ("4 solver settings", class_solver),
    ("5 blow-up and its last good state", class_blow_up),
    ("6 arithmetic and memory", arithmetic::class_arithmetic),
    ("7 disk full and signals", disk::class_disk_and_signals),
    ("8 silently accepted input", accepted::class_accepted),
    ("9 metrics", class_metrics),
    ("10 a stopped solver rank", stall::class_stalled_rank),
    ("11 failure records", records::class_failure_records),
    ("12 check's refusals", refusals::class_refusals),
];

#[test]
fn every_failure_is_recorded_with_its_step() {
    assert_class(CLASSES[10].0, CLASSES[10].1);
}

#[test]
fn check_refuses_what_run_would_and_no_more() {
    assert_class(CLASSES[11].0, CLASSES[11].1);
}

#[test]
fn a_stopped_rank_ends_the_job_promptly() {
    assert_class(CLASSES[9].0, CLASSES[9].1);
}

#[test]
fn resume_against_another_problem_is_refused() {
    assert_class(CLASSES[0].0, CLASSES[0].1);
}

#[test]
fn a_damaged_checkpoint_is_refused() {
    assert_class(CLASSES[1].0, CLASSES[1].1);
}

#[test]
fn force_locks_and_status_leave_nothing_to_misread() {
    assert_class(CLASSES[2].0, CLASSES[2].1);
}

#[test]
fn solver_settings_are_checked_before_hypre() {
    assert_class(CLASSES[3].0, CLASSES[3].1);
}

#[test]
fn a_blow_up_is_caught_early_and_its_advice_works() {
    assert_class(CLASSES[4].0, CLASSES[4].1);
}

#[test]
fn absurd_sizes_are_refused_before_allocation() {
    assert_class(CLASSES[5].0, CLASSES[5].1);
}

#[test]
fn a_full_disk_and_signals_lose_nothing() {
    assert_class(CLASSES[6].0, CLASSES[6].1);
}

#[test]
fn nothing_wrong_is_silently_accepted() {
    assert_class(CLASSES[7].0, CLASSES[7].1);
}

#[test]
fn metrics_name_what_they_measure() {
    assert_class(CLASSES[8].0, CLASSES[8].1);
}

/// Every scenario, and the table of outcomes by class (the README's reliability section).
#[test]
#[ignore = "the table: cargo test --release --test faults -- --ignored --nocapture"]
fn table() {
    let mut rows = Vec::new();
    for (class, f) in CLASSES {
        let tmp = tempfile::tempdir().unwrap();
        rows.push((class, f(tmp.path())));
    }
    println!(
        "| class | scenarios | handled | clear errors | unclear errors | crashes | hangs | silent wrong | data lost |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut total = [0usize; 8];
    for (class, checks) in &rows {
        let count = |o: Outcome| checks.iter().filter(|c| c.outcome == o).count();
        let row = [
            checks.len(),
            count(Handled),
            count(ClearError),
            count(UnclearError),
            count(Crash),
            count(Hang),
            count(SilentWrong),
            count(DataLost),
        ];
        for (t, r) in total.iter_mut().zip(row) {
            *t += r;
        }
        println!("| {class} | {} |", row.map(|x| x.to_string()).join(" | "));
    }
    println!("| all | {} |", total.map(|x| x.to_string()).join(" | "));
    for (class, checks) in &rows {
        for c in checks {
            if !matches!(c.outcome, Handled | ClearError) {
                println!("{class}: {} → {:?}: {}", c.name, c.outcome, c.detail);
            }
        }
    }
}
