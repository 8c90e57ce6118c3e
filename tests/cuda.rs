//! The GPU tests: the CUDA backend against the CPU oracle (2D Taylor–Green, the 2D
//! cavity, stencil neighbour lists in 2D and 3D), the device solve by the CUDA hypre
//! against the CPU hypre's host solve, and the row-block Galerkin product, N = 1, 2 and 4
//! partitions on the GPU(s) (under CUDA MPS where several share one). Each skips, saying so
//! in one line, where there is no GPU or no CUDA hypre (CI); with `EISPH_REQUIRE_GPU=1`
//! (scripts/gpu-test.sh) a skip is a failure. `bash scripts/gpu-test.sh` runs them all.

mod common;

use common::metrics;

/// Whether a missing GPU or CUDA hypre fails the test rather than skipping it.
fn required() -> bool {
    std::env::var_os("EISPH_REQUIRE_GPU").is_some_and(|v| v == "1")
}

/// Whether the CUDA hypre is here (`eisph info`); prints the skip line when not.
fn cuda_hypre_present() -> bool {
    let o = common::run(&["info", "--json"], &common::repo());
    let i: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
    let ok = i["hypre_device"]["Ok"]["cuda"] == true;
    assert!(ok || !required(), "no CUDA hypre: {}", i["hypre_device"]);
    if !ok {
        eprintln!("skipped: no CUDA hypre here ({})", i["hypre_device"]);
    }
    ok
}

/// Whether this machine runs the CUDA backend; prints the skip line when not.
fn gpu_present(tmp: &std::path::Path) -> bool {
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "probe".into();
        v["time"]["end_time"] = 0.001.into();
    });
    let (o, _) = common::run_profile_n(tmp, &v, 1, &["--backend", "cuda"]);
    if o.status.success() {
        return true;
    }
    let t = common::text(&o);
    assert!(
        t.contains("--backend cuda: CUDA:"),
        "a CUDA run failed for another reason than a missing GPU: {t}"
    );
    assert!(!required(), "EISPH_REQUIRE_GPU=1 but no GPU: {t}");
    eprintln!(
        "skipped: no GPU here ({})",
        t.lines().last().unwrap_or("").trim()
    );
    false
}

fn compare(v: serde_json::Value) {
    let tmp = tempfile::tempdir().unwrap();
    if !gpu_present(tmp.path()) {
        return;
    }
    let mut v = v;
    v["output"] = serde_json::json!({ "fields": true, "lines": false });
    let (o, cpu) = common::run_profile_n(tmp.path(), &v, 1, &["--backend", "cpu"]);
    assert!(o.status.success(), "{}", common::text(&o));
    let cpu_fields = common::read_fields(&cpu);
    // (partitions, pretend nodes): N = 4 also as 2 nodes, its halos between them staged
    // through the host and sent over MPI.
    for (n, nodes) in [(1, 1), (2, 1), (4, 1), (4, 2)] {
        let mut w = v.clone();
        w["name"] = format!("{}-cuda-nodes{nodes}", v["name"].as_str().unwrap()).into();
        let (o, gpu) = common::run_profile_with(tmp.path(), &w, n, &["--backend", "cuda"], |c| {
            c.env("EISPH_PRETEND_NODES", nodes.to_string());
        });
        assert!(
            o.status.success(),
            "N = {n}, {nodes} node(s): {}",
            common::text(&o)
        );
        let m = metrics(&gpu);
        assert_eq!(m["backend"], "cuda");
        assert_eq!(m["nodes"], nodes);
        assert_eq!(m["steps"], metrics(&cpu)["steps"]);
        let (du, dp) = common::field_diff(&common::read_fields(&gpu), &cpu_fields);
        eprintln!(
            "{}: CUDA N = {n} on {nodes} node(s) against CPU N = 1: velocity {du:.2e}, \
             pressure {dp:.2e}",
            v["name"]
        );
        if nodes > 1 {
            let between = m["between_nodes"].as_array().expect("halos between nodes");
            assert_eq!(between.len(), 2, "{between:?}");
            eprintln!("{}: between nodes {between:?}", v["name"]);
        }
        assert!(
            du <= 1e-10 && dp <= 1e-10,
            "N = {n}: velocity {du:e}, pressure {dp:e}"
        );
        device_timed(&gpu, n);
        // The error norms, from the GPU's reduction, against the CPU's (analytic flows).
        let (ec, eg) = (&metrics(&cpu)["errors"], &m["errors"]);
        if !ec.is_null() {
            for k in ["velocity_l2", "pressure_l2"] {
                let (a, b) = (ec[k].as_f64().unwrap(), eg[k].as_f64().unwrap());
                assert!((a - b).abs() <= 1e-8 * a, "N = {n}: {k} CUDA {b}, CPU {a}");
            }
        }
        // N > 1: every worker's halo arrived by device-to-device copies, timed.
        let copies = m["halo_copies"].as_array().expect("halo copies on CUDA");
        assert_eq!(copies.len(), n);
        for c in copies {
            let k = c["copies"].as_u64().unwrap();
            assert_eq!(k > 0, n > 1, "N = {n}: {c}");
            if n > 1 {
                assert!(
                    c["bytes"].as_u64().unwrap() > 0 && c["bandwidth_gb_s"].as_f64().unwrap() > 0.0
                );
                eprintln!("{}: halo copies {c}", v["name"]);
            }
        }
    }
}

