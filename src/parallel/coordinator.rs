//! Rank 0's coordinator (paper §3, Fig. 3–4): its main thread (MT) creates the particles,
//! decomposes them, spawns one worker thread per partition (ST0 … ST(N-1),
//! [`super::worker`]), hands each solver rank its partition's PPE handles, solves
//! partition 0 itself, and coordinates the main loop: Go → steps 1–2 on the workers →
//! Synchronise (pre-solve) → solve on every rank → Synchronise (post-solve) → step 3 on
//! the workers. Workers sleep on their command queue during the solve; solver ranks sleep
//! on their doorbell otherwise. A plain `eisph run` is N = 1: MT, one worker, no other
//! rank. Stages carry `tracing` spans with the paper's Table 2 names.
//!
//! [`Coordinator`] is MT's state through a run: [`Coordinator::start_up`] (exports, the
//! solvers' set-up), [`Coordinator::step`] (one time step), [`Coordinator::save`] (a
//! checkpoint) and [`Coordinator::finish`] (the ranks' records and every output file).

use super::blowup::advice;
use super::bridge;
use super::exports::{self, StepIo};
use super::plan::{RunPlan, backend_of, layout};
use super::protocol::{Command, Injection, Report, SignalTo, StartUp, control};
use super::spawn;
use super::uses::Uses;
use crate::backend::cuda::device::Gpu;
use crate::backend::{BackendChoice, BackendKind};
use crate::error::RunError;
use crate::lattice::Lattice;
use crate::measure::memory;
use crate::measure::stage;
use crate::output::checkpoint::{self, Checkpoint};
use crate::output::{self, Metrics, RunDir};
use crate::parallel::halo;
use crate::parallel::partition::Decomposition;
use crate::profile::Profile;
use crate::solver::{HypreLibrary, PpeSolver};

use crossbeam_channel::{Receiver, Sender, unbounded};
use ipc::host::{Doorbell, SharedBuf};
use mpi::collective::CommunicatorCollectives;
use mpi::point_to_point::Destination;
use mpi::topology::{Communicator, SimpleCommunicator};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Options of `eisph run` that are not in the profile.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub quiet: bool,
    /// Fill each halo with NaN before every transfer (tests the exchange protocol).
    pub poison_halo: bool,
    /// A debug failure to inject.
    pub inject: Option<Injection>,
    /// Which backend the workers run.
    pub backend: BackendChoice,
    /// Start from this checkpoint (`--resume`).
    pub resume: Option<Arc<Checkpoint>>,
    /// Write a Chrome/Perfetto trace of every rank's spans here.
    pub trace: Option<std::path::PathBuf>,
    /// Set by a signal: checkpoint at the end of the step and stop.
    pub terminate: Option<Arc<AtomicBool>>,

    /// The rank timeout's floor (s; `--rank-timeout`, default
    /// [`super::watch::DEFAULT_SECONDS`]).
    pub rank_timeout: Option<f64>,
    /// The job's nodes and the communicator between them, where it has several.
    pub nodes: Option<Arc<super::nodes::Job>>,
}

/// What a finished run returns.
pub struct RunOutcome {
    pub metrics: Metrics,
}

/// Run a profile as rank 0 of `world` (N = world size partitions), writing into `dir`.
pub fn run(
    p: &Profile,
    dir: &RunDir,
    comm: &SimpleCommunicator,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    match p.dimensions {
        2 => run_dim::<2>(p, dir, comm, opts),
        3 => run_dim::<3>(p, dir, comm, opts),
        d => Err(RunError::Internal(format!(
            "dimensions {d} is not supported"
        ))),
    }
}

/// Where MT's commands to a worker go.
pub(super) enum Recipient {
    /// Its queue, in this process.
    Queue(Sender<Command>),
    /// Over MPI to its node's leader (`rank`), through the coordinator's uplink.
    Node { rank: usize },
}

