//! The particle lattice (paper §2.3, Fig. 1).
//!
//! Particles are fixed interpolation points on a Cartesian lattice of spacing dp over the
//! box [0, L]^D padded with `m` layers of dummy particles. A lattice node with signed
//! coordinates c (c_a ∈ [−m, n_a + m], n_a = L_a/dp) is
//! - **fluid** when every c_a ∈ [1, n_a − 1],
//! - **wall** when every c_a ∈ [0, n_a] and some c_a ∈ {0, n_a} (walls lie on the boundary),
//! - **dummy** otherwise.
//!
//! Each dummy D has a nearest wall particle W (clamp every coordinate into [0, n_a]) and
//! an interpolation particle I = 2W − D, its reflection through W; in a corner W is the
//! corner particle and I lies on the diagonal, as in Fig. 1.
//!
//! Particles are numbered in lattice order with x slowest, so an x-slab of the lattice is
//! a contiguous block of the global numbering (what the 1D decomposition along x needs).

/// Particle kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    Fluid = 0,
    Wall = 1,
    Dummy = 2,
}

/// A dummy particle with its wall and interpolation particles (global indices).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dummy {
    pub dummy: u32,
    pub wall: u32,
    pub interp: u32,
}

/// Points of a dummy's line into the fluid that the polynomial wall closure reads
/// (`operators.wall_closure`): W − j(x_D − x_W) for j = 1 ..= LINE (j = 1 is I).
pub const LINE: usize = crate::profile::WALL_LINE_POINTS;

/// The lattice of a box domain in D dimensions, or one partition's part of it.
///
/// A partition's lattice ([`Lattice::restrict`]) holds its core particles first, then its
/// halo (Fig. 2), in local numbering; `global` maps local to global indices. Only the
/// core (`owned`) has neighbour lists, PPE rows and dummies; the halo holds copies.
#[derive(Debug, Clone)]
pub struct Lattice<const D: usize> {
    /// Spacing (L_ref).
    pub dp: f64,
    /// Dummy layers m.
    pub layers: usize,
    /// Lattice cells per axis, n_a = L_a/dp.
    pub cells: [usize; D],
    /// Nodes per axis, n_a + 1 + 2m.
    pub nodes: [usize; D],
    strides: [usize; D],
    /// Positions, structure of arrays (L_ref).
    pub pos: [Vec<f64>; D],
    pub kind: Vec<Kind>,
    /// Every (owned) dummy with its W and I, in index order.
    pub dummies: Vec<Dummy>,
    /// Each dummy's line W − j(x_D − x_W), j = 1 ..= [`LINE`] (indices as `dummies`'),
    /// in the order of `dummies`; empty unless [`Lattice::build_lines`] ran.
    pub lines: Vec<[u32; LINE]>,
    /// Particles this lattice computes: all of them, or a partition's core.
    pub owned: usize,
    /// Global index of each local particle; empty on the global lattice (identity).
    pub global: Vec<u32>,
}

impl<const D: usize> Lattice<D> {
    /// The lattice; panics where its arrays cannot be allocated (tests and small
    /// lattices: a run builds through [`Lattice::try_new`]).
    pub fn new(dp: f64, cells: [usize; D], layers: usize) -> Self {
        match Self::try_new(dp, cells, layers) {
            Ok(l) => l,
            Err(e) => panic!("{e}"),
        }
    }

