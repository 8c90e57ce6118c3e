//! The pressure Poisson equation (paper eq. 9, §3.2.3): assembled once, in CSR.
//!
//! One unknown per particle (fluid, wall and dummy), global numbering; a partition
//! assembles the rows of its core (`owned`) with global column indices. Rows:
//! - fluid, and walls that solve the PPE (Neumann boundaries):
//!   Σ_j c_ij (p_i − p_j) = (1/Δt) ∇·u*_i with c_ij = V_j (1/ρ_i + 1/ρ_j) G_ij (eq. 5);
//! - walls with a Dirichlet pressure: p_W = p_bc(t); dummies of an exact-state boundary:
//!   p_D = p_exact(x_D, t);
//! - dummies (the table in [`crate::bc`]): p_D − 2p_W + p_I = 0 (eq. 11) or
//!   p_D − p_I = 2Δξ ρ g·n (eq. 12);
//! - the pinned particle, if any: p = pin value.
//!
//! Every row is then scaled so that its diagonal is 1 (row scaling, §3.2.3); the scale is
//! kept so that the right-hand side, rebuilt each step, gets the same factor.

use crate::bc::{self, Boundaries, PressureBc};
use crate::flows::Flow;
use crate::lattice::{Kind, Lattice};
use crate::operators::Sph;

mod tolerance;
pub use tolerance::{AutoTolerance, auto_tolerance};

/// What a row's right-hand side is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RowKind {
    /// scale · (∇·u*)/Δt
    Laplace,
    /// p_exact(x, t^{n+1})
    ExactDirichlet,
    /// 0
    DummyDirichlet,
    /// 2Δξ ρ g·n (kept in `value`)
    DummyNeumann,
    /// the pin value (kept in `value`)
    Pin,
    /// a Neumann dummy's slope term c v·∇p_W, rebuilt each step from the wall's momentum
    /// balance ([`MomentumRow`]); `value` keeps its constant part c ρ v·g
    DummyMomentum,
}

/// A Neumann dummy row whose right-hand side changes with the flow: c v·∇p_W with
/// ∇p_W = ρ(g + f(x_W, t) + ν∇²u_W), f a body-force field (the manufactured flow) and the
/// viscous term only for the polynomial closure (eq. 12 keeps ρg).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentumRow {
    /// Local row (the dummy).
    pub row: u32,
    /// Local index of its wall particle.
    pub wall: u32,
    /// v = x_D − x_W (L_ref), the first D entries.
    pub v: [f64; 3],
    /// c: 2 for eq. 12, [`bc::NEUMANN_WEIGHTS`]' slope weight for the polynomial.
    pub weight: f64,
    /// Whether ν∇²u_W enters (the polynomial closure).
    pub viscous: bool,
}

/// The assembled, row-scaled PPE.
#[derive(Debug, Clone)]
pub struct Ppe {
    pub row_start: Vec<usize>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
    pub kind: Vec<RowKind>,
    /// Laplace rows: 1/diagonal; DummyNeumann and Pin rows: their right-hand side.
    pub value: Vec<f64>,
    /// The pinned particle (local index).
    pub pin: Option<usize>,
    /// Global index of row 0.
    pub first: usize,
    /// The [`RowKind::DummyMomentum`] rows, in row order.
    pub momentum: Vec<MomentumRow>,
}

impl Ppe {
    pub fn rows(&self) -> usize {
        self.kind.len()
    }

    pub fn nnz(&self) -> usize {
        self.col.len()
    }

