//! Physics of whole runs through the binary: convergence orders of the analytic cases,
//! and the 2D cavity against Marchi et al. (2009), Botella & Peyret (1998) and Ghia, Ghia &
//! Shin (1982).

mod common;

fn l2(m: &serde_json::Value, key: &str) -> f64 {
    m["errors"][key].as_f64().unwrap()
}

fn order(e_coarse: f64, e_fine: f64) -> f64 {
    (e_coarse / e_fine).log2()
}

/// 2D Taylor–Green, Re = 1000, t = 0.1: observed orders of the velocity and the pressure
/// ≥ 1.5 between dp = 0.04, 0.02 and 0.01.
#[test]
fn taylor_green_2d_converges_at_second_order() {
    let tmp = tempfile::tempdir().unwrap();
    let mut errs = Vec::new();
    for dp in [0.04, 0.02, 0.01] {
        let v = common::profile_with("tgv2d", |v| {
            v["name"] = format!("tgv2d-{dp}").into();
            v["particles"]["dp"] = dp.into();
            v["time"]["end_time"] = 0.1.into();
        });
        let m = common::run_profile(tmp.path(), &v);
        assert!(
            m["solver_residual"]
                .as_array()
                .unwrap()
                .iter()
                .all(|r| r.as_f64().unwrap() <= 1e-12)
        );
        errs.push((l2(&m, "velocity_l2"), l2(&m, "pressure_l2")));
    }
    eprintln!("TGV 2D errors at dp 0.04, 0.02, 0.01: {errs:?}");
    for w in errs.windows(2) {
        let (ou, op) = (order(w[0].0, w[1].0), order(w[0].1, w[1].1));
        assert!(ou >= 1.5, "velocity order {ou}: {errs:?}");
        assert!(op >= 1.5, "pressure order {op}: {errs:?}");
    }
    assert!(errs[2].0 < 4e-4, "velocity at dp = 0.01: {errs:?}");
}

/// The fourth-order operators with exact-state dummies, consistent boundary data and
/// SSP-RK2 (profiles/validation/tgv2d-t1-exact.json), 2D Taylor–Green, t = 0.1: observed
/// orders ≥ 3.5 for the velocity and the pressure between dp = 0.04, 0.02 and 0.01
/// (measured 4.0 and 4.2, 4.0 and 4.0), where the lattice set shows its second order.
#[test]
fn taylor_green_2d_fourth_order() {
    let tmp = tempfile::tempdir().unwrap();
    let base: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::repo().join("profiles/validation/tgv2d-t1-exact.json"))
            .unwrap(),
    )
    .unwrap();
    let run = |dp: f64, ops: &str| {
        let mut v = base.clone();
        v["name"] = format!("tgv2d-{ops}-{dp}").into();
        v["particles"]["dp"] = dp.into();
        v["time"]["end_time"] = 0.1.into();
        v["operators"]["gradient_correction"] = ops.into();
        v["solver"]["tolerance"] = 1e-12.into();
        let m = common::run_profile(tmp.path(), &v);
        (l2(&m, "velocity_l2"), l2(&m, "pressure_l2"))
    };
    let errs: Vec<(f64, f64)> = [0.04, 0.02, 0.01]
        .iter()
        .map(|&dp| run(dp, "fourth_order"))
        .collect();
    eprintln!("fourth order, TGV 2D errors at dp 0.04, 0.02, 0.01: {errs:?}");
    for w in errs.windows(2) {
        let (ou, op) = (order(w[0].0, w[1].0), order(w[0].1, w[1].1));
        assert!(ou >= 3.5, "velocity order {ou}: {errs:?}");
        assert!(op >= 3.5, "pressure order {op}: {errs:?}");
    }
    let lattice = [run(0.02, "lattice"), run(0.01, "lattice")];
    let ou = order(lattice[0].0, lattice[1].0);
    assert!(
        (1.8..2.5).contains(&ou),
        "lattice velocity order {ou}: {lattice:?}"
    );
}

