//! 1D decomposition along x by neighbour-list cells (paper §3.1, Fig. 2).
//!
//! The lattice numbers particles with x slowest, so a run of whole x-planes is a contiguous
//! block of the global numbering. Planes are grouped into the columns of the neighbour
//! search's cells (edge ≥ 2h); cuts fall between columns, placed so that each partition
//! holds as close to 1/N of the particles as the columns allow. A partition's core is its
//! block; its halo is the `reach` planes on either side that its kernel sums read
//! (reach = ⌊2h/dp⌋), which always lie in the adjacent partition's core because a column
//! holds at least that many planes. A partition's local numbering is its core, then the
//! left halo, then the right halo (halo appended after the core).
//!
//! Each owned dummy must find its wall and interpolation particles in its own core, so
//! that the velocity boundary conditions (eq. 11) need no halo; a decomposition that
//! breaks this is refused.

use crate::lattice::Lattice;
use std::ops::Range;

/// One partition, global numbering for the ranges.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Part {
    pub index: usize,
    /// Global particles of the core.
    pub core: Range<usize>,
    /// The left halo: the tail of partition k−1's core (empty for k = 0).
    pub left: Range<usize>,
    /// The right halo: the head of partition k+1's core (empty for the last).
    pub right: Range<usize>,
    /// Owned (local) rows whose sums read no halo: computed before the halo arrives.
    pub inner: Range<usize>,
}

impl Part {
    /// Core particles (= PPE rows of this partition).
    pub fn owned(&self) -> usize {
        self.core.len()
    }

    /// Local particles: core and halo.
    pub fn local_len(&self) -> usize {
        self.core.len() + self.left.len() + self.right.len()
    }

    /// Global index of each local particle: core, left halo, right halo.
    pub fn order(&self) -> Vec<u32> {
        self.core
            .clone()
            .chain(self.left.clone())
            .chain(self.right.clone())
            .map(|g| g as u32)
            .collect()
    }

    /// Local positions of the left halo.
    pub fn left_local(&self) -> Range<usize> {
        let s = self.owned();
        s..s + self.left.len()
    }

    /// Local positions of the right halo.
    pub fn right_local(&self) -> Range<usize> {
        let s = self.owned() + self.left.len();
        s..s + self.right.len()
    }

    /// Local rows of the core that form the halo of partition `other` (a neighbour).
    pub fn sent_to(&self, other: &Part) -> Range<usize> {
        let h = if other.index + 1 == self.index {
            &other.right
        } else {
            &other.left
        };
        debug_assert!(h.is_empty() || (h.start >= self.core.start && h.end <= self.core.end));
        h.start.saturating_sub(self.core.start)..h.end.saturating_sub(self.core.start)
    }

    /// Owned rows that read the halo: computed after it arrives.
    pub fn boundary_rows(&self) -> [Range<usize>; 2] {
        [0..self.inner.start, self.inner.end..self.owned()]
    }
}

/// Why a decomposition was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("partitions: {0}")]
pub struct PartitionError(pub String);

/// The partitions of a lattice.
#[derive(Debug, Clone)]
pub struct Decomposition {
    pub parts: Vec<Part>,
    /// Particles per x-plane.
    pub plane: usize,
    /// Planes of halo on each side: ⌊2h/dp⌋.
    pub reach: usize,
}

/// What a decomposition needs of a lattice: its shape along x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape {
    /// Spacing (L_ref).
    pub dp: f64,
    /// Dummy layers m.
    pub layers: usize,
    /// Lattice cells along x, n_0.
    pub cells_x: usize,
    /// Nodes along x, n_0 + 1 + 2m: the planes.
    pub planes: usize,
    /// Particles per x-plane.
    pub plane: usize,
}

impl Shape {
    pub fn of<const D: usize>(lat: &Lattice<D>) -> Self {
        Shape {
            dp: lat.dp,
            layers: lat.layers,
            cells_x: lat.cells[0],
            planes: lat.nodes[0],
            plane: lat.len() / lat.nodes[0],
        }
    }

