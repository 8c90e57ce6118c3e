//! Step 1, eq. 8: u*_i = u_i + (ν∇²u_i − (u_i·∇)u_i) Δt, on fluid particles.
//! One pass over the neighbours gives the Laplacian (eq. 5) and the gradient (eq. 4) of
//! every component. A body-force field f(x, t) (the manufactured flow) adds f Δt; a
//! uniform body force enters in step 3 instead.

use crate::flows::Singular;
use crate::operators::Sph;

/// u*_i for fluid particle i. `singular`: the subtracted singular velocity u_s at x_i
/// and its gradient (`case.corners = "subtracted"`), where the particles carry u − u_s:
/// the convection is then (u·∇)u with u = u_i + u_s, the gradient of u_s exact; the
/// viscous and pressure terms of u_s cancel (it is a Stokes flow).
#[inline]
pub fn at<const D: usize>(
    sph: &Sph<'_, D>,
    u: &[Vec<f64>; D],
    nu: f64,
    dt: f64,
    force: Option<[f64; D]>,
    singular: Option<Singular<D>>,
    i: usize,
) -> [f64; D] {
    let ui: [f64; D] = std::array::from_fn(|a| u[a][i]);
    let mut lap = [0.0; D];
    let mut grad = [[0.0; D]; D]; // grad[c][d] = ∂u_c/∂x_d
    sph.for_each_pair(i, |j, xij, vg| {
        for c in 0..D {
            let duc = u[c][j] - ui[c];
            lap[c] -= 2.0 * vg * duc;
            let g = duc * vg;
            for d in 0..D {
                grad[c][d] += g * xij[d];
            }
        }
    });
    let a: [f64; D] = match &singular {
        Some((us, gs)) => {
            for c in 0..D {
                for d in 0..D {
                    grad[c][d] += gs[c][d];
                }
            }
            std::array::from_fn(|d| ui[d] + us[d])
        }
        None => ui,
    };
    std::array::from_fn(|c| {
        let adv: f64 = (0..D).map(|d| a[d] * grad[c][d]).sum();
        let f = force.map_or(0.0, |f| f[c]);
        ui[c] + (nu * lap[c] - adv + f) * dt
    })
}
