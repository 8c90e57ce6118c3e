//! The maximum-norm errors of a finished run against the exact solution, from the fields
//! gathered on rank 0 in global numbering: over the whole fluid, and over the fluid near
//! the walls (within the kernel support 2h of a wall particle), where the wall closure's
//! error lives and an L2 norm over the whole domain dilutes it.

use crate::flows::Flow;
use crate::lattice::{Kind, Lattice};

/// Relative maximum-norm errors (see [`max_norms`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaxNorms {
    pub velocity: f64,
    pub pressure: f64,
    /// None where no fluid particle is near a wall (the periodic flows).
    pub velocity_near_wall: Option<f64>,
    pub pressure_near_wall: Option<f64>,
}

/// max |u − u_e| / max |u_e| and max |(p − p̄) − (p_e − p̄_e)| / max |p_e − p̄_e| over the
/// fluid at time t (|·| the vector norm, the means over the whole fluid), and the same
/// maxima over the fluid particles within `support` of a wall particle, divided by the
/// same whole-fluid maxima of the exact field. None where the flow has no exact solution.
pub fn max_norms<const D: usize>(
    lat: &Lattice<D>,
    flow: &Flow,
    u: &[Vec<f64>; D],
    p: &[f64],
    t: f64,
    support: f64,
) -> Option<MaxNorms> {
    let reach = (support / lat.dp).ceil() as i64;
    let near = near_walls(lat, reach, support);
    let mut rows = Vec::new();
    for i in 0..lat.len() {
        if lat.kind[i] != Kind::Fluid {
            continue;
        }
        let (ue, pe) = flow.exact::<D>(&lat.x(i), t)?;
        let du = (0..D)
            .map(|a| (u[a][i] - ue[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        let nu = ue.iter().map(|v| v * v).sum::<f64>().sqrt();
        rows.push((i, du, nu, p[i], pe));
    }
    if rows.is_empty() {
        return None;
    }
    let m = rows.len() as f64;
    let (pm, em) = (
        rows.iter().map(|r| r.3).sum::<f64>() / m,
        rows.iter().map(|r| r.4).sum::<f64>() / m,
    );
    let (mut eu, mut nu, mut ep, mut np) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut wu, mut wp, mut any) = (0.0f64, 0.0f64, false);
    for &(i, du, n, pi, pe) in &rows {
        let dp = ((pi - pm) - (pe - em)).abs();
        eu = eu.max(du);
        nu = nu.max(n);
        ep = ep.max(dp);
        np = np.max((pe - em).abs());
        if near[i] {
            any = true;
            wu = wu.max(du);
            wp = wp.max(dp);
        }
    }
    Some(MaxNorms {
        velocity: eu / nu,
        pressure: ep / np,
        velocity_near_wall: any.then(|| wu / nu),
        pressure_near_wall: any.then(|| wp / np),
    })
}

/// Whether each particle lies within `support` (closer than it) of a wall particle: the
/// lattice nodes within `reach` cells of it looked up by their coordinates.
fn near_walls<const D: usize>(lat: &Lattice<D>, reach: i64, support: f64) -> Vec<bool> {
    let (lo, hi): ([i64; D], [i64; D]) = (
        [-(lat.layers as i64); D],
        std::array::from_fn(|a| (lat.cells[a] + lat.layers) as i64),
    );
    let span = (2 * reach + 1) as usize;
    let offsets = span.pow(D as u32);
    (0..lat.len())
        .map(|i| {
            if lat.kind[i] != Kind::Fluid {
                return false;
            }
            let c = lat.coords(i);
            (0..offsets).any(|k| {
                let mut r = k;
                let mut q = c;
                let mut d2 = 0.0;
                for a in 0..D {
                    let o = (r % span) as i64 - reach;
                    r /= span;
                    q[a] += o;
                    d2 += (o as f64 * lat.dp).powi(2);
                }
                (0..D).all(|a| (lo[a]..=hi[a]).contains(&q[a]))
                    && d2 < support * support * (1.0 - 1e-9)
                    && lat.kind[lat.index(q)] == Kind::Wall
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The manufactured flow's exact fields have no error; a disturbance at one particle
    /// next to a wall is the maximum of both norms, and one in the middle of the box is
    /// the whole fluid's but not the near-wall one.
    #[test]
    fn the_max_norms_find_the_worst_particle_and_where_it_is() {
        let mut flow = crate::test_support::tg_flow();
        flow.case = crate::flows::FlowKind::Manufactured { period: 1.0 };
        let lat = Lattice::<2>::new(0.05, [20, 20], 3);
        let t = 0.1;
        let exact = |i: usize| flow.exact::<2>(&lat.x(i), t).unwrap();
        let mut u: [Vec<f64>; 2] =
            std::array::from_fn(|a| (0..lat.len()).map(|i| exact(i).0[a]).collect());
        let mut p: Vec<f64> = (0..lat.len()).map(|i| exact(i).1).collect();
        let support = 2.0 * 1.5 * lat.dp;
        let m = max_norms(&lat, &flow, &u, &p, t, support).unwrap();
        assert!(m.velocity < 1e-14 && m.pressure < 1e-14, "{m:?}");
        assert_eq!(m.velocity_near_wall, Some(0.0));
        let umax = (0..lat.len())
            .filter(|&i| lat.kind[i] == Kind::Fluid)
            .map(|i| exact(i).0.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        let (wall_side, centre) = (lat.index([1, 7]), lat.index([10, 10]));
        u[0][wall_side] += 0.1;
        let m = max_norms(&lat, &flow, &u, &p, t, support).unwrap();
        assert!((m.velocity - 0.1 / umax).abs() < 1e-12, "{m:?}");
        assert_eq!(m.velocity_near_wall, Some(m.velocity));
        u[0][wall_side] -= 0.1;
        u[1][centre] += 0.2;
        p[centre] += 1.0;
        let m = max_norms(&lat, &flow, &u, &p, t, support).unwrap();
        assert!((m.velocity - 0.2 / umax).abs() < 1e-12, "{m:?}");
        assert!(m.velocity_near_wall.unwrap() < 1e-14, "{m:?}");
        assert!(m.pressure > 0.1 && m.pressure_near_wall.unwrap() < m.pressure);
        // Near means closer than the support: 3 cells at 2h = 3 dp is not near.
        let near = near_walls(&lat, 3, support);
        assert!(near[lat.index([2, 7])] && !near[lat.index([3, 7])]);
    }
}
