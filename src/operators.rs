//! The SPH operators (paper eq. 4–5) on the CPU: the reference formulas.
//!
//! - gradient, eq. 4: ∇φ_i = Σ_j V_j (φ_j − φ_i) ∇_iW_ij, with ∇_iW_ij = x_ij G_ij
//! - Laplacian, eq. 5: (∇·a∇b)_i = Σ_j V_j (a_i + a_j) G_ij (b_i − b_j), G_ij = W'(r)/r
//!   (x_ij·∇_iW_ij / x_ij² = G_ij; no ε in the denominator: particles never coincide).
//!
//! Every particle that evaluates a sum (fluid and wall) has a full support on the same
//! lattice, so the second moment M = −Σ_j V_j G_ij (x_ij)_x² is one constant. M ≠ 1 on a
//! lattice (M − 1 = −7.8e-3 in 2D at h/dp = √2): that is the dp/h error term behind the
//! plateau of the paper's Fig. 8. [`GradientCorrection::Lattice`] divides G by M.

use crate::kernel::Wendland;
use crate::lattice::Lattice;
use crate::neighbours::Neighbours;
use crate::profile::{CoefficientStorage, GradientCorrection};

/// The operators over one lattice and its neighbour lists.
pub struct Sph<'a, const D: usize> {
    pub lat: &'a Lattice<D>,
    pub nb: &'a Neighbours,
    pub kernel: Wendland,
    /// Particle volume V = dp^D.
    pub vol: f64,
    /// V_j G_ij per pair, when stored.
    vg: Option<Vec<f64>>,
}

/// The lattice second moment M = −Σ_j V_j G(r_j) (x_j)_0² over the lattice offsets.
pub fn lattice_moment<const D: usize>(kernel: &Wendland, dp: f64) -> f64 {
    let reach = (kernel.support() / dp).ceil() as i64;
    let vol = dp.powi(D as i32);
    let width = (2 * reach + 1) as usize;
    let mut m = 0.0;
    for flat in 0..width.pow(D as u32) {
        let mut f = flat;
        let mut r2 = 0.0;
        let mut x0 = 0.0;
        for a in 0..D {
            let o = (f % width) as i64 - reach;
            f /= width;
            let x = o as f64 * dp;
            if a == 0 {
                x0 = x;
            }
            r2 += x * x;
        }
        if r2 > 0.0 && Wendland::interacts(r2, kernel.support()) {
            m -= vol * kernel.g(r2.sqrt()) * x0 * x0;
        }
    }
    m
}

impl<'a, const D: usize> Sph<'a, D> {
    pub fn new(
        lat: &'a Lattice<D>,
        nb: &'a Neighbours,
        h: f64,
        storage: CoefficientStorage,
        correction: GradientCorrection,
    ) -> Self {
        let mut kernel = Wendland::new(D, h);
        kernel.gradient_scale = match correction {
            GradientCorrection::None => 1.0,
            GradientCorrection::Lattice => 1.0 / lattice_moment::<D>(&kernel, lat.dp),
        };
        let vol = lat.dp.powi(D as i32);
        let mut s = Sph {
            lat,
            nb,
            kernel,
            vol,
            vg: None,
        };
        s.vg = match storage {
            CoefficientStorage::Recomputed => None,
            CoefficientStorage::Stored => {
                let mut v = Vec::with_capacity(nb.pairs());
                for i in 0..lat.len() {
                    for &j in nb.of(i) {
                        v.push(vol * kernel.g(s.dist(i, j as usize)));
                    }
                }
                Some(v)
            }
        };
        s
    }

    /// The stored V_j G_ij per pair, in neighbour-list order, if stored.
    pub fn stored_coefficients(&self) -> Option<&[f64]> {
        self.vg.as_deref()
    }

    /// Bytes of stored coefficients.
    pub fn coefficient_bytes(&self) -> usize {
        self.vg.as_ref().map_or(0, |v| v.len() * 8)
    }

    #[inline]
    fn dist(&self, i: usize, j: usize) -> f64 {
        let mut r2 = 0.0;
        for a in 0..D {
            let d = self.lat.pos[a][i] - self.lat.pos[a][j];
            r2 += d * d;
        }
        r2.sqrt()
    }