/// The workers' SPH stages are timed by CUDA events: a GPU time above zero and no more
/// than the host time of the same spans, which timing.json keeps beside it.
fn device_timed(dir: &std::path::Path, n: usize) {
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("timing.json")).unwrap()).unwrap();
    let workers: Vec<&serde_json::Value> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["thread"].as_str().unwrap().contains(" ST"))
        .collect();
    assert_eq!(workers.len(), n);
    for c in workers {
        for stage in ["Intermediate Velocity", "Set RHS", "Project Velocity"] {
            let gpu = c["seconds"][stage].as_f64().unwrap();
            let host = c["host_seconds"][stage].as_f64().unwrap_or(f64::NAN);
            assert!(
                gpu > 0.0 && gpu <= host,
                "{}: {stage}: GPU {gpu} s, host {host} s",
                c["thread"]
            );
        }
    }
}

#[test]
fn cuda_taylor_green_2d_matches_cpu() {
    compare(common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-gpu".into();
        v["time"]["end_time"] = 0.02.into();
    }));
}

/// Recomputed coefficients: the GPU holds the neighbour lists in stencil form
/// (src/neighbours.rs, `nb_row` / `nb_at` of cuda/common.cuh), 2D and 3D.
#[test]
fn cuda_stencil_neighbours_match_cpu() {
    compare(common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-gpu-stencil".into();
        v["time"]["end_time"] = 0.02.into();
        v["operators"] = serde_json::json!({ "storage": "recomputed" });
    }));
    compare(common::profile_with("tgv3d", |v| {
        v["name"] = "tgv3d-gpu-stencil".into();
        v["particles"]["dp"] = 0.05.into();
        v["time"]["end_time"] = (5.0 * 0.05 / 20.0).into();
        v["operators"] = serde_json::json!({ "storage": "recomputed" });
    }));
}

/// The fourth-order weights recomputed per pair (cuda/common.cuh's `pair_vg`), the
/// Runge–Kutta stages' blend (`blend_stage`) and the consistent boundary data's pressure
/// term (`scatter_add_scaled`) on exact-state dummies, against the CPU.
#[test]
fn cuda_fourth_order_stages_match_cpu() {
    for storage in ["stored", "recomputed"] {
        compare(common::profile_with("tgv2d", |v| {
            v["name"] = format!("tgv2d-gpu-fourth-{storage}").into();
            v["time"]["end_time"] = 0.02.into();
            v["time"]["scheme"] = "ssp_rk3".into();
            v["time"]["boundary_data"] = "consistent".into();
            v["case"]["dummy_velocity"] = "exact_state".into();
            v["operators"] = serde_json::json!({
                "storage": storage,
                "gradient_correction": "fourth_order",
            });
        }));
    }
}

#[test]
fn cuda_cavity_2d_matches_cpu() {
    compare(common::profile_with("ldc2d", |v| {
        v["name"] = "ldc2d-gpu".into();
        v["particles"]["dp"] = 0.03125.into();
        v["time"]["end_time"] = (20.0 * 0.03125 / 10.0).into();
        v["time"]["steady_tolerance"] = serde_json::Value::Null;
    }));
}

