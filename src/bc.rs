//! Boundary conditions (paper §2.3, eq. 11–12): the one table, applied every step.
//!
//! Every wall particle lies on a boundary of one of three kinds; its dummies follow it.
//!
//! | boundary  | velocity at wall W   | velocity at dummy D        | pressure at wall W        | pressure row of dummy D                       |
//! |-----------|----------------------|----------------------------|---------------------------|-----------------------------------------------|
//! | Analytic  | u_exact(x_W, t)      | u_D = 2u_W − u_I (eq. 11)  | p_W = p_exact(x_W, t)     | p_D − 2p_W + p_I = 0 (eq. 11, Dirichlet)      |
//! | AnalyticExactDummies | u_exact(x_W, t) | u_D = u_exact(x_D, t) | p_W = p_exact(x_W, t)     | p_D − 2p_W + p_I = 0 (eq. 11, Dirichlet)      |
//! | AnalyticExactState | u_exact(x_W, t) | u_D = u_exact(x_D, t)   | p_W = p_exact(x_W, t)     | p_D = p_exact(x_D, t) (exact)                 |
//! | NoSlip    | 0                    | u_D = 2u_W − u_I (eq. 11)  | PPE row (wall is solved)  | p_D − p_I = 2Δξ ρ g·n (eq. 12, Neumann)       |
//! | Lid       | (lid(x_W), 0, 0)     | u_D = 2u_W − u_I (eq. 11)  | PPE row (wall is solved)  | p_D − p_I = 2Δξ ρ g·n (eq. 12, Neumann)       |
//! | AnalyticPolynomial | u_exact(x_W, t) | u_D = Σ_j e_j u_j (degree k) | p_W = p_exact(x_W, t) | p_D = Σ_j e_j p_j (degree k, Dirichlet)     |
//! | NoSlipPolynomial | 0             | u_D = Σ_j e_j u_j (degree k) | PPE row (wall is solved) | p_D = p_I + 2 v·∇p_W, ∇p_W from momentum   |
//! | LidPolynomial | (lid(x_W), 0, 0) | u_D = Σ_j e_j u_j (degree k) | PPE row (wall is solved) | p_D = p_I + 2 v·∇p_W, ∇p_W from momentum   |
//!
//! The polynomial rows (`operators.wall_closure` = `quadratic`, `cubic` or `polynomial`,
//! degree k = 2, 3 or 4) read the dummy's line u_j = u(x_W − j v), v = x_D − x_W, j = 0 …
//! k (j = 0 the wall, j = 1 I), and take the value at x_W + v of the degree-k polynomial
//! through them: e = (3, −3, 1), (4, −6, 4, −1) or (5, −10, 10, −5, 1).
//! The Neumann rows keep the mirror's form, p_D = p_I + 2 v·∇p_W (m = (0, 1), see
//! [`NEUMANN_WEIGHTS`] for why not a higher degree), with ∇p_W = ρ(g + ν∇²u_W), the
//! momentum balance at a wall at rest (uniform tangential motion included: u·∇u = 0
//! there), ν∇²u_W the SPH Laplacian at the wall; eq. 12 keeps only ρg. Corners take the
//! same rows along their line through the corner particle.
//!
//! With the incremental boundary data (u*_W = u_bc + (Δt/ρ)∇pⁿ_W) a closure of degree
//! above 2 extrapolates the pressure increment (Δt/ρ)∇pⁿ at degree 2 only
//! ([`increment_weights`], [`correct_increment`]): u*_D = Σ_j e_j u*_j − (Δt/ρ) Σ_j
//! (e_j − q_j) ∇pⁿ_j, q the quadratic weights. The increment is O(Δt), so its degree-2
//! error O(Δt dp³) is below the velocity's; extrapolated at degree 3 or 4 it feeds back
//! through the next solve and grows by a fixed factor each step, whatever Δt (the cubic
//! closure blows up by t = 0.25 at C = 20 and at the same step at C = 60 on the
//! manufactured flow, dp = 0.04; with the increment at degree 2 it is stable and of
//! fourth order). Dummies whose wall lies within one spacing of a jump in the wall
//! velocity (the uniform lid's corners, [`near_velocity_jump`]) take at most the quadratic
//! weights: no polynomial holds across the jump, and the cubic one amplifies it.
//!
//! n is the outward unit normal (x_D − x_W)/Δξ and Δξ = |x_D − x_W|. The Neumann value is
//! ∂p/∂n = ρ g·n, the wall-normal momentum balance at a wall at rest (zero without body
//! force). On a cavity, a wall particle shared by the lid and a side wall is NoSlip.
//! I can itself be a wall particle (a dummy beside a corner): eq. 11 then reads the
//! wall's value, which is set first.
//!
//! An analytic boundary may give its dummies the exact velocity instead of eq. 11
//! (`dummy_velocity: "exact"` in the profile's case); eq. 11 is the default, as in the
//! paper; `"exact_state"` gives them the exact pressure too, so that the wall adds no
//! extrapolation error to a verification of the interior operators. Eq. 11 and exact
//! dummy velocities both converge at second order on the 3D Antuono flow (pressure L2 at
//! t = 0.05, dp 0.1 → 0.05: 0.242 → 0.050 with eq. 11, 0.221 → 0.046 exact), once the
//! steps to the end time are equal (see the run plan's `time_step`; a shortened last step
//! had made eq. 11 look inconsistent).

