//! Class 12: what `check` says is what `run` does, and its refusals are exact: the
//! partition count it advises fits, a profile that can only fail at step 0 is refused
//! before it, a file that cannot be a profile is refused without being read whole, and
//! no bound is printed as a 300-digit number.

use super::*;

/// The advised "use at most N" of an error text.
fn advised(text: &str) -> Option<usize> {
    text.rsplit("use at most ")
        .next()?
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

pub(super) fn class_refusals(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // The advised partition count passes check, and one more does not.
    for name in ["ldc2d", "tgv3d"] {
        let path = common::repo().join("profiles").join(format!("{name}.json"));
        let p = path.to_str().unwrap();
        let e = exec(
            eisph_cmd(1, &["check", p, "--partitions", "64"], tmp),
            Duration::from_secs(60),
        );
        let mut r = expect_error(&e, 2, "partitions");
        if r.0 == ClearError {
            r = match advised(&e.text) {
                Some(m) => {
                    let ok = exec(
                        eisph_cmd(1, &["check", p, "--partitions", &m.to_string()], tmp),
                        Duration::from_secs(60),
                    );
                    let over = exec(
                        eisph_cmd(1, &["check", p, "--partitions", &(m + 1).to_string()], tmp),
                        Duration::from_secs(60),
                    );
                    if ok.code == Some(0) && over.code == Some(2) {
                        (ClearError, format!("use at most {m}"))
                    } else {
                        (
                            SilentWrong,
                            format!(
                                "advised {m}: check gave {:?}, and {:?} for {}",
                                ok.code,
                                over.code,
                                m + 1
                            ),
                        )
                    }
                }
                None => (UnclearError, r.1),
            };
        }
        out.push(check(
            format!("check {name} --partitions 64 advises a count that fits"),
            r,
        ));
    }
    // Profiles that pass no check and would fail at step 0.
    let cases: [(&str, &str, Edit); 2] = [
        (
            "fourth-order operators at h/dp = 1",
            "particles.h_over_dp",
            |v| {
                v["operators"] = serde_json::json!({"gradient_correction": "fourth_order"});
                v["particles"]["h_over_dp"] = 1.0.into();
            },
        ),
        ("end_time = 1e-300", "time.end_time", |v| {
            v["time"]["end_time"] = 1e-300.into()
        }),
    ];
    out.extend(refused_edits(tmp, "step0-", &cases));
    // check refuses what run refuses on this machine, in run's words.
    let mut v = small("devhere");
    v["solver"]["location"] = "device".into();
    let path = write_profile(tmp, &v);
    let c = exec(
        eisph_cmd(1, &["check", path.to_str().unwrap()], tmp),
        Duration::from_secs(60),
    );
    let r = exec(
        eisph_cmd(
            1,
            &[
                "run",
                path.to_str().unwrap(),
                "--out",
                tmp.join("runs/devhere").to_str().unwrap(),
            ],
            tmp,
        ),
        Duration::from_secs(60),
    );
    let line = |e: &Exec| {
        e.text
            .lines()
            .find(|l| l.starts_with("eisph: error:"))
            .map(str::to_string)
    };
    out.push(check(
        "check and run of a device solve on this machine",
        if c.code == r.code && line(&c) == line(&r) {
            (
                if c.code == Some(0) {
                    Handled
                } else {
                    ClearError
                },
                format!("{:?}", line(&c)),
            )
        } else {
            (
                SilentWrong,
                format!(
                    "check {:?} {:?}, run {:?} {:?}",
                    c.code,
                    line(&c),
                    r.code,
                    line(&r)
                ),
            )
        },
    ));
    // A device and a folder given as the profile.
    for (what, p) in [("/dev/zero", "/dev/zero"), ("a folder", "/tmp")] {
        let e = exec(eisph_cmd(1, &["check", p], tmp), Duration::from_secs(20));
        out.push(check(format!("check {what}"), expect_error(&e, 2, p)));
    }
    // Bounds and values in errors: no number of more than 20 characters.
    let mut long = Vec::new();
    for (field, value) in [("max_speed_growth", 1e-300), ("max_speed_growth", -1e308)] {
        let mut v = small("digits");
        v["time"][field] = value.into();
        let path = write_profile(tmp, &v);
        let e = exec(
            eisph_cmd(1, &["check", path.to_str().unwrap()], tmp),
            Duration::from_secs(20),
        );
        let digits = e
            .text
            .split(|c: char| !c.is_ascii_digit())
            .map(str::len)
            .max()
            .unwrap_or(0);
        if digits > 20 {
            long.push(format!("{field} = {value}: {}", e.text.trim()));
        }
    }
    out.push(check(
        "huge and tiny values in errors",
        if long.is_empty() {
            (ClearError, String::new())
        } else {
            (UnclearError, long.join("; "))
        },
    ));
    out
}
