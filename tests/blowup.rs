//! A run that blows up stops early — at a non-finite value, at a speed far above the
//! flow's own, or at a step that grows max |u| faster than any flow does — and writes the
//! state at the start of that step (the last good one) to last-good.bin, beside the
//! periodic checkpoints, which it leaves as they were. The advice it prints works:
//! following it, the run resumes from that state to the end. N = 1 and N = 2.

mod common;

use common::metrics;
use eisph::output::checkpoint::Checkpoint;

fn blow_up(n: usize) {
    let tmp = tempfile::tempdir().unwrap();
    // Explicit advection with Δt = 2 dp / u_max at Re 1000 (C = 0.5): unstable (the map in
    // docs/performance.md). The bounds are out of reach, so only a non-finite value stops it.
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = format!("blow{n}").into();
        v["particles"]["dp"] = 0.04.into();
        v["time"]["end_time"] = 3.0.into();
        v["time"]["dt_factor"] = 0.5.into();
        v["time"]["viscous_dt_factor"] = 10.0.into();
        v["time"]["max_velocity"] = 1e300.into();
        v["time"]["max_speed_growth"] = 1e300.into();
        v["time"]["max_speed_rise"] = 1e300.into();
        v["output"] = serde_json::json!({ "lines": false, "checkpoint_interval_steps": 5 });
    });
    let (o, dir) = common::run_profile_n(tmp.path(), &v, n, &["--backend", "cpu"]);
    let text = common::text(&o);
    assert_eq!(o.status.code(), Some(1), "it should blow up: {text}");
    assert!(
        text.contains("blow-up") && text.contains("the last good state (step"),
        "{text}"
    );
    let m = metrics(&dir);
    assert_eq!(m["status"], "failed");
    let failed = m["failed_at_step"].as_u64().unwrap();
    let c = Checkpoint::load(&dir.join("last-good.bin")).unwrap();
    // The state from before the growth began: no later than the failed step's start, and
    // no faster than the flow at the start (a flow without forcing only slows down).
    assert!(c.step <= failed, "kept {}, failed {failed}", c.step);
    assert!(
        kept_speed(&text) <= 1.0 + 1e-3,
        "the kept state (step {}) has grown already: {text}",
        c.step
    );
    assert!(c.u.iter().flatten().chain(&c.p).all(|x| x.is_finite()));
    assert_eq!(c.dt.len() as u64, c.step);
    // The periodic checkpoint is its own file, untouched by the failure.
    let periodic = Checkpoint::load(&dir.join("checkpoint.bin")).unwrap();
    assert_eq!(periodic.step % 5, 0);
    assert!(periodic.step <= failed);
    // Resumed as it was, the run fails where it failed before: the kept state is the
    // same run's.
    let lg = dir.join("last-good.bin");
    let o = common::command(n, &["run", "--resume", lg.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert_eq!(
        metrics(&dir)["failed_at_step"].as_u64().unwrap(),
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

/// max |u| of the kept state, as the error names it: "the last good state (step K, t =
/// T, max |u| = U)" (the workers' max |u|, over the particles the blow-up test reads).
fn kept_speed(text: &str) -> f64 {
    text.split("the last good state (step ")
        .nth(1)
        .and_then(|s| s.split("max |u| = ").nth(1))
        .and_then(|s| s.split(')').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no kept state named in {text}"))
}

/// With the default bounds the growth of max |u| is caught while the state is near the
/// flow's scale, and the state kept is the one from before the growth began; the printed
/// advice (a larger time.dt_factor in the run's profile.json, then `--resume` from
/// last-good.bin) taken literally runs the flow to its end time — for unstable cells of
/// the stability map (docs/validation/stability-tgv2d.md) at Re 10, 100 and 1000.
fn follow_the_advice(name: &str, reynolds: f64, c: f64, operators: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let v = common::profile_with("tgv2d", |v| {
        v["name"] = name.into();
        v["particles"]["dp"] = 0.04.into();
        v["fluid"]["reynolds"] = reynolds.into();
        v["time"]["end_time"] = 3.0.into();
        v["time"]["dt_factor"] = c.into();
        v["time"]["viscous_dt_factor"] = 10.0.into();
        v["operators"] = serde_json::json!({ "gradient_correction": operators });
        v["output"] = serde_json::json!({ "lines": false });
    });
    let (o, dir) = common::run_profile_n(tmp.path(), &v, 1, &[]);
    let mut text = common::text(&o);
    assert_eq!(o.status.code(), Some(1), "{name}: {text}");
    // Each round: the advice taken literally, then --resume; a run that blows up again
    // gives new advice from its own kept state, taken the same way.
    for round in 1..=ROUNDS {
        assert!(text.contains("blow-up"), "{name}: {text}");
        assert!(
            kept_speed(&text) <= 1.0 + 1e-3,
            "{name}: the kept state is within the flow's scale: {text}"
        );
        let c = Checkpoint::load(&dir.join("last-good.bin")).unwrap();
        // "raise it (to X for a quarter of the step) in DIR/profile.json"
        let to: f64 = text
            .split("raise it (to ")
            .nth(1)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("no advice in {text}"));
        let pj = dir.join("profile.json");
        let mut p: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&pj).unwrap()).unwrap();
        p["time"]["dt_factor"] = to.into();
        if let Some(cv) = viscous_advice(&text) {
            p["time"]["viscous_dt_factor"] = cv.into();
        }
        std::fs::write(&pj, p.to_string()).unwrap();
        let resume = text
            .split("`eisph run --resume ")
            .nth(1)
            .and_then(|s| s.split('`').next())
            .unwrap()
            .to_string();
        let o = common::command(1, &["run", "--resume", &resume, "--quiet"])
            .current_dir(tmp.path())
            .output()
            .unwrap();
        text = common::text(&o);
        if o.status.success() {
            let m = metrics(&dir);
            assert_eq!(m["status"], "completed");
            assert_eq!(m["end_time"], 3.0);
            assert_eq!(m["resumed_from_step"], c.step);
            eprintln!("{name}: to the end after {round} round(s) of advice (C = {to})");
            return;
        }
    }
    panic!("{name}: still blowing up after {ROUNDS} rounds of advice: {text}");
}

/// Rounds of advice a test follows before it gives up.
const ROUNDS: usize = 3;

#[test]
fn following_the_advice_resumes_to_the_end() {
    follow_the_advice("advice-re100-c0.5", 100.0, 0.5, "lattice");
}

#[test]
fn following_the_advice_resumes_unstable_map_cells_to_the_end() {
    for (re, c, ops) in [
        (1000.0, 5.0, "lattice"),
        (1000.0, 2.0, "none"),
        (1000.0, 1.0, "fourth_order"),
        (10.0, 5.0, "lattice"),
    ] {
        follow_the_advice(&format!("advice-re{re}-c{c}-{ops}"), re, c, ops);
    }
}

/// The C_ν the advice asks for, where it asks for one: "lower time.viscous_dt_factor (…)
/// to X in".
fn viscous_advice(text: &str) -> Option<f64> {
    let rest = text.split("lower time.viscous_dt_factor").nth(1)?;
    let rest = rest.split(") to ").nth(1)?;
    rest.split_whitespace().next()?.parse().ok()
}