/// The PPE solved by the CUDA build of hypre in device memory (`solver.location = device`)
/// against Debian's CPU hypre on the host with the same AMG options: the pressures agree
/// to the solver tolerance, N = 1, 2 and 4 under MPS. Skips without a GPU or without the
/// CUDA hypre.
#[test]
fn cuda_hypre_solves_like_cpu_hypre() {
    let tmp = tempfile::tempdir().unwrap();
    if !gpu_present(tmp.path()) {
        return;
    }
    if !cuda_hypre_present() {
        return;
    }
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "tgv2d-devsolve".into();
        v["particles"]["dp"] = 0.01.into();
        v["time"]["end_time"] = 0.002.into();
        v["output"] = serde_json::json!({ "fields": true, "lines": false });
        v["solver"] = serde_json::json!({
            "tolerance": 1e-10,
            "amg": { "coarsening": "pmis", "interpolation": "extended_i",
                     "smoother": "l1_jacobi", "max_interp_elements": 4,
                     "relax_order": 0, "keep_transpose": true }
        });
    });
    let run = |w: &serde_json::Value, n: usize| {
        let (o, out) = common::run_profile_n(tmp.path(), w, n, &["--backend", "cuda"]);
        assert!(
            o.status.success(),
            "{} N = {n}: {}",
            w["name"],
            common::text(&o)
        );
        out
    };
    let mut h = v.clone();
    h["solver"]["location"] = "host".into();
    let host = run(&h, 1);
    let host_fields = common::read_fields(&host);
    let host_its = metrics(&host)["solver_iterations"].clone();
    // hypre's IJ assembly and eisph's direct ParCSR blocks: the same answers as the CPU
    // hypre, and the same matrix as each other (fields agree to rounding); the direct
    // blocks again with the workers' SPH buffers on the host during the set-up: the same
    // run to the bit; and hypre's diag blocks lent from the exported arrays (in place).
    for n in [1, 2, 4] {
        let mut by = Vec::new();
        for (assembly, during_setup) in [
            ("ij", "device"),
            ("direct", "device"),
            ("direct", "host"),
            ("in_place", "host"),
        ] {
            let mut w = v.clone();
            w["name"] = format!("tgv2d-devsolve-{assembly}-{during_setup}").into();
            w["solver"]["location"] = "device".into();
            w["solver"]["assembly"] = assembly.into();
            w["solver"]["sph_state_during_setup"] = during_setup.into();
            let dev = run(&w, n);
            let fields = common::read_fields(&dev);
            let (du, dp) = common::field_diff(&fields, &host_fields);
            let m = metrics(&dev);
            eprintln!(
                "CUDA hypre ({assembly}, SPH state on the {during_setup} during the set-up) \
                 N = {n} against CPU hypre N = 1: velocity {du:.2e}, pressure {dp:.2e}; \
                 iterations {} (CPU {host_its})",
                m["solver_iterations"]
            );
            assert!(
                du <= 1e-8 && dp <= 1e-7,
                "{assembly} N = {n}: velocity {du:e}, pressure {dp:e}"
            );
            by.push((fields, m["solver_iterations"].clone()));
        }
        let (du, dp) = common::field_diff(&by[1].0, &by[0].0);
        eprintln!("CUDA hypre direct against ij N = {n}: velocity {du:.2e}, pressure {dp:.2e}");
        assert!(
            du <= 1e-10 && dp <= 1e-10,
            "direct against ij N = {n}: velocity {du:e}, pressure {dp:e}"
        );
        eprintln!("  iterations direct {} ij {}", by[1].1, by[0].1);
        // Runs that must be the same to the bit: fields and iterations.
        let bitwise = |a: usize, b: usize, what: &str| {
            let (du, dp) = common::field_diff(&by[a].0, &by[b].0);
            eprintln!("CUDA hypre, {what}, N = {n}: velocity {du:.2e}, pressure {dp:.2e}");
            assert!(
                du == 0.0 && dp == 0.0 && by[a].1 == by[b].1,
                "{what} N = {n}: velocity {du:e}, pressure {dp:e}"
            );
        };
        bitwise(2, 1, "SPH state parked on the host against not");
        // The exported arrays rewritten in place are the direct blocks to the bit (with
        // N > 1 the partitions' offd entries leave gaps, moved out in chunks).
        bitwise(3, 2, "the matrix in place against direct");
    }
}