    /// Calls f(j, x_ij, V_j G_ij) for every neighbour j of i.
    #[inline(always)]
    pub fn for_each_pair(&self, i: usize, mut f: impl FnMut(usize, [f64; D], f64)) {
        let (s, e) = (self.nb.start[i], self.nb.start[i + 1]);
        let pos = &self.lat.pos;
        let xi: [f64; D] = std::array::from_fn(|a| pos[a][i]);
        match &self.vg {
            Some(vg) => {
                for (k, &j) in self.nb.j[s..e].iter().enumerate() {
                    let j = j as usize;
                    let xij: [f64; D] = std::array::from_fn(|a| xi[a] - pos[a][j]);
                    f(j, xij, vg[s + k]);
                }
            }
            None => {
                for &j in &self.nb.j[s..e] {
                    let j = j as usize;
                    let xij: [f64; D] = std::array::from_fn(|a| xi[a] - pos[a][j]);
                    let r = xij.iter().map(|x| x * x).sum::<f64>().sqrt();
                    f(j, xij, self.vol * self.kernel.g(r));
                }
            }
        }
    }

    /// Σ_j V_j W_ij φ_j over the support, i itself included (the SPH interpolant, eq. 3).
    pub fn interpolate(&self, i: usize, phi: &[f64]) -> f64 {
        let mut s = self.vol * self.kernel.w(0.0) * phi[i];
        for &j in self.nb.of(i) {
            let j = j as usize;
            s += self.vol * self.kernel.w(self.dist(i, j)) * phi[j];
        }
        s
    }

    /// Eq. 4.
    #[inline]
    pub fn gradient(&self, i: usize, phi: &[f64]) -> [f64; D] {
        let mut g = [0.0; D];
        let pi = phi[i];
        self.for_each_pair(i, |j, xij, vg| {
            let d = (phi[j] - pi) * vg;
            for a in 0..D {
                g[a] += d * xij[a];
            }
        });
        g
    }

    /// Divergence by eq. 4 applied to each component.
    #[inline]
    pub fn divergence(&self, i: usize, u: &[Vec<f64>; D]) -> f64 {
        let mut s = 0.0;
        let ui: [f64; D] = std::array::from_fn(|a| u[a][i]);
        self.for_each_pair(i, |j, xij, vg| {
            let mut dot = 0.0;
            for a in 0..D {
                dot += (u[a][j] - ui[a]) * xij[a];
            }
            s += dot * vg;
        });
        s
    }

