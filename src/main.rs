//! The `eisph` command line.

use clap::{Parser, Subcommand};
use eisph::cli::{bench, check};
use eisph::driver::{self, RunOptions};
use eisph::error::RunError;
use eisph::output::RunDir;
use eisph::profile::{self, CoefficientStorage, Profile};
use mpi::topology::Communicator;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "eisph",
    version,
    about = "Eulerian incompressible SPH with an implicit AMG-GMRES pressure solve"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a profile: `eisph run profiles/tgv2d.json` (under `mpirun -np N` for N partitions).
    Run {
        profile: PathBuf,
        /// Run directory (default runs/<profile name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overwrite an existing run directory.
        #[arg(long)]
        force: bool,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Validate a profile and print the resolved problem.
    Check {
        profile: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Measure the CPU backend on a 2D and a 3D problem (a benchmark, not a test).
    Bench {
        /// 2D profile to size from.
        #[arg(long, default_value = "profiles/tgv2d.json")]
        profile2d: PathBuf,
        /// 3D profile to size from.
        #[arg(long, default_value = "profiles/tgv3d.json")]
        profile3d: PathBuf,
        /// Spacing of the 2D problem (dp = 0.001 gives 1.01 M particles).
        #[arg(long, default_value_t = 0.001)]
        dp2d: f64,
        /// Spacing of the 3D problem (1/52 gives 205 k particles).
        #[arg(long, default_value_t = 1.0 / 52.0)]
        dp3d: f64,
        /// Coefficient storage to measure: stored, recomputed, or both.
        #[arg(long, default_value = "both")]
        storage: String,
        /// Which problems: 2d, 3d or 2d,3d. Peak RSS is the process high-water mark, so it
        /// is exact only for the first case a process runs: run one case per call for it.
        #[arg(long, default_value = "2d,3d")]
        cases: String,
        /// Repetitions of each SPH step (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Also write the figures as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn main() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    let cli = Cli::parse();
    let code = match execute(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("eisph: error: {e}");
            e.exit_code()
        }
    };
    std::process::exit(code);
}

fn with_dp(p: &Profile, dp: f64) -> Result<Profile, RunError> {
    let mut q = p.clone();
    q.particles.dp = dp;
    q.name = format!("{}-dp{dp:.3e}", p.name);
    profile::check(&q)?;
    Ok(q)
}

fn execute(cli: Cli) -> Result<(), RunError> {
    match cli.command {
        Command::Check { profile, json } => {
            let p = profile::load(&profile)?;
            let r = check::resolve(&p);
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&r).expect("serialisable")
                );
            } else {
                print!("{}", check::render(&r));
            }
            Ok(())
        }
        Command::Run {
            profile,
            out,
            force,
            quiet,
        } => {
            let p = profile::load(&profile)?;
            let universe = mpi::initialize()
                .ok_or_else(|| RunError::Usage("MPI was already initialised".into()))?;
            let world = universe.world();
            if world.size() as usize != p.partitions {
                return Err(RunError::Profile(profile::ProfileError::new(
                    "partitions",
                    format!(
                        "the profile asks for {} partitions but {} MPI ranks were started \
                         (launch with `mpirun -np {}`)",
                        p.partitions,
                        world.size(),
                        p.partitions
                    ),
                )));
            }
            if p.partitions > 1 {
                return Err(RunError::Usage(
                    "more than one partition needs the multi-process design (rank-0 worker \
                     threads and solver ranks), which this build does not have yet"
                        .into(),
                ));
            }
            let dir_path = out.unwrap_or_else(|| PathBuf::from("runs").join(&p.name));
            let dir = RunDir::create(&dir_path, force)?;
            dir.write_json("profile.json", &p)?;
            let result = driver::run(&p, &dir, &world, &RunOptions { quiet });
            match result {
                Ok(o) => {
                    let m = &o.metrics;
                    eprintln!(
                        "eisph: {} done: {} steps to t = {:.6} in {:.2} s ({} particles), run directory {}",
                        p.name,
                        m.steps,
                        m.end_time,
                        m.wall_seconds,
                        m.particles.total,
                        dir_path.display()
                    );
                    if let Some(e) = &m.errors {
                        eprintln!(
                            "eisph: relative L2 errors: velocity {:.4e}, pressure {:.4e}",
                            e.velocity_l2, e.pressure_l2
                        );
                    }
                    if let Some(r) = &m.reference {
                        for (k, v) in &r.max_abs_error {
                            eprintln!("eisph: max |u - Ghia| on {k}: {v:.4}");
                        }
                    }
                    Ok(())
                }
                Err(e) => {
                    let failed = serde_json::json!({
                        "status": "failed",
                        "error": e.to_string(),
                        "profile": p.name,
                    });
                    let _ = dir.write_json("metrics.json", &failed);
                    Err(e)
                }
            }
        }
        Command::Bench {
            profile2d,
            profile3d,
            dp2d,
            dp3d,
            storage,
            cases: which,
            repeats,
            json,
        } => {
            let (do2, do3) = (which.contains("2d"), which.contains("3d"));
            if !(do2 || do3) || which.split(',').any(|c| c != "2d" && c != "3d") {
                return Err(RunError::Usage(format!(
                    "--cases: expected 2d, 3d or 2d,3d, got {which:?}"
                )));
            }
            let storages = match storage.as_str() {
                "stored" => vec![CoefficientStorage::Stored],
                "recomputed" => vec![CoefficientStorage::Recomputed],
                "both" => vec![CoefficientStorage::Stored, CoefficientStorage::Recomputed],
                other => {
                    return Err(RunError::Usage(format!(
                        "--storage: expected stored, recomputed or both, got {other:?}"
                    )));
                }
            };
            if repeats == 0 {
                return Err(RunError::Usage("--repeats: must be ≥ 1".into()));
            }
            let p2 = with_dp(&profile::load(&profile2d)?, dp2d)?;
            let p3 = with_dp(&profile::load(&profile3d)?, dp3d)?;
            let universe = mpi::initialize()
                .ok_or_else(|| RunError::Usage("MPI was already initialised".into()))?;
            let world = universe.world();
            let lib = eisph::solver::HypreLibrary::init()?;
            let mut cases = Vec::new();
            for st in storages {
                if do2 {
                    let mut q2 = p2.clone();
                    q2.operators.storage = st;
                    cases.push(bench::bench_case::<2>(&q2, &world, &lib, repeats)?);
                }
                if do3 {
                    let mut q3 = p3.clone();
                    q3.operators.storage = st;
                    cases.push(bench::bench_case::<3>(&q3, &world, &lib, repeats)?);
                }
            }
            // Measured after the cases, so that its buffers stay out of their peak RSS.
            let copy = bench::copy_bandwidth();
            for (k, c) in cases.iter_mut().enumerate() {
                c.set_copy_bandwidth(copy);
                if k > 0 {
                    // The high-water mark of a later case includes the earlier ones.
                    c.peak_rss_bytes = None;
                    c.peak_rss_bytes_per_particle = None;
                }
            }
            let report = bench::BenchReport {
                copy_bandwidth_gb_s: copy,
                threads: 1,
                cases,
            };
            print!("{}", bench::render(&report));
            if let Some(j) = json {
                eisph::output::rundir::write_atomic(
                    &j,
                    serde_json::to_string_pretty(&report)
                        .expect("serialisable")
                        .as_bytes(),
                )?;
            }
            Ok(())
        }
    }
}