    /// Assemble the owned rows. `pin` is the (local) particle whose pressure is held, if
    /// it is owned here.
    pub fn assemble<const D: usize>(
        sph: &Sph<'_, D>,
        bnd: &Boundaries,
        flow: &Flow,
        body_force: Option<&[f64]>,
        pin: Option<(usize, f64)>,
    ) -> Self {
        let lat: &Lattice<D> = sph.lat;
        let n = lat.owned;
        let gl = |i: usize| lat.global_index(i) as u32;
        let mut row_start = Vec::with_capacity(n + 1);
        row_start.push(0);
        let mut col: Vec<u32> = Vec::with_capacity(sph.nb.pairs() + n);
        let mut val: Vec<f64> = Vec::with_capacity(sph.nb.pairs() + n);
        let mut kind = Vec::with_capacity(n);
        let mut value = Vec::with_capacity(n);
        let two_over_rho = 2.0 / flow.rho;
        let mut lrow: Vec<(u32, f64)> = Vec::with_capacity(256);
        let momentum = rows(sph, bnd, flow, body_force, pin, |i, r| {
            let (k, v) = match r {
                Row::Laplace => {
                    // The formula of cuda/ppe.cu's Laplace rows, term by term.
                    lrow.clear();
                    let mut diag = 0.0;
                    sph.for_each_pair(i, |j, _, vg| {
                        let c = laplace_coefficient(two_over_rho, vg);
                        diag += c;
                        lrow.push((gl(j), -c));
                    });
                    lrow.push((gl(i), diag));
                    let s = 1.0 / diag;
                    for e in lrow.iter_mut() {
                        e.1 *= s;
                    }
                    lrow.sort_unstable_by_key(|e| e.0);
                    for &(c, x) in &lrow {
                        col.push(c);
                        val.push(x);
                    }
                    (RowKind::Laplace, s)
                }
                Row::Fixed(k, v, entries) => {
                    for &(c, x) in entries {
                        col.push(c);
                        val.push(x);
                    }
                    (k, v)
                }
            };
            row_start.push(col.len());
            kind.push(k);
            value.push(v);
        });
        Ppe {
            row_start,
            col,
            val,
            kind,
            value,
            pin: pin.map(|(p, _)| p),
            first: lat.global_index(0),
            momentum,
        }
    }

    /// The PPE without its Laplace rows' values, for assembly on a device: `row_start`
    /// (a Laplace row holds its neighbours and itself), the kinds and right-hand-side
    /// values (0 for Laplace rows: the device writes 1/diagonal), `col` and `val` empty;
    /// and the boundary rows' entries at their places in the CSR arrays. A few bytes a
    /// particle on the host instead of the whole matrix.
    pub fn layout<const D: usize>(
        sph: &Sph<'_, D>,
        bnd: &Boundaries,
        flow: &Flow,
        body_force: Option<&[f64]>,
        pin: Option<(usize, f64)>,
    ) -> (Self, FixedEntries) {
        let lat: &Lattice<D> = sph.lat;
        let n = lat.owned;
        let mut row_start = Vec::with_capacity(n + 1);
        row_start.push(0usize);
        let mut kind = Vec::with_capacity(n);
        let mut value = Vec::with_capacity(n);
        let mut fixed = FixedEntries::default();
        let mut at = 0usize;
        let momentum = rows(sph, bnd, flow, body_force, pin, |i, r| {
            let (k, v, len) = match r {
                Row::Laplace => (RowKind::Laplace, 0.0, sph.nb.of(i).len() + 1),
                Row::Fixed(k, v, entries) => {
                    for (m, &(c, x)) in entries.iter().enumerate() {
                        fixed.at.push((at + m) as u64);
                        fixed.col.push(c);
                        fixed.val.push(x);
                    }
                    (k, v, entries.len())
                }
            };
            at += len;
            row_start.push(at);
            kind.push(k);
            value.push(v);
        });
        let ppe = Ppe {
            row_start,
            col: Vec::new(),
            val: Vec::new(),
            kind,
            value,
            pin: pin.map(|(p, _)| p),
            first: lat.global_index(0),
            momentum,
        };
        (ppe, fixed)
    }

    /// Drop the matrix (kinds and values stay, for the RHS).
    pub fn free_matrix(&mut self) {
        self.row_start = Vec::new();
        self.col = Vec::new();
        self.val = Vec::new();
    }

    /// The rows, as the solver takes them.
    pub fn local_rows(&self) -> LocalRows<'_> {
        LocalRows {
            first: self.first,
            row_start: &self.row_start,
            col: &self.col,
            val: &self.val,
        }
    }

    /// y = A x (x in global numbering; for the whole lattice's matrix).
    pub fn matvec(&self, x: &[f64]) -> Vec<f64> {
        (0..self.rows())
            .map(|i| {
                (self.row_start[i]..self.row_start[i + 1])
                    .map(|k| self.val[k] * x[self.col[k] as usize])
                    .sum()
            })
            .collect()
    }

    /// The diagonal entry of row i.
    pub fn diagonal(&self, i: usize) -> f64 {
        (self.row_start[i]..self.row_start[i + 1])
            .find(|&k| self.col[k] as usize == i)
            .map_or(0.0, |k| self.val[k])
    }
}

/// The boundary rows' entries (walls with a Dirichlet pressure, dummies, the pin), each
/// at its index in the CSR arrays: [`Ppe::layout`]'s part of a device assembly.
#[derive(Debug, Clone, Default)]
pub struct FixedEntries {
    pub at: Vec<u64>,
    pub col: Vec<u32>,
    pub val: Vec<f64>,
}

