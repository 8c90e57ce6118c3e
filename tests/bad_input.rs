//! Broken profiles: each exits 2 with a message naming the field, none panics.

mod common;

/// (file, field path the message must name)
const CASES: &[(&str, &str)] = &[
    ("unknown_field.json", "particles"),
    ("dp_negative.json", "particles.dp"),
    ("dp_zero.json", "particles.dp"),
    ("h_over_dp_small.json", "particles.h_over_dp"),
    ("end_time_zero.json", "time.end_time"),
    ("end_time_negative.json", "time.end_time"),
    ("three_d_fields_in_2d.json", "domain.length"),
    ("body_force_3d_in_2d.json", "fluid.body_force"),
    ("support_wider_than_dummies.json", "particles.dummy_layers"),
    ("antuono_in_2d.json", "case.type"),
    ("cavity_without_pin.json", "pressure.pin"),
    ("corners_subtracted_in_3d.json", "case.corners"),
    ("corners_subtracted_regularised.json", "case.corners"),
    ("dp_not_dividing_domain.json", "particles.dp"),
    ("wrong_type.json", "particles.dp"),
    ("unknown_smoother.json", "solver.amg.smoother"),
    ("device_solve_falgout.json", "solver.amg.coarsening"),
    ("trunc_factor_one.json", "solver.amg.trunc_factor"),
    ("galerkin_blocks_on_host.json", "solver.galerkin_row_blocks"),
    ("unknown_spgemm.json", "solver.spgemm"),
    (
        "device_aggressive_multipass.json",
        "solver.amg.aggressive_interpolation",
    ),
    ("consistent_on_cavity.json", "time.boundary_data"),
    ("consistent_with_body_force.json", "time.boundary_data"),
    (
        "extrapolated_guess_with_stages.json",
        "solver.initial_guess",
    ),
    ("tolerance_unknown_word.json", "solver.tolerance"),
    ("tolerance_above_one.json", "solver.tolerance"),
    ("probe_outside.json", "output.probes[1][1]"),
    (
        "settle_pressure_on_moving_walls.json",
        "output.settle_pressure",
    ),
    ("settle_pressure_too_many.json", "output.settle_pressure"),
    ("truncated.json", "`"),
];

#[test]
fn every_broken_profile_exits_2_naming_its_field() {
    let dir = common::repo().join("tests/profiles/bad");
    let n = std::fs::read_dir(&dir).unwrap().count();
    assert_eq!(
        n,
        CASES.len(),
        "every file in tests/profiles/bad has a case here"
    );
    let tmp = tempfile::tempdir().unwrap();
    for (file, field) in CASES {
        let path = dir.join(file);
        for cmd in ["check", "run"] {
            let o = common::run(&[cmd, path.to_str().unwrap()], tmp.path());
            let t = common::text(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd} {file}: {t}");
            assert!(!t.contains("panicked"), "{cmd} {file} panicked: {t}");
            assert!(
                t.contains(&format!("`{}", field.trim_matches('`'))),
                "{cmd} {file} must name `{field}`: {t}"
            );
        }
    }
    // Nothing was written for a rejected profile.
    assert!(!tmp.path().join("runs").exists());
}

#[test]
fn the_shipped_profiles_are_valid() {
    for name in ["tgv2d", "tgv3d", "ldc2d", "ldc3d", "tgv2d-device"] {
        let path = common::repo().join("profiles").join(format!("{name}.json"));
        let o = common::run(&["check", path.to_str().unwrap()], &common::repo());
        // The device profile is valid where a GPU and the CUDA hypre are; elsewhere check
        // says so, as run would.
        if name == "tgv2d-device" && !o.status.success() {
            let t = common::text(&o);
            assert!(
                o.status.code() == Some(2) && t.contains("`solver.location`"),
                "{t}"
            );
            continue;
        }
        assert!(o.status.success(), "{name}: {}", common::text(&o));
        assert!(common::text(&o).contains("is valid"));
    }
}

