//! The Stokes flow of a corner between a sliding wall and a wall at rest (Taylor's
//! scraper; Moffatt 1964), which the uniform lid's two top corners carry at leading
//! order: the velocity is homogeneous of degree 0 in the distance r to the corner (it
//! jumps from the lid's to zero at r = 0) and the pressure of degree −1 (p ~ 1/r).
//! Botella & Peyret (1998) subtract it from the cavity's solution so that the part left
//! to the discretisation, u − u_s, takes continuous wall values; eisph does the same where
//! `case.corners = "subtracted"` (`crate::flows::Flow::singular`).
//!
//! In the corner's frame (ξ along the lid away from the corner, η along the wall at rest
//! away from the corner, θ from ξ towards η, the fluid in 0 ≤ θ ≤ π/2) the stream function
//! is ψ = r F(θ), F = A sin θ + C θ sin θ + D θ cos θ, with u_r = F′, u_θ = −F: F(0) = 0 and
//! F′(0) = s U (the lid's speed along ξ, s = ±1) on the lid, F(π/2) = F′(π/2) = 0 on the wall
//! at rest, so D = s U / (1 − π²/4), C = π D / 2, A = −π² D / 4. Then
//! u_ξ = F′ cos θ + F sin θ, u_η = F′ sin θ − F cos θ, their θ-derivatives (F″ + F)(cos θ,
//! sin θ) with F″ + F = 2C cos θ − 2D sin θ, and the pressure p = μ (2C sin θ + 2D cos θ) / r,
//! which with u satisfies the Stokes equations μ∇²u = ∇p, ∇·u = 0 (tested below).

/// One corner: its point and frame, the lid's speed along ξ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Corner {
    at: [f64; 2],
    /// Unit vectors ξ (along the lid, away from the corner) and η (along the wall at rest).
    xi: [f64; 2],
    eta: [f64; 2],
    /// D of the module doc (s U / (1 − π²/4)).
    d: f64,
}

/// The two top corners of the 2D cavity [0, L_x] × [0, L_y], lid y = L_y moving in +x at
/// speed U.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StokesCorners {
    corners: [Corner; 2],
    /// Dynamic viscosity μ = ρν.
    mu: f64,
}

impl StokesCorners {
    pub fn new(length: [f64; 2], speed: f64, mu: f64) -> Self {
        let d = |s: f64| s * speed / (1.0 - std::f64::consts::PI.powi(2) / 4.0);
        StokesCorners {
            corners: [
                // Top left: the lid moves away from it (along +ξ = +x).
                Corner {
                    at: [0.0, length[1]],
                    xi: [1.0, 0.0],
                    eta: [0.0, -1.0],
                    d: d(1.0),
                },
                // Top right: the lid moves towards it (ξ = −x).
                Corner {
                    at: [length[0], length[1]],
                    xi: [-1.0, 0.0],
                    eta: [0.0, -1.0],
                    d: d(-1.0),
                },
            ],
            mu,
        }
    }

