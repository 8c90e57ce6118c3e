//! Class 3: `--force` and the run directory: a rerun replaces only what eisph wrote.

use super::*;

pub(super) fn class_force(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // A rerun with --force leaves nothing of the old run behind.
    let mut v = small("force");
    v["output"]["fields"] = true.into();
    let (e, dir) = run(tmp, &v, &[]);
    assert_eq!(e.code, Some(0), "{}", e.text);
    let mut w = small("force");
    w["output"] = serde_json::json!({"lines": false});
    let (e, _) = run(tmp, &w, &["--force"]);
    let stale = dir.join("fields.csv").exists() || dir.join("checkpoint.bin").exists();
    out.push(check(
        "a --force rerun beside the old run's files",
        (
            if e.code == Some(0) && !stale {
                Handled
            } else {
                SilentWrong
            },
            format!("stale files left: {stale}; {}", e.text),
        ),
    ));
    // A --force rerun that dies leaves a failure, not the old run's "completed".
    let (e, _) = run(tmp, &w, &["--force", "--inject-failure", "worker:0:3"]);
    let m = metrics(&dir);
    out.push(check(
        "a --force rerun that fails",
        (
            if e.code == Some(1) && m["status"] == "failed" && !dir.join("fields.csv").exists() {
                Handled
            } else {
                SilentWrong
            },
            format!("status {}; {}", m["status"], e.text),
        ),
    ));
    // A run killed mid-way says "running": nothing to read as a result.
    let mut long = small("killed");
    long["time"]["end_time"] = 2.0.into();
    let path = write_profile(tmp, &long);
    let kdir = tmp.join("runs/killed");
    let mut c = eisph_cmd(
        1,
        &[
            "run",
            path.to_str().unwrap(),
            "--out",
            kdir.to_str().unwrap(),
            "--quiet",
        ],
        tmp,
    );
    let mut child = c.spawn().unwrap();
    let t0 = Instant::now();
    while !kdir.join("checkpoint.bin").exists() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(5));
    }
    // SAFETY: kills the child this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let _ = child.wait();
    let m = metrics(&kdir);
    out.push(check(
        "a run killed (SIGKILL) mid-way",
        (
            if m["status"] == "running" {
                Handled
            } else {
                SilentWrong
            },
            format!("status {}", m["status"]),
        ),
    ));
    // Two runs into one directory: the second is refused while the first runs.
    long["name"] = "concurrent".into();
    long["time"]["dt_factor"] = 400.0.into();
    let path = write_profile(tmp, &long);
    let cdir = tmp.join("runs/concurrent");
    let mut first = eisph_cmd(
        1,
        &[
            "run",
            path.to_str().unwrap(),
            "--out",
            cdir.to_str().unwrap(),
            "--quiet",
        ],
        tmp,
    )
    .spawn()
    .unwrap();
    let t0 = Instant::now();
    while !cdir.join("metrics.json").exists() && t0.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let e = exec(
        eisph_cmd(
            1,
            &[
                "run",
                path.to_str().unwrap(),
                "--out",
                cdir.to_str().unwrap(),
                "--quiet",
                "--force",
            ],
            tmp,
        ),
        Duration::from_secs(60),
    );
    let mut r = expect_error(&e, 2, "in use by another eisph run");
    let done = first.wait().unwrap();
    if !done.success() || metrics(&cdir)["status"] != "completed" {
        r = (DataLost, format!("the first run: {done:?}; {}", r.1));
    }
    out.push(check("a second run into a running run's directory", r));
    // --force only ever removes what an eisph run wrote: a folder of the user's own files
    // (with a profile.json or another tool's metrics.json beside them), `--out .` inside a
    // project, and a finished run the user has since added a file to are all refused,
    // naming the file, with everything left in place.
    let cases: [(&str, &[&str], &str, &str); 4] = [
        (
            "a project folder holding its own profile.json",
            &["profile.json", "thesis.tex", "src/main.rs"],
            "proj",
            "",
        ),
        (
            "--out . inside a project folder",
            &["data/measured.csv", "notes.md"],
            "here",
            ".",
        ),
        (
            "a folder with another tool's metrics.json",
            &["metrics.json", "model.bin"],
            "tool",
            "",
        ),
        ("a finished run the user added files to", &[], "force", ""),
    ];
    for (what, files, name, out_arg) in cases {
        let home = if name == "force" {
            dir.clone()
        } else {
            tmp.join(name)
        };
        for f in files {
            let p = home.join(f);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, format!("the user's {f}")).unwrap();
        }
        let mut keep: Vec<String> = files.iter().map(|f| f.to_string()).collect();
        if name == "force" {
            std::fs::write(dir.join("lines/my-plot.py"), "x").unwrap();
            keep.push("lines/my-plot.py".into());
        }
        let path = if name == "proj" {
            home.join("profile.json")
        } else {
            write_profile(tmp, &small(name))
        };
        if name == "proj" {
            std::fs::write(&path, serde_json::to_string(&small("proj")).unwrap()).unwrap();
        }
        let out_dir = if out_arg.is_empty() {
            home.to_str().unwrap().to_string()
        } else {
            out_arg.to_string()
        };
        let e = exec(
            eisph_cmd(
                1,
                &[
                    "run",
                    path.to_str().unwrap(),
                    "--out",
                    &out_dir,
                    "--force",
                    "--quiet",
                ],
                &home,
            ),
            Duration::from_secs(60),
        );
        let named = keep.iter().find(|f| *f != "profile.json").unwrap().clone();
        let mut r = expect_error(&e, 2, &named);
        let lost: Vec<&String> = keep.iter().filter(|f| !home.join(f).exists()).collect();
        if !lost.is_empty() || (name == "force" && !dir.join("metrics.json").exists()) {
            r = (DataLost, format!("lost {lost:?}; {}", r.1));
        }
        out.push(check(format!("--force onto {what}"), r));
    }
    out
}