    /// The lattice, or why its largest arrays (positions and kinds) cannot be allocated:
    /// reserved with `try_reserve_exact` before they are filled, so that a lattice the
    /// memory estimate let through on a host whose memory has since gone is an error,
    /// not an abort.
    pub fn try_new(dp: f64, cells: [usize; D], layers: usize) -> Result<Self, String> {
        let nodes = cells.map(|n| n + 1 + 2 * layers);
        let mut strides = [1usize; D];
        for a in (0..D.saturating_sub(1)).rev() {
            strides[a] = strides[a + 1] * nodes[a + 1];
        }
        let total: usize = nodes.iter().product();
        let no_room = |e: std::collections::TryReserveError| {
            format!("cannot allocate the lattice of {total} particles: {e}")
        };
        let mut pos: [Vec<f64>; D] = std::array::from_fn(|_| Vec::new());
        for p in &mut pos {
            p.try_reserve_exact(total).map_err(no_room)?;
        }
        let mut kind = Vec::new();
        kind.try_reserve_exact(total).map_err(no_room)?;
        let mut lat = Lattice {
            dp,
            layers,
            cells,
            nodes,
            strides,
            pos: std::array::from_fn(|_| Vec::new()),
            kind: Vec::new(),
            dummies: Vec::new(),
            lines: Vec::new(),
            owned: total,
            global: Vec::new(),
        };
        let mut dummies = Vec::new();
        for i in 0..total {
            let c = lat.coords(i);
            for a in 0..D {
                pos[a].push(c[a] as f64 * dp);
            }
            let k = lat.classify(c);
            kind.push(k);
            if k == Kind::Dummy {
                let w = lat.wall_of(c);
                let interp: [i64; D] = std::array::from_fn(|a| 2 * w[a] - c[a]);
                dummies.push(Dummy {
                    dummy: i as u32,
                    wall: lat.index(w) as u32,
                    interp: lat.index(interp) as u32,
                });
            }
        }
        lat.pos = pos;
        lat.kind = kind;
        lat.dummies = dummies;
        Ok(lat)
    }

    /// Number of particles (all kinds).
    pub fn len(&self) -> usize {
        self.kind.len()
    }

    pub fn is_empty(&self) -> bool {
        self.kind.is_empty()
    }

    /// Global index of local particle i.
    #[inline]
    pub fn global_index(&self, i: usize) -> usize {
        if self.global.is_empty() {
            i
        } else {
            self.global[i] as usize
        }
    }

    /// Whether this is the whole lattice (local and global numbering agree).
    pub fn is_global(&self) -> bool {
        self.global.is_empty()
    }

    /// Signed lattice coordinates of particle i (0 and n_a are the walls).
    #[inline]
    pub fn coords(&self, i: usize) -> [i64; D] {
        let mut r = self.global_index(i);
        std::array::from_fn(|a| {
            let c = r / self.strides[a];
            r %= self.strides[a];
            c as i64 - self.layers as i64
        })
    }

    /// Global index of the node with signed coordinates c.
    #[inline]
    pub fn index(&self, c: [i64; D]) -> usize {
        let mut i = 0usize;
        for a in 0..D {
            let s = (c[a] + self.layers as i64) as usize;
            debug_assert!(s < self.nodes[a]);
            i += s * self.strides[a];
        }
        i
    }

    /// The lattice of one partition: the global particles `order` (core first, `owned` of
    /// them, then the halo) in local numbering. Fails, naming the particle, when an owned
    /// dummy's wall or interpolation particle is not in `order`.
    pub fn restrict(&self, order: &[u32], owned: usize) -> Result<Lattice<D>, String> {
        debug_assert!(self.is_global());
        let mut local = std::collections::HashMap::with_capacity(order.len());
        for (l, &g) in order.iter().enumerate() {
            local.insert(g, l as u32);
        }
        let pos = std::array::from_fn(|a| order.iter().map(|&g| self.pos[a][g as usize]).collect());
        let kind = order.iter().map(|&g| self.kind[g as usize]).collect();
        let mut dummies = Vec::new();
        let mut lines = Vec::new();
        for (l, &g) in order[..owned].iter().enumerate() {
            if self.kind[g as usize] != Kind::Dummy {
                continue;
            }
            let k = self
                .dummies
                .binary_search_by_key(&g, |d| d.dummy)
                .map_err(|_| format!("particle {g} is a dummy without a record"))?;
            let d = self.dummies[k];
            let find = |x: u32, what: &str| {
                local.get(&x).copied().ok_or_else(|| {
                    format!("the {what} particle {x} of dummy {g} lies outside its partition")
                })
            };
            dummies.push(Dummy {
                dummy: l as u32,
                wall: find(d.wall, "wall")?,
                interp: find(d.interp, "interpolation")?,
            });
            if let Some(line) = self.lines.get(k) {
                let mut l = [0u32; LINE];
                for (m, &g) in l.iter_mut().zip(line) {
                    *m = find(g, "wall closure's line")?;
                }
                lines.push(l);
            }
        }
        Ok(Lattice {
            dp: self.dp,
            layers: self.layers,
            cells: self.cells,
            nodes: self.nodes,
            strides: self.strides,
            pos,
            kind,
            dummies,
            lines,
            owned,
            global: order.to_vec(),
        })
    }