    /// The velocity u_s at x, the gradient ∂u_s,c/∂x_d, and the pressure p_s, the sum of
    /// both corners'. At a corner point itself (r = 0) that corner adds nothing: its
    /// limit along the wall at rest, so that u − u_s is continuous there.
    pub fn at(&self, x: [f64; 2]) -> ([f64; 2], [[f64; 2]; 2], f64) {
        let mut u = [0.0; 2];
        let mut g = [[0.0; 2]; 2];
        let mut p = 0.0;
        for c in &self.corners {
            let rel = [x[0] - c.at[0], x[1] - c.at[1]];
            let xi = rel[0] * c.xi[0] + rel[1] * c.xi[1];
            let eta = rel[0] * c.eta[0] + rel[1] * c.eta[1];
            let r = xi.hypot(eta);
            if r == 0.0 {
                continue;
            }
            let th = eta.atan2(xi);
            let (s, co) = th.sin_cos();
            let (dd, cc) = (c.d, std::f64::consts::PI * c.d / 2.0);
            let aa = -std::f64::consts::PI * std::f64::consts::PI * c.d / 4.0;
            let f = aa * s + cc * th * s + dd * th * co;
            let fp = aa * co + cc * (s + th * co) + dd * (co - th * s);
            let local = [fp * co + f * s, fp * s - f * co];
            // ∂/∂ξ = −(sin θ / r) ∂/∂θ and ∂/∂η = (cos θ / r) ∂/∂θ on a degree-0 field.
            let gg = 2.0 * cc * co - 2.0 * dd * s;
            let dth = [gg * co, gg * s];
            let lg = [
                [-s / r * dth[0], co / r * dth[0]],
                [-s / r * dth[1], co / r * dth[1]],
            ];
            let e = [c.xi, c.eta];
            for a in 0..2 {
                u[a] += local[0] * e[0][a] + local[1] * e[1][a];
                for b in 0..2 {
                    for i in 0..2 {
                        for j in 0..2 {
                            g[a][b] += e[i][a] * lg[i][j] * e[j][b];
                        }
                    }
                }
            }
            p += self.mu * (2.0 * cc * s + 2.0 * dd * co) / r;
        }
        (u, g, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corners() -> StokesCorners {
        StokesCorners::new([1.0, 1.0], 1.0, 0.01)
    }

    /// Each corner's field alone (the other's zero) takes the lid's velocity along the
    /// lid and zero along the wall at rest, and nothing at the corner point.
    #[test]
    fn each_corner_takes_the_walls_values() {
        for (k, c) in corners().corners.iter().enumerate() {
            let one = StokesCorners {
                corners: [*c, Corner { d: 0.0, ..*c }],
                mu: 0.01,
            };
            for r in [1e-3, 0.1, 0.7] {
                // Along the lid: u = (1, 0) whichever way the lid meets the corner.
                let on_lid = [c.at[0] + r * c.xi[0], c.at[1] + r * c.xi[1]];
                let (u, _, _) = one.at(on_lid);
                assert!(
                    (u[0] - 1.0).abs() < 1e-12 && u[1].abs() < 1e-12,
                    "{k} {u:?}"
                );
                let on_wall = [c.at[0] + r * c.eta[0], c.at[1] + r * c.eta[1]];
                let (u, _, _) = one.at(on_wall);
                assert!(u[0].abs() < 1e-12 && u[1].abs() < 1e-12, "{k} {u:?}");
            }
            assert_eq!(one.at(c.at).0, [0.0, 0.0]);
        }
    }

    /// The gradient is that of the velocity, and u_s, p_s satisfy the Stokes equations
    /// μ∇²u = ∇p and ∇·u = 0: central differences at points inside the cavity.
    #[test]
    fn the_field_is_a_stokes_flow_with_its_gradient() {
        let s = corners();
        let h = 1e-4;
        for x in [
            [0.3, 0.8],
            [0.05, 0.97],
            [0.9, 0.9],
            [0.5, 0.2],
            [0.97, 0.55],
        ] {
            let at = |dx: f64, dy: f64| s.at([x[0] + dx, x[1] + dy]);
            let (_, g, _) = at(0.0, 0.0);
            let steps = [[h, 0.0], [0.0, h]];
            let mut lap = [0.0; 2];
            let mut gp = [0.0; 2];
            for (b, st) in steps.iter().enumerate() {
                let (up, _, pp) = at(st[0], st[1]);
                let (um, _, pm) = at(-st[0], -st[1]);
                let (u0, _, _) = at(0.0, 0.0);
                gp[b] = (pp - pm) / (2.0 * h);
                for a in 0..2 {
                    let fd = (up[a] - um[a]) / (2.0 * h);
                    let scale = g[a][b].abs().max(1.0);
                    assert!(
                        (fd - g[a][b]).abs() < 1e-5 * scale,
                        "{x:?} ∂{a}/∂{b}: {fd} vs {}",
                        g[a][b]
                    );
                    lap[a] += (up[a] - 2.0 * u0[a] + um[a]) / (h * h);
                }
            }
            let div = g[0][0] + g[1][1];
            assert!(div.abs() < 1e-9, "{x:?} div {div}");
            for a in 0..2 {
                let scale = gp[a].abs().max(1e-3);
                assert!(
                    (s.mu * lap[a] - gp[a]).abs() < 1e-4 * scale.max(s.mu * lap[a].abs()),
                    "{x:?} component {a}: μ∇²u {} against ∇p {}",
                    s.mu * lap[a],
                    gp[a]
                );
            }
        }
    }
}
