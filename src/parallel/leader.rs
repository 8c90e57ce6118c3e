//! The leader of a node other than rank 0's, in a job on several nodes: its node's
//! lowest rank. It builds the particles and the decomposition as rank 0 does (the same
//! profile gives the same ones), spawns the worker threads of its node's partitions,
//! hands its node's solver ranks their handles and rings their doorbells as rank 0 does
//! on node 0, and solves its own partition on its main thread. Rank 0 keeps the time
//! loop: its commands reach this node's workers and their reports reach it over MPI
//! ([`super::bridge`]), and so do its solve and stop orders.

use super::bridge::{self, Bridge, FromWorker, NodeCommand, Routes};
use super::coordinator::ring;
use super::exports;
use super::halo;
use super::nodes::Job;
use super::plan::RunPlan;
use super::plan::{backend_of, layout};
use super::protocol::{Command, Exports, Injection, Report, SignalTo, StartUp, control};
use super::solver_rank::RankRecords;
use super::spawn;
use crate::backend::BackendChoice;
use crate::backend::cuda::device::Gpu;
use crate::error::RunError;
use crate::measure::{memory, stage, trace};
use crate::output::RunDir;
use crate::output::checkpoint::Checkpoint;
use crate::profile::{FreeExported, Profile};
use crossbeam_channel::{Receiver, unbounded};
use ipc::host::SharedBuf;
use mpi::collective::CommunicatorCollectives;
use mpi::point_to_point::{Destination, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use tracing::info_span;

/// Rank 0 → each other node's leader, once the run directory exists.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub struct LeaderStart {
    /// The run directory (on a file system every node sees: the workers write their
    /// VTK pieces there).
    pub dir: PathBuf,
    /// The checkpoint a resumed run starts from ([`Checkpoint::to_bytes`]).
    pub resume: Option<Vec<u8>>,
}

