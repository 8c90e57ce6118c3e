//! Cross-field checks of a parsed profile. Each failure names the field it blames.

use super::{Case, Profile, ProfileError};

fn err(path: &str, reason: impl Into<String>) -> Result<(), ProfileError> {
    Err(ProfileError::new(path, reason))
}

fn positive(path: &str, v: f64) -> Result<(), ProfileError> {
    if !(v.is_finite() && v > 0.0) {
        return err(path, format!("must be a finite number > 0, got {v}"));
    }
    Ok(())
}

fn vector_len(path: &str, v: &[f64], dim: usize) -> Result<(), ProfileError> {
    if v.len() != dim {
        return err(
            path,
            format!(
                "has {} components but the case is {dim}D (`dimensions` = {dim})",
                v.len()
            ),
        );
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return err(path, format!("components must be finite, got {x}"));
    }
    Ok(())
}

/// Every check that needs more than one field, or a range.
pub fn check(p: &Profile) -> Result<(), ProfileError> {
    if p.name.is_empty()
        || p.name.starts_with('.')
        || !p
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
    {
        return err(
            "name",
            format!(
                "must be letters, digits, '-', '_' or '.', not starting with '.' (it names the \
                 run directory), got {:?}",
                p.name
            ),
        );
    }
    let dim = p.dimensions;
    if dim != 2 && dim != 3 {
        return err("dimensions", format!("must be 2 or 3, got {dim}"));
    }
    match &p.case {
        Case::TaylorGreen { wavenumber, .. } => {
            if dim != 2 {
                return err(
                    "case.type",
                    "taylor_green is a 2D case: set `dimensions` to 2",
                );
            }
            positive("case.wavenumber", *wavenumber)?;
        }
        Case::Antuono {
            wavenumber,
            phase_r,
            ..
        } => {
            if dim != 3 {
                return err("case.type", "antuono is a 3D case: set `dimensions` to 3");
            }
            positive("case.wavenumber", *wavenumber)?;
            if !phase_r.is_finite() {
                return err("case.phase_r", "must be finite");
            }
        }
        Case::LidDrivenCavity { lid_speed, .. } => {
            positive("case.lid_speed", *lid_speed)?;
            if p.pressure.pin.is_none() && !p.pressure.allow_singular {
                return err(
                    "pressure.pin",
                    "every wall of the cavity is Neumann, so the pressure is defined only up to a \
                     constant and the PPE is singular: pin one particle (e.g. [0, 0.5] in 2D, \
                     [0, 0.5, 0] in 3D), or set pressure.allow_singular to run it anyway",
                );
            }
        }
    }
    vector_len("domain.length", &p.domain.length, dim)?;
    for (a, &l) in p.domain.length.iter().enumerate() {
        positive(&format!("domain.length[{a}]"), l)?;
    }
    let dp = p.particles.dp;
    positive("particles.dp", dp)?;
    let hr = p.particles.h_over_dp;
    if !(hr.is_finite() && hr >= 1.0) {
        return err(
            "particles.h_over_dp",
            format!("must be ≥ 1 (the kernel support must reach the next particles), got {hr}"),
        );
    }
    if hr > 4.0 {
        return err(
            "particles.h_over_dp",
            format!("must be ≤ 4 (wider supports cost memory for no gain here), got {hr}"),
        );
    }
    for (a, &l) in p.domain.length.iter().enumerate() {
        let n = l / dp;
        if (n - n.round()).abs() > 1e-6 * n.max(1.0) {
            return err(
                "particles.dp",
                format!(
                    "domain.length[{a}] = {l} is not a whole number of spacings ({n:.6} dp): \
                     walls must lie on the lattice"
                ),
            );
        }
    }
    let layers = p.dummy_layers();
    if (layers as f64) * dp < 2.0 * p.h() * (1.0 - 1e-12) {
        return err(
            "particles.dummy_layers",
            format!(
                "{layers} layers of dp = {dp} are {:.6} thick, thinner than the kernel support \
                 2h = {:.6}: need at least {}",
                layers as f64 * dp,
                2.0 * p.h(),
                (2.0 * hr - 1e-9).ceil()
            ),
        );
    }
    let cells = p.cells();
    let min_cells = 2 * layers + 1;
    if let Some(a) = cells.iter().position(|&n| n < min_cells) {
        return err(
            "particles.dp",
            format!(
                "too coarse: domain.length[{a}] holds {} spacings, fewer than {min_cells} \
                 (each dummy needs its mirror particle inside the domain)",
                cells[a]
            ),
        );
    }
    let total: f64 = cells.iter().map(|&n| (n + 1 + 2 * layers) as f64).product();
    if total > u32::MAX as f64 / 2.0 {
        return err(
            "particles.dp",
            format!("{total:.3e} particles exceed the 32-bit global numbering"),
        );
    }
    positive("fluid.density", p.fluid.density)?;
    positive("fluid.reynolds", p.fluid.reynolds)?;
    if let Some(g) = &p.fluid.body_force {
        vector_len("fluid.body_force", g, dim)?;
    }
    positive("time.end_time", p.time.end_time)?;
    positive("time.dt_factor", p.time.dt_factor)?;
    positive("time.viscous_dt_factor", p.time.viscous_dt_factor)?;
    positive("time.max_velocity", p.time.max_velocity)?;
    if let Some(s) = p.time.steady_tolerance {
        positive("time.steady_tolerance", s)?;
    }
    if p.time.max_steps == Some(0) {
        return err("time.max_steps", "must be ≥ 1");
    }
    if let Some(pin) = &p.pressure.pin {
        vector_len("pressure.pin", pin, dim)?;
        for (a, (&x, &l)) in pin.iter().zip(&p.domain.length).enumerate() {
            if !(0.0..=l).contains(&x) {
                return err(
                    &format!("pressure.pin[{a}]"),
                    format!("{x} lies outside the domain [0, {l}]"),
                );
            }
        }
    }
    if !p.pressure.pin_value.is_finite() {
        return err("pressure.pin_value", "must be finite");
    }
    let s = &p.solver;
    if s.restart == 0 {
        return err("solver.restart", "must be ≥ 1");
    }
    if !(s.tolerance > 0.0 && s.tolerance < 1.0) {
        return err(
            "solver.tolerance",
            format!("must lie in (0, 1), got {}", s.tolerance),
        );
    }
    if s.max_iterations == 0 {
        return err("solver.max_iterations", "must be ≥ 1");
    }
    if s.fixed_iterations == Some(0) {
        return err("solver.fixed_iterations", "must be ≥ 1");
    }
    let a = &s.amg;
    if a.sweeps == 0 {
        return err("solver.amg.sweeps", "must be ≥ 1");
    }
    if a.max_levels < 2 {
        return err("solver.amg.max_levels", "must be ≥ 2");
    }
    if !(a.strong_threshold > 0.0 && a.strong_threshold < 1.0) {
        return err(
            "solver.amg.strong_threshold",
            format!("must lie in (0, 1), got {}", a.strong_threshold),
        );
    }
    if !(a.trunc_factor >= 0.0 && a.trunc_factor < 1.0) {
        return err(
            "solver.amg.trunc_factor",
            format!("must lie in [0, 1), got {}", a.trunc_factor),
        );
    }
    if a.relax_order.is_some_and(|o| o > 1) {
        return err(
            "solver.amg.relax_order",
            "must be 0 (lexicographic) or 1 (C/F)",
        );
    }
    if s.galerkin_row_blocks > 1 && s.location != crate::profile::SolverLocation::Device {
        return err(
            "solver.galerkin_row_blocks",
            "the row-block Galerkin product is in the CUDA hypre's set-up: use solver.location = device (or 0)",
        );
    }
    if s.location == crate::profile::SolverLocation::Device {
        // What hypre's BoomerAMG runs on a GPU (hypre 2.32 manual, "GPU-supported options").
        use crate::profile::{AggressiveInterpolation, Coarsening, Interpolation, Smoother};
        if a.coarsening != Coarsening::Pmis {
            return err(
                "solver.amg.coarsening",
                format!(
                    "{:?} does not run on the GPU: use pmis with solver.location = device",
                    a.coarsening
                ),
            );
        }
        if !matches!(
            a.interpolation,
            Interpolation::ExtendedI | Interpolation::Extended | Interpolation::MmExtendedI
        ) {
            return err(
                "solver.amg.interpolation",
                "classical does not run on the GPU: use extended_i, extended or mm_extended_i with solver.location = device",
            );
        }
        if a.aggressive_levels > 0
            && !matches!(
                a.aggressive_interpolation,
                AggressiveInterpolation::TwoStageExtendedMm
                    | AggressiveInterpolation::TwoStageExtendedEMm
            )
        {
            return err(
                "solver.amg.aggressive_interpolation",
                format!(
                    "{:?} does not run on the GPU: use two_stage_extended_mm or two_stage_extended_e_mm with solver.location = device",
                    a.aggressive_interpolation
                ),
            );
        }
        if a.smoother != Smoother::L1Jacobi {
            return err(
                "solver.amg.smoother",
                format!(
                    "{:?} does not run on the GPU here: use l1_jacobi with solver.location = device",
                    a.smoother
                ),
            );
        }
    }
    // Whether the lattice splits into that many partitions is the decomposition's check
    // (crate::partition), made before any work.
    if p.output.vtk_interval_steps == Some(0) {
        return err(
            "output.vtk_interval_steps",
            "must be ≥ 1 (or left out for no VTK)",
        );
    }
    if p.output.checkpoint_interval_steps == Some(0) {
        return err(
            "output.checkpoint_interval_steps",
            "must be ≥ 1 (or left out for checkpoints on SIGTERM only)",
        );
    }
    if p.partitions == Some(0) {
        return err("partitions", "must be ≥ 1");
    }
    Ok(())
}
