//! Raw declarations of the hypre 2.26 calls eisph uses (IJ, ParCSR, BoomerAMG, GMRES).
//!
//! Written by hand rather than with bindgen: the surface is about forty functions, the
//! types are fixed by Debian's build (32-bit `HYPRE_Int` and `HYPRE_BigInt`, double
//! `HYPRE_Real`; `HYPRE_BIGINT`, `HYPRE_MIXEDINT` and `HYPRE_SINGLE` are unset in its
//! `HYPRE_config.h`), and a bindgen pass over hypre's headers would pull in all of MPI's.
#![allow(non_camel_case_types, non_snake_case)]

use std::ffi::{c_char, c_void};

pub type HYPRE_Int = i32;
pub type HYPRE_BigInt = i32;
pub type HYPRE_Real = f64;
pub type MPI_Comm = mpi::ffi::MPI_Comm;
pub type HYPRE_IJMatrix = *mut c_void;
pub type HYPRE_IJVector = *mut c_void;
pub type HYPRE_ParCSRMatrix = *mut c_void;
pub type HYPRE_ParVector = *mut c_void;
pub type HYPRE_Solver = *mut c_void;

/// `HYPRE_PARCSR` object type.
pub const HYPRE_PARCSR: HYPRE_Int = 5555;
/// The convergence error bit (`HYPRE_ERROR_CONV`).
pub const HYPRE_ERROR_CONV: HYPRE_Int = 256;

pub type HYPRE_PtrToParSolverFcn = Option<
    unsafe extern "C" fn(
        HYPRE_Solver,
        HYPRE_ParCSRMatrix,
        HYPRE_ParVector,
        HYPRE_ParVector,
    ) -> HYPRE_Int,
>;

#[link(name = "HYPRE")]
unsafe extern "C" {
    pub fn HYPRE_Init() -> HYPRE_Int;
    pub fn HYPRE_Finalize() -> HYPRE_Int;
    pub fn HYPRE_GetError() -> HYPRE_Int;
    pub fn HYPRE_ClearAllErrors() -> HYPRE_Int;
    pub fn HYPRE_DescribeError(code: HYPRE_Int, descr: *mut c_char);

    pub fn HYPRE_IJMatrixCreate(
        comm: MPI_Comm,
        ilower: HYPRE_BigInt,
        iupper: HYPRE_BigInt,
        jlower: HYPRE_BigInt,
        jupper: HYPRE_BigInt,
        matrix: *mut HYPRE_IJMatrix,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixDestroy(matrix: HYPRE_IJMatrix) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixSetObjectType(matrix: HYPRE_IJMatrix, t: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixSetDiagOffdSizes(
        matrix: HYPRE_IJMatrix,
        diag_sizes: *const HYPRE_Int,
        offdiag_sizes: *const HYPRE_Int,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixInitialize(matrix: HYPRE_IJMatrix) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixSetValues(
        matrix: HYPRE_IJMatrix,
        nrows: HYPRE_Int,
        ncols: *mut HYPRE_Int,
        rows: *const HYPRE_BigInt,
        cols: *const HYPRE_BigInt,
        values: *const HYPRE_Real,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixAssemble(matrix: HYPRE_IJMatrix) -> HYPRE_Int;
    pub fn HYPRE_IJMatrixGetObject(matrix: HYPRE_IJMatrix, object: *mut *mut c_void) -> HYPRE_Int;

    pub fn HYPRE_IJVectorCreate(
        comm: MPI_Comm,
        jlower: HYPRE_BigInt,
        jupper: HYPRE_BigInt,
        vector: *mut HYPRE_IJVector,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJVectorDestroy(vector: HYPRE_IJVector) -> HYPRE_Int;
    pub fn HYPRE_IJVectorSetObjectType(vector: HYPRE_IJVector, t: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_IJVectorInitialize(vector: HYPRE_IJVector) -> HYPRE_Int;
    pub fn HYPRE_IJVectorSetValues(
        vector: HYPRE_IJVector,
        nvalues: HYPRE_Int,
        indices: *const HYPRE_BigInt,
        values: *const HYPRE_Real,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJVectorGetValues(
        vector: HYPRE_IJVector,
        nvalues: HYPRE_Int,
        indices: *const HYPRE_BigInt,
        values: *mut HYPRE_Real,
    ) -> HYPRE_Int;
    pub fn HYPRE_IJVectorAssemble(vector: HYPRE_IJVector) -> HYPRE_Int;
    pub fn HYPRE_IJVectorGetObject(vector: HYPRE_IJVector, object: *mut *mut c_void) -> HYPRE_Int;

    pub fn HYPRE_BoomerAMGCreate(solver: *mut HYPRE_Solver) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGDestroy(solver: HYPRE_Solver) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetup(
        solver: HYPRE_Solver,
        a: HYPRE_ParCSRMatrix,
        b: HYPRE_ParVector,
        x: HYPRE_ParVector,
    ) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSolve(
        solver: HYPRE_Solver,
        a: HYPRE_ParCSRMatrix,
        b: HYPRE_ParVector,
        x: HYPRE_ParVector,
    ) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetCoarsenType(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetInterpType(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetRelaxType(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetNumSweeps(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetMaxLevels(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetStrongThreshold(solver: HYPRE_Solver, v: HYPRE_Real) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetPMaxElmts(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetCycleType(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetMaxIter(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetTol(solver: HYPRE_Solver, v: HYPRE_Real) -> HYPRE_Int;
    pub fn HYPRE_BoomerAMGSetPrintLevel(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;

    pub fn HYPRE_ParCSRGMRESCreate(comm: MPI_Comm, solver: *mut HYPRE_Solver) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESDestroy(solver: HYPRE_Solver) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetKDim(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetTol(solver: HYPRE_Solver, v: HYPRE_Real) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetAbsoluteTol(solver: HYPRE_Solver, v: HYPRE_Real) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetMaxIter(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetPrintLevel(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetLogging(solver: HYPRE_Solver, v: HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetPrecond(
        solver: HYPRE_Solver,
        precond: HYPRE_PtrToParSolverFcn,
        precond_setup: HYPRE_PtrToParSolverFcn,
        precond_solver: HYPRE_Solver,
    ) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSetup(
        solver: HYPRE_Solver,
        a: HYPRE_ParCSRMatrix,
        b: HYPRE_ParVector,
        x: HYPRE_ParVector,
    ) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESSolve(
        solver: HYPRE_Solver,
        a: HYPRE_ParCSRMatrix,
        b: HYPRE_ParVector,
        x: HYPRE_ParVector,
    ) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESGetNumIterations(solver: HYPRE_Solver, v: *mut HYPRE_Int) -> HYPRE_Int;
    pub fn HYPRE_ParCSRGMRESGetFinalRelativeResidualNorm(
        solver: HYPRE_Solver,
        v: *mut HYPRE_Real,
    ) -> HYPRE_Int;
}
