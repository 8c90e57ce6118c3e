//! A solver's view of a partition's exported buffers, whichever the transport: host shared
//! memory (mapped and used in place) or CUDA IPC (device buffers: the matrix copied to the
//! host once, the RHS every step, and the pressure copied back).

use super::protocol::Exports;
use super::split::{device_rows, split_rows};
use crate::backend::cuda::device::{self, Gpu};
use crate::error::RunError;
use crate::measure::stage;
use crate::solver::{LocalRows, PpeSolver, SolveInfo};
use ipc::cuda::CudaMapping;
use ipc::host::Mapping;
use ipc::{Element, Handle, TransportKind};
use std::sync::Arc;

/// The GPU whose context must be current to open a partition's CUDA handles.
pub fn gpu_for(e: &Exports) -> Result<Option<Arc<Gpu>>, RunError> {
    if e.device < 0 {
        return Ok(None);
    }
    device::Gpu::open(e.device as usize)
        .map(Some)
        .map_err(|err| RunError::Internal(err.to_string()))
}

/// An array of the partition, on the host.
pub enum HostArray<T: Element> {
    Mapped(Mapping<T>),
    Copied(Vec<T>),
}

impl<T: Element> std::ops::Deref for HostArray<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match self {
            HostArray::Mapped(m) => m,
            HostArray::Copied(v) => v,
        }
    }
}

fn fetch<T: Element + Default>(h: &Handle, len: u64) -> Result<HostArray<T>, RunError> {
    match h.transport {
        TransportKind::HostShm => Ok(HostArray::Mapped(Mapping::open(h, len)?)),
        TransportKind::CudaIpc => {
            // SAFETY: the caller holds the exporter's GPU context current (gpu_for).
            let m = unsafe { CudaMapping::<T>::open(h, len) }?;
            let mut v = vec![T::default(); len as usize];
            m.read(&mut v)?;
            Ok(HostArray::Copied(v))
        }
    }
}

/// The PPE rows of a partition, on the host (closed when dropped).
pub struct Rows {
    first: usize,
    row_start: HostArray<usize>,
    col: HostArray<u32>,
    val: HostArray<f64>,
}

impl Rows {
    pub fn open(e: &Exports) -> Result<Self, RunError> {
        Ok(Rows {
            first: e.first as usize,
            row_start: fetch(&e.row_start, e.rows + 1)?,
            col: fetch(&e.col, e.nnz)?,
            val: fetch(&e.val, e.nnz)?,
        })
    }

    pub fn local_rows(&self) -> LocalRows<'_> {
        LocalRows {
            first: self.first,
            row_start: &self.row_start,
            col: &self.col,
            val: &self.val,
        }
    }
}

/// hypre, the solver and the per-step buffers of partition `e`, as the profile's
/// `solver.location` says: on the host (the rows copied or mapped to the host), or on the
/// device (a CUDA hypre on the partition's GPU, `gpu`; `solver.assembly` says how hypre
/// gets the rows). Rows not kept by hypre are closed when this returns. The solver holds
/// its copy of the matrix; its AMG set-up is the caller's next step
/// ([`PpeSolver::set_up`]), after the exported rows are freed or not
/// (`solver.free_exported`).
pub fn open_solver<C>(
    world: &C,
    e: &Exports,
    gpu: Option<&Gpu>,
    params: &crate::solver::SolverParams,
) -> Result<(Arc<crate::solver::HypreLibrary>, PpeSolver, StepIo), RunError>
where
    C: mpi::topology::Communicator + mpi::raw::AsRaw<Raw = crate::solver::sys::MPI_Comm>,
{
    use crate::profile::{Assembly, SolverLocation};
    match (params.location(), gpu) {
        (SolverLocation::Host, _) => {
            let lib = crate::solver::HypreLibrary::init()?;
            let solver = {
                let _s = tracing::info_span!(stage::COPY_PPE_TO_SOLVER).entered();
                let rows = Rows::open(e)?;
                PpeSolver::build(
                    Arc::clone(&lib),
                    world,
                    crate::solver::Rows::Host(rows.local_rows()),
                    params,
                )?
            };
            Ok((lib, solver, StepIo::open(e, false)?))
        }
        (SolverLocation::Device, Some(g)) => {
            let lib = crate::solver::HypreLibrary::init_on(Some(g.ordinal))?;
            let io = StepIo::open(e, true)?;
            let solver = {
                let _s = tracing::info_span!(stage::COPY_PPE_TO_SOLVER).entered();
                let (rows, csr) = match params.assembly {
                    Assembly::Ij => {
                        let (r, csr) = device_rows(e, g)?;
                        (crate::solver::Rows::Device(r), csr)
                    }
                    Assembly::Direct | Assembly::InPlace => {
                        let in_place = params.assembly == Assembly::InPlace;
                        // hypre's vectors are made over the exported RHS and pressure.
                        let lent = match &io {
                            StepIo::Device { rhs, p, .. } => {
                                Some((rhs.dptr() as *mut f64, p.dptr() as *mut f64))
                            }
                            _ => None,
                        };
                        let (r, csr) = split_rows(e, g, in_place, lent)?;
                        (crate::solver::Rows::Split(r), csr)
                    }
                };
                let s = PpeSolver::build(Arc::clone(&lib), world, rows, params)?;
                drop(csr);
                s
            };
            Ok((lib, solver, io))
        }
        (SolverLocation::Device, None) => Err(RunError::Internal(
            "solver.location = device needs the PPE on a GPU: run with --backend cuda".into(),
        )),
    }
}