/// One row of the PPE, as the BC table makes it.
enum Row<'r> {
    /// Σ_j c_ij (p_i − p_j), scaled to a unit diagonal (computed by the backend).
    Laplace,
    /// A boundary row: its kind, right-hand-side value and entries, sorted by column.
    Fixed(RowKind, f64, &'r [(u32, f64)]),
}

/// The Laplace row's coefficient of neighbour j, (2/ρ) V_j G_ij p_ij, before the row is
/// scaled by its diagonal (the formula of cuda/ppe.cu's Laplace rows).
#[inline(always)]
pub fn laplace_coefficient(two_over_rho: f64, vg: f64) -> f64 {
    two_over_rho * vg
}

/// The unscaled Laplace row of particle i applied to p: Σ_j c_ij (p_i − p_j), with the
/// coefficients of [`laplace_coefficient`] (the assembled row times its diagonal).
pub fn laplace_product<const D: usize>(sph: &Sph<'_, D>, rho: f64, i: usize, p: &[f64]) -> f64 {
    let two_over_rho = 2.0 / rho;
    let mut s = 0.0;
    sph.for_each_pair(i, |j, _, vg| {
        s += laplace_coefficient(two_over_rho, vg) * (p[i] - p[j])
    });
    s
}

/// Walk the owned rows in order, telling each one's form (one place for the BC table's
/// pressure rows, shared by the host and the device assembly); returns the rows whose
/// right-hand side the flow rebuilds each step.
fn rows<const D: usize>(
    sph: &Sph<'_, D>,
    bnd: &Boundaries,
    flow: &Flow,
    body_force: Option<&[f64]>,
    pin: Option<(usize, f64)>,
    mut each: impl FnMut(usize, Row<'_>),
) -> Vec<MomentumRow> {
    let mut momentum = Vec::new();
    let force_field = flow.body_force_at::<D>(&[0.0; D], 0.0).is_some();
    let lat: &Lattice<D> = sph.lat;
    let gl = |i: usize| lat.global_index(i) as u32;
    let mut wall_cursor = 0usize;
    let mut dummy_cursor = 0usize;
    let mut row: Vec<(u32, f64)> = Vec::with_capacity(8);
    // Δξ ρ g·n of a Neumann dummy (Δξ its distance from the wall, n the wall's normal).
    let rho_g_dxi = |d: &crate::lattice::Dummy| {
        let (dxi, nrm) = lat.dummy_geometry(d);
        let gn: f64 = body_force.map_or(0.0, |g| (0..D).map(|a| g[a] * nrm[a]).sum());
        dxi * flow.rho * gn
    };
    for i in 0..lat.owned {
        row.clear();
        let wall_bc = (lat.kind[i] == Kind::Wall).then(|| {
            let (w, b) = bnd.walls[wall_cursor];
            debug_assert_eq!(w as usize, i);
            wall_cursor += 1;
            bc::rule(b).pressure
        });
        let dummy = (lat.kind[i] == Kind::Dummy).then(|| {
            let d = (lat.dummies[dummy_cursor], bnd.dummies[dummy_cursor]);
            debug_assert_eq!(d.0.dummy as usize, i);
            dummy_cursor += 1;
            d
        });
        let (k, v) = if let Some((_, v)) = pin.filter(|(p, _)| *p == i) {
            row.push((gl(i), 1.0));
            (RowKind::Pin, v)
        } else {
            match (lat.kind[i], wall_bc, dummy) {
                (Kind::Fluid, _, _) => {
                    each(i, Row::Laplace);
                    continue;
                }
                (Kind::Wall, Some(bc), _) if bc.wall_solves() => {
                    each(i, Row::Laplace);
                    continue;
                }
                (Kind::Wall, _, _) => {
                    row.push((gl(i), 1.0));
                    (RowKind::ExactDirichlet, 0.0)
                }
                (Kind::Dummy, _, None) => unreachable!("a dummy has its table entry"),
                (Kind::Dummy, _, Some((d, b))) => {
                    row.push((gl(i), 1.0));
                    match bc::rule(b).pressure {
                        PressureBc::Exact => (RowKind::ExactDirichlet, 0.0),
                        PressureBc::Dirichlet => {
                            row.push((gl(d.wall as usize), -2.0));
                            row.push((gl(d.interp as usize), 1.0));
                            (RowKind::DummyDirichlet, 0.0)
                        }
                        PressureBc::Neumann => {
                            row.push((gl(d.interp as usize), -1.0));
                            let value = 2.0 * rho_g_dxi(&d);
                            if force_field {
                                momentum.push(momentum_row(lat, &d, i, 2.0, false));
                                (RowKind::DummyMomentum, value)
                            } else {
                                (RowKind::DummyNeumann, value)
                            }
                        }
                        PressureBc::DirichletPolynomial => {
                            let e = bc::closure_weights(flow.closure);
                            let line = &lat.lines[dummy_cursor - 1];
                            row.push((gl(d.wall as usize), -e[0]));
                            for (ej, &j) in e[1..].iter().zip(line) {
                                row.push((gl(j as usize), -ej));
                            }
                            (RowKind::DummyDirichlet, 0.0)
                        }
                        PressureBc::NeumannPolynomial => {
                            let ((m, c), line) =
                                (bc::NEUMANN_WEIGHTS, &lat.lines[dummy_cursor - 1]);
                            if m[0] != 0.0 {
                                row.push((gl(d.wall as usize), -m[0]));
                            }
                            for (mj, &j) in m[1..].iter().zip(line) {
                                row.push((gl(j as usize), -mj));
                            }
                            momentum.push(momentum_row(lat, &d, i, c, true));
                            (RowKind::DummyMomentum, c * rho_g_dxi(&d))
                        }
                    }
                }
            }
        };
        row.sort_unstable_by_key(|e| e.0);
        each(i, Row::Fixed(k, v, &row));
    }
    momentum
}

/// The [`MomentumRow`] of dummy `d` (local row `i`).
fn momentum_row<const D: usize>(
    lat: &Lattice<D>,
    d: &crate::lattice::Dummy,
    i: usize,
    weight: f64,
    viscous: bool,
) -> MomentumRow {
    let (w, x) = (d.wall as usize, d.dummy as usize);
    let mut v = [0.0; 3];
    for (a, va) in v.iter_mut().enumerate().take(D) {
        *va = lat.pos[a][x] - lat.pos[a][w];
    }
    MomentumRow {
        row: i as u32,
        wall: d.wall,
        v,
        weight,
        viscous,
    }
}

/// The local rows of the PPE on this rank, global numbering.
#[derive(Debug, Clone, Copy)]
pub struct LocalRows<'a> {
    /// Global index of the first row.
    pub first: usize,
    pub row_start: &'a [usize],
    pub col: &'a [u32],
    pub val: &'a [f64],
}

