//! The PPE solver: hypre's GMRES preconditioned by BoomerAMG, on an MPI communicator.
//!
//! Three layers, as cudarc does: [`sys`] (raw declarations), [`result`] (each call's
//! error code checked) and this module's RAII types, whose `Drop` never panics. Each rank
//! owns a contiguous block of global rows. The AMG hierarchy is built once, in
//! [`PpeSolver::new`]; [`PpeSolver::solve`] runs GMRES with the previous pressure as
//! initial guess and returns [`SolveInfo`] or a [`SolverError`] carrying the numbers.

mod amg;
mod assembly;
mod handles;
pub mod result;
mod rows;
pub mod sys;

use handles::{Amg, DeviceIndex, Gmres, IjVector, LentVector, Matrix, Vectors, initialize};
pub use rows::{DeviceRows, FillBlocks, ParCsrArrays, Rows, SplitRows};

use crate::profile::SolverOptions;
use mpi::raw::AsRaw;
use mpi::topology::Communicator;
use result::HypreError;
use std::ffi::c_void;
use std::ptr;
use std::sync::Arc;
use thiserror::Error;

/// Solver parameters: the profile's `solver` section.
pub type SolverParams = SolverOptions;

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveInfo {
    pub iterations: u32,
    /// Final relative residual ‖r‖/‖b‖.
    pub residual: f64,
}

/// Why a solve failed.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SolverError {
    #[error("rank {rank}: {source}")]
    Hypre {
        rank: i32,
        #[source]
        source: HypreError,
    },
    #[error(
        "rank {rank}, step {step}: the PPE solve did not converge: relative residual {residual:.3e} \
         after {iterations} iterations (tolerance {tolerance:.1e})"
    )]
    NotConverged {
        rank: i32,
        step: u64,
        iterations: u32,
        residual: f64,
        tolerance: f64,
    },
    #[error(
        "rank {rank}, step {step}: the PPE solve gave a non-finite pressure (relative residual {residual:.3e})"
    )]
    NonFinite { rank: i32, step: u64, residual: f64 },
    #[error(
        "rank {rank}, step {step}: blow-up: the right-hand side or the pressure guess is not \
         finite, or so large that its norm is not (u* has blown up); the solve was not started"
    )]
    NonFiniteRhs { rank: i32, step: u64 },
    /// A setting that does not fit hypre's `int` (the profile's check bounds every one far
    /// below; this is the conversion's own guard).
    #[error("{field} = {value} does not fit hypre's 32-bit int")]
    Setting { field: &'static str, value: u64 },
    /// `solver.tolerance = "auto"` given to a solver: a run resolves it to a number first
    /// (`crate::parallel::resolve_profile`).
    #[error("solver.tolerance = \"auto\" was not resolved to a number before the solver was built")]
    UnresolvedTolerance,
}

/// A profile integer as hypre's `int`, or the error naming its field.
fn int(field: &'static str, v: u32) -> Result<i32, SolverError> {
    i32::try_from(v).map_err(|_| SolverError::Setting {
        field,
        value: v.into(),
    })
}

/// hypre's library state: `HYPRE_Init` on creation, `HYPRE_Finalize` when the last user
/// (every solver holds one) is dropped. Create after MPI is initialised.
pub struct HypreLibrary(());

impl HypreLibrary {
    /// Load hypre for a host solve (`sys::load`: `$EISPH_HYPRE` or the system's libHYPRE)
    /// and initialise it.
    pub fn init() -> Result<Arc<Self>, HypreError> {
        Self::init_on(None)
    }

