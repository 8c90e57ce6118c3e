//! Step 2's right-hand side, eq. 9: (1/Δt) ∇·u*_i on rows that solve the PPE, the boundary
//! value on the others; each scaled like its row (see [`crate::ppe`]).

use crate::flows::Flow;
use crate::operators::Sph;
use crate::ppe::RowKind;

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
    }
}
