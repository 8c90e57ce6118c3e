//! Step 3, eq. 10: u^{n+1}_i = u*_i − (∇p_i/ρ − g) Δt on fluid particles. The body force
//! enters with the sign of eq. 7 (the paper's eq. 10 prints it with the other sign).

use crate::operators::Sph;

/// u^{n+1}_i for fluid particle i.
#[inline]
pub fn at<const D: usize>(
    sph: &Sph<'_, D>,
    p: &[f64],
    ustar: &[Vec<f64>; D],
    rho: f64,
    g: &[f64; D],
    dt: f64,
    i: usize,
) -> [f64; D] {
    let gp = sph.gradient(i, p);
    std::array::from_fn(|a| ustar[a][i] - (gp[a] / rho - g[a]) * dt)
}
