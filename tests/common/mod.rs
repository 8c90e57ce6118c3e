//! Helpers shared by the integration tests: run the built binary, directly or under
//! `mpirun -np N`, and read what it wrote.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

/// The binary under test: $EISPH_BIN (a carried binary on the GPU machine), else the
/// one cargo built.
pub fn eisph() -> PathBuf {
    std::env::var_os("EISPH_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_eisph")))
}

/// The repository (profiles/): $EISPH_REPO, else the one cargo built from.
pub fn repo() -> PathBuf {
    std::env::var_os("EISPH_REPO")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// Run `eisph ARGS` in `cwd`.
pub fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(eisph())
        .args(args)
        .current_dir(cwd)
        .env("RUST_LOG", "warn")
        .output()
        .expect("eisph starts")
}

/// `eisph ARGS` with N ranks: plainly for N = 1, else `mpirun -np N` (oversubscribed,
/// unbound, allowed as root) — the one helper every multi-rank test goes through.
pub fn command(n: usize, args: &[&str]) -> Command {
    let mut c = if n == 1 {
        Command::new(eisph())
    } else {
        let mut c = Command::new("mpirun");
        c.args([
            "--oversubscribe",
            "--allow-run-as-root",
            "--bind-to",
            "none",
            "-np",
        ])
        .arg(n.to_string())
        .arg(eisph());
        c
    };
    c.args(args).env("RUST_LOG", "warn");
    c
}

/// Run `mpirun -np N eisph ARGS` in `cwd`.
pub fn mpirun(n: usize, args: &[&str], cwd: &Path) -> Output {
    command(n, args)
        .current_dir(cwd)
        .output()
        .expect("mpirun starts")
}

/// The largest relative L2 difference over the velocity components, and that of the
/// pressure, between two runs' fields.
pub fn field_diff(a: &(Vec<Vec<f64>>, Vec<f64>), b: &(Vec<Vec<f64>>, Vec<f64>)) -> (f64, f64) {
    let du =
        a.0.iter()
            .zip(&b.0)
            .map(|(x, y)| rel_diff(x, y))
            .fold(0.0f64, f64::max);
    (du, rel_diff(&a.1, &b.1))
}

pub fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A profile from `profiles/NAME.json` with edits applied to its JSON.
pub fn profile_with(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> serde_json::Value {
    let text =
        std::fs::read_to_string(repo().join("profiles").join(format!("{name}.json"))).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    v
}

/// The mean of a run's GMRES iterations a step (`metrics.json`'s `solver_iterations`).
pub fn mean_iterations(m: &serde_json::Value) -> f64 {
    let its = m["solver_iterations"].as_array().unwrap();
    its.iter().map(|x| x.as_f64().unwrap()).sum::<f64>() / its.len() as f64
}

/// Write a profile into `dir` and run it; returns the parsed metrics.
pub fn run_profile(dir: &Path, v: &serde_json::Value) -> serde_json::Value {
    let name = v["name"].as_str().unwrap().to_string();
    let path = dir.join(format!("{name}.json"));
    std::fs::write(&path, serde_json::to_string_pretty(v).unwrap()).unwrap();
    let out = dir.join("runs").join(&name);
    let o = run(
        &[
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "run {name} failed: {}", text(&o));
    let m = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    serde_json::from_str(&m).unwrap()
}

/// Write a profile into `dir` and run it with `n` ranks (`mpirun` when n > 1) and extra
/// arguments; returns the process output and the run directory.
pub fn run_profile_n(
    dir: &Path,
    v: &serde_json::Value,
    n: usize,
    extra: &[&str],
) -> (Output, PathBuf) {
    run_profile_with(dir, v, n, extra, |_| {})
}

/// As [`run_profile_n`], with `adjust` given the command before it starts (its
/// environment, say).
pub fn run_profile_with(
    dir: &Path,
    v: &serde_json::Value,
    n: usize,
    extra: &[&str],
    adjust: impl FnOnce(&mut Command),
) -> (Output, PathBuf) {
    let name = v["name"].as_str().unwrap().to_string();
    let path = dir.join(format!("{name}-np{n}.json"));
    std::fs::write(&path, serde_json::to_string_pretty(v).unwrap()).unwrap();
    let out = dir.join("runs").join(format!("{name}-np{n}"));
    let mut args = vec![
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--force",
    ];
    args.extend_from_slice(extra);
    let mut c = command(n, &args);
    adjust(&mut c);
    let o = c.current_dir(dir).output().expect("eisph starts");
    (o, out)
}

/// `metrics.json` of a run directory.
pub fn metrics(run_dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run_dir.join("metrics.json")).unwrap()).unwrap()
}

/// `fields.csv` of a run: (velocity components, pressure), global numbering.
pub fn read_fields(run_dir: &Path) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut r = csv::Reader::from_path(run_dir.join("fields.csv")).unwrap();
    let d = (r.headers().unwrap().len() - 3) / 2;
    let mut u = vec![Vec::new(); d];
    let mut p = Vec::new();
    for rec in r.deserialize::<Vec<f64>>() {
        let c = rec.unwrap();
        for a in 0..d {
            u[a].push(c[2 + d + a]);
        }
        p.push(c[2 + 2 * d]);
    }
    (u, p)
}

/// ‖a − b‖ / ‖b‖ over every entry.
pub fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    (num / den.max(1e-300)).sqrt()
}

/// The pid of MPI rank `rank` among the children of `root`, mpirun (its
/// OMPI_COMM_WORLD_RANK).
pub fn rank_pid(root: u32, rank: usize) -> Option<i32> {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(10) {
        for e in std::fs::read_dir("/proc").ok()?.flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let env = std::fs::read(format!("/proc/{pid}/environ")).unwrap_or_default();
            let want = format!("OMPI_COMM_WORLD_RANK={rank}");
            let ours = env.split(|&b| b == 0).any(|kv| kv == want.as_bytes());
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            // The parent is the fourth field of /proc/PID/stat (the second after the name).
            let parent = stat
                .rsplit(')')
                .next()
                .and_then(|s| s.split_whitespace().nth(1))
                .and_then(|s| s.parse::<u32>().ok());
            if ours && parent == Some(root) {
                return Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    None
}
