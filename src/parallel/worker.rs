//! A worker thread (ST<k>): owns partition k's arrays, builds its neighbour lists and PPE
//! rows, exports them, and hands them to its main loop (`worker_loop`), which runs the
//! three SPH steps of every time step with the halo exchange of Fig. 5 around each.

use super::plan::{RunPlan, pin_of};
use super::protocol::{Command, Exports, Injection, Report};
use super::worker_loop::{Failure, device_time, drive};
use crate::backend::BackendKind;
use crate::backend::cpu::CpuBackend;
use crate::backend::cuda::CudaBackend;
use crate::backend::cuda::device;
use crate::bc::Boundaries;
use crate::lattice::Lattice;
use crate::measure::memory;
use crate::measure::stage;
use crate::neighbours::Neighbours;
use crate::operators::Sph;
use crate::parallel::halo::Links;
use crate::parallel::partition::Part;
use crate::ppe::Ppe;
use crate::profile::Profile;
use crossbeam_channel::{Receiver, Sender};
use ipc::cuda::CudaExport;
use ipc::host::SharedBuf;
use tracing::info_span;

/// What a worker is given.
pub struct WorkerInput<'a, const D: usize> {
    pub profile: &'a Profile,
    /// What the run is (computed once, shared with the coordinator).
    pub plan: RunPlan<D>,
    pub global: &'a Lattice<D>,
    pub part: Part,
    /// The partition's place among its node's (its GPU: this modulo the node's count).
    pub on_node: usize,
    pub links: Links,
    pub inject: Option<Injection>,
    pub dir: &'a crate::output::RunDir,
    /// The state to start from (`--resume`), global numbering.
    pub start: Option<&'a crate::output::checkpoint::Checkpoint>,
    pub commands: Receiver<Command>,
    pub reports: Sender<(usize, Report<D>)>,
}

/// Run the worker; a failure or a panic is reported to MT as [`Report::Failed`].
pub fn run<const D: usize>(w: WorkerInput<'_, D>) {
    let k = w.part.index;
    let reports = w.reports.clone();
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| body(w)));
    let err = match r {
        Ok(Ok(())) => return,
        Ok(Err(e)) => e,
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into());
            Failure::from(format!("panicked: {msg}"))
        }
    };
    let _ = reports.send((
        k,
        Report::Failed {
            message: err.message,
            neighbour_stopped: err.neighbour_stopped,
        },
    ));
}