fn run_dim<const D: usize>(
    p: &Profile,
    dir: &RunDir,
    world: &SimpleCommunicator,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    let t0 = Instant::now();
    let n = world.size() as usize;
    let backend = backend_of(p, opts.backend)?;
    let plan = RunPlan::<D>::new(p, backend);
    let (lat, dec) = layout::<D>(p, n)?;
    // This node's partitions; the others' are reached over MPI.
    let job = opts.nodes.as_deref();
    let mine = job.map_or(0..n, |j| j.nodes.ranks(0));
    let (out, pending) = bridge::channel();
    let leader_of = |k: usize| job.map_or(0, |j| j.nodes.leader_of(k));
    let others = job.map(|_| halo::OtherNodes {
        out: out.clone(),
        leader_of: &leader_of,
    });
    let (links, halos) = halo::node_links(&dec, mine.clone(), opts.poison_halo, others);
    let (cmd_tx, cmd_rx): (Vec<_>, Vec<_>) = mine.clone().map(|_| unbounded::<Command>()).unzip();
    let (rep_tx, rep_rx) = unbounded::<(usize, Report<D>)>();
    let bridge = match job {
        Some(j) => {
            let routes = bridge::Routes::<D> {
                reports: Some(rep_tx.clone()),
                halos,
                signals: true,
                ..Default::default()
            };
            Some(bridge::Bridge::start(
                j.comm.clone(),
                (out.clone(), pending),
                routes,
            )?)
        }
        None => None,
    };
    let cmd: Vec<Recipient> = (0..n)
        .map(
            |k| match k.checked_sub(mine.start).and_then(|i| cmd_tx.get(i)) {
                Some(tx) => Recipient::Queue(tx.clone()),
                None => Recipient::Node { rank: leader_of(k) },
            },
        )
        .collect();
    drop(cmd_tx);
    // Device memory sampled between the checkpoints (GPU 0, every process on it).
    let _sampler = match backend {
        BackendKind::Cuda => Gpu::context(0)
            .ok()
            .map(|g| crate::backend::cuda::device::memory_sampler(Arc::new(g))),
        BackendKind::Cpu => None,
    };
    std::thread::scope(|s| -> Result<RunOutcome, RunError> {
        let node = spawn::NodeInput {
            profile: p,
            plan,
            global: &lat,
            inject: opts.inject,
            dir,
            start: opts.resume.as_deref(),
            reports: rep_tx,
        };
        spawn::spawn(s, &node, &dec.parts[mine.clone()], links, cmd_rx)?;
        drop(node);
        // On any error below, the coordinator and its command queues drop with this
        // closure's frame: every worker then sees its queue close and leaves, so the
        // scope's join cannot hang.
        let mut c = Coordinator {
            p,
            plan,
            dir,
            world,
            opts,
            lat: &lat,
            dec: &dec,
            cmd,
            reports: rep_rx,
            mine: mine.clone(),
            leaders: job.map_or(Vec::new(), |j| j.nodes.leaders()[1..].to_vec()),
            out: out.clone(),
            t0,
            wall_before: opts.resume.as_ref().map_or(0.0, |c| c.wall_seconds),
            fixed: checkpoint::fixed_fields(p).to_string(),
        };
        let (mut solve, mut started) = c.start_up()?;
        let mut h = History::start(opts.resume.as_deref());
        let ready = std::mem::take(&mut started.ready);
        let end = c.main_loop(&mut solve, &mut h, ready)?;
        let done = c.finish(solve, h, started, end);
        if let Some(b) = bridge {
            b.close();
        }
        done
    })
}

/// The step, the time and the per-step history of a run.
pub(super) struct History {
    pub(super) step: u64,
    pub(super) t: f64,
    pub(super) dts: Vec<f64>,
    pub(super) its: Vec<u32>,
    pub(super) res: Vec<f64>,
}

impl History {
    pub(super) fn start(from: Option<&Checkpoint>) -> Self {
        match from {
            Some(c) => History {
                step: c.step,
                t: c.time,
                dts: c.dt.clone(),
                its: c.iterations.clone(),
                res: c.residual.clone(),
            },
            None => History {
                step: 0,
                t: 0.0,
                dts: Vec::new(),
                its: Vec::new(),
                res: Vec::new(),
            },
        }
    }
}

/// The state the workers kept at the start of the last step.
#[derive(Debug, Clone, Copy)]
pub(super) struct Kept {
    pub(super) step: u64,
    pub(super) t: f64,
    /// The history's length then.
    pub(super) len: usize,
    pub(super) umax: f64,
}