    /// As [`HypreLibrary::init`]; with `Some(gpu)`, for solves in device memory on that GPU:
    /// hypre must be a CUDA build (else a clear error), its runtime is pointed at the GPU
    /// before `HYPRE_Init`, and its memory location and execution policy are the device.
    pub fn init_on(gpu: Option<usize>) -> Result<Arc<Self>, HypreError> {
        let fail = HypreError::local;
        let api = sys::load(gpu.is_some()).map_err(|m| fail("loading libHYPRE", m))?;
        tracing::debug!("hypre from {}", api.path);
        if let Some(g) = gpu {
            api.cuda_set_device(g as i32)
                .map_err(|m| fail("cudaSetDevice", m))?;
        }
        // SAFETY: called once MPI is initialised; no arguments.
        unsafe { result::HYPRE_Init() }?;
        // Said either way: a CUDA hypre defaults to the device, and the host path passes
        // host arrays.
        let (mem, exec) = match gpu {
            Some(_) => (sys::HYPRE_MEMORY_DEVICE, sys::HYPRE_EXEC_DEVICE),
            None => (sys::HYPRE_MEMORY_HOST, sys::HYPRE_EXEC_HOST),
        };
        // SAFETY: scalar settings, after HYPRE_Init.
        unsafe {
            result::HYPRE_SetMemoryLocation(mem)?;
            result::HYPRE_SetExecutionPolicy(exec)?;
        }
        Ok(Arc::new(HypreLibrary(())))
    }
}

impl Drop for HypreLibrary {
    fn drop(&mut self) {
        // SAFETY: every hypre object holds an Arc to this value, so none is alive now.
        if let Err(e) = unsafe { result::HYPRE_Finalize() } {
            tracing::warn!("{e}");
        }
    }
}

pub use crate::ppe::LocalRows;

/// GMRES + BoomerAMG over the PPE rows of one rank. Field order = drop order: the
/// solvers go before the matrix and vectors they reference, and hypre last.
pub struct PpeSolver {
    gmres: Gmres,
    amg: Amg,
    a: Matrix,
    v: Vectors,
    _lib: Arc<HypreLibrary>,
    rank: i32,
    first: i32,
    indices: Vec<i32>,
    /// The device row indices (a CUDA hypre): they serve the vectors.
    device: Option<DeviceIndex>,
    /// Whether the AMG hierarchy is built ([`PpeSolver::set_up`]).
    set_up: bool,
    params: SolverParams,
    /// The relative tolerance, `params.tolerance` resolved.
    tolerance: f64,
    /// The solver's own copy of the communicator (the right-hand side check).
    comm: mpi::topology::SimpleCommunicator,
}

impl PpeSolver {
    /// Build the distributed matrix from this rank's rows and set up AMG once.
    pub fn new<C: Communicator + AsRaw<Raw = sys::MPI_Comm>>(
        lib: Arc<HypreLibrary>,
        comm: &C,
        rows: LocalRows<'_>,
        params: &SolverParams,
    ) -> Result<Self, SolverError> {
        let mut s = Self::build(lib, comm, Rows::Host(rows), params)?;
        s.set_up()?;
        Ok(s)
    }

    /// Vectors, AMG and GMRES over the assembled matrix; AMG set up once.
    fn finish<C: Communicator + AsRaw<Raw = sys::MPI_Comm>>(
        lib: Arc<HypreLibrary>,
        comm: &C,
        a: Matrix,
        (first, last): (i32, i32),
        device: Option<DeviceIndex>,
        lent: Option<(*mut f64, *mut f64)>,
        params: &SolverParams,
    ) -> Result<Self, SolverError> {
        let rank = comm.rank();
        let h = |source| SolverError::Hypre { rank, source };
        let tolerance = params
            .tolerance
            .relative()
            .ok_or(SolverError::UnresolvedTolerance)?;
        let raw = comm.as_raw();
        let on_device = device.is_some();
        let new_vector = || -> Result<IjVector, HypreError> {
            let mut v: sys::HYPRE_IJVector = ptr::null_mut();
            // SAFETY: `v` receives a new vector handle over this rank's rows.
            unsafe {
                result::HYPRE_IJVectorCreate(raw, first, last, &mut v)?;
                let v = IjVector(v);
                result::HYPRE_IJVectorSetObjectType(v.0, sys::HYPRE_PARCSR)?;
                initialize(&v, on_device)?;
                result::HYPRE_IJVectorAssemble(v.0)?;
                Ok(v)
            }
        };
        let v = match (lent, &a) {
            (Some((rb, rx)), Matrix::Par(m)) => {
                // SAFETY: a live ParCSR matrix whose head direct_matrix checked; its global
                // row count is the one direct_matrix summed over the ranks.
                let global = unsafe { (*m.0).global_num_rows };
                Vectors::Lent {
                    b: LentVector::new(raw, global, first, last, rb).map_err(h)?,
                    x: LentVector::new(raw, global, first, last, rx).map_err(h)?,
                    at: (rb.cast_const(), rx.cast_const()),
                }
            }
            // Vectors are lent only with a split matrix (Rows::Split → Matrix::Par).
            _ => Vectors::Ij {
                b: new_vector().map_err(h)?,
                x: new_vector().map_err(h)?,
            },
        };

        let (amg, gmres) = amg::create(raw, params, rank)?;
        let mut s = PpeSolver {
            gmres,
            amg,
            a,
            v,
            _lib: lib,
            rank,
            first,
            indices: if on_device {
                Vec::new()
            } else {
                (first..=last).collect()
            },
            device,
            set_up: false,
            params: params.clone(),
            tolerance,
            comm: comm.duplicate(),
        };
        s.set_iteration_mode()?;
        Ok(s)
    }