    /// Fill [`Lattice::lines`] (the global lattice): fails where a line leaves the
    /// fluid, on a lattice with fewer than LINE · m cells along an axis.
    pub fn build_lines(&mut self) -> Result<(), String> {
        debug_assert!(self.is_global());
        let mut lines = Vec::with_capacity(self.dummies.len());
        for d in &self.dummies {
            let (cd, cw) = (self.coords(d.dummy as usize), self.coords(d.wall as usize));
            let mut l = [0u32; LINE];
            for (j, slot) in l.iter_mut().enumerate() {
                let c: [i64; D] = std::array::from_fn(|a| cw[a] - (j as i64 + 1) * (cd[a] - cw[a]));
                if (0..D).any(|a| c[a] < 0 || c[a] > self.cells[a] as i64) {
                    let need = LINE * self.layers;
                    return Err(format!(
                        "the polynomial wall closure reads {LINE} points along each dummy's \
                         line into the fluid, {need} cells deep with {} dummy layers: the \
                         lattice has {:?} cells, it needs at least {need} along every axis",
                        self.layers, self.cells
                    ));
                }
                *slot = self.index(c) as u32;
            }
            lines.push(l);
        }
        self.lines = lines;
        Ok(())
    }

    fn classify(&self, c: [i64; D]) -> Kind {
        let inside = (0..D).all(|a| c[a] >= 0 && c[a] <= self.cells[a] as i64);
        if !inside {
            return Kind::Dummy;
        }
        let on_wall = (0..D).any(|a| c[a] == 0 || c[a] == self.cells[a] as i64);
        if on_wall { Kind::Wall } else { Kind::Fluid }
    }

    /// The nearest wall node of a dummy: every coordinate clamped into [0, n_a].
    fn wall_of(&self, c: [i64; D]) -> [i64; D] {
        std::array::from_fn(|a| c[a].clamp(0, self.cells[a] as i64))
    }

    /// For a dummy: Δξ = |x_D − x_W| (L_ref) and the outward unit normal (x_D − x_W)/Δξ.
    pub fn dummy_geometry(&self, d: &Dummy) -> (f64, [f64; D]) {
        let (i, w) = (d.dummy as usize, d.wall as usize);
        let v: [f64; D] = std::array::from_fn(|a| self.pos[a][i] - self.pos[a][w]);
        let len = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        (len, v.map(|x| x / len))
    }