    /// The shape of a profile's lattice, before any particle exists (a checked profile).
    pub fn of_profile(p: &crate::profile::Profile) -> Self {
        let m = p.dummy_layers();
        let nodes: Vec<usize> = p.cells().iter().map(|&c| c + 1 + 2 * m).collect();
        Shape {
            dp: p.particles.dp,
            layers: m,
            cells_x: p.cells()[0],
            planes: nodes[0],
            plane: nodes[1..].iter().product(),
        }
    }
}

impl Decomposition {
    /// Split `lat` into `n` partitions along x for kernel support `support` (= 2h).
    pub fn new<const D: usize>(
        lat: &Lattice<D>,
        support: f64,
        n: usize,
    ) -> Result<Self, PartitionError> {
        assert!(lat.is_global());
        let d = Self::of_shape(Shape::of(lat), support, n)?;
        // Every dummy's wall and interpolation particle in the dummy's own core.
        for du in &lat.dummies {
            let k = d.owner(du.dummy as usize);
            for (what, g) in [("wall", du.wall), ("interpolation", du.interp)] {
                if d.owner(g as usize) != k {
                    return Err(PartitionError(format!(
                        "{n} partitions: the dummy at x = {:?} reflects through partition {}'s \
                         {what} particle, outside its own partition {k}; use fewer partitions",
                        lat.x(du.dummy as usize),
                        d.owner(g as usize)
                    )));
                }
            }
        }
        // The polynomial closure's lines too (a first or last partition narrower than
        // the lines' depth would split them).
        for (du, line) in lat.dummies.iter().zip(&lat.lines) {
            let k = d.owner(du.dummy as usize);
            if let Some(&g) = line.iter().find(|&&g| d.owner(g as usize) != k) {
                return Err(PartitionError(format!(
                    "{n} partitions: the polynomial wall closure of the dummy at x = {:?} reads \
                     the particle at x = {:?} in partition {}, outside its own partition {k}; \
                     use fewer partitions",
                    lat.x(du.dummy as usize),
                    lat.x(g as usize),
                    d.owner(g as usize)
                )));
            }
        }
        Ok(d)
    }

    /// The decomposition of a lattice of this shape: the same cuts as [`Decomposition::new`]
    /// makes, computed before any particle exists (so that a refused partition count is
    /// known before a run directory is made or memory taken).
    ///
    /// A count that does not fit is refused with the largest count that does.
    pub fn of_shape(shape: Shape, support: f64, n: usize) -> Result<Self, PartitionError> {
        if n == 0 {
            return Err(PartitionError("must be ≥ 1".into()));
        }
        Self::cut(shape, support, n).map_err(|(e, ncol)| {
            // The counts below n that could fit, from the largest: the first that does.
            let most = (1..n.min(ncol + 1))
                .rev()
                .find(|&m| Self::cut(shape, support, m).is_ok())
                .unwrap_or(1);
            PartitionError(format!("{e}; use at most {most}"))
        })
    }