impl LeaderStart {
    pub fn to_bytes(&self) -> Vec<u8> {
        // Plain data: postcard cannot fail on it.
        postcard::to_stdvec(self).unwrap_or_default()
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, String> {
        postcard::from_bytes(b).map_err(|e| format!("the leader's start-up message: {e}"))
    }
}

/// Send every other node's leader its start.
pub fn send_starts(job: &Job, world: &SimpleCommunicator, m: &LeaderStart) {
    let b = m.to_bytes();
    for &r in &job.nodes.leaders()[1..] {
        world.process_at_rank(r as i32).send(&b[..]);
    }
}

/// What a leader takes from the command line (the same on every rank).
#[derive(Debug, Clone, Copy)]
pub struct LeaderOptions {
    pub backend: BackendChoice,
    pub poison_halo: bool,
    pub inject: Option<Injection>,
    pub rank_timeout: Option<f64>,
}

/// Lead this node until rank 0 stops the run. A signal this process gets is sent to rank
/// 0 over MPI.
pub fn run(
    p: &Profile,
    world: &SimpleCommunicator,
    job: &Job,
    opts: LeaderOptions,
    signalled: &Arc<AtomicBool>,
) -> Result<(), RunError> {
    let rank = world.rank() as usize;
    super::solver_rank::forward_signals(
        signalled.clone(),
        SignalTo::RankZero,
        rank,
        Some(job.comm.clone()),
    );
    let (bytes, _) = world.process_at_rank(0).receive_vec::<u8>();
    let start = LeaderStart::from_bytes(&bytes)
        .map_err(|e| RunError::Internal(format!("rank {rank}: {e}")))?;
    let r = match p.dimensions {
        2 => run_dim::<2>(p, world, job, opts, &start),
        _ => run_dim::<3>(p, world, job, opts, &start),
    };
    r.map_err(|e| fail_now(world, job, &start, e))
}

/// Record a failure of this leader in metrics.json, say it and end the job (MPI_Abort):
/// rank 0 may be waiting in a collective, and this node's workers for its commands.
fn fail_now(world: &SimpleCommunicator, job: &Job, start: &LeaderStart, e: RunError) -> ! {
    let rank = world.rank() as usize;
    let node = job.nodes.node_of[rank];
    let what = format!("rank {rank} (the leader of node {node}): {e}");
    let metrics = start.dir.join("metrics.json");
    if let Err(w) = crate::output::record_failure(&metrics, &what, e.step()) {
        tracing::warn!("rank {rank}: the failure could not be recorded: {w}");
    }
    crate::error::say(&what);
    world.abort(e.exit_code())
}

fn run_dim<const D: usize>(
    p: &Profile,
    world: &SimpleCommunicator,
    job: &Job,
    opts: LeaderOptions,
    start: &LeaderStart,
) -> Result<(), RunError> {
    let (rank, n) = (world.rank() as usize, world.size() as usize);
    let backend = backend_of(p, opts.backend)?;
    let plan = RunPlan::<D>::new(p, backend);
    let (lat, dec) = layout::<D>(p, n)?;
    let resume = match &start.resume {
        Some(b) => Some(
            Checkpoint::from_bytes(b)
                .map_err(|e| RunError::Internal(format!("rank {rank}: the checkpoint: {e}")))?,
        ),
        None => None,
    };
    // Rank 0 holds the directory's lock and lists this node's files in its manifest.
    let dir = RunDir::unlocked(&start.dir);
    let mine = job.nodes.ranks(job.nodes.node_of[rank]);
    let (out, pending) = bridge::channel();
    let leader_of = |k: usize| job.nodes.leader_of(k);
    let others = halo::OtherNodes {
        out: out.clone(),
        leader_of: &leader_of,
    };
    let (links, halos) = halo::node_links(&dec, mine.clone(), opts.poison_halo, Some(others));
    let (cmd_tx, cmd_rx): (Vec<_>, Vec<_>) = mine.clone().map(|_| unbounded::<Command>()).unzip();
    let (rep_tx, rep_rx) = unbounded::<(usize, Report<D>)>();
    let (node_tx, node_rx) = unbounded::<NodeCommand>();
    let routes = Routes::<D> {
        commands: mine.clone().zip(cmd_tx).collect(),
        halos,
        node: Some(node_tx),
        ..Default::default()
    };
    let bridge = Bridge::start(job.comm.clone(), (out.clone(), pending), routes)?;
    let led = std::thread::scope(|s| -> Result<(), RunError> {
        let node = spawn::NodeInput {
            profile: p,
            plan,
            global: &lat,
            inject: opts.inject,
            dir: &dir,
            start: resume.as_ref(),
            reports: rep_tx,
        };
        let workers = spawn::spawn(s, &node, &dec.parts[mine.clone()], links, cmd_rx)?;
        drop(node);
        // The reports go to rank 0; the exports of this node's partitions also here.
        let (exp_tx, exp_rx) = unbounded::<(usize, Exports)>();
        let relay_out = out.clone();
        let node = job.nodes.node_of[rank];
        let relay = std::thread::Builder::new()
            .name("relay".into())
            .spawn_scoped(s, move || {
                for (part, mut report) in rep_rx {
                    match &mut report {
                        Report::Exported { exports, .. } => {
                            let _ = exp_tx.send((part, (**exports).clone()));
                        }
                        // Rank 0 says the failure: with the node it happened on.
                        Report::Failed { message, .. } => {
                            *message = format!("on node {node} (rank {rank}'s process): {message}");
                        }
                        _ => {}
                    }
                    let m = FromWorker { part, report };
                    if relay_out.send(0, bridge::tag::REPORT, &m).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| RunError::Internal(format!("cannot spawn the relay thread: {e}")))?;
        if let Err(e) = serve(p, world, &dir, &mine, exp_rx, &node_rx, opts) {
            fail_now(world, job, start, e);
        }
        // The workers stop at rank 0's Stop (or on their own failure, reported).
        for w in workers {
            let _ = w.join();
        }
        let _ = relay.join();
        Ok(())
    });
    // Everything this node's workers reported is sent before the records.
    bridge.close();
    led?;
    let rec = serde_json::to_vec(&RankRecords {
        timing: trace::snapshot(),
        memory: memory::RankMemory::now(rank, memory::take()),
        events: trace::take_events(),
    })
    .map_err(|e| RunError::Internal(format!("rank {rank}: the records: {e}")))?;
    world.process_at_rank(0).send(&rec[..]);
    Ok(())
}

/// The main thread's part: the node's solver ranks started, this partition's solver,
/// then rank 0's orders until Stop.
fn serve(
    p: &Profile,
    world: &SimpleCommunicator,
    dir: &RunDir,
    mine: &std::ops::Range<usize>,
    exp_rx: Receiver<(usize, Exports)>,
    node_rx: &Receiver<NodeCommand>,
    opts: LeaderOptions,
) -> Result<(), RunError> {
    let rank = mine.start;
    let mut exported = HashMap::new();
    while exported.len() < mine.len() {
        let (k, e) = exp_rx.recv().map_err(|_| RunError::Worker {
            partition: None,
            message: format!("every worker of rank {rank}'s node stopped before exporting"),
        })?;
        exported.insert(k, e);
    }
    let mut controls = Vec::with_capacity(mine.len() - 1);
    for k in mine.clone().skip(1) {
        let ctl = SharedBuf::<u32>::new(control::LEN)?;
        let msg = StartUp {
            exports: exported[&k].clone(),
            control: ctl.export(),
            signals: SignalTo::RankZero,
            metrics: dir.path.join("metrics.json"),
        };
        world.process_at_rank(k as i32).send(&msg.to_bytes()[..]);
        controls.push(ctl);
    }
    let e = exported.remove(&rank).ok_or_else(|| {
        RunError::Internal(format!("rank {rank}: its own partition was not exported"))
    })?;
    let e = &e;
    let gpu = exports::gpu_for(e)?;
    let (_lib, mut solver, io) = exports::open_solver(world, e, gpu.as_deref(), &p.solver)?;
    let mut io = Some(io);
    drop(exported);
    // The same collective order as every solver rank's (and rank 0's).
    let early_free = p.solver.free_exported == FreeExported::BeforeSetup;
    if !early_free {
        exports::set_up(&mut solver, gpu.as_deref())?;
    }
    world.barrier();
    world.barrier();
    if early_free {
        exports::set_up(&mut solver, gpu.as_deref())?;
    }
    memory::checkpoint(
        stage::START_MAIN_LOOP,
        gpu.as_deref().and_then(Gpu::used_bytes),
    );
    let controls = Arc::new(controls);
    // The watch of this node's solver ranks: a rank that does not take a solve up is
    // named (rank 0 watches this process the same way, through the collectives' wait).
    let watch = super::watch::Watch::new(controls.clone(), rank + 1, None, opts.rank_timeout, None);
    let mut guess = super::guess::Guess::new(p.solver.initial_guess, gpu.clone());
    let owned = e.rows as usize;
    let main_loop = info_span!(stage::MAIN_LOOP).entered();
    loop {
        let order = {
            let _w = info_span!(stage::SYNCHRONISE_PRE_SOLVE).entered();
            node_rx.recv().map_err(|_| {
                RunError::Internal(format!("rank {rank}: rank 0's orders stopped coming"))
            })?
        };
        match order {
            NodeCommand::Solve { step } => {
                for ctl in controls.iter() {
                    ring(ctl, control::SOLVE, step);
                }
                watch.await_taken(step)?;
                if opts.inject == Some(Injection::Rank { k: rank, step }) {
                    return Err(RunError::Injected {
                        rank,
                        step,
                        option: format!("rank:{rank}:{step}"),
                    });
                }
                let io = io.as_mut().ok_or_else(|| {
                    RunError::Internal(format!("rank {rank}: the solver buffers are closed"))
                })?;
                let solved = {
                    let _s = info_span!(stage::SOLVE_PPE).entered();
                    io.solve(&mut solver, owned, step, &mut guess)
                };
                match solved {
                    Ok(_) => {}
                    // As on a solver rank: rank 0 fails too (the residual is global), keeps
                    // the last good state and ends the job; this rank joins the barrier and
                    // waits for that.
                    Err(e @ RunError::Solver(_)) => {
                        super::watch::quiet_barrier(world);
                        let _ = node_rx.recv();
                        return Err(e);
                    }
                    Err(e) => return Err(e),
                }
                let _s = info_span!(stage::SYNCHRONISE_POST_SOLVE).entered();
                super::watch::quiet_barrier(world);
            }
            NodeCommand::Stop { step } => {
                for ctl in controls.iter() {
                    ring(ctl, control::STOP, step);
                }
                drop(main_loop);
                drop(io.take());
                memory::checkpoint(
                    stage::END_MAIN_LOOP,
                    gpu.as_deref().and_then(Gpu::used_bytes),
                );
                return Ok(());
            }
        }
    }
}