/// The AMG set-up of `solver` (the Set Up Solver stage) and its Fig. 13 checkpoint, with
/// the device memory in use on `gpu` where one is bound and read.
pub fn set_up(solver: &mut PpeSolver, gpu: Option<&Gpu>) -> Result<(), RunError> {
    {
        let _s = tracing::info_span!(stage::SET_UP_SOLVER).entered();
        solver.set_up()?;
    }
    crate::measure::memory::checkpoint(stage::SET_UP_SOLVER, gpu.and_then(Gpu::used_bytes));
    Ok(())
}

/// The right-hand side and pressure of a partition, for every step's solve.
pub enum StepIo {
    Host {
        rhs: Mapping<f64>,
        p: Mapping<f64>,
    },
    Cuda {
        rhs: CudaMapping<f64>,
        p: CudaMapping<f64>,
        /// Recorded by the worker after Set RHS: waited on before the RHS is read.
        rhs_ready: ipc::cuda::CudaEventMapping,
        rhs_h: Vec<f64>,
        p_h: Vec<f64>,
    },
    /// A CUDA hypre reads the RHS and writes the pressure in device memory.
    Device {
        rhs: CudaMapping<f64>,
        p: CudaMapping<f64>,
        rhs_ready: ipc::cuda::CudaEventMapping,
    },
}

impl StepIo {
    /// Open the RHS and pressure; `on_device`: for a CUDA hypre (no host copies).
    /// (`on_device` comes only with CUDA IPC handles: the PPE is on a GPU.)
    pub fn open(e: &Exports, on_device: bool) -> Result<Self, RunError> {
        match e.rhs.transport {
            TransportKind::HostShm => Ok(StepIo::Host {
                rhs: Mapping::open(&e.rhs, e.rows)?,
                p: Mapping::open(&e.pressure, e.local)?,
            }),
            TransportKind::CudaIpc => {
                // SAFETY: the caller holds the exporter's GPU context current (gpu_for).
                let (rhs, p, rhs_ready) = unsafe {
                    (
                        CudaMapping::open(&e.rhs, e.rows)?,
                        CudaMapping::open(&e.pressure, e.local)?,
                        ipc::cuda::CudaEventMapping::open(&e.rhs_ready)?,
                    )
                };
                if on_device {
                    return Ok(StepIo::Device { rhs, p, rhs_ready });
                }
                // The owned pressure is written only by this solve (the worker writes its
                // halo rows alone), so the host copy read once here stays the next guess.
                let mut p_h = vec![0.0; e.rows as usize];
                p.read(&mut p_h)?;
                Ok(StepIo::Cuda {
                    rhs,
                    p,
                    rhs_ready,
                    rhs_h: vec![0.0; e.rows as usize],
                    p_h,
                })
            }
        }
    }

    /// Solve this partition's rows: the pressure in place, made into the initial guess by
    /// `guess`, gets the solution.
    pub fn solve(
        &mut self,
        solver: &mut PpeSolver,
        owned: usize,
        step: u64,
        guess: &mut super::guess::Guess,
    ) -> Result<SolveInfo, RunError> {
        match self {
            StepIo::Host { rhs, p } => {
                guess.host(&mut p[..owned]);
                Ok(solver.solve(rhs, &mut p[..owned], step)?)
            }
            StepIo::Cuda {
                rhs,
                p,
                rhs_ready,
                rhs_h,
                p_h,
            } => {
                rhs_ready.synchronize()?;
                rhs.read(rhs_h)?;
                guess.host(p_h);
                let info = solver.solve(rhs_h, p_h, step)?;
                p.write(p_h)?;
                Ok(info)
            }
            StepIo::Device { rhs, p, rhs_ready } => {
                rhs_ready.synchronize()?;
                // SAFETY: p holds this rank's owned rows (and its halo) on hypre's GPU; the
                // worker does not write them while the solve is pending.
                unsafe { guess.device(p.dptr(), owned) }
                    .map_err(|e| RunError::Internal(e.to_string()))?;
                // SAFETY: rhs holds the owned rows and p every local particle, on the GPU
                // hypre runs on; the worker waits (PressureReady) while hypre writes.
                let info = unsafe {
                    solver.solve_device(rhs.dptr() as *const f64, p.dptr() as *mut f64, step)?
                };
                // The pressure is complete before the barrier that lets the worker read it.
                device::synchronize().map_err(|e| RunError::Internal(e.to_string()))?;
                Ok(info)
            }
        }
    }
}