    /// [`Decomposition::of_shape`] for `n ≥ 1`; a refusal says why and how many columns
    /// the lattice has.
    fn cut(shape: Shape, support: f64, n: usize) -> Result<Self, (String, usize)> {
        let planes = shape.planes;
        let plane = shape.plane;
        // The neighbour search's cell columns along x (as in Neighbours::build).
        let m = shape.layers as f64;
        let (lo, hi) = (-m * shape.dp, (shape.cells_x as f64 + m) * shape.dp);
        let ncell = (((hi - lo) / support).floor() as usize).max(1);
        let edge = (hi - lo) / ncell as f64;
        let column = |c: usize| {
            let x = (c as f64 - m) * shape.dp;
            (((x - lo) / edge) as usize).min(ncell - 1)
        };
        // First plane of each column.
        let mut col_start = vec![0usize];
        for c in 1..planes {
            if column(c) != column(c - 1) {
                col_start.push(c);
            }
        }
        let ncol = col_start.len();
        if n > ncol {
            return Err((
                format!(
                    "{n} partitions, but the lattice has only {ncol} neighbour-list columns \
                     along x (cell edge {edge:.4e})"
                ),
                ncol,
            ));
        }
        col_start.push(planes);
        // Cut k at the column boundary nearest to k/n of the planes, keeping ≥ 1 column each;
        // the end partitions keep their dummies' reflections (2m + 1 planes from the end).
        let edge_planes = 2 * shape.layers + 1;
        let mut cuts = vec![0usize]; // indices into col_start
        for k in 1..n {
            let target = k as f64 * planes as f64 / n as f64;
            let prev = *cuts.last().expect("non-empty");
            let (lo_c, hi_c) = (prev + 1, ncol - (n - k));
            let best = (lo_c..=hi_c)
                .filter(|&c| col_start[c] >= edge_planes && planes - col_start[c] >= edge_planes)
                .min_by(|&a, &b| {
                    let da = (col_start[a] as f64 - target).abs();
                    let db = (col_start[b] as f64 - target).abs();
                    da.total_cmp(&db)
                })
                .ok_or_else(|| {
                    (
                        format!(
                            "{n} partitions do not fit: {planes} planes along x in {ncol} \
                             columns, and each end partition needs {edge_planes} planes"
                        ),
                        ncol,
                    )
                })?;
            cuts.push(best);
        }
        cuts.push(ncol);
        let reach = ((support / shape.dp) * (1.0 + 1e-12)).floor() as usize;
        let first_plane: Vec<usize> = cuts.iter().map(|&c| col_start[c]).collect();
        let mut parts = Vec::with_capacity(n);
        for k in 0..n {
            let (p0, p1) = (first_plane[k], first_plane[k + 1]);
            let left = if k > 0 {
                let s = p0.saturating_sub(reach).max(first_plane[k - 1]);
                s * plane..p0 * plane
            } else {
                0..0
            };
            let right = if k + 1 < n {
                let e = (p1 + reach).min(first_plane[k + 2]);
                p1 * plane..e * plane
            } else {
                0..0
            };
            for (side, h) in [("left", &left), ("right", &right)] {
                if !h.is_empty() && h.len() < reach * plane {
                    return Err((
                        format!(
                            "partition {k}'s {side} neighbour is narrower than the kernel \
                             support ({} planes, {reach} needed)",
                            h.len() / plane
                        ),
                        ncol,
                    ));
                }
            }
            let owned = (p1 - p0) * plane;
            let (a, b) = (
                if k > 0 { reach * plane } else { 0 },
                if k + 1 < n { reach * plane } else { 0 },
            );
            let inner = if a + b < owned { a..owned - b } else { 0..0 };
            parts.push(Part {
                index: k,
                core: p0 * plane..p1 * plane,
                left,
                right,
                inner,
            });
        }
        Ok(Decomposition {
            parts,
            plane,
            reach,
        })
    }

    /// The partition that owns global particle g.
    pub fn owner(&self, g: usize) -> usize {
        self.parts.partition_point(|p| p.core.end <= g)
    }

