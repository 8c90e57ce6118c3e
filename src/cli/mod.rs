//! The command line: its arguments ([`args`]), and each command run from them — `run`
//! ([`run`]), `check`, `info` and `bench` here, the studies (`crate::study`) and the report
//! (`crate::report`) through [`execute`].

pub mod args;
pub mod bench;
pub mod check;
pub mod info;
pub mod run;

use crate::backend::BackendKind;
use crate::error::RunError;
use crate::profile::{self, CoefficientStorage, Profile};
use crate::study;
use args::{Command, StorageChoice};
use std::path::PathBuf;
use std::process::ExitCode;

/// A sweep's list of values as given, or the profile's one value where none was.
fn or<T>(v: Vec<T>, default: T) -> Vec<T> {
    if v.is_empty() { vec![default] } else { v }
}

/// `--partitions`, `--repeats` and their like: a count of at least one, or clap's error
/// naming the option (exit 2).
fn at_least_one(what: &str, n: usize) -> Result<usize, RunError> {
    if n == 0 {
        return Err(RunError::Usage(format!("{what}: must be ≥ 1")));
    }
    Ok(n)
}

/// A list of counts (`--partitions 1,2`): each at least one, none twice.
fn counts(what: &str, v: Vec<usize>) -> Result<Vec<usize>, RunError> {
    let mut seen = Vec::new();
    for n in v {
        if seen.contains(&n) {
            return Err(RunError::Usage(format!("{what}: {n} is given twice")));
        }
        seen.push(at_least_one(what, n)?);
    }
    Ok(seen)
}

/// The default directory of a command's output: runs/<prefix><profile name>.
fn default_out(out: Option<PathBuf>, prefix: &str, p: &Profile) -> PathBuf {
    out.unwrap_or_else(|| PathBuf::from("runs").join(format!("{prefix}{}", p.name)))
}

fn with_dp(p: &Profile, dp: f64) -> Result<Profile, RunError> {
    let mut q = p.clone();
    q.particles.dp = dp;
    q.name = format!("{}-dp{dp:.3e}", p.name);
    profile::check(&q)?;
    Ok(q)
}