/// Partition 0's solve on MT, with what it needs alive: the fields drop in this order,
/// the GPU context last.
pub(super) struct Solve0 {
    pub(super) solver: PpeSolver,
    pub(super) io: Option<StepIo>,
    /// The history of partition 0's solutions (device buffers on `gpu`).
    pub(super) guess: super::guess::Guess,
    pub(super) owned: usize,
    pub(super) controls: Arc<Vec<SharedBuf<u32>>>,
    /// The watch over the solver ranks ([`super::watch`]).
    pub(super) watch: Arc<super::watch::Watch>,
    pub(super) _lib: Arc<HypreLibrary>,
    pub(super) gpu: Option<Arc<Gpu>>,
}

/// What the start-up found.
pub(super) struct Started {
    pub(super) uses: Uses,
    pub(super) setup_seconds: f64,
    pub(super) ppe_rows: usize,
    pub(super) ppe_nnz: usize,
    pub(super) pairs: usize,
    /// Each worker's max |u| of the initial fields.
    pub(super) ready: Vec<f64>,
}

/// How the main loop ended.
pub(super) struct LoopEnd {
    pub(super) steady: bool,
    pub(super) terminated: bool,
    /// Each settling solve's largest relative change of p (`output.settle_pressure`).
    pub(super) settle_changes: Vec<f64>,
    pub(super) main_loop_seconds: f64,
}

/// MT's state through a run.
pub(super) struct Coordinator<'a, const D: usize> {
    pub(super) p: &'a Profile,
    pub(super) plan: RunPlan<D>,
    pub(super) dir: &'a RunDir,
    pub(super) world: &'a SimpleCommunicator,
    pub(super) opts: &'a RunOptions,
    pub(super) lat: &'a Lattice<D>,
    pub(super) dec: &'a Decomposition,
    pub(super) cmd: Vec<Recipient>,
    pub(super) reports: Receiver<(usize, Report<D>)>,
    /// This node's partitions (and solver ranks).
    pub(super) mine: std::ops::Range<usize>,
    /// The other nodes' leaders (world ranks).
    pub(super) leaders: Vec<usize>,
    /// The uplink to the other nodes (unused on one).
    pub(super) out: bridge::Out,
    pub(super) t0: Instant,
    /// Wall time of the segments before this one (a resumed run's), for the checkpoints.
    pub(super) wall_before: f64,
    /// The profile's fixed fields, for the checkpoints ([`checkpoint::fixed_fields`]).
    pub(super) fixed: String,
}

