//! `solver.initial_guess`: a guess extrapolated from the last solutions cuts the GMRES
//! iterations of the 2D Taylor–Green flow and leaves the result as it was to the solver's
//! tolerance, on one rank and on two (where rank 1's solver keeps its own history).

mod common;

#[test]
fn an_extrapolated_guess_takes_fewer_iterations_to_the_same_result() {
    for n in [1, 2] {
        let tmp = tempfile::tempdir().unwrap();
        let mut runs = Vec::new();
        for g in ["previous", "linear", "quadratic"] {
            let v = common::profile_with("tgv2d", |v| {
                v["name"] = format!("guess-{g}").into();
                v["solver"]["tolerance"] = 1e-10.into();
                v["solver"]["initial_guess"] = g.into();
                v["output"] = serde_json::json!({ "fields": true });
            });
            let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &[]);
            assert!(o.status.success(), "{g}, N = {n}: {}", common::text(&o));
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap())
                    .unwrap();
            runs.push((g, common::mean_iterations(&m), common::read_fields(&dir), m));
        }
        let (_, base_its, base_fields, base) = &runs[0];
        for (g, its, fields, m) in &runs[1..] {
            assert!(
                *its < 0.75 * base_its,
                "N = {n}: {g} takes {its:.2} iterations a step, previous {base_its:.2}"
            );
            for e in ["velocity_l2", "pressure_l2"] {
                let (a, b) = (
                    m["errors"][e].as_f64().unwrap(),
                    base["errors"][e].as_f64().unwrap(),
                );
                assert!(
                    (a - b).abs() < 1e-6 * b,
                    "N = {n}, {g}: {e} {a} against {b}"
                );
            }
            let (du, dp) = common::field_diff(fields, base_fields);
            assert!(
                du < 1e-7 && dp < 1e-6,
                "N = {n}, {g}: fields differ by {du:e}, {dp:e}"
            );
        }
    }
}