/// Run one command; the exit code of a command that ends without an error to report.
pub fn execute(command: Command) -> Result<ExitCode, RunError> {
    match command {
        Command::Run(a) => run::run(a),
        Command::Check {
            profile,
            json,
            partitions,
            memory_limit_gib,
            backend,
        } => {
            let p = profile::load(&profile)?;
            let n = at_least_one("--partitions", partitions.or(p.partitions).unwrap_or(1))?;
            // What `run` refuses, `check` refuses too, with the same words, before it
            // builds anything: the profile is resolved for this machine as `run` does.
            let kind = backend.resolve()?;
            let p = crate::parallel::resolve_profile(&p, kind)?;
            crate::parallel::preflight(&p, n, kind == BackendKind::Cuda, memory_limit_gib)?;
            let r = check::resolve(&p, Some(n))?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
            } else {
                print!("{}", check::render(&r));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Schema { markdown } => {
            use crate::profile::reference;
            print!(
                "{}",
                if markdown {
                    reference::markdown()
                } else {
                    reference::schema_text()
                }
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Info { json } => {
            let i = info::gather();
            if json {
                println!("{}", serde_json::to_string_pretty(&i).unwrap_or_default());
            } else {
                print!("{}", info::render(&i));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Stability {
            profile,
            dt_factors,
            reynolds,
            flow_times,
            error_bound,
            operators,
            partitions,
            h_over_dp,
            unpinned,
            backend,
            out,
        } => {
            let mut p = profile::load(&profile)?;
            let partitions = at_least_one("--partitions", partitions)?;
            if let Some(h) = h_over_dp {
                p.particles.h_over_dp = h;
            }
            if unpinned {
                p.pressure.pin = None;
                p.pressure.allow_singular = true;
            }
            profile::check(&p)?;
            if dt_factors
                .iter()
                .chain(&reynolds)
                .any(|x| !(x.is_finite() && *x > 0.0))
            {
                return Err(RunError::Usage(
                    "--dt-factors and --reynolds: positive numbers".into(),
                ));
            }
            if !(flow_times.is_finite() && flow_times > 0.0) {
                return Err(RunError::Usage(format!(
                    "--flow-times: a positive number, not {flow_times}"
                )));
            }
            if !(error_bound.is_finite() && error_bound > 0.0) {
                return Err(RunError::Usage(format!(
                    "--error-bound: a positive relative error, not {error_bound}"
                )));
            }
            let operators = if operators.is_empty() {
                vec![p.operators.gradient_correction]
            } else {
                operators
            };
            let grid = study::stability::Grid {
                dt_factors: &dt_factors,
                reynolds: &reynolds,
                operators: &operators,
                flow_times,
                error_bound,
            };
            let out = default_out(out, "stability-", &p);
            let m = study::stability::run(&p, &grid, partitions, backend, &out)?;
            print!("{}", study::stability::markdown(&m, &grid));
            eprintln!(
                "eisph: stability.json, stability.md and stability.svg in {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Redraw { dir, merge } => {
            let s = study::sweep::redraw(&dir, &merge)?;
            study::cost::write(&s, &dir).map_err(RunError::Internal)?;
            print!("{}", study::sweep::markdown(&s));
            eprintln!("eisph: sweep redrawn in {}", dir.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan(a) => plan(a),
        Command::Sweep {
            profile,
            dp,
            h_over_dp,
            tolerance,
            operators,
            wall_closures,
            schemes,
            dt_factors,
            backend,
            partitions,
            out,
        } => {
            let p = profile::load(&profile)?;
            let partitions = counts("--partitions", partitions)?;
            let grid = study::sweep::Grid {
                dp: or(dp, p.particles.dp),
                h_over_dp: or(h_over_dp, p.particles.h_over_dp),
                tolerance: or(tolerance, p.solver.tolerance),
                operators: or(operators, p.operators.gradient_correction),
                wall_closure: or(wall_closures, p.operators.wall_closure),
                scheme: or(schemes, p.time.scheme),
                dt_factor: or(dt_factors, p.time.dt_factor),
                backend,
                partitions,
            };
            let out = default_out(out, "sweep-", &p);
            let s = study::sweep::run(&p, &grid, &out)?;
            study::cost::write(&s, &out).map_err(RunError::Internal)?;
            print!("{}", study::sweep::markdown(&s));
            eprintln!(
                "eisph: sweep.csv, sweep.json, sweep.md, sweep.svg and sweep.png, and cost against \
                 size in cost.md, cost.svg and cost.png, in {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Capacity {
            profile,
            budget_gib,
            partitions,
            backend,
            memory,
            oversubscribe,
            out,
        } => {
            use study::capacity::Memory;
            let p = profile::load(&profile)?;
            let partitions = at_least_one("--partitions", partitions)?;
            let memory = memory.unwrap_or(match backend.resolve()? {
                BackendKind::Cpu => Memory::Host,
                BackendKind::Cuda => Memory::Device,
            });
            let launch = study::launch::Launch {
                oversubscribe,
                ..study::launch::Launch::new(1, backend)
            };
            let ns: Vec<usize> = (1..=partitions).collect();
            let out = default_out(out, "capacity-", &p);
            let r = study::capacity::run(&p, budget_gib, &ns, &launch, memory, &out)?;
            print!("{}", study::capacity::markdown(&r));
            eprintln!(
                "eisph: capacity.json, capacity.md, capacity.svg and capacity.png in {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Report { runs, out } => {
            let path = crate::report::run(&runs, &out)?;
            eprintln!("eisph: report in {}", path.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Scale {
            kind,
            profile,
            partitions,
            nodes,
            fixed_iterations,
            backend,
            oversubscribe,
            out,
        } => {
            let p = profile::load(&profile)?;
            if partitions.is_empty() || partitions.contains(&0) {
                return Err(RunError::Usage(
                    "--partitions: a list of counts ≥ 1, e.g. 1,2,4".into(),
                ));
            }
            if nodes.is_empty() || nodes.contains(&0) {
                return Err(RunError::Usage(
                    "--nodes: a list of node counts ≥ 1, e.g. 1,2".into(),
                ));
            }
            let prefix = format!("scale-{kind:?}-").to_lowercase();
            let out = default_out(out, &prefix, &p);
            let s = study::scale::run(
                &p,
                kind,
                &partitions,
                &nodes,
                fixed_iterations,
                backend,
                oversubscribe,
                &out,
            )?;
            print!("{}", study::scale::markdown(&s));
            eprintln!(
                "eisph: scale.json, scale.md and scale.svg in {}",
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench {
            profile2d,
            profile3d,
            dp2d,
            dp3d,
            storage,
            cases,
            repeats,
            json,
            backend,
        } => {
            let storages = match storage {
                StorageChoice::Stored => vec![CoefficientStorage::Stored],
                StorageChoice::Recomputed => vec![CoefficientStorage::Recomputed],
                StorageChoice::Both => {
                    vec![CoefficientStorage::Stored, CoefficientStorage::Recomputed]
                }
            };
            let repeats = at_least_one("--repeats", repeats)?;
            let p2 = with_dp(&profile::load(&profile2d)?, dp2d)?;
            let p3 = with_dp(&profile::load(&profile3d)?, dp3d)?;
            bench::run(
                &p2,
                &p3,
                &cases,
                &storages,
                repeats,
                json.as_deref(),
                backend,
            )?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The sweep grid of one run of profile q's setting at spacing dp.
fn one_point(
    q: &Profile,
    dp: f64,
    backend: crate::backend::BackendChoice,
    partitions: usize,
) -> study::sweep::Grid {
    study::sweep::Grid {
        dp: vec![dp],
        h_over_dp: vec![q.particles.h_over_dp],
        tolerance: vec![q.solver.tolerance],
        operators: vec![q.operators.gradient_correction],
        wall_closure: vec![q.operators.wall_closure],
        scheme: vec![q.time.scheme],
        dt_factor: vec![q.time.dt_factor],
        backend: vec![backend],
        partitions: vec![partitions],
    }
}

fn plan(a: args::PlanArgs) -> Result<ExitCode, RunError> {
    use study::planner;
    let p = profile::load(&a.profile)?;
    let partitions = counts("--partitions", a.partitions)?;
    // A GCI of an output the profile does not report is refused before any run.
    if let planner::Target::Gci { output, .. } = &a.target {
        let cavity = matches!(p.case, profile::Case::LidDrivenCavity { .. });
        let names = crate::output::outputs::output_names(p.dimensions, &p.output.probes, cavity);
        if !names.contains(output) {
            return Err(RunError::Usage(format!(
                "--target gci:{output}: {} reports no output `{output}`; it reports {} \
                 (`output.probes` adds the velocity at points)",
                p.name,
                names.join(", ")
            )));
        }
    }
    if a.limit_wall_seconds.is_nan() || a.limit_wall_seconds <= 0.0 {
        return Err(RunError::Usage("--limit-wall-seconds: must be > 0".into()));
    }
    let memory_bytes = match a.limit_memory_gib {
        Some(g) if g > 0.0 && g.is_finite() => g * 1073741824.0,
        Some(g) => {
            return Err(RunError::Usage(format!(
                "--limit-memory-gib {g}: must be > 0"
            )));
        }
        None => profile::estimate::available_bytes().map_or(f64::INFINITY, |m| m.bytes),
    };
    let out = default_out(a.out, "plan-", &p);
    let sweep = match &a.from {
        Some(dir) => study::sweep::read_of(dir, &p.name, "--from")?,
        None => {
            let l0 = p.domain.length.iter().copied().fold(f64::MAX, f64::min);
            let dp = if a.dp.is_empty() {
                [16.0, 24.0, 32.0].iter().map(|n| l0 / n).collect()
            } else {
                a.dp
            };
            let grid = study::sweep::Grid {
                dp,
                h_over_dp: vec![p.particles.h_over_dp],
                tolerance: or(a.tolerance, p.solver.tolerance),
                operators: if a.operators.is_empty() {
                    vec![
                        profile::GradientCorrection::None,
                        profile::GradientCorrection::Lattice,
                        profile::GradientCorrection::FourthOrder,
                    ]
                } else {
                    a.operators
                },
                wall_closure: or(a.wall_closures, p.operators.wall_closure),
                scheme: or(a.schemes, p.time.scheme),
                dt_factor: or(a.dt_factors, p.time.dt_factor),
                backend: a.backend,
                partitions,
            };
            let dir = out.join("sweep");
            let s = study::sweep::run(&p, &grid, &dir)?;
            study::cost::write(&s, &dir).map_err(RunError::Internal)?;
            s
        }
    };
    let limits = planner::Limits {
        wall_seconds: a.limit_wall_seconds,
        memory_bytes,
    };
    let mut pl = planner::plan(&p, &sweep, &a.target, &limits);
    // Calibration runs near the spacings of the three cheapest, then the plan again, until
    // those three rest on runs near their spacings (three rounds at most).
    let mut s = sweep.clone();
    let mut runs = 0;
    for _ in 0..3 {
        let cal = planner::calibrations(&p, &pl);
        if cal.is_empty() {
            break;
        }
        for (i, dp) in cal {
            let k = runs;
            runs += 1;
            let c = &pl.candidates[i];
            let q = planner::profile_of(&p, c)?;
            let grid = one_point(&q, dp, c.backend_choice(), c.partitions);
            let done = study::sweep::run(&p, &grid, &out.join(format!("calibrate-{k}")))?;
            s.merge(done);
        }
        pl = planner::plan(&p, &s, &a.target, &limits);
    }
    // --run: the chosen setting, and on a miss the next plan's, three at most.
    let (mut ran, mut attempts) = (None, 0);
    if a.run {
        for attempt in 1..=3 {
            let Some(k) = pl.chosen else { break };
            attempts = attempt;
            let c = pl.candidates[k].clone();
            let q = planner::profile_of(&p, &c)?;
            let grid = one_point(&q, c.dp, c.backend_choice(), c.partitions);
            let done = study::sweep::run(&p, &grid, &out.join(format!("run-{attempt}")))?;
            let point = done.points.into_iter().next();
            let met = planner::meets(&pl.target, point.as_ref());
            if let Some(pt) = point {
                eprintln!(
                    "eisph: run-{attempt}: {} / {} / C {} at dp {}: {}, {:.1} s",
                    c.operators,
                    c.scheme,
                    q.time.dt_factor,
                    c.dp,
                    pt.velocity_error
                        .map_or("no result".into(), |e| format!("error {e:.3e}")),
                    pt.wall_seconds.unwrap_or(f64::NAN)
                );
                s.points.push(pt);
            }
            if met {
                ran = Some(attempt);
                break;
            }
            pl = planner::plan(&p, &s, &a.target, &limits);
        }
    }
    if runs > 0 || a.run {
        study::sweep::write_merged(&s, &out.join("calibrated"))?;
    }
    let written = out.join(format!("{}-plan.json", p.name));
    let chosen = planner::write(&p, &pl, &sweep.error_kind, &out, &written)?;
    print!(
        "{}",
        planner::markdown(
            &pl,
            &sweep.error_kind,
            chosen.as_ref().map(|_| written.as_path())
        )
    );
    // Runs were made and none met the target: a result, not the user's input (exit 1).
    // No run made: nothing could be chosen, refused below as without --run (exit 2).
    if a.run && ran.is_none() && attempts > 0 {
        return Err(RunError::Internal(format!(
            "--run: no run met {} (plan.md and the runs in {})",
            planner::describe(&pl.target, &sweep.error_kind),
            out.display()
        )));
    }
    if let Some(k) = ran {
        eprintln!(
            "eisph: run-{k} met the target: {}",
            out.join(format!("run-{k}")).display()
        );
    }
    match (chosen, pl.chosen) {
        (Some(_), Some(k)) => {
            let c = &pl.candidates[k];
            let mpi = if c.partitions > 1 {
                format!("mpirun -np {} ", c.partitions)
            } else {
                String::new()
            };
            eprintln!(
                "eisph: plan.md and plan.json in {}; run the chosen setting with\n  {mpi}eisph run {} --backend {}",
                out.display(),
                written.display(),
                c.backend.split('-').next().unwrap_or("cpu")
            );
            Ok(ExitCode::SUCCESS)
        }
        _ => {
            let why: Vec<String> = pl
                .candidates
                .iter()
                .map(|c| {
                    format!(
                        "{} / {}: {}",
                        c.operators,
                        c.scheme,
                        c.refused.clone().unwrap_or_default()
                    )
                })
                .collect();
            Err(RunError::Usage(format!(
                "--target: no setting meets {} within the limits ({}); plan.md in {}",
                planner::describe(&pl.target, &sweep.error_kind),
                why.join("; "),
                out.display()
            )))
        }
    }
}