    /// Build the AMG hierarchy, then GMRES's work space, once (later calls do nothing).
    /// Collective. hypre's GMRES set-up would allocate its restart + 3 Krylov vectors
    /// first and set the preconditioner up after; here the AMG set-up runs first, so its
    /// working set (the memory peak on a GPU) does not hold those vectors as well.
    pub fn set_up(&mut self) -> Result<(), SolverError> {
        if self.set_up {
            return Ok(());
        }
        let rank = self.rank;
        let h = |source| SolverError::Hypre { rank, source };
        let (pa, pb, px) = self.objects().map_err(h)?;
        // SAFETY: the ParCSR objects belong to the live matrix and vectors of `self`, and
        // the AMG handle is the preconditioner GMRES was given (its set-up entry point is
        // `amg_set_up_already`, so GMRES does not set it up a second time).
        unsafe {
            result::HYPRE_BoomerAMGSetup(self.amg.0, pa, pb, px).map_err(h)?;
            result::HYPRE_ParCSRGMRESSetup(self.gmres.0, pa, pb, px).map_err(h)?;
        }
        self.set_up = true;
        Ok(())
    }

    fn set_iteration_mode(&mut self) -> Result<(), SolverError> {
        let (tol, maxit) = match self.params.fixed_iterations {
            Some(k) => (0.0, int("solver.fixed_iterations", k)?),
            None => (
                self.tolerance,
                int("solver.max_iterations", self.params.max_iterations)?,
            ),
        };
        let rank = self.rank;
        let h = |source| SolverError::Hypre { rank, source };
        // SAFETY: scalar options on a live solver.
        unsafe {
            result::HYPRE_ParCSRGMRESSetTol(self.gmres.0, tol).map_err(h)?;
            result::HYPRE_ParCSRGMRESSetAbsoluteTol(self.gmres.0, 0.0).map_err(h)?;
            result::HYPRE_ParCSRGMRESSetMaxIter(self.gmres.0, maxit).map_err(h)
        }
    }

    fn objects(
        &self,
    ) -> Result<
        (
            sys::HYPRE_ParCSRMatrix,
            sys::HYPRE_ParVector,
            sys::HYPRE_ParVector,
        ),
        HypreError,
    > {
        let (mut pa, mut pb, mut px): (*mut c_void, *mut c_void, *mut c_void) =
            (ptr::null_mut(), ptr::null_mut(), ptr::null_mut());
        // SAFETY: the IJ objects are assembled; each call writes one pointer.
        unsafe {
            match &self.a {
                Matrix::Ij(a) => result::HYPRE_IJMatrixGetObject(a.0, &mut pa)?,
                Matrix::Par(a) => pa = a.0.cast(),
            }
            match &self.v {
                Vectors::Ij { b, x } => {
                    result::HYPRE_IJVectorGetObject(b.0, &mut pb)?;
                    result::HYPRE_IJVectorGetObject(x.0, &mut px)?;
                }
                Vectors::Lent { b, x, .. } => (pb, px) = (b.0.cast(), x.0.cast()),
            }
        }
        Ok((pa, pb, px))
    }

