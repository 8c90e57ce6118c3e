//! Class 11: every failure leaves its record — metrics.json "failed" with the error and
//! the step — whichever thread or rank failed, and wherever in the step.

use super::*;

pub(super) fn class_failure_records(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    let cases: [(&str, usize, &str, &str, u64); 3] = [
        ("a solver rank that fails", 2, "rank:1:5", "rank 1", 5),
        (
            "a worker thread that fails",
            1,
            "worker:0:3",
            "worker ST0",
            3,
        ),
        ("a full disk", 1, "disk:3000", "File too large", 0),
    ];
    for (what, n, inject, named, step) in cases {
        let mut v = small(&format!("record-{}", inject.split(':').next().unwrap()));
        v["particles"]["dp"] = 0.02.into();
        let (e, dir) = run_n(tmp, &v, n, &["--inject-failure", inject]);
        let m = metrics(&dir);
        let mut r = expect_error(&e, 1, "eisph: error:");
        let at = m["failed_at_step"].as_u64();
        let recorded = m["status"] == "failed"
            && m["error"].as_str().is_some_and(|t| t.contains(named))
            && at.is_some_and(|s| step == 0 || s == step);
        if r.0 == ClearError && !recorded {
            r = (
                UnclearError,
                format!(
                    "metrics.json: {} at {}, error {}; {}",
                    m["status"], m["failed_at_step"], m["error"], r.1
                ),
            );
        }
        out.push(check(what, r));
    }
    out
}
