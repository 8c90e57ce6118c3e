//! The BoomerAMG preconditioner and the GMRES solver made and configured from the
//! profile's `solver` section: hypre's codes for each option, and the integers passed
//! through `try_from` (the profile's check bounds them far below `int`'s range).

use super::handles::{Amg, Gmres};
use super::{SolverError, SolverParams, int, result, sys};
use crate::profile::{AggressiveInterpolation, Coarsening, Cycle, Interpolation, Smoother};
use std::ptr;

/// The AMG preconditioner and GMRES of `params` on communicator `raw` (rank `rank`, for
/// the errors); GMRES calls the AMG cycle, whose set-up is [`super::PpeSolver::set_up`]'s.
pub(super) fn create(
    raw: sys::MPI_Comm,
    params: &SolverParams,
    rank: i32,
) -> Result<(Amg, Gmres), SolverError> {
    let h = |source| SolverError::Hypre { rank, source };
    let mut amg: sys::HYPRE_Solver = ptr::null_mut();
    let mut gmres: sys::HYPRE_Solver = ptr::null_mut();
    let am = &params.amg;
    let sweeps = int("solver.amg.sweeps", am.sweeps)?;
    let max_levels = int("solver.amg.max_levels", am.max_levels)?;
    let pmax = int("solver.amg.max_interp_elements", am.max_interp_elements)?;
    let agg_levels = int("solver.amg.aggressive_levels", am.aggressive_levels)?;
    let restart = int("solver.restart", params.restart)?;
    let relax_order = am
        .relax_order
        .map(|o| int("solver.amg.relax_order", o))
        .transpose()?;
    // SAFETY: the solver handles are created here and configured with scalar options.
    let (amg, gmres) = unsafe {
        result::HYPRE_BoomerAMGCreate(&mut amg).map_err(h)?;
        let amg = Amg(amg);
        result::HYPRE_BoomerAMGSetCoarsenType(amg.0, coarsen_code(am.coarsening())).map_err(h)?;
        result::HYPRE_BoomerAMGSetInterpType(amg.0, interp_code(am.interpolation())).map_err(h)?;
        result::HYPRE_BoomerAMGSetRelaxType(amg.0, relax_code(am.smoother())).map_err(h)?;
        result::HYPRE_BoomerAMGSetNumSweeps(amg.0, sweeps).map_err(h)?;
        result::HYPRE_BoomerAMGSetMaxLevels(amg.0, max_levels).map_err(h)?;
        result::HYPRE_BoomerAMGSetStrongThreshold(amg.0, am.strong_threshold).map_err(h)?;
        result::HYPRE_BoomerAMGSetPMaxElmts(amg.0, pmax).map_err(h)?;
        result::HYPRE_BoomerAMGSetTruncFactor(amg.0, am.trunc_factor).map_err(h)?;
        result::HYPRE_BoomerAMGSetCycleType(amg.0, cycle_code(am.cycle)).map_err(h)?;
        // As a preconditioner: one cycle, no tolerance.
        result::HYPRE_BoomerAMGSetMaxIter(amg.0, 1).map_err(h)?;
        result::HYPRE_BoomerAMGSetTol(amg.0, 0.0).map_err(h)?;
        result::HYPRE_BoomerAMGSetPrintLevel(amg.0, i32::from(am.print_statistics)).map_err(h)?;
        if let Some(o) = relax_order {
            result::HYPRE_BoomerAMGSetRelaxOrder(amg.0, o).map_err(h)?;
        }
        // Only where the profile says: hypre 2.32's default is 1 on the device, 0 on
        // the CPU (passing `false` by default would make a device profile without the
        // field transpose P at every restriction).
        if let Some(k) = am.keep_transpose {
            result::HYPRE_BoomerAMGSetKeepTranspose(amg.0, i32::from(k)).map_err(h)?;
        }
        if am.aggressive_levels > 0 {
            result::HYPRE_BoomerAMGSetAggNumLevels(amg.0, agg_levels).map_err(h)?;
            result::HYPRE_BoomerAMGSetAggInterpType(
                amg.0,
                agg_interp_code(am.aggressive_interpolation()),
            )
            .map_err(h)?;
        }
        result::HYPRE_ParCSRGMRESCreate(raw, &mut gmres).map_err(h)?;
        let gmres = Gmres(gmres);
        result::HYPRE_ParCSRGMRESSetKDim(gmres.0, restart).map_err(h)?;
        result::HYPRE_ParCSRGMRESSetPrintLevel(gmres.0, 0).map_err(h)?;
        result::HYPRE_ParCSRGMRESSetLogging(gmres.0, 1).map_err(h)?;
        result::HYPRE_ParCSRGMRESSetPrecond(
            gmres.0,
            // hypre's own solve, as GMRES calls it; the AMG set-up is ours to call
            // (`set_up`), before GMRES allocates its Krylov vectors.
            Some(sys::api().HYPRE_BoomerAMGSolve),
            Some(amg_set_up_already),
            amg.0,
        )
        .map_err(h)?;
        (amg, gmres)
    };
    Ok((amg, gmres))
}

/// The preconditioner set-up GMRES calls from its own set-up: nothing, as
/// [`PpeSolver::set_up`] has already set the AMG up (before GMRES's vectors exist).
pub(super) unsafe extern "C" fn amg_set_up_already(
    _solver: sys::HYPRE_Solver,
    _a: sys::HYPRE_ParCSRMatrix,
    _b: sys::HYPRE_ParVector,
    _x: sys::HYPRE_ParVector,
) -> sys::HYPRE_Int {
    0
}

pub(super) fn coarsen_code(c: Coarsening) -> i32 {
    match c {
        Coarsening::Falgout => 6,
        Coarsening::RugeStueben => 3,
        Coarsening::Pmis => 8,
        Coarsening::Hmis => 10,
    }
}
pub(super) fn interp_code(i: Interpolation) -> i32 {
    match i {
        Interpolation::Classical => 0,
        Interpolation::ExtendedI => 6,
        Interpolation::Extended => 14,
        Interpolation::MmExtendedI => 17,
    }
}
pub(super) fn agg_interp_code(i: AggressiveInterpolation) -> i32 {
    match i {
        AggressiveInterpolation::Multipass => 4,
        AggressiveInterpolation::TwoStageExtendedI => 1,
        AggressiveInterpolation::TwoStageExtendedMm => 5,
        AggressiveInterpolation::TwoStageExtendedEMm => 7,
    }
}
pub(super) fn relax_code(s: Smoother) -> i32 {
    match s {
        Smoother::SymmetricHybridGaussSeidel => 6,
        Smoother::HybridGaussSeidel => 3,
        Smoother::L1GaussSeidel => 8,
        Smoother::L1Jacobi => 18,
        Smoother::Jacobi => 0,
        Smoother::TwoStageGaussSeidel => 11,
        Smoother::TwoStageGaussSeidelTwice => 12,
        Smoother::Chebyshev => 16,
    }
}
pub(super) fn cycle_code(c: Cycle) -> i32 {
    match c {
        Cycle::V => 1,
        Cycle::W => 2,
    }
}