/// The CUDA hypre's row-block Galerkin product (scripts/hypre-cuda/rap-chunks.patch):
/// with 8 row blocks of R the same answers to the solver tolerance and the same iterations
/// (±1 a step) as hypre's own product, which runs where the profile asks for none. N = 1
/// and 2. Skipped without a GPU or the CUDA hypre.
#[test]
fn cuda_hypre_row_block_galerkin_product() {
    let tmp = tempfile::tempdir().unwrap();
    if !gpu_present(tmp.path()) || !cuda_hypre_present() {
        return;
    }
    let v = common::profile_with("tgv3d", |v| {
        v["name"] = "tgv3d-rapblocks".into();
        v["particles"]["dp"] = (1.0 / 24.0).into();
        v["time"]["end_time"] = 0.004.into();
        v["output"] = serde_json::json!({ "fields": true, "lines": false });
        v["solver"] = serde_json::json!({
            "tolerance": 1e-10, "location": "device", "assembly": "in_place",
            "sph_state_during_setup": "host",
            "amg": { "max_interp_elements": 4, "strong_threshold": 0.5 }
        });
    });
    for n in [1, 2] {
        let mut out = Vec::new();
        for blocks in [0, 8] {
            let mut w = v.clone();
            w["name"] = format!("tgv3d-rapblocks-{blocks}").into();
            w["solver"]["galerkin_row_blocks"] = blocks.into();
            let (o, dir) =
                common::run_profile_with(tmp.path(), &w, n, &["--backend", "cuda"], |c| {
                    c.env_remove("EISPH_RAP_CHUNKS");
                });
            assert!(
                o.status.success(),
                "N = {n}, {blocks} blocks: {}",
                common::text(&o)
            );
            out.push((
                common::read_fields(&dir),
                metrics(&dir)["solver_iterations"].clone(),
            ));
        }
        let (du, dp) = common::field_diff(&out[1].0, &out[0].0);
        eprintln!(
            "8 row blocks against hypre's product, N = {n}: velocity {du:.2e}, pressure \
             {dp:.2e}; iterations {} (without {})",
            out[1].1, out[0].1
        );
        assert!(du <= 1e-8 && dp <= 1e-7, "N = {n}: {du:e} {dp:e}");
        // Another association of the same sums: a step may end one iteration apart.
        let its = |x: &serde_json::Value| -> Vec<i64> {
            x.as_array()
                .unwrap()
                .iter()
                .map(|i| i.as_i64().unwrap())
                .collect()
        };
        let (a, b) = (its(&out[1].1), its(&out[0].1));
        assert!(
            a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 1),
            "N = {n}: iterations {a:?} against {b:?}"
        );
    }
}

/// The default profile with `--backend auto` and nothing set by hand runs its SPH steps on
/// the GPU and solves in GPU memory with the CUDA hypre set-up made, and says so.
#[test]
fn auto_runs_on_the_gpu_with_the_solve_in_gpu_memory() {
    let tmp = tempfile::tempdir().unwrap();
    if !gpu_present(tmp.path()) || !cuda_hypre_present() {
        return;
    }
    let out = tmp.path().join("auto");
    let o = common::run(
        &[
            "run",
            common::repo().join("profiles/tgv2d.json").to_str().unwrap(),
            "--backend",
            "auto",
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    let t = common::text(&o);
    assert!(o.status.success(), "{t}");
    let m = metrics(&out);
    assert_eq!(m["backend"], "cuda", "{t}");
    assert_eq!(m["solver_location"], "device", "{t}");
    assert!(
        m["gpu"].is_string() && m["hypre_version"] == "2.32.0",
        "{m}"
    );
    assert!(
        t.contains("the PPE solved on the device by hypre 2.32.0"),
        "{t}"
    );
    eprintln!("{}", t.lines().next().unwrap_or(""));
}