impl LocalRows<'_> {
    pub fn len(&self) -> usize {
        self.row_start.len() - 1
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{cavity_flow, tg_flow, with_grid_sph};

    #[test]
    fn unit_diagonal_and_boundary_rows() {
        with_grid_sph(0.1, 2f64.sqrt(), |lat, sph| {
            let exact_state = crate::flows::Flow {
                dummy_velocity: crate::profile::DummyVelocityMode::ExactState,
                ..tg_flow()
            };
            for flow in [cavity_flow(), tg_flow(), exact_state] {
                let bnd = Boundaries::new(&flow, lat);
                let g = [0.0, -9.81];
                let ppe = Ppe::assemble(sph, &bnd, &flow, Some(&g), None);
                assert_eq!(ppe.rows(), lat.len());
                for i in 0..ppe.rows() {
                    assert!((ppe.diagonal(i) - 1.0).abs() < 1e-14, "row {i}");
                }
                for (d, b) in lat.dummies.iter().zip(&bnd.dummies) {
                    let i = d.dummy as usize;
                    let r = ppe.row_start[i]..ppe.row_start[i + 1];
                    let entries: Vec<(u32, f64)> = r.map(|k| (ppe.col[k], ppe.val[k])).collect();
                    match bc::rule(*b).pressure {
                        PressureBc::Exact => {
                            assert_eq!(ppe.kind[i], RowKind::ExactDirichlet);
                            assert_eq!(entries, [(d.dummy, 1.0)]);
                        }
                        PressureBc::Dirichlet => {
                            assert_eq!(ppe.kind[i], RowKind::DummyDirichlet);
                            assert!(
                                entries.contains(&(d.wall, -2.0))
                                    && entries.contains(&(d.interp, 1.0))
                            );
                            assert_eq!(entries.len(), 3);
                        }
                        PressureBc::Neumann => {
                            assert_eq!(ppe.kind[i], RowKind::DummyNeumann);
                            assert_eq!(entries.len(), 2);
                            // Hydrostatic check: p = ρ g·x satisfies p_D − p_I = 2Δξ ρ g·n.
                            let p = |j: usize| 1.0 * (g[0] * lat.pos[0][j] + g[1] * lat.pos[1][j]);
                            let lhs = p(i) - p(d.interp as usize);
                            assert!(
                                (lhs - ppe.value[i]).abs() < 1e-12,
                                "{lhs} vs {}",
                                ppe.value[i]
                            );
                        }
                        PressureBc::DirichletPolynomial | PressureBc::NeumannPolynomial => {
                            unreachable!("these flows close their walls by the mirror")
                        }
                    }
                }
            }
        });
    }

    /// [`laplace_product`] is the assembled Laplace row's product with p, unscaled: (A p)_i
    /// = value_i · laplace_product(i, p) on every Laplace row.
    #[test]
    fn the_laplace_product_is_the_assembled_rows() {
        with_grid_sph(0.1, 2f64.sqrt(), |lat, sph| {
            let flow = cavity_flow();
            let bnd = Boundaries::new(&flow, lat);
            let ppe = Ppe::assemble(sph, &bnd, &flow, None, None);
            let p: Vec<f64> = (0..lat.len())
                .map(|i| (3.0 * lat.pos[0][i]).sin() + lat.pos[1][i].powi(3))
                .collect();
            let mut rows = 0;
            for i in 0..ppe.rows() {
                if ppe.kind[i] != RowKind::Laplace {
                    continue;
                }
                let (a, b) = (ppe.row_start[i], ppe.row_start[i + 1]);
                let ap: f64 = (a..b).map(|k| ppe.val[k] * p[ppe.col[k] as usize]).sum();
                let want = ppe.value[i] * laplace_product(sph, flow.rho, i, &p);
                assert!(
                    (ap - want).abs() < 1e-12 * (1.0 + ap.abs()),
                    "row {i}: {ap} vs {want}"
                );
                rows += 1;
            }
            assert!(rows > 50, "{rows} Laplace rows");
        });
    }

    /// The device assembly's layout is the host matrix's: the same row pointers, kinds and
    /// boundary values, and its fixed entries are the host's boundary rows, in place.
    #[test]
    fn layout_matches_the_assembled_matrix() {
        with_grid_sph(0.1, 2f64.sqrt(), |lat, sph| {
            for flow in [cavity_flow(), tg_flow()] {
                let bnd = Boundaries::new(&flow, lat);
                let g = [0.0, -9.81];
                let pin = Some((lat.nearest_inside(&[0.0, 0.5]), 0.25));
                let full = Ppe::assemble(sph, &bnd, &flow, Some(&g), pin);
                let (lay, fixed) = Ppe::layout(sph, &bnd, &flow, Some(&g), pin);
                assert_eq!(lay.row_start, full.row_start);
                assert_eq!(lay.kind, full.kind);
                assert!(lay.col.is_empty() && lay.val.is_empty());
                let mut covered = vec![false; full.nnz()];
                for k in 0..fixed.at.len() {
                    let at = fixed.at[k] as usize;
                    assert_eq!((fixed.col[k], fixed.val[k]), (full.col[at], full.val[at]));
                    covered[at] = true;
                }
                for i in 0..full.rows() {
                    let r = full.row_start[i]..full.row_start[i + 1];
                    let laplace = full.kind[i] == RowKind::Laplace;
                    assert!(r.clone().all(|k| covered[k] != laplace), "row {i}");
                    if laplace {
                        assert_eq!(lay.value[i], 0.0);
                    } else {
                        assert_eq!(lay.value[i], full.value[i]);
                    }
                }
            }
        });
    }

    /// Without a pin the all-Neumann matrix annihilates constants (singular); the pin
    /// replaces one row by the identity, which removes the null space.
    #[test]
    fn all_neumann_is_singular_until_pinned() {
        with_grid_sph(0.1, 2f64.sqrt(), |lat, sph| {
            let flow = cavity_flow();
            let bnd = Boundaries::new(&flow, lat);
            let ppe = Ppe::assemble(sph, &bnd, &flow, None, None);
            let ones = vec![1.0; lat.len()];
            let r = ppe.matvec(&ones);
            assert!(r.iter().all(|v| v.abs() < 1e-12));
            let pin = lat.nearest_inside(&[0.0, 0.5]);
            let ppe = Ppe::assemble(sph, &bnd, &flow, None, Some((pin, 0.0)));
            let r = ppe.matvec(&ones);
            assert_eq!(r[pin], 1.0);
            assert_eq!(ppe.kind[pin], RowKind::Pin);
        });
    }
}
