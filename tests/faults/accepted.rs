//! Class 8: nothing wrong is silently accepted.

use super::*;

pub(super) fn class_accepted(tmp: &Path) -> Vec<Check> {
    let mut out = Vec::new();
    // Text after the profile's object.
    let path = tmp.join("override.json");
    std::fs::write(
        &path,
        format!("{}\n{{\"time\": {{\"end_time\": 9}}}}", small("override")),
    )
    .unwrap();
    out.extend(refused_by_check_and_run(
        tmp,
        &path,
        &[],
        "with a second JSON object after the profile",
        "text after the profile",
    ));
    let cases: [(&str, &str, Edit); 8] = [
        ("end_time = 1e30", "time.", |v| {
            v["time"]["end_time"] = 1e30.into()
        }),
        ("dt_factor = 1e10", "time.end_time", |v| {
            v["time"]["dt_factor"] = 1e10.into()
        }),
        (
            "reynolds = 1e-300 (Δt underflows)",
            "time.dt_factor",
            |v| v["fluid"]["reynolds"] = 1e-300.into(),
        ),
        ("density = 1e300", "fluid.density", |v| {
            v["fluid"]["density"] = 1e300.into()
        }),
        (
            "a wavenumber the lattice cannot resolve",
            "case.wavenumber",
            |v| v["case"]["wavenumber"] = 1e6.into(),
        ),
        ("a name of 150 characters", "name", |v| {
            v["name"] = "n".repeat(150).into()
        }),
        ("max_speed_growth = 0.5", "time.max_speed_growth", |v| {
            v["time"]["max_speed_growth"] = 0.5.into()
        }),
        ("a pin value of 1e300", "pressure.pin_value", |v| {
            v["pressure"]["pin_value"] = 1e300.into()
        }),
    ];
    out.extend(refused_edits(tmp, "accepted", &cases));
    let path = write_profile(tmp, &small("flags"));
    let p = path.to_str().unwrap();
    let e = exec(
        eisph_cmd(1, &["check", p, "--partitions", "30"], tmp),
        Duration::from_secs(60),
    );
    out.push(check(
        "check --partitions 30",
        expect_error(&e, 2, "partitions"),
    ));
    let e = exec(
        eisph_cmd(
            1,
            &["run", p, "--quiet", "--inject-failure", "worker:5:3"],
            tmp,
        ),
        Duration::from_secs(60),
    );
    out.push(check(
        "--inject-failure worker:5:3 with one partition",
        expect_error(&e, 2, "--inject-failure"),
    ));
    let trace = tmp.join("trace.json");
    std::fs::write(&trace, "precious").unwrap();
    let e = exec(
        eisph_cmd(
            1,
            &[
                "run",
                p,
                "--quiet",
                "--out",
                tmp.join("runs/tr").to_str().unwrap(),
                "--trace",
                trace.to_str().unwrap(),
            ],
            tmp,
        ),
        Duration::from_secs(60),
    );
    let mut r = expect_error(&e, 2, "--trace");
    if std::fs::read_to_string(&trace).unwrap_or_default() != "precious" {
        r.0 = DataLost;
    }
    out.push(check("--trace onto an existing file", r));
    // A decomposition refused: nothing is made.
    let mut v = small("refused");
    v["particles"]["dp"] = 0.1.into();
    let path = write_profile(tmp, &v);
    let rdir = tmp.join("runs/refused");
    let e = exec(
        eisph_cmd(
            8,
            &[
                "run",
                path.to_str().unwrap(),
                "--out",
                rdir.to_str().unwrap(),
                "--quiet",
            ],
            tmp,
        ),
        Duration::from_secs(90),
    );
    let mut r = expect_error(&e, 2, "partitions");
    if r.0 == ClearError && rdir.exists() {
        r = (SilentWrong, format!("{} was made; {}", rdir.display(), r.1));
    }
    out.push(check("8 partitions of a lattice that has 5 columns", r));
    out
}