fn body<const D: usize>(mut w: WorkerInput<'_, D>) -> Result<(), Failure> {
    let p = w.profile;
    let part = w.part.clone();
    let k = part.index;
    let send = |r: Report<D>| {
        w.reports
            .send((k, r))
            .map_err(|_| "main thread gone".to_string())
    };
    let mut lat = {
        let _s = info_span!(stage::CREATE_PARTICLES).entered();
        w.global.restrict(&part.order(), part.owned())?
    };
    // The halo's positions come from the neighbours, once.
    w.links.exchange_positions(&mut lat)?;
    let lat = lat;
    let nb = {
        let _s = info_span!(stage::CREATE_NEIGHBOUR_LIST).entered();
        Neighbours::build(&lat, 2.0 * p.h())
    };
    memory::checkpoint(stage::CREATE_NEIGHBOUR_LIST, None);
    let sph = Sph::new(
        &lat,
        &nb,
        p.h(),
        p.operators.storage,
        p.operators.gradient_correction,
    );
    let flow = w.plan.flow;
    let bnd = Boundaries::new(&flow, &lat);
    let pin = pin_of(p, w.global)
        .filter(|(g, _)| part.core.contains(g))
        .map(|(g, v)| (g - part.core.start, v));
    let body_force = p.fluid.body_force.as_deref();
    let (mut u0, mut p0) = flow.initial_fields(&lat);
    if let Some(c) = w.start {
        for l in 0..lat.len() {
            let g = lat.global_index(l);
            for a in 0..D {
                u0[a][l] = c.u[a][g];
            }
            p0[l] = c.p[g];
        }
    }
    let t_start = w.start.map_or(0.0, |c| c.time);
    let base = |nnz: usize| Exports {
        first: part.core.start as u64,
        rows: part.owned() as u64,
        local: part.local_len() as u64,
        nnz: nnz as u64,
        device: -1,
        row_start: ipc::Handle::placeholder(),
        col: ipc::Handle::placeholder(),
        val: ipc::Handle::placeholder(),
        rhs: ipc::Handle::placeholder(),
        pressure: ipc::Handle::placeholder(),
        rhs_ready: ipc::Handle::placeholder(),
    };
    let pairs = nb.pairs();
    match w.plan.backend {
        BackendKind::Cpu => {
            let mut ppe = {
                let _s = info_span!(stage::BUILD_PPE).entered();
                Ppe::assemble(&sph, &bnd, &flow, body_force, pin)
            };
            memory::checkpoint(stage::BUILD_PPE, None);
            let nnz = ppe.nnz();
            // The rows go into shared memory for the solver rank; the assembly's copy goes.
            let (row_start, col, val) = {
                let _s = info_span!(stage::PASS_PPE_TO_SOLVER).entered();
                let r = (
                    SharedBuf::from_slice(&ppe.row_start)?,
                    SharedBuf::from_slice(&ppe.col)?,
                    SharedBuf::from_slice(&ppe.val)?,
                );
                ppe.free_matrix();
                r
            };
            memory::checkpoint(stage::PASS_PPE_TO_SOLVER, None);
            let pressure = SharedBuf::from_slice(&p0)?;
            drop(p0);
            let rhs = SharedBuf::<f64>::new(part.owned())?;
            send(Report::Exported {
                pairs,
                exports: Box::new(Exports {
                    row_start: row_start.export(),
                    col: col.export(),
                    val: val.export(),
                    rhs: rhs.export(),
                    pressure: pressure.export(),
                    ..base(nnz)
                }),
            })?;
            if !wait_for(&w.commands, Command::FreePpe, "the main loop")? {
                return Ok(());
            }
            {
                let _s = info_span!(stage::FREE_ORIGINAL_PPE).entered();
                let open = row_start.opened() + col.opened() + val.opened();
                if open > 0 {
                    return Err(still_open(open).into());
                }
                row_start.free().map_err(|e| still_open(e.opened))?;
                col.free().map_err(|e| still_open(e.opened))?;
                val.free().map_err(|e| still_open(e.opened))?;
            }
            memory::checkpoint(stage::FREE_ORIGINAL_PPE, None);
            let be = CpuBackend::new(&sph, &bnd, flow, &ppe, w.plan.g, u0, pressure, rhs);
            drive(
                be,
                &lat,
                &flow,
                w.dir,
                &mut w.links,
                &w.commands,
                &send,
                &part,
                w.inject,
                None,
                t_start,
                w.plan.keep_last_good,
            )
        }
        BackendKind::Cuda => {
            let cuda_err = |e: crate::backend::cuda::device::CudaError| format!("ST{k}: {e}");
            let count = device::device_count().map_err(cuda_err)?;
            let gpu = device::Gpu::open(w.on_node % count).map_err(cuda_err)?;
            // The host keeps the rows' layout and the boundary rows; the Laplace rows are
            // assembled on the GPU (cuda/ppe.cu), so the matrix never exists on the host.
            let (mut be, dppe) = {
                let _s = info_span!(stage::BUILD_PPE).entered();
                let (ppe, fixed) = Ppe::layout(&sph, &bnd, &flow, body_force, pin);
                let mut be =
                    CudaBackend::new(gpu.clone(), &sph, &bnd, flow, &ppe, w.plan.g, u0, p0)
                        .map_err(cuda_err)?;
                let dppe = be.assemble_ppe(&ppe, &fixed).map_err(cuda_err)?;
                device_time(&mut be)?;
                (be, dppe)
            };
            memory::checkpoint(stage::BUILD_PPE, gpu.used_bytes());
            let park = w.plan.parks;
            if park {
                let _s = info_span!(stage::PARK_SPH_STATE).entered();
                be.park().map_err(cuda_err)?;
            }
            let nnz = dppe.col.len();
            let (row_start, col, val) = (dppe.row_start, dppe.col, dppe.val);
            let pass = info_span!(stage::PASS_PPE_TO_SOLVER).entered();
            // SAFETY: each pointer is the start of a live allocation of that many elements
            // (the DevBufs above and the backend's), kept alive past every importer.
            let ex = unsafe {
                [
                    CudaExport::new::<usize>(row_start.ptr(), row_start.len()),
                    CudaExport::new::<u32>(col.ptr(), col.len()),
                    CudaExport::new::<f64>(val.ptr(), val.len()),
                    CudaExport::new::<f64>(be.rhs.ptr(), be.rhs.len()),
                    CudaExport::new::<f64>(be.p.ptr(), be.p.len()),
                ]
            };
            let rhs_ready = be.rhs_event.export();
            let [e_rs, e_col, e_val, e_rhs, e_p] = ex;
            let (e_rs, e_col, e_val, e_rhs, e_p) = (e_rs?, e_col?, e_val?, e_rhs?, e_p?);
            drop(pass);
            memory::checkpoint(stage::PASS_PPE_TO_SOLVER, gpu.used_bytes());
            send(Report::Exported {
                pairs,
                exports: Box::new(Exports {
                    device: gpu.ordinal as i32,
                    row_start: e_rs.export(),
                    col: e_col.export(),
                    val: e_val.export(),
                    rhs: e_rhs.export(),
                    pressure: e_p.export(),
                    rhs_ready,
                    ..base(nnz)
                }),
            })?;
            if !wait_for(&w.commands, Command::FreePpe, "the main loop")? {
                return Ok(());
            }
            // With the matrix lent (`solver.assembly = in_place`) hypre's diag blocks are
            // the exported columns and values: only the row offsets go now.
            let lent = {
                let _s = info_span!(stage::FREE_ORIGINAL_PPE).entered();
                if w.plan.lends_ppe {
                    if e_rs.opened() > 0 {
                        return Err(still_open(e_rs.opened()).into());
                    }
                    drop((e_rs, row_start));
                    Some((e_col, e_val, col, val))
                } else {
                    let open = e_rs.opened() + e_col.opened() + e_val.opened();
                    if open > 0 {
                        return Err(still_open(open).into());
                    }
                    drop((e_rs, e_col, e_val));
                    drop((row_start, col, val));
                    None
                }
            };
            memory::checkpoint(stage::FREE_ORIGINAL_PPE, gpu.used_bytes());
            if park {
                send(Report::Parked)?;
                if !wait_for(&w.commands, Command::Restore, "the SPH state's restore")? {
                    return Ok(());
                }
                let _s = info_span!(stage::RESTORE_SPH_STATE).entered();
                be.restore().map_err(cuda_err)?;
            }
            let r = drive(
                be,
                &lat,
                &flow,
                w.dir,
                &mut w.links,
                &w.commands,
                &send,
                &part,
                w.inject,
                Some(&gpu),
                t_start,
                w.plan.keep_last_good,
            );
            // The right-hand side and pressure (and a lent matrix) stay exported until the
            // loop is over.
            drop((e_rhs, e_p));
            drop(lent);
            r
        }
    }
}

fn still_open(n: u32) -> String {
    format!("the PPE rows are still mapped by {n} importer(s) after the solver set-up")
}

/// Wait for the start-up command `next` (FreePpe, Restore) with `before` saying what it
/// precedes; false when told to stop instead.
fn wait_for(commands: &Receiver<Command>, next: Command, before: &str) -> Result<bool, String> {
    match commands.recv() {
        Ok(c) if c == next => Ok(true),
        Ok(Command::Stop) | Err(_) => Ok(false),
        Ok(c) => Err(format!("unexpected {c:?} before {before}")),
    }
}