/// 2D cavity, Re = 100, dp = 1/64, to steady state: the centre-line extrema within 0.003
/// of Marchi et al. (2009) (measured: u_min +0.0018, v_max −0.0005, v_min −0.0001), the
/// lines within 0.02 of Ghia, Ghia & Shin (1982) at their tabulated points.
#[test]
fn cavity_2d_matches_marchi_and_ghia_at_re_100() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("ldc2d", |_| {});
    let m = common::run_profile(tmp.path(), &v);
    assert_eq!(m["steady_state_reached"], true, "steady by t = 30");
    let marchi = &m["reference"];
    assert!(marchi["source"].as_str().unwrap().contains("Marchi"));
    eprintln!("cavity Re 100 vs Marchi: {}", marchi["extrema"]);
    for q in ["u_min", "v_max", "v_min"] {
        let e = marchi["extrema"][q]["error"].as_f64().unwrap();
        assert!(e.abs() < 0.003, "{q}: computed − Marchi = {e}");
    }
    let ghia = &m["references_beside"][0];
    assert!(ghia["source"].as_str().unwrap().contains("Ghia"));
    let errs = &ghia["max_abs_error"];
    eprintln!("cavity Re 100 vs Ghia: {errs} after {} steps", m["steps"]);
    for line in ["u_x0.5", "v_y0.5"] {
        let e = errs[line].as_f64().unwrap();
        assert!(e < 0.02, "{line}: max |u - Ghia| = {e}");
    }
    let lines = tmp.path().join("runs/ldc2d/lines");
    let csv = std::fs::read_to_string(lines.join("u_x0.5_ghia1982.csv")).unwrap();
    assert_eq!(csv.lines().count(), 18, "17 tabulated points and a header");
    let csv = std::fs::read_to_string(lines.join("extrema_marchi2009.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "three extrema and a header");
}

/// 2D cavity, Re = 1000, dp = 1/32, the fourth-order set with quadratic walls, to t = 60:
/// within a recorded distance of Botella & Peyret (1998), the spectral solution (measured
/// on the dev machine, 2026-12-20: lines 0.083 (u) and 0.140 (v), extrema −0.050, +0.044,
/// −0.075). The bounds are 1.2 times those: a change that makes the walls or the
/// comparison worse fails here.
#[test]
fn cavity_2d_at_re_1000_stays_within_its_recorded_distance_of_botella_and_peyret() {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("validation/ldc2d-re1000", |v| {
        v["name"] = "ldc2d-re1000-coarse".into();
        v["particles"]["dp"] = (1.0 / 32.0).into();
        v["operators"] = serde_json::json!({
            "gradient_correction": "fourth_order", "wall_closure": "quadratic"
        });
    });
    let m = common::run_profile(tmp.path(), &v);
    let bp = &m["reference"];
    assert!(bp["source"].as_str().unwrap().contains("Botella"), "{bp}");
    eprintln!("cavity Re 1000, dp 1/32, vs Botella & Peyret: {bp}");
    for (line, bound) in [("u_x0.5", 1.2 * 0.083), ("v_y0.5", 1.2 * 0.140)] {
        let e = bp["max_abs_error"][line].as_f64().unwrap();
        assert!(e < bound, "{line}: max |u − BP| = {e} ≥ {bound}");
    }
    for (q, bound) in [("u_min", 0.050), ("v_max", 0.044), ("v_min", 0.075)] {
        let e = bp["extrema"][q]["error"].as_f64().unwrap();
        assert!(e.abs() < 1.2 * bound, "{q}: computed − BP = {e}");
    }
}

/// 2D cavity, Re = 100, dp = 1/32, the fourth-order set with quadratic walls and the
/// corners' Stokes singularity subtracted (`case.corners = "subtracted"`), steady to 1e-6:
/// the outputs are the whole field (the lid's speed at the lid, rest at the corner), the
/// extrema are within 0.0015 of Marchi et al. (measured on the dev machine, 2026-12-21:
/// +0.0004, −0.0007, +0.0001 at C = 10; +0.0006, −0.0010, +0.0007 at C = 20), and the
/// steady state moves by less than 0.001 from C = 10 to C = 20. With the corners left to
/// the lattice the same spacing is 0.0082, 0.0051, 0.0085 from Marchi at C = 10 and
/// moves by 0.005–0.007 from C = 10 to C = 40: the corners' pressure source of O(1/Δt).
#[test]
fn cavity_2d_with_its_corners_subtracted_meets_marchi_whatever_the_time_step() {
    let tmp = tempfile::tempdir().unwrap();
    let mut extrema = Vec::new();
    for c in [10.0, 20.0] {
        let v = common::profile_with("validation/ldc2d-re100", |v| {
            v["name"] = format!("ldc2d-re100-subtracted-c{c}").into();
            v["particles"]["dp"] = (1.0 / 32.0).into();
            v["case"]["corners"] = "subtracted".into();
            v["operators"] = serde_json::json!({
                "gradient_correction": "fourth_order", "wall_closure": "quadratic"
            });
            v["time"]["dt_factor"] = c.into();
            v["time"]["steady_tolerance"] = 1e-6.into();
            v["time"]["end_time"] = 300.0.into();
        });
        let m = common::run_profile(tmp.path(), &v);
        assert_eq!(
            m["steady_state_reached"], true,
            "C = {c}: steady to 1e-6 by t = 300"
        );
        let marchi = &m["reference"];
        assert!(
            marchi["source"].as_str().unwrap().contains("Marchi"),
            "{marchi}"
        );
        eprintln!(
            "cavity Re 100, corners subtracted, C = {c}: {}",
            marchi["extrema"]
        );
        let e: Vec<f64> = ["u_min", "v_max", "v_min"]
            .iter()
            .map(|q| marchi["extrema"][q]["error"].as_f64().unwrap())
            .collect();
        for (q, e) in ["u_min", "v_max", "v_min"].iter().zip(&e) {
            assert!(e.abs() < 0.0015, "C = {c}, {q}: computed − Marchi = {e}");
        }
        extrema.push(e);
        // The whole field in the outputs: u = 1 at the lid's end of x = 0.5, u = 0 at the
        // bottom (without u_s added back the lid would read 1 − 2 = −1).
        let lines = tmp
            .path()
            .join(format!("runs/ldc2d-re100-subtracted-c{c}/lines"));
        let csv = std::fs::read_to_string(lines.join("u_x0.5.csv")).unwrap();
        let rows: Vec<(f64, f64)> = csv
            .lines()
            .skip(1)
            .map(|l| {
                let (a, b) = l.split_once(',').unwrap();
                (a.parse().unwrap(), b.parse().unwrap())
            })
            .collect();
        assert_eq!(rows.first().map(|r| r.1), Some(0.0), "{csv}");
        assert_eq!(rows.last().map(|r| (r.0, r.1)), Some((1.0, 1.0)), "{csv}");
    }
    for (k, q) in ["u_min", "v_max", "v_min"].iter().enumerate() {
        let moved = (extrema[1][k] - extrema[0][k]).abs();
        assert!(moved < 1e-3, "{q} moved by {moved} from C = 10 to C = 20");
    }
}

/// The cavity starts impulsively: its first pressure is the start's impulse, O(1/Δt) at
/// the lid corners, and the incremental boundary data leave it out; and the pressure is
/// singular where the uniform lid meets the walls, so the walls within one spacing of
/// the lid's corners keep u_bc. Without the first, the second step's walls would get an
/// O(1) velocity and the fluid by the lid corners 1.2 times the lid speed in one step
/// (the blow-up check's default trips); without the second, the same at the third step
/// with the fourth-order set (1.21 times). With both the start is as calm as with the
/// paper's data, for each operator set.
#[test]
fn the_cavity_starts_calmly_with_incremental_boundary_data() {
    let tmp = tempfile::tempdir().unwrap();
    for ops in ["none", "fourth_order"] {
        let v = common::profile_with("ldc2d", |v| {
            v["name"] = format!("ldc2d-incremental-start-{ops}").into();
            v["particles"]["dp"] = 0.015625.into();
            v["fluid"]["reynolds"] = 1000.0.into();
            v["operators"] = serde_json::json!({ "gradient_correction": ops });
            v["time"]["boundary_data"] = "incremental".into();
            v["time"]["end_time"] = 0.05.into();
        });
        let m = common::run_profile(tmp.path(), &v);
        assert_eq!(m["status"], "completed", "{ops}");
        assert!(m["steps"].as_u64().unwrap() > 20, "{ops}");
        // The outputs give the walls their velocity, not the step's u* = u_bc + (Δt/ρ)∇pⁿ
        // (the lid's middle read 0.99965 at Re 1000, dp = 1/64, C = 5).
        let lines = tmp
            .path()
            .join(format!("runs/ldc2d-incremental-start-{ops}/lines"));
        for (line, first, last) in [("u_x0.5", 0.0, 1.0), ("v_y0.5", 0.0, 0.0)] {
            let csv = std::fs::read_to_string(lines.join(format!("{line}.csv"))).unwrap();
            let rows: Vec<f64> = csv
                .lines()
                .skip(1)
                .map(|l| l.split_once(',').unwrap().1.parse().unwrap())
                .collect();
            assert_eq!(
                (rows[0], rows[rows.len() - 1]),
                (first, last),
                "{ops}, {line}: the walls' values"
            );
        }
    }
}

/// The quadratic wall closure (`operators.wall_closure = "quadratic"`) with the
/// fourth-order set, the incremental boundary data and SSP-RK3 on the manufactured flow:
/// past second order between dp = 0.04 and 0.02 (measured: velocity 2.87, pressure 3.42;
/// the mirror's 2.35 and 2.39), and at dp = 0.02 below 1e-4 (measured 4.5e-5 and 4.4e-5,
/// the mirror's 4.3e-4 and 6.0e-4).
#[test]
fn the_quadratic_closure_lifts_the_walls_past_second_order() {
    let errs = closure_errors("quadratic");
    let (c, f) = (errs[0], errs[1]);
    assert!(order(c.0, f.0) >= 2.5, "velocity order: {errs:?}");
    assert!(order(c.1, f.1) >= 2.5, "pressure order: {errs:?}");
    assert!(f.0 < 1e-4 && f.1 < 1e-4, "{errs:?}");
}

/// The velocity's and the pressure's relative L2 errors of a wall closure with the
/// fourth-order set, the incremental boundary data and SSP-RK3 on the manufactured flow
/// at t = 0.25, dp = 0.04 and 0.02.
fn closure_errors(closure: &str) -> Vec<(f64, f64)> {
    let tmp = tempfile::tempdir().unwrap();
    let mut errs = Vec::new();
    for dp in [0.04, 0.02] {
        let v = common::profile_with("mms2d", |v| {
            v["name"] = format!("mms-{closure}-{dp}").into();
            v["particles"]["dp"] = dp.into();
            v["operators"]["gradient_correction"] = "fourth_order".into();
            v["operators"]["wall_closure"] = closure.into();
            v["time"]["boundary_data"] = "incremental".into();
            v["time"]["scheme"] = "ssp_rk3".into();
        });
        let m = common::run_profile(tmp.path(), &v);
        assert_eq!(m["status"], "completed", "{m}");
        errs.push((l2(&m, "velocity_l2"), l2(&m, "pressure_l2")));
    }
    eprintln!("{closure} closure errors: {errs:?}");
    errs
}

/// The cubic wall closure with the fourth-order set, the incremental boundary data (their
/// pressure increment extrapolated at degree 2) and SSP-RK3 on the manufactured flow: it
/// is stable, and fourth order between dp = 0.04 and 0.02 (measured: velocity L2 7.41e-4
/// → 4.17e-5, order 4.15; pressure 4.50e-4 → 2.86e-5, 3.98), where the quadratic
/// closure's is third (2.87 and 3.42). With the increment at degree 3 the same run blows
/// up by t = 0.25 at dp = 0.04.
#[test]
fn the_cubic_closure_is_fourth_order_with_the_incremental_data() {
    let errs = closure_errors("cubic");
    let (c, f) = (errs[0], errs[1]);
    assert!(order(c.0, f.0) >= 3.7, "velocity order: {errs:?}");
    assert!(order(c.1, f.1) >= 3.5, "pressure order: {errs:?}");
    assert!(f.0 < 5e-5 && f.1 < 4e-5, "{errs:?}");
}

/// The pressure settled at the end time (`output.settle_pressure`) on the manufactured
/// flow at t = 1, where the amplitude changes fastest and the last stage's pressure is
/// first order (its error the time step's): 10 settling solves give it the spacing's
/// order (measured 5.07e-4 → 5.53e-5, order 3.2, against the stage's 3.59e-3 → 1.68e-3),
/// the velocity untouched; two partitions settle it as one does.
#[test]
fn the_settled_pressure_keeps_its_order_where_the_flow_changes() {
    let tmp = tempfile::tempdir().unwrap();
    let profile = |dp: f64, settle: u32, name: &str| {
        common::profile_with("mms2d", |v| {
            v["name"] = format!("mms-settle-{name}").into();
            v["particles"]["dp"] = dp.into();
            v["operators"]["gradient_correction"] = "fourth_order".into();
            v["operators"]["wall_closure"] = "quadratic".into();
            v["time"]["boundary_data"] = "incremental".into();
            v["time"]["scheme"] = "ssp_rk3".into();
            v["time"]["end_time"] = 1.0.into();
            v["output"] =
                serde_json::json!({"lines": false, "fields": true, "settle_pressure": settle});
        })
    };
    let stage = common::run_profile(tmp.path(), &profile(0.04, 0, "stage"));
    let mut errs = Vec::new();
    for dp in [0.04, 0.02] {
        let m = common::run_profile(tmp.path(), &profile(dp, 10, &format!("{dp}")));
        let changes = m["pressure_settle_changes"].as_array().map_or(0, Vec::len);
        assert_eq!(changes, 10, "{m}");
        errs.push((l2(&m, "velocity_l2"), l2(&m, "pressure_l2")));
    }
    eprintln!(
        "settled pressure errors: {errs:?}; the stage's at 0.04: {}",
        l2(&stage, "pressure_l2")
    );
    assert_eq!(
        l2(&stage, "velocity_l2"),
        errs[0].0,
        "the velocity is untouched"
    );
    assert!(l2(&stage, "pressure_l2") > 5.0 * errs[0].1, "{errs:?}");
    assert!(order(errs[0].1, errs[1].1) >= 2.8, "{errs:?}");
    assert!(errs[1].1 < 1e-4, "{errs:?}");
    let v = profile(0.04, 10, "np2");
    let (o, two) = common::run_profile_n(tmp.path(), &v, 2, &[]);
    assert!(o.status.success(), "{}", common::text(&o));
    let one = tmp.path().join("runs/mms-settle-0.04");
    let (du, dp) = common::field_diff(&common::read_fields(&one), &common::read_fields(&two));
    assert!(du < 1e-9 && dp < 1e-9, "two partitions: {du:e}, {dp:e}");
}

/// 3D Antuono flow, Re = 50: errors fall at an observed order ≥ 1.5 between dp = 0.1
/// and 0.05.
#[test]
fn antuono_3d_converges() {
    let tmp = tempfile::tempdir().unwrap();
    let mut errs = Vec::new();
    for dp in [0.1, 0.05] {
        let v = common::profile_with("tgv3d", |v| {
            v["name"] = format!("tgv3d-{dp}").into();
            v["particles"]["dp"] = dp.into();
            v["time"]["end_time"] = 0.05.into();
        });
        let m = common::run_profile(tmp.path(), &v);
        errs.push((l2(&m, "velocity_l2"), l2(&m, "pressure_l2")));
    }
    eprintln!("Antuono 3D errors at dp 0.1, 0.05: {errs:?}");
    let (ou, op) = (order(errs[0].0, errs[1].0), order(errs[0].1, errs[1].1));
    assert!(ou >= 1.5, "velocity order {ou}: {errs:?}");
    assert!(op >= 1.5, "pressure order {op}: {errs:?}");
}

/// The manufactured flow with no-slip walls (profiles/mms2d.json, t = 0.25, the lattice
/// set, eq. 11–12 walls): with `time.boundary_data = "incremental"` the velocity and the
/// pressure converge at second order between dp = 0.04 and 0.02 (measured 2.06 and 2.21),
/// and the error at dp = 0.02 is below that of the paper's boundary data, whose O(Δt)
/// wall layer the incremental data removes (4.3e-3 against 2.5e-3).
#[test]
fn manufactured_flow_converges_with_its_walls() {
    let tmp = tempfile::tempdir().unwrap();
    let mut errs = std::collections::BTreeMap::new();
    for bd in ["paper", "incremental"] {
        for dp in [0.04, 0.02] {
            let v = common::profile_with("mms2d", |v| {
                v["name"] = format!("mms-{bd}-{dp}").into();
                v["particles"]["dp"] = dp.into();
                v["operators"]["gradient_correction"] = "lattice".into();
                v["operators"]["wall_closure"] = "mirror".into();
                v["time"]["boundary_data"] = bd.into();
            });
            let m = common::run_profile(tmp.path(), &v);
            errs.insert(
                (bd, (dp * 100.0) as u32),
                (l2(&m, "velocity_l2"), l2(&m, "pressure_l2")),
            );
        }
    }
    eprintln!("manufactured flow errors: {errs:?}");
    let (c, f) = (errs[&("incremental", 4)], errs[&("incremental", 2)]);
    assert!(order(c.0, f.0) >= 1.8, "velocity order: {errs:?}");
    assert!(order(c.1, f.1) >= 1.8, "pressure order: {errs:?}");
    assert!(f.0 < errs[&("paper", 2)].0, "{errs:?}");
}