use crate::flows::{Flow, FlowKind};
use crate::lattice::{Kind, Lattice};
use crate::profile::{DummyVelocityMode, WallClosure};

/// The kind of boundary a wall particle lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundary {
    Analytic,
    AnalyticExactDummies,
    AnalyticExactState,
    NoSlip,
    Lid,
    AnalyticPolynomial,
    NoSlipPolynomial,
    LidPolynomial,
}

/// The degree-4 extrapolation weights e_j of the polynomial rows (module doc).
pub const POLYNOMIAL_WEIGHTS: [f64; 5] = [5.0, -10.0, 10.0, -5.0, 1.0];

/// The extrapolation weights e_j (on the wall particle, then the line's points) of a
/// closure that uses lines: Lagrange extrapolation to one step beyond the wall from the
/// wall and the first `degree` points; the mirror's (2, −1) on the wall and the first.
pub fn closure_weights(closure: WallClosure) -> [f64; 5] {
    match closure {
        WallClosure::Mirror => [2.0, -1.0, 0.0, 0.0, 0.0],
        WallClosure::Quadratic => [3.0, -3.0, 1.0, 0.0, 0.0],
        WallClosure::Cubic => [4.0, -6.0, 4.0, -1.0, 0.0],
        WallClosure::Polynomial => POLYNOMIAL_WEIGHTS,
    }
}
/// The weights a closure's dummies use: its own, or at most the quadratic ones where the
/// dummy's wall lies by a jump in the wall velocity (module doc).
pub fn dummy_weights(closure: WallClosure, near_jump: bool) -> [f64; 5] {
    match (closure, near_jump) {
        (WallClosure::Cubic | WallClosure::Polynomial, true) => {
            closure_weights(WallClosure::Quadratic)
        }
        (_, _) => closure_weights(closure),
    }
}

/// e − q: what the incremental data's pressure increment loses of a dummy's weights e so
/// that it is extrapolated at degree 2 (q the quadratic weights; zero for the mirror and
/// the quadratic closure, whose degree is at most 2).
pub fn increment_weights(weights: [f64; 5]) -> [f64; 5] {
    let q = closure_weights(WallClosure::Quadratic);
    if weights[3] == 0.0 && weights[4] == 0.0 {
        return [0.0; 5];
    }
    std::array::from_fn(|j| weights[j] - q[j])
}