    /// Rank that owns this solver.
    pub fn rank(&self) -> i32 {
        self.rank
    }

    /// First global row of this rank.
    pub fn first_row(&self) -> usize {
        self.first as usize
    }

    /// Solve with the right-hand side and the guess/solution in device memory (a CUDA
    /// hypre, built from [`DeviceRows`]): `b` and `x` hold this rank's n rows. Collective.
    ///
    /// # Safety
    /// `b` and `x` are device allocations of at least n doubles, in the context hypre
    /// runs in, not written by anyone else during the call.
    pub unsafe fn solve_device(
        &mut self,
        b: *const f64,
        x: *mut f64,
        step: u64,
    ) -> Result<SolveInfo, SolverError> {
        let rank = self.rank;
        let h = |source| SolverError::Hypre { rank, source };
        let d = self
            .device
            .as_ref()
            .expect("solve_device on a solver built from device rows");
        let (n, idx) = (d.n as i32, d.rows);
        self.set_up()?;
        let lent = match self.v {
            Vectors::Lent { at, .. } if at == (b, x.cast_const()) => true,
            Vectors::Lent { .. } => return Err(h(HypreError::local(
                "solve_device",
                "the right-hand side and pressure are not the arrays the vectors were made over"
                    .into(),
            ))),
            Vectors::Ij { .. } => false,
        };
        if !lent {
            // SAFETY: idx, b and x are device arrays of n entries (caller, DeviceRows).
            unsafe { self.set_vectors(n, idx, b, x) }.map_err(h)?;
        }
        let (pa, pb, px) = self.objects().map_err(h)?;
        // The blow-up check of the host path, from global inner products (every rank gets
        // the same answer).
        let (mut bb, mut xx) = (0.0, 0.0);
        // SAFETY: live vectors; each call writes one scalar.
        unsafe {
            result::HYPRE_ParVectorInnerProd(pb, pb, &mut bb).map_err(h)?;
            result::HYPRE_ParVectorInnerProd(px, px, &mut xx).map_err(h)?;
        }
        if !(bb.is_finite() && xx.is_finite()) {
            return Err(SolverError::NonFiniteRhs { rank, step });
        }
        // SAFETY: the objects belong to this solver's live IJ matrix and vectors.
        let solved = unsafe { result::HYPRE_ParCSRGMRESSolve(self.gmres.0, pa, pb, px) };
        let info = self.outcome(solved, step)?;
        if let Vectors::Ij { x: xv, .. } = &self.v {
            // SAFETY: idx and x hold n entries on the device.
            unsafe { result::HYPRE_IJVectorGetValues(xv.0, n, idx, x) }.map_err(h)?;
        }
        let mut xx = 0.0;
        // SAFETY: a live vector; writes one scalar.
        unsafe { result::HYPRE_ParVectorInnerProd(px, px, &mut xx) }.map_err(h)?;
        self.check_solution(info, xx.is_finite(), step)
    }

    /// The IJ vectors (a solver over lent arrays has none: an error).
    fn ij(&self) -> Result<(&IjVector, &IjVector), HypreError> {
        match &self.v {
            Vectors::Ij { b, x } => Ok((b, x)),
            Vectors::Lent { .. } => Err(HypreError::local(
                "the solver's vectors",
                "made over lent device arrays, not loaded from values".into(),
            )),
        }
    }

    /// Load the right-hand side and the guess into hypre's vectors, in the memory the
    /// solver was built for.
    ///
    /// # Safety
    /// `idx`, `b` and `x` hold n entries each, in that memory.
    unsafe fn set_vectors(
        &self,
        n: i32,
        idx: *const i32,
        b: *const f64,
        x: *const f64,
    ) -> Result<(), HypreError> {
        let on_device = self.device.is_some();
        let (bv, xv) = self.ij()?;
        for (v, values) in [(bv, b), (xv, x)] {
            // SAFETY: forwarded from the caller; the vectors span this rank's n rows.
            unsafe {
                initialize(v, on_device)?;
                result::HYPRE_IJVectorSetValues(v.0, n, idx, values)?;
                result::HYPRE_IJVectorAssemble(v.0)?;
            }
        }
        Ok(())
    }

