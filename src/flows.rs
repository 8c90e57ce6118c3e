//! The flows of the profiles: analytic solutions and lid profiles.
//!
//! Known typos in the paper's text, corrected here: eq. 16–18 decay as e^(−3νk²t) (the
//! paper prints k³), and eq. 10's body force enters with the sign of eq. 7.

pub mod corners;

use crate::profile::{Case, CornerTreatment, DummyVelocityMode, LidProfile, Profile, WallClosure};

/// A subtracted singular velocity u_s at a point and its gradient ∂u_s,c/∂x_d
/// ([`Flow::singular_at`]).
pub type Singular<const D: usize> = ([f64; D], [[f64; D]; D]);

/// Everything the boundary conditions and errors need to know about the case.
#[derive(Debug, Clone, Copy)]
pub struct Flow {
    pub case: FlowKind,
    /// Kinematic viscosity ν.
    pub nu: f64,
    /// Density ρ.
    pub rho: f64,
    /// First domain length (the lid profile scales x by it).
    pub length: f64,
    /// Dummy velocity rule of analytic boundaries.
    pub dummy_velocity: DummyVelocityMode,
    /// How the dummies close the walls (`operators.wall_closure`).
    pub closure: WallClosure,
    /// u* on the walls gets (Δt/ρ)∇pⁿ (`time.boundary_data = "incremental"`).
    pub incremental: bool,
    /// The cavity's corner singularity, subtracted (`case.corners = "subtracted"`): the
    /// particles carry u − u_s and p − p_s.
    pub singular: Option<corners::StokesCorners>,
}

#[derive(Debug, Clone, Copy)]
pub enum FlowKind {
    TaylorGreen {
        k: f64,
    },
    Antuono {
        k: f64,
        theta: f64,
        phi: f64,
        psi: f64,
    },
    Cavity {
        lid: LidProfile,
        speed: f64,
    },
    /// The manufactured flow of [`Case::Manufactured`], amplitude period T.
    Manufactured {
        period: f64,
    },
}

impl Flow {
    pub fn from_profile(p: &Profile) -> Self {
        let (case, dummy_velocity) = match p.case {
            Case::TaylorGreen {
                wavenumber,
                dummy_velocity,
            } => (FlowKind::TaylorGreen { k: wavenumber }, dummy_velocity),
            Case::Antuono {
                wavenumber,
                phase_r,
                dummy_velocity,
            } => {
                let psi = (phase_r / (1.0 + phase_r * phase_r).sqrt()).acos();
                (
                    FlowKind::Antuono {
                        k: wavenumber,
                        theta: psi - 5.0 * std::f64::consts::PI / 6.0,
                        phi: psi - std::f64::consts::PI / 6.0,
                        psi,
                    },
                    dummy_velocity,
                )
            }
            Case::LidDrivenCavity { lid, lid_speed, .. } => (
                FlowKind::Cavity {
                    lid,
                    speed: lid_speed,
                },
                DummyVelocityMode::Extrapolated,
            ),
            Case::Manufactured { period } => (
                FlowKind::Manufactured { period },
                DummyVelocityMode::Extrapolated,
            ),
        };
        Flow {
            case,
            nu: p.viscosity(),
            rho: p.fluid.density,
            length: p.domain.length[0],
            dummy_velocity,
            closure: p.operators.wall_closure,
            incremental: p.time.boundary_data == crate::profile::BoundaryData::Incremental,
            singular: match p.case {
                Case::LidDrivenCavity {
                    lid_speed,
                    corners: CornerTreatment::Subtracted,
                    ..
                } if p.domain.length.len() == 2 => Some(corners::StokesCorners::new(
                    [p.domain.length[0], p.domain.length[1]],
                    lid_speed,
                    p.fluid.density * p.viscosity(),
                )),
                _ => None,
            },
        }
    }

