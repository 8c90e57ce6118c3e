//! Class 6: absurd sizes and values, refused before any allocation, and memory limits.

use super::*;

pub(super) fn class_arithmetic(tmp: &Path) -> Vec<Check> {
    let cases: [(&str, &str, Edit); 5] = [
        ("dp = 1e-300", "particles.dp", |v| {
            v["particles"]["dp"] = 1e-300.into()
        }),
        ("a domain of 1e308", "particles.dp", |v| {
            v["domain"]["length"] = serde_json::json!([1e308, 1e308])
        }),
        ("dummy_layers = 2^63", "particles.dummy_layers", |v| {
            v["particles"]["dummy_layers"] = 9223372036854775808u64.into()
        }),
        (
            "1.6e9 particles, under the 32-bit cap",
            "particles.dp",
            |v| v["particles"]["dp"] = 2.5e-5.into(),
        ),
        ("h/dp = 1e300", "particles.h_over_dp", |v| {
            v["particles"]["h_over_dp"] = 1e300.into()
        }),
    ];
    let mut out = refused_edits(tmp, "arith", &cases);
    let path = write_profile(tmp, &small("limit"));
    out.extend(refused_by_check_and_run(
        tmp,
        &path,
        &["--memory-limit-gib", "0.0001"],
        "over --memory-limit-gib",
        "particles.dp",
    ));
    // Under an address-space limit below the host's memory (ulimit -v 4000000), a lattice
    // of 1.23e7 particles (about 16.7 GiB) is refused before anything is allocated, also
    // when --memory-limit-gib asks for more.
    let mut big = small("ulimit");
    big["particles"]["dp"] = (1.0 / 3507.0).into();
    let path = write_profile(tmp, &big);
    let udir = tmp.join("runs/ulimit");
    for (what, extra) in [
        ("check", vec!["check", path.to_str().unwrap()]),
        (
            "run",
            vec![
                "run",
                path.to_str().unwrap(),
                "--out",
                udir.to_str().unwrap(),
            ],
        ),
        (
            "run with --memory-limit-gib 30",
            vec![
                "run",
                path.to_str().unwrap(),
                "--out",
                udir.to_str().unwrap(),
                "--memory-limit-gib",
                "30",
            ],
        ),
    ] {
        let mut c = eisph_cmd(1, &extra, tmp);
        // SAFETY: setrlimit only, in the child between fork and exec.
        unsafe {
            c.pre_exec(|| {
                let l = libc::rlimit {
                    rlim_cur: 4_000_000 * 1024,
                    rlim_max: 4_000_000 * 1024,
                };
                if libc::setrlimit(libc::RLIMIT_AS, &l) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            })
        };
        let e = exec(c, Duration::from_secs(60));
        let mut r = expect_error(&e, 2, "RLIMIT_AS");
        if metrics(&udir)["status"] == "running" {
            r = (SilentWrong, format!("metrics.json left running; {}", r.1));
        }
        out.push(check(format!("{what} under ulimit -v 4000000"), r));
    }
    // Memory that runs out during a run: exit 1, the failure recorded with its step, no
    // abort.
    let v = small("oom");
    let (e, dir) = run(tmp, &v, &["--inject-failure", "memory:3"]);
    let m = metrics(&dir);
    let mut r = expect_error(&e, 1, "out of memory");
    if r.0 == ClearError && !(m["status"] == "failed" && m["failed_at_step"] == 3) {
        r = (
            UnclearError,
            format!(
                "metrics.json: {} at {}; {}",
                m["status"], m["failed_at_step"], r.1
            ),
        );
    }
    out.push(check("memory that runs out at step 3", r));
    out
}