impl<const D: usize> Coordinator<'_, D> {
    pub(super) fn n(&self) -> usize {
        self.dec.parts.len()
    }

    pub(super) fn broadcast(&self, c: Command) -> Result<(), RunError> {
        for (k, to) in self.cmd.iter().enumerate() {
            let sent = match to {
                Recipient::Queue(tx) => tx.send(c).is_ok(),
                Recipient::Node { rank } => {
                    let m = bridge::ToWorker {
                        part: k,
                        command: c,
                    };
                    self.out.send(*rank, bridge::tag::COMMAND, &m).is_ok()
                }
            };
            if !sent {
                return Err(RunError::Worker {
                    partition: Some(k),
                    message: "stopped before the main thread's command".into(),
                });
            }
        }
        Ok(())
    }

    /// Send the other nodes' leaders an order.
    pub(super) fn order_nodes(&self, c: bridge::NodeCommand) -> Result<(), RunError> {
        for &rank in &self.leaders {
            self.out.send(rank, bridge::tag::NODE, &c)?;
        }
        Ok(())
    }

    pub(super) fn gather<T>(
        &self,
        what: &str,
        take: impl FnMut(usize, Report<D>) -> Option<T>,
    ) -> Result<Vec<T>, RunError> {
        super::reports::gather(&self.reports, self.n(), what, take)
    }

    /// Start-up (Fig. 4 c–f): exports from every worker, handles to the solver ranks, the
    /// solver of partition 0 and every rank's AMG set-up, the initial fields.
    fn start_up(&mut self) -> Result<(Solve0, Started), RunError> {
        let (p, n) = (self.p, self.n());
        let exported = self.gather("the exported PPE", |_, r| match r {
            Report::Exported { exports, pairs } => Some((exports, pairs)),
            _ => None,
        })?;
        let mut controls = Vec::with_capacity(n);
        // This node's solver ranks; the other nodes' leaders start theirs.
        for (k, (e, _)) in exported.iter().enumerate().take(self.mine.end).skip(1) {
            let ctl = SharedBuf::<u32>::new(control::LEN)?;
            let msg = StartUp {
                exports: (**e).clone(),
                control: ctl.export(),
                signals: SignalTo::Process(std::process::id()),
                metrics: self.dir.path.join("metrics.json"),
            };
            self.world
                .process_at_rank(k as i32)
                .send(&msg.to_bytes()[..]);
            controls.push(ctl);
        }
        let controls = Arc::new(controls);
        let e0 = &exported[0].0;
        // Partition 0's GPU context, current on MT while it opens and copies CUDA buffers.
        let gpu = exports::gpu_for(e0)?;
        let (lib, mut solver, io) =
            exports::open_solver(self.world, e0, gpu.as_deref(), &p.solver)?;
        // What this run uses, said once (and kept in metrics.json).
        let uses = Uses::now(p, self.plan.backend, self.opts.backend, gpu.as_deref(), n)
            .on_nodes(self.opts.nodes.as_deref().map(|j| &j.nodes));
        eprintln!("eisph: {}", uses.line());
        // The AMG set-up comes after the workers free their exported rows (the paper's
        // Fig. 13 order), or before (`solver.free_exported = after_setup`). MT reads
        // partition 0's GPU (the whole device: every process on it) at its checkpoints.
        let early_free = p.solver.free_exported == crate::profile::FreeExported::BeforeSetup;
        if !early_free {
            exports::set_up(&mut solver, gpu.as_deref())?;
        }
        let owned = e0.rows as usize;
        let ppe_rows: usize = exported.iter().map(|(e, _)| e.rows as usize).sum();
        let ppe_nnz: usize = exported.iter().map(|(e, _)| e.nnz as usize).sum();
        let pairs: usize = exported.iter().map(|(_, p)| *p).sum();
        drop(exported);
        // Every rank has closed its PPE mappings: the workers may free them.
        self.world.barrier();
        self.broadcast(Command::FreePpe)?;
        let initial = |c: &Self, what| {
            c.gather(what, |_, r| match r {
                Report::Ready { umax, .. } => Some(umax),
                _ => None,
            })
        };
        // With the SPH buffers on the host during the set-up, the workers report them
        // parked now and their initial fields after the set-up.
        let mut ready = if self.plan.parks {
            self.gather("the freed PPE and the parked SPH state", |_, r| {
                matches!(r, Report::Parked).then_some(())
            })?;
            Vec::new()
        } else {
            initial(self, "the freed PPE and the initial fields")?
        };
        // Every worker has freed its exported rows: the solver ranks may set up.
        self.world.barrier();
        if early_free {
            exports::set_up(&mut solver, gpu.as_deref())?;
        }
        if self.plan.parks {
            self.broadcast(Command::Restore)?;
            ready = initial(self, "the restored SPH state and the initial fields")?;
        }
        let setup_seconds = self.t0.elapsed().as_secs_f64();
        memory::checkpoint(
            stage::START_MAIN_LOOP,
            gpu.as_deref().and_then(Gpu::used_bytes),
        );
        Ok((
            Solve0 {
                solver,
                io: Some(io),
                guess: super::guess::Guess::new(p.solver.initial_guess, gpu.clone()),
                owned,
                watch: super::watch::Watch::new(
                    controls.clone(),
                    1,
                    self.opts.terminate.clone(),
                    self.opts.rank_timeout,
                    Some(self.dir.path.join("metrics.json")),
                ),
                controls,
                _lib: lib,
                gpu,
            },
            Started {
                uses,
                setup_seconds,
                ppe_rows,
                ppe_nnz,
                pairs,
                ready,
            },
        ))
    }

    /// The core's fields of every partition, in global numbering: as they are, or
    /// (`good`) the state kept at the start of the last step.
    pub(super) fn gather_fields(&self, good: bool) -> Result<([Vec<f64>; D], Vec<f64>), RunError> {
        self.broadcast(Command::Gather { good })?;
        let parts = self.gather("the fields", |_, r| match r {
            Report::Fields { u, p } => Some((u, p)),
            _ => None,
        })?;
        let n = self.lat.len();
        let mut u: [Vec<f64>; D] = std::array::from_fn(|_| Vec::with_capacity(n));
        let mut pr = Vec::with_capacity(n);
        for (uk, pk) in parts {
            for a in 0..D {
                u[a].extend_from_slice(&uk[a]);
            }
            pr.extend_from_slice(&pk);
        }
        Ok((u, pr))
    }

    /// Write the fields (now, or the kept ones: `good`) and the history up to `len` steps
    /// as a checkpoint into `file`.
    fn save(
        &self,
        file: &str,
        good: bool,
        step: u64,
        t: f64,
        h: &History,
        len: usize,
    ) -> Result<(), RunError> {
        let (u, pr) = self.gather_fields(good)?;
        let c = Checkpoint {
            step,
            time: t,
            wall_seconds: self.wall_before + self.t0.elapsed().as_secs_f64(),
            cells: self.lat.cells.iter().map(|&c| c as u64).collect(),
            layers: self.lat.layers as u64,
            fixed: self.fixed.clone(),
            u: u.to_vec(),
            p: pr,
            dt: h.dts[..len].to_vec(),
            iterations: h.its[..len].to_vec(),
            residual: h.res[..len].to_vec(),
        };
        self.dir.write(file, &c.to_bytes())
    }

    /// A periodic (or signalled) checkpoint: the newest is checkpoint.bin, the ones before
    /// it kept as checkpoint-<step>.bin up to output.checkpoints_kept in all.
    pub(super) fn save_periodic(&self, h: &History) -> Result<(), RunError> {
        checkpoint::rotate(self.dir, self.p.output.checkpoints_kept as usize)?;
        self.save(checkpoint::FILE, false, h.step, h.t, h, h.dts.len())
    }

    /// A failure after which the last good state is written to its own file first (the
    /// periodic checkpoints stay as they are); the error then says where and what to do.
    pub(super) fn keep_last_good(&self, e: RunError, kept: Option<Kept>, h: &History) -> RunError {
        let Some(k) = kept.filter(|_| self.plan.keep_last_good) else {
            return e;
        };
        let file = checkpoint::LAST_GOOD;
        match self.save(file, true, k.step, k.t, h, k.len) {
            Ok(()) => RunError::KeptState {
                advice: advice(self.p, &e, &self.dir.path, k.umax),
                source: Box::new(e),
                step: k.step,
                time: k.t,
                umax: k.umax,
                file: self.dir.path.join(file).display().to_string(),
            },
            // The original failure is what the user must see; the save's failure is logged.
            Err(w) => {
                tracing::error!("the last good state could not be written: {w}");
                e
            }
        }
    }

    /// The VTK files of `step` at t (once a time), and the series file.
    pub(super) fn write_vtk(
        &self,
        step: u64,
        t: f64,
        series: &mut Vec<(f64, String)>,
    ) -> Result<(), RunError> {
        if self.p.output.vtk_interval_steps.is_none() || series.last().is_some_and(|e| e.0 == t) {
            return Ok(());
        }
        // The other nodes' workers write their pieces through handles without the lock:
        // listed in the manifest here, before they are written.
        if !self.leaders.is_empty() {
            for k in (0..self.n()).filter(|k| !self.mine.contains(k)) {
                self.dir
                    .record(&format!("vtk/{}", output::vtk::piece_name(step, k)))?;
            }
        }
        self.broadcast(Command::Vtk { step })?;
        let pieces = self.gather("the VTK pieces", |_, r| match r {
            Report::VtkWritten(f) => Some(f),
            _ => None,
        })?;
        let name = format!("step{step:07}.pvtu");
        self.dir.write(
            &format!("vtk/{name}"),
            output::vtk::pvtu(&pieces).as_bytes(),
        )?;
        series.push((t, format!("vtk/{name}")));
        self.dir
            .write("eisph.pvd", output::vtk::pvd(series).as_bytes())
    }
}

/// Ring solver rank k's control block with a command.
pub(super) fn ring(ctl: &SharedBuf<u32>, command: u32, step: u64) {
    use std::sync::atomic::Ordering::Release;
    ctl.word(control::COMMAND).store(command, Release);
    ctl.word(control::STEP_LO).store(step as u32, Release);
    ctl.word(control::STEP_HI)
        .store((step >> 32) as u32, Release);
    Doorbell::of_buf(ctl).ring();
}