    /// The iterations and residual of the last GMRES solve, or the error it ended with.
    fn outcome(&self, solved: Result<(), HypreError>, step: u64) -> Result<SolveInfo, SolverError> {
        let rank = self.rank;
        let h = |source| SolverError::Hypre { rank, source };
        let (mut its, mut res) = (0i32, 0f64);
        // SAFETY: each call writes one scalar.
        unsafe {
            result::HYPRE_ParCSRGMRESGetNumIterations(self.gmres.0, &mut its).map_err(h)?;
            result::HYPRE_ParCSRGMRESGetFinalRelativeResidualNorm(self.gmres.0, &mut res)
                .map_err(h)?;
        }
        let info = SolveInfo {
            iterations: its as u32,
            residual: res,
        };
        match solved {
            Ok(()) => Ok(info),
            Err(e) if e.is_convergence_only() => {
                if self.params.fixed_iterations.is_some() {
                    Ok(info)
                } else {
                    Err(SolverError::NotConverged {
                        rank,
                        step,
                        iterations: info.iterations,
                        residual: res,
                        tolerance: self.tolerance,
                    })
                }
            }
            Err(e) => Err(h(e)),
        }
    }

    /// A finite solution within the tolerance (unless the iterations are fixed).
    fn check_solution(
        &self,
        info: SolveInfo,
        finite: bool,
        step: u64,
    ) -> Result<SolveInfo, SolverError> {
        let rank = self.rank;
        let res = info.residual;
        if !res.is_finite() || !finite {
            return Err(SolverError::NonFinite {
                rank,
                step,
                residual: res,
            });
        }
        if self.params.fixed_iterations.is_none() && res > self.tolerance {
            return Err(SolverError::NotConverged {
                rank,
                step,
                iterations: info.iterations,
                residual: res,
                tolerance: self.tolerance,
            });
        }
        Ok(info)
    }

    /// Solve A x = b for this rank's rows; `x` holds the initial guess and receives the
    /// solution. Collective over the communicator.
    pub fn solve(&mut self, b: &[f64], x: &mut [f64], step: u64) -> Result<SolveInfo, SolverError> {
        let rank = self.rank;
        let h = |source| SolverError::Hypre { rank, source };
        let n = self.indices.len();
        assert_eq!(b.len(), n, "right-hand side length");
        assert_eq!(x.len(), n, "solution length");
        self.set_up()?;
        // hypre would only say "INFs and/or NaNs detected": every rank learns whether any
        // rank's right-hand side is not finite, and all stop with the same error.
        {
            use mpi::collective::{CommunicatorCollectives, SystemOperation};
            let finite = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().is_finite();
            let bad = i32::from(!(finite(b) && finite(x)));
            let mut any = 0i32;
            self.comm
                .all_reduce_into(&bad, &mut any, SystemOperation::max());
            if any != 0 {
                return Err(SolverError::NonFiniteRhs { rank, step });
            }
        }
        // SAFETY: indices, b and x hold n entries each; the vectors span these rows.
        unsafe { self.set_vectors(n as i32, self.indices.as_ptr(), b.as_ptr(), x.as_ptr()) }
            .map_err(h)?;
        let (pa, pb, px) = self.objects().map_err(h)?;
        // SAFETY: the objects belong to this solver's live IJ matrix and vectors.
        let solved = unsafe { result::HYPRE_ParCSRGMRESSolve(self.gmres.0, pa, pb, px) };
        let info = self.outcome(solved, step)?;
        let (_, xv) = self.ij().map_err(h)?;
        // SAFETY: indices and x hold n entries.
        unsafe {
            result::HYPRE_IJVectorGetValues(xv.0, n as i32, self.indices.as_ptr(), x.as_mut_ptr())
                .map_err(h)?;
        }
        self.check_solution(info, x.iter().all(|v| v.is_finite()), step)
    }
}
