//! Solver rank k ≥ 1 (paper Fig. 3): a single-threaded process that receives the handles
//! of partition k's PPE rows, right-hand side and pressure from rank 0, opens them, feeds
//! its rows (global numbering) into the distributed hypre matrix, sets up AMG once, and
//! then per step sleeps on its doorbell until rank 0 rings (Synchronise, pre-solve),
//! solves, writes the pressure through the handle and joins the post-solve barrier.

use crate::measure::stage;
use crate::parallel::bridge::{Comm, SignalWire, tag};
use crate::parallel::protocol::{Injection, SignalTo, StartUp, control};

use crate::error::RunError;
use crate::profile::Profile;

use ipc::host::{Doorbell, Mapping};
use mpi::collective::CommunicatorCollectives;
use mpi::point_to_point::{Destination, Source};
use mpi::topology::{Communicator, SimpleCommunicator};

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use tracing::info_span;

/// A thread that waits for `signalled` and then tells rank 0 once: by SIGUSR1 to its
/// process on this node, or by a message over MPI from another node. The job stops at
/// rank 0's next step end, with a checkpoint. (This rank sleeps on its doorbell or in
/// hypre, so the handler only sets a flag; a second signal ends this rank at once, and
/// mpirun the job.)
pub fn forward_signals(
    signalled: Arc<AtomicBool>,
    to: SignalTo,
    rank: usize,
    bridge: Option<Arc<Comm>>,
) {
    let spawned = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            while !signalled.load(Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            match (to, bridge) {
                (SignalTo::Process(pid), _) => {
                    // SAFETY: kill has no memory preconditions; the pid is rank 0's, which
                    // outlives this rank (it ends the job).
                    unsafe { libc::kill(pid as libc::pid_t, libc::SIGUSR1) };
                }
                (SignalTo::RankZero, Some(c)) => c.send(0, tag::SIGNAL, &SignalWire { rank }),
                (SignalTo::RankZero, None) => {
                    tracing::warn!("rank {rank}: a signal, and no link to rank 0's node")
                }
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("no signal forwarding to rank 0: {e}");
    }
}

/// What a solver rank sends rank 0 at the end: its Table 2 records and memory readings.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct RankRecords {
    pub timing: std::collections::BTreeMap<String, crate::measure::trace::ThreadTimes>,
    pub memory: crate::measure::memory::RankMemory,
    /// Trace events, when `--trace` asked for them.
    pub events: Vec<crate::measure::trace::TraceEvent>,
}

/// Serve rank 0 until it rings STOP (through `leader`, this node's leader, which sends
/// the start-up message); `name` names this rank in a failure's record. A signal this
/// rank gets (`signalled`, set by the process's handlers) is forwarded to rank 0, which
/// checkpoints and stops the job (over `bridge` from another node).
pub fn run(
    p: &Profile,
    world: &SimpleCommunicator,
    inject: Option<Injection>,
    signalled: &Arc<AtomicBool>,
    leader: usize,
    bridge: Option<Arc<Comm>>,
    name: &str,
) -> Result<(), RunError> {
    let rank = world.rank() as usize;
    let (bytes, _) = world.process_at_rank(leader as i32).receive_vec::<u8>();
    let msg =
        StartUp::from_bytes(&bytes).map_err(|e| RunError::Internal(format!("rank {rank}: {e}")))?;
    forward_signals(signalled.clone(), msg.signals, rank, bridge);
    serve(p, world, &msg, inject).inspect_err(|e| {
        // Recorded before the job is ended (by the caller's abort, which ends rank 0 too).
        if let Err(w) =
            crate::output::record_failure(&msg.metrics, &format!("{name}: {e}"), e.step())
        {
            tracing::warn!("rank {rank}: the failure could not be recorded: {w}");
        }
    })
}