    /// Initial velocity and pressure: the analytic field at t = 0 where one exists, else rest.
    pub fn initial_fields<const D: usize>(
        &self,
        lat: &crate::lattice::Lattice<D>,
    ) -> ([Vec<f64>; D], Vec<f64>) {
        let flow = self;
        let n = lat.len();
        let mut u: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; n]);
        let mut pr = vec![0.0; n];
        if flow.has_exact() {
            for i in 0..n {
                if let Some((ue, pe)) = flow.exact::<D>(&lat.x(i), 0.0) {
                    for a in 0..D {
                        u[a][i] = ue[a];
                    }
                    pr[i] = pe;
                }
            }
        }
        (u, pr)
    }

    /// Whether the flow starts impulsively from rest (the cavity's lid): the first
    /// pressure solve is then the impulse that makes the start solenoidal, O(1/Δt), not
    /// a pressure of the flow, and the incremental boundary data leave it out.
    pub fn starts_impulsively(&self) -> bool {
        matches!(self.case, FlowKind::Cavity { .. })
    }

    /// Whether an analytic solution exists (errors are then reported).
    pub fn has_exact(&self) -> bool {
        match self.case {
            FlowKind::TaylorGreen { .. }
            | FlowKind::Antuono { .. }
            | FlowKind::Manufactured { .. } => true,
            FlowKind::Cavity { .. } => false,
        }
    }

    /// Whether the pressure is fixed absolutely (Dirichlet somewhere) rather than up to a
    /// constant; a pinned cavity is absolute only relative to the pin.
    pub fn pressure_is_absolute(&self) -> bool {
        match self.case {
            FlowKind::TaylorGreen { .. } | FlowKind::Antuono { .. } => true,
            FlowKind::Cavity { .. } | FlowKind::Manufactured { .. } => false,
        }
    }

    /// The amplitude a(t) = 1 + ½ sin(2πt/T) of the manufactured flow and its derivative.
    fn amplitude(period: f64, t: f64) -> (f64, f64) {
        let w = 2.0 * std::f64::consts::PI / period;
        (1.0 + 0.5 * (w * t).sin(), 0.5 * w * (w * t).cos())
    }

    /// S(z) = sin²(πz) + sin³(πz) of the manufactured stream function and its first three
    /// derivatives: S = S' = 0 at z = 0 and 1, S'''(0) = 6π³ ≠ 0.
    fn shape(z: f64) -> [f64; 4] {
        let pi = std::f64::consts::PI;
        let (s, c) = (pi * z).sin_cos();
        [
            s * s * (1.0 + s),
            pi * c * s * (2.0 + 3.0 * s),
            pi * pi * (2.0 + 6.0 * s - 4.0 * s * s - 9.0 * s * s * s),
            pi * pi * pi * c * (6.0 - 8.0 * s - 27.0 * s * s),
        ]
    }

    /// The manufactured stream function's scale 1/(4π): max |u| ≈ 1.06 a(t).
    const MMS_SCALE: f64 = 0.25 * std::f64::consts::FRAC_1_PI;

    /// The body force f(x, t) that makes the manufactured field an exact solution:
    /// f = ∂u/∂t + (u·∇)u + ∇p/ρ − ν∇²u, in closed form from ψ = a S(x) S(y)/(4π); None
    /// for the other flows.
    pub fn body_force_at<const D: usize>(&self, x: &[f64; D], t: f64) -> Option<[f64; D]> {
        let FlowKind::Manufactured { period } = self.case else {
            return None;
        };
        let pi = std::f64::consts::PI;
        let (a, da) = Self::amplitude(period, t);
        let (k, dk) = (a * Self::MMS_SCALE, da * Self::MMS_SCALE);
        let ([f, f1, f2, f3], [g, g1, g2, g3]) = (Self::shape(x[0]), Self::shape(x[1]));
        let (u, v) = (k * f * g1, -k * f1 * g);
        let (ux, uy) = (k * f1 * g1, k * f * g2);
        let (vx, vy) = (-k * f2 * g, -k * f1 * g1);
        let lap_u = k * (f2 * g1 + f * g3);
        let lap_v = -k * (f3 * g + f1 * g2);
        let (sx, cx) = (pi * x[0]).sin_cos();
        let (sy, cy) = (pi * x[1]).sin_cos();
        let (px, py) = (-a * a * pi * sx * sy, a * a * pi * cx * cy);
        let mut out = [0.0; D];
        out[0] = dk * f * g1 + u * ux + v * uy + px - self.nu * lap_u;
        out[1] = -dk * f1 * g + u * vx + v * vy + py - self.nu * lap_v;
        Some(out)
    }

    /// The analytic velocity and pressure at x and t, where they exist (D = 2 or 3).
    pub fn exact<const D: usize>(&self, x: &[f64; D], t: f64) -> Option<([f64; D], f64)> {
        match self.case {
            FlowKind::TaylorGreen { k } => {
                // Eq. 13–15.
                let (x, y) = (x[0], x[1]);
                let e = (-2.0 * self.nu * k * k * t).exp();
                let mut u = [0.0; D];
                u[0] = (k * x).cos() * (k * y).sin() * e;
                u[1] = -(k * x).sin() * (k * y).cos() * e;
                let p = -self.rho / 4.0 * ((2.0 * k * x).cos() + (2.0 * k * y).cos()) * e * e;
                Some((u, p))
            }
            FlowKind::Antuono { k, theta, phi, psi } => {
                // Eq. 16–19 with e^(−3νk²t).
                let (x, y, z) = (x[0], x[1], x[2 % D]);
                let a = 4.0 * 2f64.sqrt() / (3.0 * 3f64.sqrt());
                let e = (-3.0 * self.nu * k * k * t).exp();
                let c = |p: f64, q: f64, r: f64| {
                    (k * p + theta).sin() * (k * q + phi).cos() * (k * r + psi).sin()
                        - (k * r + theta).cos() * (k * p + phi).sin() * (k * q + psi).sin()
                };
                let mut u = [0.0; D];
                u[0] = a * c(x, y, z) * e;
                u[1] = a * c(y, z, x) * e;
                if D == 3 {
                    u[2] = a * c(z, x, y) * e;
                }
                let p = -self.rho / 2.0 * u.iter().map(|v| v * v).sum::<f64>();
                Some((u, p))
            }
            FlowKind::Manufactured { period } => {
                let pi = std::f64::consts::PI;
                let (a, _) = Self::amplitude(period, t);
                let k = a * Self::MMS_SCALE;
                let ([f, f1, ..], [g, g1, ..]) = (Self::shape(x[0]), Self::shape(x[1]));
                let mut u = [0.0; D];
                u[0] = k * f * g1;
                u[1] = -k * f1 * g;
                let p = self.rho * a * a * (pi * x[0]).cos() * (pi * x[1]).sin();
                Some((u, p))
            }
            FlowKind::Cavity { .. } => None,
        }
    }

    /// ∇p_exact(x, t)/ρ where the flow is analytic. Hand-written as a fourth-order central
    /// difference of [`Flow::exact`] with k·ε = 1e-3 (truncation (kε)⁴/30 ≈ 3e-14 and
    /// rounding about 1e-13 of |∇p|): one formula for both flows instead of two derived
    /// gradients.
    pub fn exact_pressure_gradient<const D: usize>(
        &self,
        x: &[f64; D],
        t: f64,
    ) -> Option<[f64; D]> {
        let k = match self.case {
            FlowKind::TaylorGreen { k } | FlowKind::Antuono { k, .. } => k,
            FlowKind::Cavity { .. } | FlowKind::Manufactured { .. } => return None,
        };
        let eps = 1e-3 / k;
        let p = |a: usize, s: f64| {
            let mut y = *x;
            y[a] += s * eps;
            self.exact::<D>(&y, t).map_or(0.0, |(_, p)| p)
        };
        Some(std::array::from_fn(|a| {
            (8.0 * (p(a, 1.0) - p(a, -1.0)) - (p(a, 2.0) - p(a, -2.0))) / (12.0 * eps) / self.rho
        }))
    }

    /// The wall and exact velocities at t over their values at t = 0, the same at every x:
    /// e^(−2νk²t) for Taylor–Green, e^(−3νk²t) for Antuono (computed as `exact` computes
    /// it, so u(x, 0) times this is u(x, t) to the bit), 1 for the cavity (its lid is
    /// steady).
    pub fn velocity_decay(&self, t: f64) -> f64 {
        match self.case {
            FlowKind::TaylorGreen { k } => (-2.0 * self.nu * k * k * t).exp(),
            FlowKind::Antuono { k, .. } => (-3.0 * self.nu * k * k * t).exp(),
            FlowKind::Manufactured { period } => {
                Self::amplitude(period, t).0 / Self::amplitude(period, 0.0).0
            }
            FlowKind::Cavity { .. } => 1.0,
        }
    }

    /// p_exact(x, t) / p_exact(x, 0), the same at every x for the analytic flows
    /// (e^(−4νk²t) for Taylor–Green, e^(−6νk²t) for Antuono); None without one.
    pub fn pressure_decay(&self, t: f64) -> Option<f64> {
        match self.case {
            FlowKind::TaylorGreen { k } => Some((-4.0 * self.nu * k * k * t).exp()),
            FlowKind::Antuono { k, .. } => Some((-6.0 * self.nu * k * k * t).exp()),
            FlowKind::Manufactured { period } => {
                Some((Self::amplitude(period, t).0 / Self::amplitude(period, 0.0).0).powi(2))
            }
            FlowKind::Cavity { .. } => None,
        }
    }

    /// The subtracted singular velocity u_s at x and its gradient ∂u_s,c/∂x_d
    /// ([`Flow::singular`]; 2D only), None where nothing is subtracted.
    pub fn singular_at<const D: usize>(&self, x: &[f64; D]) -> Option<Singular<D>> {
        let s = self.singular.as_ref().filter(|_| D == 2)?;
        let (u, g, _) = s.at([x[0], x[1]]);
        Some((
            std::array::from_fn(|a| u[a]),
            std::array::from_fn(|a| std::array::from_fn(|b| g[a][b])),
        ))
    }

    /// The particles' fields u − u_s, p − p_s made whole again (u_s, p_s added at each
    /// particle), for the outputs; unchanged where nothing is subtracted.
    pub fn add_singular<const D: usize>(
        &self,
        lat: &crate::lattice::Lattice<D>,
        u: &mut [Vec<f64>; D],
        p: &mut [f64],
    ) {
        let Some(s) = self.singular.as_ref().filter(|_| D == 2) else {
            return;
        };
        for i in 0..p.len().min(lat.len()) {
            let x = lat.x(i);
            let (us, _, ps) = s.at([x[0], x[1]]);
            for a in 0..D {
                u[a][i] += us[a];
            }
            p[i] += ps;
        }
    }

    /// The lid's x-velocity at x (cavity only).
    pub fn lid_speed<const D: usize>(&self, x: &[f64; D]) -> f64 {
        match self.case {
            FlowKind::Cavity { lid, speed } => match lid {
                LidProfile::Uniform => speed,
                LidProfile::Regularised => {
                    let f = |s: f64| (1.0 - (2.0 * s / self.length - 1.0).powi(14)).powi(2);
                    // Eq. 20 along x; in 3D the same factor along y (the lid is z = L).
                    let mut v = speed * f(x[0]);
                    if D == 3 {
                        v *= f(x[1]);
                    }
                    v
                }
            },
            FlowKind::TaylorGreen { .. }
            | FlowKind::Antuono { .. }
            | FlowKind::Manufactured { .. } => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numerical gradient of the exact pressure against Taylor–Green's closed form
    /// ∂p/∂x = (ρ/2) k sin(2kx) e^(−4νk²t), and zero for the cavity.
    #[test]
    fn exact_pressure_gradient_matches_the_closed_form() {
        let f = crate::test_support::tg_flow();
        let k = 2.0 * std::f64::consts::PI;
        for (x, y, t) in [(0.1, 0.7, 0.0), (0.33, 0.02, 0.5), (0.9, 0.45, 2.0)] {
            let g = f.exact_pressure_gradient::<2>(&[x, y], t).unwrap();
            let e = (-4.0 * f.nu * k * k * t).exp() / 2.0 * k;
            let want = [e * (2.0 * k * x).sin(), e * (2.0 * k * y).sin()];
            for a in 0..2 {
                assert!((g[a] - want[a]).abs() < 1e-10, "{g:?} vs {want:?}");
            }
        }
        let c = crate::test_support::cavity_flow();
        assert!(c.exact_pressure_gradient::<2>(&[0.5, 0.5], 0.0).is_none());
    }

    /// The pressure decays by one factor everywhere (what the CUDA backend's Dirichlet
    /// walls rely on).
    #[test]
    fn pressure_and_velocity_decay_uniformly() {
        // The velocity to the bit: the CUDA backend keeps the t = 0 wall velocities on the
        // device and scales them by velocity_decay.
        let tg = crate::test_support::tg_flow();
        for (x, t) in [([0.13, 0.71], 0.3), ([0.9, 0.05], 2.0), ([0.5, 0.25], 1e-3)] {
            let (u0, p0) = tg.exact::<2>(&x, 0.0).unwrap();
            let (ut, pt) = tg.exact::<2>(&x, t).unwrap();
            assert!((pt - p0 * tg.pressure_decay(t).unwrap()).abs() < 1e-14);
            for a in 0..2 {
                assert_eq!(
                    ut[a],
                    u0[a] * tg.velocity_decay(t),
                    "TG, x = {x:?}, t = {t}"
                );
            }
        }
        let an = Flow {
            case: FlowKind::Antuono {
                k: 2.0 * std::f64::consts::PI,
                theta: 0.3,
                phi: -0.4,
                psi: 1.1,
            },
            ..tg
        };
        for (x, t) in [([0.21, 0.47, 0.83], 0.7), ([0.02, 0.99, 0.5], 0.05)] {
            let (u0, p0) = an.exact::<3>(&x, 0.0).unwrap();
            let (ut, pt) = an.exact::<3>(&x, t).unwrap();
            assert!((pt - p0 * an.pressure_decay(t).unwrap()).abs() < 1e-14);
            for a in 0..3 {
                assert_eq!(
                    ut[a],
                    u0[a] * an.velocity_decay(t),
                    "Antuono, x = {x:?}, t = {t}"
                );
            }
        }
    }

    /// Both analytic fields are divergence-free and solve the Navier–Stokes equations:
    /// checked by central differences of the exact solution.
    #[test]
    fn analytic_solutions_solve_navier_stokes() {
        let tg = Flow {
            case: FlowKind::TaylorGreen {
                k: 2.0 * std::f64::consts::PI,
            },
            nu: 0.01,
            rho: 1.3,
            length: 1.0,
            dummy_velocity: DummyVelocityMode::Extrapolated,
            closure: WallClosure::Mirror,
            incremental: false,
            singular: None,
        };
        let psi = (0.0f64).acos();
        let an = Flow {
            case: FlowKind::Antuono {
                k: 2.0 * std::f64::consts::PI,
                theta: psi - 5.0 * std::f64::consts::PI / 6.0,
                phi: psi - std::f64::consts::PI / 6.0,
                psi,
            },
            nu: 0.02,
            rho: 1.0,
            length: 1.0,
            dummy_velocity: DummyVelocityMode::Extrapolated,
            closure: WallClosure::Mirror,
            incremental: false,
            singular: None,
        };
        residual::<2>(&tg);
        residual::<3>(&an);
        let mms = Flow {
            case: FlowKind::Manufactured { period: 0.7 },
            ..tg
        };
        residual::<2>(&mms);
        // No slip on every wall, and the field is not odd about the walls: the tangential
        // velocity's second normal derivative there is not zero (eq. 11's mirror is not
        // exact for it).
        let e = 1e-3;
        for (x, n) in [
            ([0.0, 0.37], [1.0, 0.0]),
            ([1.0, 0.81], [-1.0, 0.0]),
            ([0.42, 0.0], [0.0, 1.0]),
            ([0.66, 1.0], [0.0, -1.0]),
        ] {
            let (u, _) = mms.exact::<2>(&x, 0.3).unwrap();
            assert!(u.iter().all(|v| v.abs() < 1e-15), "{u:?} at {x:?}");
            let at = |s: f64| {
                mms.exact::<2>(&[x[0] + s * n[0], x[1] + s * n[1]], 0.3)
                    .unwrap()
                    .0
            };
            let tangential = if n[0] == 0.0 { 0 } else { 1 };
            let (inside, outside) = (at(e)[tangential], at(-e)[tangential]);
            assert!(
                (inside + outside).abs() > 1e-6,
                "odd about the wall at {x:?}: {inside} {outside}"
            );
        }
    }

    fn residual<const D: usize>(f: &Flow) {
        let e = 1e-4;
        let x0: [f64; D] = std::array::from_fn(|a| 0.31 + 0.17 * a as f64);
        let t = 0.4;
        let u = |x: [f64; D], t: f64| f.exact::<D>(&x, t).unwrap();
        let shift = |a: usize, s: f64| {
            let mut x = x0;
            x[a] += s;
            x
        };
        let (u0, _) = u(x0, t);
        let mut div = 0.0;
        for a in 0..D {
            div += (u(shift(a, e), t).0[a] - u(shift(a, -e), t).0[a]) / (2.0 * e);
        }
        assert!(div.abs() < 1e-6, "div {div}");
        for c in 0..D {
            let dudt = (u(x0, t + e).0[c] - u(x0, t - e).0[c]) / (2.0 * e);
            let mut adv = 0.0;
            let mut lap = 0.0;
            for a in 0..D {
                let (up, um) = (u(shift(a, e), t).0[c], u(shift(a, -e), t).0[c]);
                adv += u0[a] * (up - um) / (2.0 * e);
                lap += (up - 2.0 * u0[c] + um) / (e * e);
            }
            let dpdx = (u(shift(c, e), t).1 - u(shift(c, -e), t).1) / (2.0 * e);
            let force = f.body_force_at::<D>(&x0, t).map_or(0.0, |g| g[c]);
            let r = dudt + adv + dpdx / f.rho - f.nu * lap - force;
            assert!(r.abs() < 1e-4, "momentum residual {r} in component {c}");
        }
    }
}