    /// Load imbalance: max core / mean core − 1.
    pub fn imbalance(&self) -> f64 {
        let n = self.parts.len() as f64;
        let total: usize = self.parts.iter().map(Part::owned).sum();
        let max = self.parts.iter().map(Part::owned).max().unwrap_or(0);
        max as f64 / (total as f64 / n) - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Kind;
    use crate::neighbours::Neighbours;

    fn setup(n: usize) -> (Lattice<2>, Decomposition, f64) {
        let dp = 0.02;
        let support = 2.0 * 2f64.sqrt() * dp;
        let lat = Lattice::<2>::new(dp, [50, 40], 3);
        let d = Decomposition::new(&lat, support, n).unwrap();
        (lat, d, support)
    }

    #[test]
    fn cores_tile_the_lattice_and_balance() {
        for n in 1..=8 {
            let (lat, d, _) = setup(n);
            assert_eq!(d.parts[0].core.start, 0);
            assert_eq!(d.parts[n - 1].core.end, lat.len());
            for w in d.parts.windows(2) {
                assert_eq!(w[0].core.end, w[1].core.start);
                assert_eq!(w[0].right.start, w[1].core.start);
                assert_eq!(w[1].left.end, w[0].core.end);
            }
            // 57 planes in columns of 2 or 3: within a column of the ideal share.
            let ideal = lat.len() as f64 / n as f64;
            for p in &d.parts {
                assert!(
                    (p.owned() as f64 - ideal).abs() <= 3.0 * d.plane as f64,
                    "n = {n}"
                );
            }
            // Whole columns of ~2.8 planes: n = 6 over 57 planes must leave one partition
            // 4 columns against a mean of 9.5 planes.
            let max_imbalance = 3.0 * d.plane as f64 / ideal;
            assert!(d.imbalance() <= max_imbalance, "n = {n}: {}", d.imbalance());
        }
    }

    /// Every neighbour of an owned particle is in its core or halo; rows marked inner
    /// read only the core.
    #[test]
    fn halos_cover_every_neighbour() {
        for n in [2, 3, 5] {
            let (lat, d, support) = setup(n);
            let nb = Neighbours::build(&lat, support);
            for p in &d.parts {
                let order = p.order();
                let local: std::collections::HashMap<u32, usize> =
                    order.iter().enumerate().map(|(l, &g)| (g, l)).collect();
                for (l, &g) in order[..p.owned()].iter().enumerate() {
                    for &j in nb.of(g as usize) {
                        let lj = *local.get(&j).expect("neighbour in core or halo");
                        if p.inner.contains(&l) {
                            assert!(lj < p.owned(), "inner row {l} reads the halo");
                        }
                    }
                }
                let lat_k = lat.restrict(&order, p.owned()).unwrap();
                assert_eq!(
                    lat_k.dummies.len(),
                    (0..p.owned())
                        .filter(|&l| lat_k.kind[l] == Kind::Dummy)
                        .count()
                );
            }
        }
    }

    #[test]
    fn too_many_partitions_are_refused() {
        let dp = 0.1;
        let lat = Lattice::<2>::new(dp, [10, 10], 3);
        let e = Decomposition::new(&lat, 2.0 * 2f64.sqrt() * dp, 7).unwrap_err();
        assert!(e.to_string().contains("partitions"), "{e}");
    }

    /// The count a refusal advises fits, and one more does not.
    #[test]
    fn the_advised_most_partitions_fit() {
        for (cells, layers, h) in [(64, 3, 2f64.sqrt()), (26, 3, 2f64.sqrt()), (90, 4, 2.0)] {
            let dp = 1.0 / cells as f64;
            let shape = Shape {
                dp,
                layers,
                cells_x: cells,
                planes: cells + 1 + 2 * layers,
                plane: cells + 1 + 2 * layers,
            };
            let support = 2.0 * h * dp;
            for n in [cells, cells / 2, 200] {
                let Err(e) = Decomposition::of_shape(shape, support, n) else {
                    continue;
                };
                let most: usize =
                    e.0.rsplit("use at most ")
                        .next()
                        .and_then(|m| m.parse().ok())
                        .unwrap_or_else(|| panic!("no advice: {e}"));
                assert!(most < n, "{e}");
                assert!(Decomposition::of_shape(shape, support, most).is_ok(), "{e}");
                assert!(
                    Decomposition::of_shape(shape, support, most + 1).is_err(),
                    "{e}"
                );
            }
        }
    }
}