/// [`run`] once the start-up message is in.
fn serve(
    p: &Profile,
    world: &SimpleCommunicator,
    msg: &StartUp,
    inject: Option<Injection>,
) -> Result<(), RunError> {
    let rank = world.rank() as usize;
    let e = &msg.exports;
    let ctl = Mapping::<u32>::open(&msg.control, control::LEN as u64)?;
    let _gpu = crate::parallel::exports::gpu_for(e)?;
    // This rank's GPU sampled between the checkpoints: hypre's set-up spike shows there.
    let _sampler = _gpu
        .clone()
        .map(crate::backend::cuda::device::memory_sampler);
    let (_lib, mut solver, mut io) =
        crate::parallel::exports::open_solver(world, e, _gpu.as_deref(), &p.solver)?;
    let owned = e.rows as usize;
    // The AMG set-up after the workers have freed their exported rows (the paper's Fig.
    // 13 order), or before (`solver.free_exported = after_setup`).
    let early_free = p.solver.free_exported == crate::profile::FreeExported::BeforeSetup;
    use crate::parallel::exports::set_up;
    if !early_free {
        set_up(&mut solver, _gpu.as_deref())?;
    }
    // The PPE mappings are closed: rank 0 may let the worker free them.
    world.barrier();
    // The workers have freed them.
    world.barrier();
    if early_free {
        set_up(&mut solver, _gpu.as_deref())?;
    }
    crate::measure::memory::checkpoint(
        stage::START_MAIN_LOOP,
        _gpu.as_deref()
            .and_then(crate::backend::cuda::device::Gpu::used_bytes),
    );
    let mut guess = crate::parallel::guess::Guess::new(p.solver.initial_guess, _gpu.clone());
    let mut seen = 0u32;
    let main_loop = info_span!(stage::MAIN_LOOP).entered();
    loop {
        let wait = info_span!(stage::SYNCHRONISE_PRE_SOLVE).entered();
        seen = Doorbell::of_mapping(&ctl).wait(seen);
        drop(wait);
        let (command, step) = (
            ctl.word(control::COMMAND).load(Ordering::Acquire),
            ctl.word(control::STEP_LO).load(Ordering::Acquire) as u64
                | (ctl.word(control::STEP_HI).load(Ordering::Acquire) as u64) << 32,
        );
        if inject == Some(Injection::Stall { k: rank, step }) {
            // SAFETY: stops this process until a SIGCONT; no memory is touched.
            unsafe { libc::raise(libc::SIGSTOP) };
        }
        ctl.word(control::TAKEN)
            .store(control::mark(step), Ordering::Release);
        match command {
            control::SOLVE => {
                if inject == Some(Injection::Rank { k: rank, step }) {
                    return Err(RunError::Injected {
                        rank,
                        step,
                        option: format!("rank:{rank}:{step}"),
                    });
                }
                let solved = {
                    let _s = info_span!(stage::SOLVE_PPE).entered();
                    io.solve(&mut solver, owned, step, &mut guess)
                };
                match solved {
                    Ok(_) => ctl
                        .word(control::SOLVED)
                        .store(control::mark(step), Ordering::Release),
                    // A failed solve fails on rank 0 too (the residual is global): rank 0
                    // writes the last good state and then ends the job, so this rank must
                    // not end it first. It joins the barrier as if it had solved (where
                    // rank 0 never comes, rank 0's MPI_Abort ends the wait) and reports
                    // the failure at the next command if rank 0 did go on.
                    Err(e @ RunError::Solver(_)) => {
                        {
                            let _s = info_span!(stage::SYNCHRONISE_POST_SOLVE).entered();
                            crate::parallel::watch::quiet_barrier(world);
                        }
                        Doorbell::of_mapping(&ctl).wait(seen);
                        return Err(e);
                    }
                    Err(e) => return Err(e),
                }
                let _s = info_span!(stage::SYNCHRONISE_POST_SOLVE).entered();
                crate::parallel::watch::quiet_barrier(world);
            }
            control::STOP => {
                drop(main_loop);
                crate::measure::memory::checkpoint(
                    stage::END_MAIN_LOOP,
                    _gpu.as_deref()
                        .and_then(crate::backend::cuda::device::Gpu::used_bytes),
                );
                // This rank's Table 2 records go to rank 0.
                let rec = serde_json::to_vec(&RankRecords {
                    timing: crate::measure::trace::snapshot(),
                    memory: crate::measure::memory::RankMemory::now(
                        rank,
                        crate::measure::memory::take(),
                    ),
                    events: crate::measure::trace::take_events(),
                })
                .expect("serialisable");
                world.process_at_rank(0).send(&rec[..]);
                return Ok(());
            }
            other => {
                return Err(RunError::Internal(format!(
                    "rank {rank}: unknown command {other} in the control block"
                )));
            }
        }
    }
}
