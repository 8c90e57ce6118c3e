//! The backend a run gets: `--backend auto` takes the GPU where there is one and falls back
//! to the CPU, saying so, where there is none; a solve on the device that this machine
//! cannot do, or with an AMG option that hypre does not run on a GPU, is an error naming
//! the field; `eisph info` says what the machine offers. (On a GPU machine the GPU side of
//! these is tests/cuda.rs.)

mod common;

fn info() -> serde_json::Value {
    let o = common::run(&["info", "--json"], &common::repo());
    assert!(o.status.success(), "{}", common::text(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn short(name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> serde_json::Value {
    common::profile_with("tgv2d", |v| {
        v["name"] = name.into();
        v["particles"]["dp"] = 0.05.into();
        v["time"]["end_time"] = 0.01.into();
        v["output"] = serde_json::json!({"lines": false});
        edit(v);
    })
}

#[test]
fn auto_falls_back_to_the_cpu_and_says_so() {
    let i = info();
    let tmp = tempfile::tempdir().unwrap();
    let (o, dir) = common::run_profile_n(
        tmp.path(),
        &short("auto", |_| {}),
        1,
        &["--backend", "auto"],
    );
    let t = common::text(&o);
    assert!(o.status.success(), "{t}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    if i["gpus"].as_array().unwrap().is_empty() {
        assert_eq!(m["backend"], "cpu");
        assert_eq!(m["solver_location"], "host");
        assert!(t.contains("backend cpu (auto: no GPU here"), "{t}");
        assert!(i["auto"].as_str().unwrap().starts_with("cpu"), "{i}");
    } else {
        assert_eq!(m["backend"], "cuda", "{t}");
    }
    // The start-up line names the hypre that solved, and metrics.json keeps it.
    assert!(t.contains("the PPE solved on the"), "{t}");
    assert!(m["hypre"].as_str().unwrap().contains("libHYPRE"), "{m}");
}

#[test]
fn what_this_machine_cannot_solve_is_an_error_naming_the_field() {
    let tmp = tempfile::tempdir().unwrap();
    // A device solve with the CPU backend.
    let v = short("devcpu", |v| v["solver"]["location"] = "device".into());
    let (o, dir) = common::run_profile_n(tmp.path(), &v, 1, &["--backend", "cpu"]);
    let t = common::text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("`solver.location`") && t.contains("GPU"), "{t}");
    assert!(!dir.exists(), "nothing is made for a refused run");
    // An AMG option hypre does not run on a GPU, with the solve there: named, with what
    // to use instead (`check` needs no GPU for it).
    let v = short("devsmoother", |v| {
        v["solver"]["location"] = "device".into();
        v["solver"]["amg"] = serde_json::json!({"smoother": "symmetric_hybrid_gauss_seidel"});
    });
    let path = tmp.path().join("devsmoother.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let o = common::run(&["check", path.to_str().unwrap()], tmp.path());
    let t = common::text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains("`solver.amg.smoother`") && t.contains("l1_jacobi"),
        "{t}"
    );
    // Left out, the options are the device's: valid where run would take it, and where
    // this machine cannot (no GPU, no CUDA hypre) `check` refuses it with the words `run`
    // uses.
    let v = short("devdefault", |v| v["solver"]["location"] = "device".into());
    let path = tmp.path().join("devdefault.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let c = common::run(&["check", path.to_str().unwrap()], tmp.path());
    let (r, _) = common::run_profile_n(tmp.path(), &v, 1, &[]);
    let error = |o: &std::process::Output| {
        common::text(o)
            .lines()
            .find(|l| l.starts_with("eisph: error:"))
            .map(str::to_string)
    };
    if c.status.success() {
        assert!(
            r.status.success(),
            "check passed, run refused: {}",
            common::text(&r)
        );
    } else {
        assert_eq!(c.status.code(), Some(2), "{}", common::text(&c));
        assert_eq!(error(&c), error(&r), "check and run disagree");
    }
}

#[test]
fn cuda_without_a_gpu_is_an_error_and_info_says_why() {
    let i = info();
    if !i["gpus"].as_array().unwrap().is_empty() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let (o, _) = common::run_profile_n(
        tmp.path(),
        &short("cuda", |_| {}),
        1,
        &["--backend", "cuda"],
    );
    let t = common::text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("--backend cuda: CUDA:"), "{t}");
    let o = common::run(&["info"], tmp.path());
    let t = common::text(&o);
    assert!(
        t.contains("--backend auto cpu") && t.contains("hypre, host"),
        "{t}"
    );
}
