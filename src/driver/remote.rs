//! A solver's view of a partition's exported buffers, whichever the transport: host shared
//! memory (mapped and used in place) or CUDA IPC (device buffers: the matrix copied to the
//! host once, the RHS every step, and the pressure copied back).

use super::protocol::Exports;
use crate::backend::cuda::device::{self, Gpu};
use crate::error::RunError;
use crate::solver::{LocalRows, PpeSolver, SolveInfo};
use ipc::cuda::CudaMapping;
use ipc::host::Mapping;
use ipc::{Element, Handle, TransportKind};
use std::sync::Arc;

fn ipc_err(e: ipc::IpcError) -> RunError {
    RunError::Usage(format!("shared memory: {e}"))
}

/// The GPU whose context must be current to open a partition's CUDA handles.
pub fn gpu_for(e: &Exports) -> Result<Option<Arc<Gpu>>, RunError> {
    if e.device < 0 {
        return Ok(None);
    }
    device::Gpu::open(e.device as usize)
        .map(Some)
        .map_err(|err| RunError::Usage(err.to_string()))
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
        TransportKind::HostShm => Ok(HostArray::Mapped(Mapping::open(h, len).map_err(ipc_err)?)),
        TransportKind::CudaIpc => {
            // SAFETY: the caller holds the exporter's GPU context current (gpu_for).
            let m = unsafe { CudaMapping::<T>::open(h, len) }.map_err(ipc_err)?;
            let mut v = vec![T::default(); len as usize];
            m.read(&mut v).map_err(ipc_err)?;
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
}

impl StepIo {
    pub fn open(e: &Exports) -> Result<Self, RunError> {
        match e.rhs.transport {
            TransportKind::HostShm => Ok(StepIo::Host {
                rhs: Mapping::open(&e.rhs, e.rows).map_err(ipc_err)?,
                p: Mapping::open(&e.pressure, e.local).map_err(ipc_err)?,
            }),
            TransportKind::CudaIpc => {
                // SAFETY: the caller holds the exporter's GPU context current (gpu_for).
                let (rhs, p, rhs_ready) = unsafe {
                    (
                        CudaMapping::open(&e.rhs, e.rows).map_err(ipc_err)?,
                        CudaMapping::open(&e.pressure, e.local).map_err(ipc_err)?,
                        ipc::cuda::CudaEventMapping::open(&e.rhs_ready).map_err(ipc_err)?,
                    )
                };
                // The owned pressure is written only by this solve (the worker writes its
                // halo rows alone), so the host copy read once here stays the next guess.
                let mut p_h = vec![0.0; e.rows as usize];
                p.read(&mut p_h).map_err(ipc_err)?;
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

    /// Solve this partition's rows: the pressure in place is the initial guess and gets
    /// the solution.
    pub fn solve(
        &mut self,
        solver: &mut PpeSolver,
        owned: usize,
        step: u64,
    ) -> Result<SolveInfo, RunError> {
        match self {
            StepIo::Host { rhs, p } => Ok(solver.solve(rhs, &mut p[..owned], step)?),
            StepIo::Cuda {
                rhs,
                p,
                rhs_ready,
                rhs_h,
                p_h,
            } => {
                rhs_ready.synchronize().map_err(ipc_err)?;
                rhs.read(rhs_h).map_err(ipc_err)?;
                let info = solver.solve(rhs_h, p_h, step)?;
                p.write(p_h).map_err(ipc_err)?;
                Ok(info)
            }
        }
    }
}
