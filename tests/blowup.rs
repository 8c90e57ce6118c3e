//! A run that blows up stops within one step of the first non-finite value — a velocity
//! after the projection, or a right-hand side (from u*) before the solve — and writes the
//! state at the start of that step (the last good one) to checkpoint.bin: finite,
//! resumable, and at most one step from it is the blow-up again. N = 1 and N = 2.

mod common;

use eisph::output::checkpoint::Checkpoint;

fn blow_up(n: usize) {
    let tmp = tempfile::tempdir().unwrap();
    // Explicit advection with Δt = 2 dp / u_max at Re 1000 (C = 0.5): unstable (the map in
    // docs/performance.md). The bound is out of reach, so only a non-finite value stops it.
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = format!("blow{n}").into();
        v["particles"]["dp"] = 0.04.into();
        v["time"]["end_time"] = 3.0.into();
        v["time"]["dt_factor"] = 0.5.into();
        v["time"]["viscous_dt_factor"] = 10.0.into();
        v["time"]["max_velocity"] = 1e300.into();
        v["output"] = serde_json::json!({ "lines": false });
    });
    let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &["--backend", "cpu"]);
    let text = common::text(&o);
    assert!(!o.status.success(), "it should blow up: {text}");
    assert!(
        text.contains("blow-up") && text.contains("the last good state (step"),
        "{text}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    let failed = m["failed_at_step"].as_u64().unwrap();
    let c = Checkpoint::load(&dir).unwrap();
    assert!(
        c.step + 1 == failed || c.step == failed,
        "the state at the start of the failed step: kept {}, failed {failed}",
        c.step
    );
    assert_eq!(c.dt.len() as u64, c.step);
    assert!(
        c.u.iter().flatten().chain(&c.p).all(|x| x.is_finite()),
        "the kept state is finite"
    );
    // At most one step from it is the non-finite value: the run stopped within one step.
    let o = common::command(n, &["run", "--resume", dir.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(
        m["failed_at_step"].as_u64().unwrap(),
        failed,
        "{}",
        common::text(&o)
    );
}

#[test]
fn blow_up_keeps_the_last_good_state_n1() {
    blow_up(1);
}

#[test]
fn blow_up_keeps_the_last_good_state_n2() {
    blow_up(2);
}