/// The polynomial closure's Neumann rows: weights m_j on p_0, p_1 and on the slope v·∇p_W,
/// p_D = p_I + 2 v·∇p_W, the mirror's form with the momentum balance's slope. The
/// degree-4 rows (m = (−10/3, 6, −2, 1/3), slope weight 4) and the degree-3 ones
/// ((−3/2, 3, −1/2), 3) stall BoomerAMG-GMRES: on the manufactured flow at dp = 0.04 the
/// first solve's residual stays at 6e-2 (8e-2) after 500 iterations.
pub const NEUMANN_WEIGHTS: ([f64; 2], f64) = ([0.0, 1.0], 2.0);

/// Velocity at a wall particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WallVelocity {
    Exact,
    Zero,
    Lid,
}

/// Velocity at a dummy particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DummyVelocity {
    /// u_D = u_exact(x_D, t).
    Exact,
    /// u_D = 2u_W − u_I (eq. 11).
    Extrapolated,
    /// u_D = Σ_j e_j u_j along the dummy's line ([`POLYNOMIAL_WEIGHTS`]).
    Polynomial,
}

/// Pressure at a wall particle and in its dummies' rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureBc {
    /// p_W given (eq. 11 for the dummies).
    Dirichlet,
    /// The wall solves the PPE; ∂p/∂n given (eq. 12 for the dummies).
    Neumann,
    /// p_W and p_D given.
    Exact,
    /// p_W given, p_D = Σ_j e_j p_j along the dummy's line.
    DirichletPolynomial,
    /// The wall solves the PPE; p_D from the Neumann polynomial and the wall's momentum
    /// balance ([`NEUMANN_WEIGHTS`]).
    NeumannPolynomial,
}

