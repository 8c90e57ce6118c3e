//! `eisph run`: the profile loaded, checked and resolved on every rank, then rank 0's
//! coordinator or a solver rank. Every failure ends the job and leaves `metrics.json`
//! saying so; nothing is made for a profile that is refused.

use super::args::RunArgs;
use crate::backend::BackendKind;
use crate::error::RunError;
use crate::output::checkpoint::{self, Checkpoint};
use crate::output::{Progress, RunDir, Status};
use crate::parallel::protocol::Injection;
use crate::parallel::{self, RunOptions};
use crate::profile::{self, Profile};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

fn code(c: i32) -> ExitCode {
    ExitCode::from(u8::try_from(c).unwrap_or(1))
}

/// A rank-0 failure: with other ranks, say it and end the whole job (MPI_Abort: they may
/// be asleep on their doorbells); alone, hand it back to be said on the way out.
fn fail(world: &SimpleCommunicator, e: RunError) -> RunError {
    if world.size() > 1 {
        crate::error::say(&e);
        world.abort(e.exit_code());
    }
    e
}

/// SIGTERM, SIGINT and SIGHUP set `terminate`, and rank 0 records the signal in
/// metrics.json at once ([`parallel::watch::on_signal`]); a second one of them records
/// that too and ends the process at once (exit 1). SIGUSR1, a solver rank's forwarded
/// signal, counts as a first one however many ranks forward it.
///
/// The flag is set in the handler itself; the records are written by a thread of their
/// own (signal-hook's iterator), since a handler may not write files.
fn catch_signals(terminate: &Arc<AtomicBool>) -> Result<(), RunError> {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM, SIGUSR1};
    let e = |e: std::io::Error| RunError::Internal(format!("cannot catch signals: {e}"));
    let kinds = [SIGTERM, SIGINT, SIGHUP, SIGUSR1];
    for sig in kinds {
        signal_hook::flag::register(sig, terminate.clone()).map_err(e)?;
    }
    let mut signals = signal_hook::iterator::Signals::new(kinds).map_err(e)?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            let mut stops = 0;
            for sig in signals.forever() {
                stops += usize::from(sig != SIGUSR1);
                if stops < 2 {
                    parallel::watch::on_signal(false);
                    continue;
                }
                // Bounded: a record that cannot be written within this (a hung disk, the
                // final record's write under way) does not hold the exit back.
                let _ = std::thread::Builder::new().spawn(|| {
                    std::thread::sleep(std::time::Duration::from_secs(2));
                    // SAFETY: ends the process at once, as asked by the second signal.
                    unsafe { libc::_exit(1) }
                });
                parallel::watch::on_signal(true);
                eprintln!("eisph: a second signal: the process ends at once");
                // SAFETY: as above.
                unsafe { libc::_exit(1) }
            }
        })
        .map_err(e)?;
    Ok(())
}

/// The profile of a run with `size` MPI ranks: its partition count checked and filled in.
fn load_for_run(path: &Path, size: usize) -> Result<Profile, RunError> {
    let mut p = profile::load(path)?;
    match p.partitions {
        Some(n) if n != size => {
            return Err(RunError::Profile(profile::ProfileError::new(
                "partitions",
                format!(
                    "the profile asks for {n} partitions but {size} MPI ranks were started \
                     (launch with `mpirun -np {n}`, or leave `partitions` out)"
                ),
            )));
        }
        _ => p.partitions = Some(size),
    }
    profile::check(&p)?;
    Ok(p)
}

/// `--inject-failure` names a worker or rank that the job has.
fn check_injection(i: Option<Injection>, size: usize) -> Result<(), RunError> {
    match i {
        Some(
            Injection::Worker { k, .. } | Injection::Rank { k, .. } | Injection::Stall { k, .. },
        ) if k >= size => Err(RunError::Usage(format!(
            "--inject-failure: {} {k} does not exist: this job has {size} partition(s), \
                 0 ..= {}",
            match i {
                Some(Injection::Worker { .. }) => "worker",
                _ => "rank",
            },
            size - 1
        ))),
        _ => Ok(()),
    }
}