    /// Position of particle i.
    #[inline]
    pub fn x(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|a| self.pos[a][i])
    }

    /// Whether wall particle i lies on face (axis, high side).
    pub fn on_face(&self, i: usize, axis: usize, high: bool) -> bool {
        let c = self.coords(i)[axis];
        if high {
            c == self.cells[axis] as i64
        } else {
            c == 0
        }
    }

    /// Particle counts (fluid, wall, dummy).
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut n = [0usize; 3];
        for k in &self.kind {
            n[*k as usize] += 1;
        }
        (n[0], n[1], n[2])
    }

    /// The particle nearest to x among fluid and wall particles (global index).
    pub fn nearest_inside(&self, x: &[f64]) -> usize {
        let c: [i64; D] = std::array::from_fn(|a| {
            ((x[a] / self.dp).round() as i64).clamp(0, self.cells[a] as i64)
        });
        self.index(c)
    }

    /// Field value at x by multilinear interpolation between lattice nodes (x inside the
    /// box); `phi` in global numbering.
    pub fn interpolate(&self, phi: &[f64], x: &[f64; D]) -> f64 {
        let mut base = [0i64; D];
        let mut frac = [0f64; D];
        for a in 0..D {
            let s = x[a] / self.dp;
            let f = s.floor().clamp(0.0, (self.cells[a] - 1) as f64);
            base[a] = f as i64;
            frac[a] = s - f;
        }
        let mut acc = 0.0;
        for corner in 0..(1usize << D) {
            let mut w = 1.0;
            let c: [i64; D] = std::array::from_fn(|a| {
                let up = (corner >> a) & 1 == 1;
                w *= if up { frac[a] } else { 1.0 - frac[a] };
                base[a] + up as i64
            });
            if w != 0.0 {
                acc += w * phi[self.index(c)];
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_kinds_2d() {
        let lat = Lattice::<2>::new(0.1, [10, 10], 3);
        assert_eq!(lat.len(), 17 * 17);
        let (f, w, d) = lat.counts();
        assert_eq!(f, 9 * 9);
        assert_eq!(w, 11 * 11 - 81);
        assert_eq!(d, 17 * 17 - 121);
        assert_eq!(lat.dummies.len(), d);
        for i in 0..lat.len() {
            assert_eq!(lat.index(lat.coords(i)), i);
        }
    }

    /// Fig. 1: the reflection through the nearest wall particle, corners included.
    #[test]
    fn dummies_reflect_through_their_wall_3d() {
        let lat = Lattice::<3>::new(0.1, [8, 9, 10], 3);
        for d in &lat.dummies {
            let (cd, cw, ci) = (
                lat.coords(d.dummy as usize),
                lat.coords(d.wall as usize),
                lat.coords(d.interp as usize),
            );
            assert_eq!(lat.kind[d.wall as usize], Kind::Wall);
            assert_ne!(lat.kind[d.interp as usize], Kind::Dummy);
            for a in 0..3 {
                assert_eq!(ci[a] - cw[a], cw[a] - cd[a], "I = 2W - D");
            }
            // W is the nearest wall node: no wall node is closer.
            let dist2 = |c: [i64; 3]| (0..3).map(|a| (c[a] - cd[a]).pow(2)).sum::<i64>();
            let best = dist2(cw);
            for (j, k) in lat.kind.iter().enumerate() {
                if *k == Kind::Wall {
                    assert!(dist2(lat.coords(j)) >= best);
                }
            }
        }
        // A concave corner: D = (−2, −1, 5) → W = (0, 0, 5), I = (2, 1, 5).
        let i = lat.index([-2, -1, 5]);
        let d = lat.dummies.iter().find(|d| d.dummy as usize == i).unwrap();
        assert_eq!(lat.coords(d.wall as usize), [0, 0, 5]);
        assert_eq!(lat.coords(d.interp as usize), [2, 1, 5]);
        let (dxi, n) = lat.dummy_geometry(d);
        assert!((dxi - 0.1 * 5f64.sqrt()).abs() < 1e-12);
        assert!((n[0] + 2.0 / 5f64.sqrt()).abs() < 1e-12 && n[2] == 0.0);
    }

    #[test]
    fn multilinear_interpolation_is_exact_for_bilinear_fields() {
        let lat = Lattice::<2>::new(0.1, [10, 10], 3);
        let phi: Vec<f64> = (0..lat.len())
            .map(|i| {
                let x = lat.x(i);
                1.0 + 2.0 * x[0] - x[1] + 3.0 * x[0] * x[1]
            })
            .collect();
        let p = [0.437, 0.912];
        let exact = 1.0 + 2.0 * p[0] - p[1] + 3.0 * p[0] * p[1];
        assert!((lat.interpolate(&phi, &p) - exact).abs() < 1e-12);
    }
}