impl PressureBc {
    /// Whether the wall particle solves the PPE (a Neumann wall).
    pub fn wall_solves(self) -> bool {
        match self {
            PressureBc::Neumann | PressureBc::NeumannPolynomial => true,
            PressureBc::Dirichlet | PressureBc::Exact | PressureBc::DirichletPolynomial => false,
        }
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rule {
    pub velocity: WallVelocity,
    pub dummy_velocity: DummyVelocity,
    pub pressure: PressureBc,
}

/// The table above.
pub fn rule(b: Boundary) -> Rule {
    match b {
        Boundary::Analytic => Rule {
            velocity: WallVelocity::Exact,
            dummy_velocity: DummyVelocity::Extrapolated,
            pressure: PressureBc::Dirichlet,
        },
        Boundary::AnalyticExactDummies => Rule {
            velocity: WallVelocity::Exact,
            dummy_velocity: DummyVelocity::Exact,
            pressure: PressureBc::Dirichlet,
        },
        Boundary::AnalyticExactState => Rule {
            velocity: WallVelocity::Exact,
            dummy_velocity: DummyVelocity::Exact,
            pressure: PressureBc::Exact,
        },
        Boundary::NoSlip => Rule {
            velocity: WallVelocity::Zero,
            dummy_velocity: DummyVelocity::Extrapolated,
            pressure: PressureBc::Neumann,
        },
        Boundary::Lid => Rule {
            velocity: WallVelocity::Lid,
            dummy_velocity: DummyVelocity::Extrapolated,
            pressure: PressureBc::Neumann,
        },
        Boundary::AnalyticPolynomial => Rule {
            velocity: WallVelocity::Exact,
            dummy_velocity: DummyVelocity::Polynomial,
            pressure: PressureBc::DirichletPolynomial,
        },
        Boundary::NoSlipPolynomial => Rule {
            velocity: WallVelocity::Zero,
            dummy_velocity: DummyVelocity::Polynomial,
            pressure: PressureBc::NeumannPolynomial,
        },
        Boundary::LidPolynomial => Rule {
            velocity: WallVelocity::Lid,
            dummy_velocity: DummyVelocity::Polynomial,
            pressure: PressureBc::NeumannPolynomial,
        },
    }
}

/// The boundary a wall particle lies on, for a flow.
pub fn boundary_of<const D: usize>(flow: &Flow, lat: &Lattice<D>, wall: usize) -> Boundary {
    debug_assert_eq!(lat.kind[wall], Kind::Wall);
    let poly = flow.closure.uses_lines();
    match flow.case {
        FlowKind::TaylorGreen { .. } | FlowKind::Antuono { .. } => {
            match (flow.dummy_velocity, poly) {
                (DummyVelocityMode::Extrapolated, false) => Boundary::Analytic,
                (DummyVelocityMode::Extrapolated, true) => Boundary::AnalyticPolynomial,
                (DummyVelocityMode::Exact, _) => Boundary::AnalyticExactDummies,
                (DummyVelocityMode::ExactState, _) => Boundary::AnalyticExactState,
            }
        }
        FlowKind::Cavity { .. } => {
            let top = D - 1;
            let on_lid = lat.on_face(wall, top, true);
            let on_side = (0..D)
                .any(|a| lat.on_face(wall, a, false) || (a != top && lat.on_face(wall, a, true)));
            match (on_lid && !on_side, poly) {
                (true, false) => Boundary::Lid,
                (true, true) => Boundary::LidPolynomial,
                (false, false) => Boundary::NoSlip,
                (false, true) => Boundary::NoSlipPolynomial,
            }
        }
        FlowKind::Manufactured { .. } if poly => Boundary::NoSlipPolynomial,
        FlowKind::Manufactured { .. } => Boundary::NoSlip,
    }
}

/// Whether wall particle `wall` lies within one spacing of a jump in the wall velocity
/// (the uniform lid's edges, where the lid meets the walls at rest): there the pressure
/// is singular (p ~ 1/r, Botella & Peyret 1998) and its SPH gradient is not the
/// pressure's, so the incremental boundary data leave such particles at u_bc. The
/// regularised lid and the other flows have no jump.
pub fn near_velocity_jump<const D: usize>(flow: &Flow, lat: &Lattice<D>, wall: usize) -> bool {
    match flow.case {
        FlowKind::Cavity {
            lid: crate::profile::LidProfile::Uniform,
            ..
        } => {
            let c = lat.coords(wall);
            let top = D - 1;
            let near_lid = lat.cells[top] as i64 - c[top] <= 1;
            let near_side = (0..top).any(|a| c[a].min(lat.cells[a] as i64 - c[a]) <= 1);
            near_lid && near_side
        }
        FlowKind::Cavity { .. }
        | FlowKind::TaylorGreen { .. }
        | FlowKind::Antuono { .. }
        | FlowKind::Manufactured { .. } => false,
    }
}

/// The boundary of every wall particle and of every dummy's wall, built once.
#[derive(Debug, Clone)]
pub struct Boundaries {
    /// Owned wall particles with their boundary.
    pub walls: Vec<(u32, Boundary)>,
    /// Boundary of each entry of `lattice.dummies` (that of its wall particle).
    pub dummies: Vec<Boundary>,
    /// Whether each dummy's wall lies by a jump in the wall velocity
    /// ([`near_velocity_jump`]).
    pub near_jump: Vec<bool>,
}

impl Boundaries {
    pub fn new<const D: usize>(flow: &Flow, lat: &Lattice<D>) -> Self {
        let walls = (0..lat.owned)
            .filter(|&i| lat.kind[i] == Kind::Wall)
            .map(|i| (i as u32, boundary_of(flow, lat, i)))
            .collect();
        let dummies = lat
            .dummies
            .iter()
            .map(|d| boundary_of(flow, lat, d.wall as usize))
            .collect();
        let near_jump = lat
            .dummies
            .iter()
            .map(|d| near_velocity_jump(flow, lat, d.wall as usize))
            .collect();
        Boundaries {
            walls,
            dummies,
            near_jump,
        }
    }

    /// Whether every wall is Neumann for the pressure (then it needs a pin).
    pub fn all_neumann(&self) -> bool {
        self.walls
            .iter()
            .all(|(_, b)| rule(*b).pressure.wall_solves())
    }
}

/// Velocity of a wall particle at x and t.
/// Where the cavity's corner singularity is subtracted ([`Flow::singular`]) the walls
/// carry u_bc − u_s, continuous at the corners.
pub fn wall_velocity<const D: usize>(b: Boundary, flow: &Flow, x: &[f64; D], t: f64) -> [f64; D] {
    let mut u = match rule(b).velocity {
        WallVelocity::Exact => flow.exact::<D>(x, t).map(|(u, _)| u).unwrap_or([0.0; D]),
        WallVelocity::Zero => [0.0; D],
        WallVelocity::Lid => {
            let mut u = [0.0; D];
            u[0] = flow.lid_speed::<D>(x);
            u
        }
    };
    if let Some((us, _)) = flow.singular_at::<D>(x) {
        for a in 0..D {
            u[a] -= us[a];
        }
    }
    u
}

/// (Δt, t_p) of `time.boundary_data = consistent`: u* gets (Δt/ρ)∇p_exact(x, t_p) where
/// the table gives exact values (walls with an exact velocity, exact dummies).
pub type PressureTerm = Option<(f64, f64)>;

/// Δt ∇p_exact(x, t_p) of a [`PressureTerm`], zero without one or without an exact flow.
fn pressure_term<const D: usize>(flow: &Flow, pressure: PressureTerm, x: &[f64; D]) -> [f64; D] {
    match pressure.and_then(|(dt, tp)| Some((dt, flow.exact_pressure_gradient::<D>(x, tp)?))) {
        Some((dt, g)) => g.map(|v| dt * v),
        None => [0.0; D],
    }
}

/// Set the velocity of every wall particle at time t, then every dummy by its rule; with
/// a [`PressureTerm`], the exact values get it.
pub fn apply_velocity<const D: usize>(
    lat: &Lattice<D>,
    bnd: &Boundaries,
    flow: &Flow,
    u: &mut [Vec<f64>; D],
    t: f64,
    pressure: PressureTerm,
) {
    let term = |x: &[f64; D]| pressure_term(flow, pressure, x);
    for &(w, b) in &bnd.walls {
        let w = w as usize;
        let x = lat.x(w);
        let v = wall_velocity::<D>(b, flow, &x, t);
        let add = if rule(b).velocity == WallVelocity::Exact {
            term(&x)
        } else {
            [0.0; D]
        };
        for a in 0..D {
            u[a][w] = v[a] + add[a];
        }
    }
    set_dummies(lat, bnd, flow, u, t, pressure);
}

/// Set every dummy by its rule from the walls' and the fluid's values (the second half of
/// [`apply_velocity`]).
pub fn set_dummies<const D: usize>(
    lat: &Lattice<D>,
    bnd: &Boundaries,
    flow: &Flow,
    u: &mut [Vec<f64>; D],
    t: f64,
    pressure: PressureTerm,
) {
    let term = |x: &[f64; D]| pressure_term(flow, pressure, x);
    for (k, (d, b)) in lat.dummies.iter().zip(&bnd.dummies).enumerate() {
        let (i, w, s) = (d.dummy as usize, d.wall as usize, d.interp as usize);
        match rule(*b).dummy_velocity {
            DummyVelocity::Extrapolated => {
                for ua in u.iter_mut() {
                    ua[i] = 2.0 * ua[w] - ua[s];
                }
            }
            DummyVelocity::Polynomial => {
                let line = &lat.lines[k];
                let e = dummy_weights(flow.closure, bnd.near_jump[k]);
                for ua in u.iter_mut() {
                    let mut v = e[0] * ua[w];
                    for (ej, &j) in e[1..].iter().zip(line) {
                        v += ej * ua[j as usize];
                    }
                    ua[i] = v;
                }
            }
            DummyVelocity::Exact => {
                let x = lat.x(i);
                let v = flow.exact::<D>(&x, t).map_or([0.0; D], |(v, _)| v);
                let add = term(&x);
                for a in 0..D {
                    u[a][i] = v[a] + add[a];
                }
            }
        }
    }
}

/// The incremental data's correction of the dummies of u* (module doc): u*_D −=
/// scale Σ_j (e_j − q_j) g_j along each dummy's line, g_j = `grad(j)` (∇pⁿ) and scale
/// = Δt/ρ. Nothing for the mirror and the quadratic closure, nor by a velocity jump,
/// where the dummies take the quadratic weights (and the walls keep u_bc).
pub fn correct_increment<const D: usize>(
    lat: &Lattice<D>,
    bnd: &Boundaries,
    flow: &Flow,
    u: &mut [Vec<f64>; D],
    scale: f64,
    grad: impl Fn(usize) -> [f64; D],
) {
    if !flow.closure.uses_lines() {
        return;
    }
    for (k, (d, b)) in lat.dummies.iter().zip(&bnd.dummies).enumerate() {
        if rule(*b).dummy_velocity != DummyVelocity::Polynomial {
            continue;
        }
        let c = increment_weights(dummy_weights(flow.closure, bnd.near_jump[k]));
        if c == [0.0; 5] {
            continue;
        }
        let (i, w) = (d.dummy as usize, d.wall as usize);
        let mut sum = [0.0; D];
        let mut add = |cj: f64, g: [f64; D]| {
            for a in 0..D {
                sum[a] += cj * g[a];
            }
        };
        add(c[0], grad(w));
        for (&cj, &j) in c[1..].iter().zip(&lat.lines[k]) {
            if cj != 0.0 {
                add(cj, grad(j as usize));
            }
        }
        for a in 0..D {
            u[a][i] -= scale * sum[a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{cavity_flow, tg_flow};

    /// The uniform lid's velocity jumps where it meets the walls at rest: the walls within
    /// one spacing of each jump are the corner, its lid neighbour and its side neighbour
    /// (six in 2D, both lid corners); 3D: the lid's particles within one spacing of its
    /// edges and the side walls' ring just below the lid. The regularised lid, a flow
    /// without a lid: none.
    #[test]
    fn velocity_jumps_are_at_the_uniform_lids_edges() {
        let lat = Lattice::<2>::new(0.1, [10, 10], 3);
        let walls = |f: &Flow| {
            (0..lat.len())
                .filter(|&i| lat.kind[i] == Kind::Wall && near_velocity_jump(f, &lat, i))
                .map(|i| lat.coords(i))
                .collect::<Vec<_>>()
        };
        let mut got = walls(&cavity_flow());
        got.sort_unstable();
        assert_eq!(got, [[0, 9], [0, 10], [1, 10], [9, 10], [10, 9], [10, 10]]);
        let regularised = Flow {
            case: FlowKind::Cavity {
                lid: crate::profile::LidProfile::Regularised,
                speed: 1.0,
            },
            ..cavity_flow()
        };
        assert!(walls(&regularised).is_empty() && walls(&tg_flow()).is_empty());
        let lat = Lattice::<3>::new(0.25, [4, 4, 4], 1);
        let n = (0..lat.len())
            .filter(|&i| lat.kind[i] == Kind::Wall && near_velocity_jump(&cavity_flow(), &lat, i))
            .count();
        // On a 4 × 4 lid every particle but the centre one (24), and the ring of 16 below.
        assert_eq!(n, 24 + 16);
    }

    /// The consistent boundary data's pressure term: exact walls and exact dummies get
    /// u_exact(t) + Δt∇p_exact(t_p)/ρ; an extrapolated dummy follows its corrected wall;
    /// a cavity's walls are untouched.
    #[test]
    fn pressure_term_on_exact_values_only() {
        let lat = Lattice::<2>::new(0.1, [10, 10], 3);
        let (dt, t, tp) = (0.01, 0.3, 0.29);
        for mode in [
            DummyVelocityMode::ExactState,
            DummyVelocityMode::Extrapolated,
        ] {
            let flow = Flow {
                dummy_velocity: mode,
                ..tg_flow()
            };
            let bnd = Boundaries::new(&flow, &lat);
            let mut u = [vec![0.0; lat.len()], vec![0.0; lat.len()]];
            apply_velocity(&lat, &bnd, &flow, &mut u, t, Some((dt, tp)));
            let want = |i: usize| {
                let x = lat.x(i);
                let e = flow.exact::<2>(&x, t).unwrap().0;
                let g = flow.exact_pressure_gradient::<2>(&x, tp).unwrap();
                [e[0] + dt * g[0], e[1] + dt * g[1]]
            };
            for &(w, _) in &bnd.walls {
                let w = w as usize;
                assert_eq!([u[0][w], u[1][w]], want(w));
            }
            for d in &lat.dummies {
                let (i, w, s) = (d.dummy as usize, d.wall as usize, d.interp as usize);
                let got = [u[0][i], u[1][i]];
                match mode {
                    DummyVelocityMode::ExactState => assert_eq!(got, want(i)),
                    _ => assert_eq!(got, [2.0 * u[0][w] - u[0][s], 2.0 * u[1][w] - u[1][s]]),
                }
            }
        }
        let flow = cavity_flow();
        let bnd = Boundaries::new(&flow, &lat);
        let mut a = [vec![0.3; lat.len()], vec![-0.2; lat.len()]];
        let mut b = a.clone();
        apply_velocity(&lat, &bnd, &flow, &mut a, 0.0, None);
        apply_velocity(&lat, &bnd, &flow, &mut b, 0.0, Some((dt, tp)));
        assert_eq!(a, b);
    }

    /// Each polynomial closure reproduces every polynomial of its degree on each dummy
    /// (face layers and corners alike: a corner's line through its corner particle is a
    /// line too), to rounding, and not one of the next degree; eq. 11 only linear ones.
    #[test]
    fn polynomial_closures_reproduce_their_degree() {
        let mut lat = Lattice::<2>::new(0.05, [20, 20], 3);
        lat.build_lines().unwrap();
        // A polynomial of total degree d in x and y (every term up to it).
        let poly = |d: i32| {
            move |x: &[f64; 2]| {
                let (a, b) = (x[0] - 0.3, x[1] + 0.2);
                (0..=d)
                    .flat_map(|i| (0..=d - i).map(move |j| (i, j)))
                    .map(|(i, j)| (1.0 + 0.3 * i as f64 - 0.2 * j as f64) * a.powi(i) * b.powi(j))
                    .sum::<f64>()
            }
        };
        for (closure, degree) in [
            (WallClosure::Polynomial, 4),
            (WallClosure::Cubic, 3),
            (WallClosure::Quadratic, 2),
            (WallClosure::Mirror, 1),
        ] {
            for (d, exact_to) in [(degree, 1e-11), (degree + 1, -1.0)] {
                let p = poly(d);
                let flow = Flow {
                    closure,
                    case: FlowKind::Manufactured { period: 1.0 },
                    ..crate::test_support::cavity_flow()
                };
                let bnd = Boundaries::new(&flow, &lat);
                let mut u = [vec![0.0; lat.len()], vec![0.0; lat.len()]];
                for i in 0..lat.len() {
                    if lat.kind[i] != Kind::Dummy {
                        u[0][i] = p(&lat.x(i));
                    }
                }
                set_dummies(&lat, &bnd, &flow, &mut u, 0.0, None);
                let worst = lat
                    .dummies
                    .iter()
                    .map(|d| (u[0][d.dummy as usize] - p(&lat.x(d.dummy as usize))).abs())
                    .fold(0.0, f64::max);
                if exact_to > 0.0 {
                    assert!(worst < exact_to, "{closure:?} misses degree {d} by {worst}");
                } else {
                    assert!(worst > 1e-4, "{closure:?} is exact for degree {d}: {worst}");
                }
            }
        }
        let corner = lat.index([-3, -2]);
        let k = lat
            .dummies
            .iter()
            .position(|d| d.dummy as usize == corner)
            .unwrap();
        assert_eq!(
            lat.lines[k][0] as usize,
            lat.index([3, 2]),
            "the corner's line"
        );
        // Too coarse a lattice for the lines is an error, not a panic.
        let mut coarse = Lattice::<2>::new(0.1, [10, 10], 3);
        assert!(coarse.build_lines().unwrap_err().contains("at least 12"));
    }

    /// The cubic closure extrapolates the incremental data's pressure increment at degree
    /// 2: the correction removes what the cubic weights add past the quadratic ones (for
    /// a cubic field g exactly g(x_D) − Σ q_j g_j, for a quadratic one nothing); the
    /// quadratic closure is left alone, and so are the dummies by the uniform lid's
    /// corners, which take the quadratic weights.
    #[test]
    fn the_pressure_increment_is_extrapolated_at_degree_two() {
        let mut lat = Lattice::<2>::new(0.05, [20, 20], 3);
        lat.build_lines().unwrap();
        let g = |x: &[f64; 2], d: i32| [(x[0] - 0.3).powi(d) + x[1].powi(d), 0.5 * x[1].powi(d)];
        let q = closure_weights(WallClosure::Quadratic);
        let mms = FlowKind::Manufactured { period: 1.0 };
        for (closure, case) in [
            (WallClosure::Cubic, mms),
            (WallClosure::Quadratic, mms),
            (WallClosure::Cubic, cavity_flow().case),
        ] {
            let flow = Flow {
                closure,
                case,
                ..cavity_flow()
            };
            let bnd = Boundaries::new(&flow, &lat);
            for d in [2, 3] {
                let mut u = [vec![0.0; lat.len()], vec![0.0; lat.len()]];
                let grad = |j: usize| g(&lat.x(j), d);
                correct_increment(&lat, &bnd, &flow, &mut u, 1.0, grad);
                for (k, dm) in lat.dummies.iter().enumerate() {
                    let i = dm.dummy as usize;
                    let cubic = closure == WallClosure::Cubic && !bnd.near_jump[k];
                    let want = |a: usize| {
                        if !cubic || d == 2 {
                            return 0.0;
                        }
                        let mut quad = q[0] * grad(dm.wall as usize)[a];
                        for (qj, &j) in q[1..].iter().zip(&lat.lines[k]) {
                            quad += qj * grad(j as usize)[a];
                        }
                        -(grad(i)[a] - quad)
                    };
                    for a in 0..2 {
                        let (got, want) = (u[a][i], want(a));
                        assert!(
                            (got - want).abs() < 1e-11,
                            "{closure:?} d {d}: {got} vs {want}"
                        );
                    }
                    if cubic && d == 3 && k == 0 {
                        assert!(u[0][i].abs() > 1e-6, "a cubic field is corrected");
                    }
                }
            }
            let near = bnd.near_jump.iter().filter(|&&n| n).count();
            assert_eq!(
                near > 0,
                matches!(case, FlowKind::Cavity { .. }),
                "{closure:?}"
            );
        }
    }

    #[test]
    fn cavity_boundaries_and_dummy_extrapolation() {
        let lat = Lattice::<2>::new(0.1, [10, 10], 3);
        let flow = cavity_flow();
        let bnd = Boundaries::new(&flow, &lat);
        assert!(bnd.all_neumann());
        let lids = bnd
            .walls
            .iter()
            .filter(|(_, b)| *b == Boundary::Lid)
            .count();
        assert_eq!(lids, 9, "the lid without its two corners");
        let mut u = [vec![0.3; lat.len()], vec![-0.2; lat.len()]];
        apply_velocity(&lat, &bnd, &flow, &mut u, 0.0, None);
        // Above the lid: u_D = 2·1 − u_I; beside a side wall: u_D = −u_I.
        let d = lat.index([5, 12]);
        let i = lat.index([5, 8]);
        assert_eq!(u[0][d], 2.0 - u[0][i]);
        let d = lat.index([-1, 4]);
        assert_eq!(u[1][d], -u[1][lat.index([1, 4])]);
        assert_eq!(u[0][lat.index([0, 10])], 0.0, "corner at rest");
    }
}