/// Run `eisph run` in this process (one rank of the job).
pub fn run(a: RunArgs) -> Result<ExitCode, RunError> {
    if a.trace.is_some() {
        crate::measure::trace::keep_events();
    }
    // A signal on rank 0: checkpoint at the end of the step and stop; a second one ends
    // the process at once. A solver rank forwards its signal to rank 0.
    let terminate = Arc::new(AtomicBool::new(false));
    catch_signals(&terminate)?;
    let target = a.resume.as_deref().map(checkpoint::resume_target);
    let profile = match (&target, &a.profile) {
        (Some((d, _)), _) => d.join("profile.json"),
        (None, Some(p)) => p.clone(),
        (None, None) => return Err(RunError::Usage("run: a PROFILE or --resume".into())),
    };
    // Several threads call MPI in a job on several nodes (parallel::bridge); on one node
    // only the main threads do, whatever level MPI gives.
    let (universe, threading) = mpi::initialize_with_threading(mpi::Threading::Multiple)
        .ok_or_else(|| RunError::Internal("MPI was already initialised".into()))?;
    let world = universe.world();
    let (rank, size) = (world.rank(), world.size() as usize);
    // A write past a file-size limit is an error the run reports (EFBIG, like a full
    // disk), not a death by SIGXFSZ (whose handler Open MPI installs).
    // SAFETY: setting a signal's disposition to "ignore" has no preconditions.
    unsafe { libc::signal(libc::SIGXFSZ, libc::SIG_IGN) };
    // Which ranks share a node (collective); a job on several gets the communicator of
    // what crosses between them (collective too, on every rank alike).
    let nodes = parallel::nodes::Nodes::of(&world);
    let job = match &nodes {
        Ok(n) if n.count() > 1 && threading == mpi::Threading::Multiple => {
            Some(Arc::new(parallel::nodes::Job {
                nodes: n.clone(),
                comm: parallel::bridge::Comm::of(&world),
            }))
        }
        _ => None,
    };
    // The profile as this machine runs it: the backend, then where the solve goes and with
    // which AMG options (an error naming the field where it cannot be).
    let checked = load_for_run(&profile, size).and_then(|p| {
        if let Some(e) = nodes?.refuse_several(threading) {
            return Err(e);
        }
        let kind = a.backend.resolve()?;
        let p = parallel::resolve_profile(&p, kind)?;
        parallel::preflight(&p, size, kind == BackendKind::Cuda, a.memory_limit_gib)?;
        check_injection(a.inject_failure, size)?;
        if let Some(t) = a.rank_timeout
            && !(t.is_finite() && t > 0.0)
        {
            return Err(RunError::Usage(format!(
                "--rank-timeout: a number of seconds > 0, got {t}"
            )));
        }
        Ok(p)
    });
    let p = match checked {
        Ok(p) => p,
        // Every rank reads the same profile and finds the same fault: rank 0 says it, all
        // wait for that (a rank that left first would make mpirun kill rank 0 before it
        // spoke), and all finalise MPI on the way out.
        Err(e) => {
            if rank == 0 {
                crate::error::say(&e);
            }
            mpi::collective::CommunicatorCollectives::barrier(&world);
            return Ok(code(e.exit_code()));
        }
    };
    if rank > 0 {
        let r = rank as usize;
        let name = match &job {
            Some(j) => format!("rank {rank} (node {})", j.nodes.node_of[r]),
            None => format!("rank {rank}"),
        };
        let served = match &job {
            Some(j) if j.nodes.is_leader(r) => {
                let o = parallel::leader::LeaderOptions {
                    backend: a.backend,
                    poison_halo: a.poison_halo,
                    inject: a.inject_failure,
                    rank_timeout: a.rank_timeout,
                };
                parallel::leader::run(&p, &world, j, o, &terminate)
            }
            Some(j) => parallel::solver_rank::run(
                &p,
                &world,
                a.inject_failure,
                &terminate,
                j.nodes.leader_of(r),
                Some(j.comm.clone()),
                &name,
            ),
            None => {
                parallel::solver_rank::run(&p, &world, a.inject_failure, &terminate, 0, None, &name)
            }
        };
        if let Err(e) = served {
            crate::error::say(&format!("{name}: {e}"));
            world.abort(e.exit_code());
        }
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(t) = &a.trace
        && t.exists()
        && !a.force
    {
        return Err(fail(
            &world,
            RunError::Usage(format!(
                "--trace: {} exists: pass --force to replace it, or name another file",
                t.display()
            )),
        ));
    }
    let start = match &target {
        Some((_, file)) => {
            let c = Checkpoint::load(file).map_err(|e| fail(&world, e))?;
            c.check_resumable(&p).map_err(|e| {
                fail(
                    &world,
                    RunError::Usage(format!("--resume {}: {e}", file.display())),
                )
            })?;
            Some(Arc::new(c))
        }
        None => None,
    };
    let (dir_path, dir) = match &target {
        Some((d, _)) => (d.clone(), RunDir::resume(d)),
        None => {
            let d = a
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from("runs").join(&p.name));
            let dir = RunDir::create(&d, a.force);
            (d, dir)
        }
    };
    let dir = dir.map_err(|e| fail(&world, e))?;
    let mut record = Progress {
        status: Status::Running,
        profile: p.name.clone(),
        profile_hash: profile::fingerprint(&p),
        resumed_from_step: start.as_ref().map_or(0, |c| c.step),
        error: None,
        failed_at_step: None,
    };
    dir.write_json("profile.json", &p)
        .and_then(|()| dir.write_json("metrics.json", &record))
        .map_err(|e| fail(&world, e))?;
    crate::output::last_word::arm(
        &dir.path.join("metrics.json"),
        &Progress {
            status: Status::Failed,
            ..record.clone()
        },
    );
    // The other nodes' leaders start once the run's record exists (theirs may replace it).
    if let Some(j) = &job {
        let m = parallel::leader::LeaderStart {
            dir: dir.path.clone(),
            resume: start.as_ref().map(|c| c.to_bytes()),
        };
        parallel::leader::send_starts(j, &world, &m);
    }
    let opts = RunOptions {
        quiet: a.quiet,
        poison_halo: a.poison_halo,
        inject: a.inject_failure,
        backend: a.backend,
        resume: start,
        terminate: Some(terminate),
        trace: a.trace.clone(),
        rank_timeout: a.rank_timeout,
        nodes: job.clone(),
    };
    match parallel::run(&p, &dir, &world, &opts) {
        Ok(o) if o.metrics.status == Status::Terminated => {
            eprintln!(
                "eisph: {} stopped by a signal after step {} (t = {:.6}); checkpoint \
                 written: continue with `eisph run --resume {}`",
                p.name,
                o.metrics.steps,
                o.metrics.end_time,
                dir_path.display()
            );
            Ok(ExitCode::from(1))
        }
        Ok(o) => {
            let m = &o.metrics;
            eprintln!(
                "eisph: {} done: {} steps to t = {:.6} in {:.2} s ({} particles, {} \
                 partitions), run directory {}",
                p.name,
                m.steps,
                m.end_time,
                m.wall_seconds,
                m.particles.total,
                m.partitions,
                dir_path.display()
            );
            if let Some(e) = &m.errors {
                eprintln!(
                    "eisph: relative L2 errors: velocity {:.4e}, pressure {:.4e} (means removed)",
                    e.velocity_l2, e.pressure_l2
                );
                if let (Some(u), Some(p)) = (e.velocity_linf, e.pressure_linf) {
                    let near = match (e.velocity_linf_near_wall, e.pressure_linf_near_wall) {
                        (Some(a), Some(b)) => format!("; within 2h of a wall {a:.4e}, {b:.4e}"),
                        _ => String::new(),
                    };
                    eprintln!(
                        "eisph: relative max errors: velocity {u:.4e}, pressure {p:.4e}{near}"
                    );
                }
            }
            for r in m.reference.iter().chain(&m.references_beside) {
                match &r.differs {
                    None => eprintln!("eisph: against {}:", r.source),
                    Some(why) => eprintln!("eisph: beside {} ({why}):", r.source),
                }
                for line in r.summary() {
                    eprintln!("eisph:   {line}");
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            // The failed writes have removed their temporary files; the record of the
            // failure comes after them, and if even it cannot be written the user is told
            // (metrics.json then still says "running": no result).
            record.status = Status::Failed;
            record.error = Some(e.to_string());
            record.failed_at_step = e.step().or_else(crate::output::last_word::current_step);
            let theirs = crate::output::recorded_failure(&dir.path.join("metrics.json"));
            if theirs {
                // A solver rank recorded the failure that ended the job: it stands.
            } else if let Err(w) = dir.write_json("metrics.json", &record) {
                crate::error::say(&format!(
                    "the failure record could not be written either: {w}"
                ));
            }
            Err(fail(&world, e))
        }
    }
}