    /// Eq. 5 with a ≡ 1: ∇²φ_i = Σ_j 2 V_j G_ij (φ_i − φ_j).
    #[inline]
    pub fn laplacian(&self, i: usize, phi: &[f64]) -> f64 {
        let mut s = 0.0;
        let pi = phi[i];
        self.for_each_pair(i, |j, _, vg| s += 2.0 * vg * (pi - phi[j]));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::grid2;

    fn field<const D: usize>(lat: &Lattice<D>, f: impl Fn([f64; D]) -> f64) -> Vec<f64> {
        (0..lat.len()).map(|i| f(lat.x(i))).collect()
    }

    #[test]
    fn partition_of_unity_matches_the_lattice_sum() {
        // h/dp = 2.5 in 2D and 2 in 3D: Σ V W = 1 to 1e-3 (measured 4.0e-4 and 5.5e-4).
        // At h/dp = √2 the lattice sum is 1.0063 (2D) and 1.0042 (3D): a property of the
        // lattice, checked here against values computed independently.
        let (lat, nb) = grid2(0.05, 2.5);
        let s = Sph::new(
            &lat,
            &nb,
            2.5 * 0.05,
            CoefficientStorage::Stored,
            GradientCorrection::None,
        );
        let one = vec![1.0; lat.len()];
        let c = lat.index([10, 10]);
        assert!((s.interpolate(c, &one) - 1.0).abs() < 1e-3);
        let (lat, nb) = grid2(0.05, 2f64.sqrt());
        let s = Sph::new(
            &lat,
            &nb,
            2f64.sqrt() * 0.05,
            CoefficientStorage::Stored,
            GradientCorrection::None,
        );
        let v = s.interpolate(lat.index([10, 10]), &one);
        assert!((v - 1.006_346_999_557).abs() < 1e-9, "{v}");
        let lat3 = Lattice::<3>::new(0.1, [10, 10, 10], 4);
        let nb3 = Neighbours::build(&lat3, 2.0 * 2.0 * 0.1);
        let s3 = Sph::new(
            &lat3,
            &nb3,
            0.2,
            CoefficientStorage::Stored,
            GradientCorrection::None,
        );
        let one3 = vec![1.0; lat3.len()];
        assert!((s3.interpolate(lat3.index([5, 5, 5]), &one3) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn linear_and_quadratic_fields() {
        let hr = 2f64.sqrt();
        let (lat, nb) = grid2(0.05, hr);
        let lin = field(&lat, |x| 0.3 + 2.0 * x[0] - 1.5 * x[1]);
        let quad = field(&lat, |x| x[0] * x[0] + 3.0 * x[1] * x[1] - x[0] * x[1]);
        for corr in [GradientCorrection::None, GradientCorrection::Lattice] {
            for st in [CoefficientStorage::Stored, CoefficientStorage::Recomputed] {
                let s = Sph::new(&lat, &nb, hr * 0.05, st, corr);
                // The moment error of the plain operator on this lattice, computed apart.
                let tol = match corr {
                    GradientCorrection::None => 7.8e-3,
                    GradientCorrection::Lattice => 1e-11,
                };
                for i in 0..lat.len() {
                    if lat.kind[i] == crate::lattice::Kind::Dummy {
                        continue;
                    }
                    let g = s.gradient(i, &lin);
                    assert!((g[0] - 2.0).abs() <= 2.0 * tol, "{corr:?} {g:?}");
                    assert!((g[1] + 1.5).abs() <= 1.5 * tol, "{corr:?} {g:?}");
                    let l = s.laplacian(i, &quad);
                    assert!((l - 8.0).abs() <= 8.0 * tol, "{corr:?} {l}");
                }
            }
        }
    }

    /// Relative L2 errors of eq. 4 and 5 on a smooth field over three spacings at fixed h/dp.
    fn smooth_errors(dp: f64, corr: GradientCorrection) -> (f64, f64) {
        let hr = 2f64.sqrt();
        let (lat, nb) = grid2(dp, hr);
        let k = std::f64::consts::PI;
        let phi = field(&lat, |x| (k * x[0]).sin() * (k * x[1]).cos());
        let s = Sph::new(&lat, &nb, hr * dp, CoefficientStorage::Stored, corr);
        let (mut eg, mut ng, mut el, mut nl) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..lat.len() {
            if lat.kind[i] == crate::lattice::Kind::Dummy {
                continue;
            }
            let x = lat.x(i);
            let gx = k * (k * x[0]).cos() * (k * x[1]).cos();
            let gy = -k * (k * x[0]).sin() * (k * x[1]).sin();
            let lx = -2.0 * k * k * phi[i];
            let g = s.gradient(i, &phi);
            eg += (g[0] - gx).powi(2) + (g[1] - gy).powi(2);
            ng += gx * gx + gy * gy;
            el += (s.laplacian(i, &phi) - lx).powi(2);
            nl += lx * lx;
        }
        ((eg / ng).sqrt(), (el / nl).sqrt())
    }

    #[test]
    fn second_order_decay_on_a_smooth_field() {
        let dps = [0.1, 0.05, 0.025];
        let e: Vec<(f64, f64)> = dps
            .iter()
            .map(|&dp| smooth_errors(dp, GradientCorrection::Lattice))
            .collect();
        for w in e.windows(2) {
            let og = (w[0].0 / w[1].0).log2();
            let ol = (w[0].1 / w[1].1).log2();
            assert!(og > 1.9 && og < 2.1, "gradient order {og}: {e:?}");
            assert!(ol > 1.9 && ol < 2.1, "Laplacian order {ol}: {e:?}");
        }
        // The plain operator decays at second order until the lattice moment error of
        // 7.8e-3 takes over: it stays above that floor and falls towards it.
        let p: Vec<(f64, f64)> = dps
            .iter()
            .map(|&dp| smooth_errors(dp, GradientCorrection::None))
            .collect();
        assert!(p[0].0 > p[1].0 && p[1].0 > p[2].0, "{p:?}");
        assert!(p[2].0 > 7.0e-3 && p[2].0 < 1.2e-2, "{p:?}");
    }
}