#[test]
fn a_run_directory_is_not_overwritten_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = "short".into();
        v["particles"]["dp"] = 0.05.into();
        v["time"]["end_time"] = 0.01.into();
    });
    let m = common::run_profile(tmp.path(), &v);
    assert_eq!(m["status"], "completed");
    for key in [
        "particles",
        "steps",
        "wall_seconds",
        "dt",
        "solver_iterations",
        "solver_residual",
        "errors",
    ] {
        assert!(!m[key].is_null(), "metrics.json has {key}");
    }
    assert_eq!(
        m["dt"].as_array().unwrap().len() as u64,
        m["steps"].as_u64().unwrap()
    );
    let out = tmp.path().join("runs/short");
    assert!(out.join("profile.json").exists() && out.join("lines/y0.5.csv").exists());
    let before = std::fs::read(out.join("metrics.json")).unwrap();
    let prof = tmp.path().join("short.json");
    let o = common::run(
        &[
            "run",
            prof.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{}", common::text(&o));
    assert!(common::text(&o).contains("--force"));
    assert_eq!(
        std::fs::read(out.join("metrics.json")).unwrap(),
        before,
        "untouched"
    );
    let o = common::run(
        &[
            "run",
            prof.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--force",
            "--quiet",
        ],
        tmp.path(),
    );
    assert!(o.status.success(), "{}", common::text(&o));
    // The resolved profile holds every default and reads back as the same run.
    let resolved = std::fs::read_to_string(out.join("profile.json")).unwrap();
    let p = eisph::profile::parse(&resolved).unwrap();
    assert_eq!(
        p.solver.tolerance,
        eisph::profile::Tolerance::Relative(1e-12)
    );
    assert_eq!(p.particles.dp, 0.05);
}

/// hypre is loaded when eisph starts, from `$EISPH_HYPRE` where set: the same binary runs
/// with a named library, and a missing one is a clear error, not a crash.
#[test]
fn hypre_is_chosen_at_launch() {
    let tmp = tempfile::tempdir().unwrap();
    let tgv = common::repo().join("profiles/tgv2d.json");
    let run = |lib: &str, out: &str| {
        std::process::Command::new(common::eisph())
            .args([
                "run",
                tgv.to_str().unwrap(),
                "--quiet",
                "--force",
                "--out",
                out,
            ])
            .env("EISPH_HYPRE", lib)
            .current_dir(tmp.path())
            .output()
            .unwrap()
    };
    let real = std::fs::canonicalize("/usr/lib/x86_64-linux-gnu/libHYPRE.so")
        .map(|p| p.display().to_string())
        .unwrap_or_else(|_| "libHYPRE.so".into());
    let o = run(&real, "a");
    assert!(o.status.success(), "{}", common::text(&o));
    let o = run("/nonexistent/libHYPRE.so", "b");
    assert_eq!(o.status.code(), Some(1));
    let t = common::text(&o);
    assert!(
        t.contains("cannot load hypre") && t.contains("/nonexistent/libHYPRE.so"),
        "{t}"
    );
    assert!(!t.contains("panicked"), "{t}");
}

/// The profile's JSON Schema and reference in the repository are what the types give:
/// `eisph schema > profiles/profile.schema.json` and `eisph schema --markdown >
/// docs/profile.md` after a change to a field.
#[test]
fn the_schema_and_the_profile_reference_are_current() {
    for (args, file) in [
        (&["schema"][..], "profiles/profile.schema.json"),
        (&["schema", "--markdown"][..], "docs/profile.md"),
    ] {
        let o = common::run(args, &common::repo());
        assert!(o.status.success(), "{}", common::text(&o));
        let want = String::from_utf8_lossy(&o.stdout);
        let have = std::fs::read_to_string(common::repo().join(file)).unwrap();
        assert!(
            have == want,
            "{file} is not what `eisph {}` writes: write it again",
            args.join(" ")
        );
    }
}
