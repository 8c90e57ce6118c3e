//! Step 2's right-hand side, eq. 9: (1/Δt) ∇·u*_i on rows that solve the PPE, the boundary
//! value on the others; each scaled like its row (see [`crate::ppe`]).

use crate::flows::Flow;
use crate::operators::Sph;
use crate::ppe::{MomentumRow, RowKind};

/// The right-hand side of row i; `value` is the row's kept scale or constant.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn at<const D: usize>(
    sph: &Sph<'_, D>,
    kind: RowKind,
    value: f64,
    flow: &Flow,
    ustar: &[Vec<f64>; D],
    dt: f64,
    t_next: f64,
    i: usize,
) -> f64 {
    match kind {
        RowKind::Laplace => value * sph.divergence(i, ustar) / dt,
        RowKind::ExactDirichlet => flow
            .exact::<D>(&sph.lat.x(i), t_next)
            .map_or(0.0, |(_, p)| p),
        RowKind::DummyDirichlet => 0.0,
        RowKind::DummyNeumann | RowKind::Pin => value,
        // The constant part; the backend adds the flow's with [`momentum`].
        RowKind::DummyMomentum => value,
    }
}

/// The flow's part of a [`RowKind::DummyMomentum`] row's right-hand side at t:
/// c ρ v·(f(x_W, t) + ν∇²u_W), the viscous term where the row asks for it, ∇²u_W the
/// SPH Laplacian (eq. 5) of the current velocity at the wall.
pub fn momentum<const D: usize>(
    sph: &Sph<'_, D>,
    row: &MomentumRow,
    flow: &Flow,
    u: &[Vec<f64>; D],
    t: f64,
) -> f64 {
    let w = row.wall as usize;
    let x = sph.lat.x(w);
    let mut acc = flow.body_force_at::<D>(&x, t).unwrap_or([0.0; D]);
    if row.viscous {
        let mut lap = [0.0; D];
        sph.for_each_pair(w, |j, _, vg| {
            for c in 0..D {
                lap[c] -= 2.0 * vg * (u[c][j] - u[c][w]);
            }
        });
        for c in 0..D {
            acc[c] += flow.nu * lap[c];
        }
    }
    let vf: f64 = (0..D).map(|a| row.v[a] * acc[a]).sum();
    row.weight * flow.rho * vf
}
