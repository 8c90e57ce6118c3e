//! The SPH operators (paper eq. 4–5) on the CPU: the reference formulas.
//!
//! - gradient, eq. 4: ∇φ_i = Σ_j V_j (φ_j − φ_i) ∇_iW_ij, with ∇_iW_ij = x_ij G_ij
//! - Laplacian, eq. 5: (∇·a∇b)_i = Σ_j V_j (a_i + a_j) G_ij (b_i − b_j), G_ij = W'(r)/r
//!   (x_ij·∇_iW_ij / x_ij² = G_ij; no ε in the denominator: particles never coincide).
//!
//! Every particle that evaluates a sum (fluid and wall) has a full support on the same
//! lattice, so the moments of G over the support are constants of the lattice. The second
//! moment M = −Σ_j V_j G_ij (x_ij)_x² ≠ 1 (M − 1 = −7.8e-3 in 2D at h/dp = √2): that is
//! the dp/h error term behind the plateau of the paper's Fig. 8.
//!
//! Each pair's coefficient is V_j G_ij p(x_ij), with a [`PairWeight`] p of the operator
//! set: p = 1 (the paper's), p = 1/M ([`GradientCorrection::Lattice`]: eq. 4 exact for
//! linear fields, eq. 5 for quadratic ones), or p = c₀ + c₁ s² + c₂ Σ_a s_a⁴ with
//! s = x_ij/dp ([`GradientCorrection::FourthOrder`]). The conditions that make eq. 4
//! exact to degree 4 and eq. 5 to degree 5 are the same three on both (the odd moments
//! vanish by symmetry): −Σ V G p x² = 1, Σ V G p x⁴ = 0 and Σ V G p x² y² = 0, so one
//! polynomial serves both operators.

use crate::kernel::Wendland;
use crate::lattice::Lattice;
use crate::neighbours::Neighbours;
use crate::profile::{CoefficientStorage, GradientCorrection};

/// The factor p(x_ij) of each pair's coefficient V_j G_ij p (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairWeight {
    /// c₀, c₁, c₂ of p = c₀ + c₁ s² + c₂ Σ_a s_a⁴.
    pub c: [f64; 3],
    /// 1/dp², for s² = r²/dp².
    pub inv_dp2: f64,
}

impl PairWeight {
    /// The weight of an operator set on a lattice of spacing dp.
    pub fn new<const D: usize>(kernel: &Wendland, dp: f64, set: GradientCorrection) -> Self {
        let c = match set {
            GradientCorrection::None => [1.0, 0.0, 0.0],
            GradientCorrection::Lattice => [1.0 / lattice_moment::<D>(kernel, dp), 0.0, 0.0],
            GradientCorrection::FourthOrder => fourth_order::<D>(kernel, dp),
        };
        PairWeight {
            c,
            inv_dp2: 1.0 / (dp * dp),
        }
    }

    /// p(x) for a pair x_ij = x. The formula of cuda/common.cuh's `pair_vg`.
    #[inline(always)]
    pub fn at<const D: usize>(&self, x: &[f64; D]) -> f64 {
        let (mut s2, mut s4) = (0.0, 0.0);
        for xa in x {
            let q = xa * xa * self.inv_dp2;
            s2 += q;
            s4 += q * q;
        }
        self.c[0] + self.c[1] * s2 + self.c[2] * s4
    }
}

/// Calls f(offset, r) for every lattice offset within the kernel's support but 0.
fn for_each_offset<const D: usize>(kernel: &Wendland, dp: f64, mut f: impl FnMut([f64; D], f64)) {
    let reach = (kernel.support() / dp).ceil() as i64;
    let width = (2 * reach + 1) as usize;
    for flat in 0..width.pow(D as u32) {
        let mut fl = flat;
        let mut x = [0.0; D];
        for xa in x.iter_mut() {
            *xa = ((fl % width) as i64 - reach) as f64 * dp;
            fl /= width;
        }
        let r2: f64 = x.iter().map(|v| v * v).sum();
        if r2 > 0.0 && Wendland::interacts(r2, kernel.support()) {
            f(x, r2.sqrt());
        }
    }
}

/// The lattice second moment M = −Σ_j V_j G(r_j) (x_j)_0² over the lattice offsets.
pub fn lattice_moment<const D: usize>(kernel: &Wendland, dp: f64) -> f64 {
    let vol = dp.powi(D as i32);
    let mut m = 0.0;
    for_each_offset::<D>(kernel, dp, |x, r| m -= vol * kernel.g(r) * x[0] * x[0]);
    m
}

/// c₀, c₁, c₂ of the fourth-order weight: the 3 × 3 system −Σ V G p x² = 1,
/// Σ V G p x⁴ = 0, Σ V G p x²y² = 0 over the lattice offsets (x, y the first two axes;
/// the lattice's cubic symmetry makes every other pair of axes the same), in units of dp.
pub fn fourth_order<const D: usize>(kernel: &Wendland, dp: f64) -> [f64; 3] {
    let vol = dp.powi(D as i32);
    let mut a = [[0.0; 3]; 3];
    for_each_offset::<D>(kernel, dp, |x, r| {
        let s: [f64; D] = std::array::from_fn(|k| x[k] / dp);
        let s2: f64 = s.iter().map(|v| v * v).sum();
        let s4: f64 = s.iter().map(|v| v.powi(4)).sum();
        let basis = [1.0, s2, s4];
        let tests = [-s[0] * s[0], s[0].powi(4), s[0] * s[0] * s[1] * s[1]];
        let w = vol * kernel.g(r) * dp * dp;
        for (row, t) in a.iter_mut().zip(tests) {
            for (e, b) in row.iter_mut().zip(basis) {
                *e += w * t * b;
            }
        }
    });
    // Hand-written: a 3 × 3 solve (Cramer's rule) does not need a linear-algebra crate.
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    let rhs = [1.0, 0.0, 0.0];
    std::array::from_fn(|k| {
        let mut m = a;
        for (row, r) in m.iter_mut().zip(rhs) {
            row[k] = r;
        }
        det(&m) / d
    })
}

/// The relative errors of eq. 4 and eq. 5 with weight `w` on a Fourier mode e^{ik·x} on
/// the lattice: |σ_G − k|/|k| and |σ_L/(−|k|²) − 1|, where σ_G = −Σ_j V G_j p_j
/// sin(k·x_j) x_j and σ_L = Σ_j 2 V G_j p_j (1 − cos(k·x_j)) are the operators' exact
/// responses to the mode (their symbols; the odd parts vanish by the lattice's symmetry).
pub fn symbol_errors<const D: usize>(
    kernel: &Wendland,
    dp: f64,
    w: &PairWeight,
    k: [f64; D],
) -> (f64, f64) {
    let vol = dp.powi(D as i32);
    let (mut grad, mut lap) = ([0.0; D], 0.0);
    for_each_offset::<D>(kernel, dp, |x, r| {
        let vg = vol * kernel.g(r) * w.at(&x);
        let kx: f64 = (0..D).map(|a| k[a] * x[a]).sum();
        let vs = vg * kx.sin();
        for (g, xa) in grad.iter_mut().zip(x) {
            *g -= vs * xa;
        }
        lap += 2.0 * vg * (1.0 - kx.cos());
    });
    let k2: f64 = k.iter().map(|v| v * v).sum();
    let dg: f64 = (0..D).map(|a| (grad[a] - k[a]).powi(2)).sum();
    ((dg / k2).sqrt(), (lap / -k2 - 1.0).abs())
}

/// The operators' relative truncation error at wavenumber `k`: the largest of
/// [`symbol_errors`] for k along an axis and along the diagonal. It is the error they
/// make on a smooth field of that wavenumber wherever the support is full (interior,
/// walls and next to the dummy layers): second order in k·dp for the lattice set, fourth
/// for the fourth-order set, the dp/h plateau of the lattice moment for the paper's.
pub fn truncation_error<const D: usize>(kernel: &Wendland, dp: f64, w: &PairWeight, k: f64) -> f64 {
    let axis: [f64; D] = std::array::from_fn(|a| if a == 0 { k } else { 0.0 });
    let diagonal = [k / (D as f64).sqrt(); D];
    [axis, diagonal]
        .into_iter()
        .map(|kv| {
            let (g, l) = symbol_errors::<D>(kernel, dp, w, kv);
            g.max(l)
        })
        .fold(0.0, f64::max)
}

/// The operators over one lattice and its neighbour lists.
pub struct Sph<'a, const D: usize> {
    pub lat: &'a Lattice<D>,
    pub nb: &'a Neighbours,
    pub kernel: Wendland,
    /// Particle volume V = dp^D.
    pub vol: f64,
    /// The operator set's factor of every pair's coefficient.
    pub weight: PairWeight,
    /// V_j G_ij p_ij per pair, when stored.
    vg: Option<Vec<f64>>,
}

impl<'a, const D: usize> Sph<'a, D> {
    pub fn new(
        lat: &'a Lattice<D>,
        nb: &'a Neighbours,
        h: f64,
        storage: CoefficientStorage,
        correction: GradientCorrection,
    ) -> Self {
        let kernel = Wendland::new(D, h);
        let weight = PairWeight::new::<D>(&kernel, lat.dp, correction);
        let vol = lat.dp.powi(D as i32);
        let mut s = Sph {
            lat,
            nb,
            kernel,
            vol,
            weight,
            vg: None,
        };
        s.vg = match storage {
            CoefficientStorage::Recomputed => None,
            CoefficientStorage::Stored => {
                let mut v = Vec::with_capacity(nb.pairs());
                for i in 0..lat.len() {
                    for &j in nb.of(i) {
                        let j = j as usize;
                        let x: [f64; D] = std::array::from_fn(|a| lat.pos[a][i] - lat.pos[a][j]);
                        v.push(s.coefficient(&x));
                    }
                }
                Some(v)
            }
        };
        s
    }

    /// V_j G_ij p_ij of a pair x_ij = x.
    #[inline(always)]
    pub fn coefficient(&self, x: &[f64; D]) -> f64 {
        let r = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        self.vol * self.kernel.g(r) * self.weight.at(x)
    }

    /// The stored V_j G_ij p_ij per pair, in neighbour-list order, if stored.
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

    /// Calls f(j, x_ij, V_j G_ij p_ij) for every neighbour j of i.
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
                    f(j, xij, self.coefficient(&xij));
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
        for corr in [
            GradientCorrection::None,
            GradientCorrection::Lattice,
            GradientCorrection::FourthOrder,
        ] {
            for st in [CoefficientStorage::Stored, CoefficientStorage::Recomputed] {
                let s = Sph::new(&lat, &nb, hr * 0.05, st, corr);
                // The moment error of the plain operator on this lattice, computed apart.
                let tol = match corr {
                    GradientCorrection::None => 7.8e-3,
                    GradientCorrection::Lattice | GradientCorrection::FourthOrder => 1e-11,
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

    /// The fourth-order weights on a lattice with its dummy layers: eq. 4 reproduces the
    /// gradient of every monomial of degree ≤ 4 and eq. 5 the Laplacian of every monomial
    /// of degree ≤ 5 to rounding, at every particle that evaluates a sum (the fluid next to
    /// the dummies included), in 2D and 3D, stored and recomputed.
    #[test]
    fn fourth_order_operators_are_exact_for_polynomials() {
        fn check<const D: usize>(lat: &Lattice<D>, nb: &Neighbours, h: f64) {
            // Monomials x^e about an off-lattice centre, so that no term vanishes by symmetry.
            let c = [0.37, 0.41, 0.29];
            let mut exps: Vec<[i32; D]> = Vec::new();
            let top = 5;
            let n = (top + 1) as usize;
            for flat in 0..n.pow(D as u32) {
                let mut f = flat;
                let e: [i32; D] = std::array::from_fn(|_| {
                    let v = (f % n) as i32;
                    f /= n;
                    v
                });
                if e.iter().sum::<i32>() <= top {
                    exps.push(e);
                }
            }
            for st in [CoefficientStorage::Stored, CoefficientStorage::Recomputed] {
                let s = Sph::new(lat, nb, h, st, GradientCorrection::FourthOrder);
                for e in &exps {
                    let deg: i32 = e.iter().sum();
                    let mono = |x: &[f64; D], e: &[i32; D]| -> f64 {
                        (0..D).map(|a| (x[a] - c[a]).powi(e[a])).product()
                    };
                    let phi = field(lat, |x| mono(&x, e));
                    let mut worst = (0.0f64, 0.0f64);
                    for i in 0..lat.len() {
                        if lat.kind[i] == crate::lattice::Kind::Dummy {
                            continue;
                        }
                        let x = lat.x(i);
                        // ∂φ/∂x_a and ∇²φ of the monomial, exactly.
                        let d = |a: usize, k: i32| -> f64 {
                            if e[a] < k {
                                return 0.0;
                            }
                            let mut f = *e;
                            f[a] -= k;
                            let coef: f64 = (0..k).map(|m| (e[a] - m) as f64).product();
                            coef * mono(&x, &f)
                        };
                        if deg <= 4 {
                            let g = s.gradient(i, &phi);
                            for (a, ga) in g.iter().enumerate() {
                                worst.0 = worst.0.max((ga - d(a, 1)).abs());
                            }
                        }
                        let lap: f64 = (0..D).map(|a| d(a, 2)).sum();
                        worst.1 = worst.1.max((s.laplacian(i, &phi) - lap).abs());
                    }
                    // Rounding of sums of O(1/dp²) terms over fields of O(1).
                    assert!(
                        worst.0 < 1e-9,
                        "{D}D {st:?} x^{e:?}: gradient off by {}",
                        worst.0
                    );
                    assert!(
                        worst.1 < 1e-7,
                        "{D}D {st:?} x^{e:?}: Laplacian off by {}",
                        worst.1
                    );
                }
            }
        }
        let hr = 2f64.sqrt();
        let (lat, nb) = grid2(0.1, hr);
        check(&lat, &nb, hr * 0.1);
        let lat3 = Lattice::<3>::new(0.125, [8, 8, 8], 3);
        let nb3 = Neighbours::build(&lat3, 2.0 * hr * 0.125);
        check(&lat3, &nb3, hr * 0.125);
    }

    /// The fourth-order weight's coefficients solve their moment conditions, and differ
    /// from the second-order scale (c₁, c₂ ≠ 0).
    #[test]
    fn fourth_order_weights_meet_their_moments() {
        for hr in [2f64.sqrt(), 3f64.sqrt(), 2.0] {
            let dp = 0.01;
            let k = Wendland::new(2, hr * dp);
            let w = PairWeight::new::<2>(&k, dp, GradientCorrection::FourthOrder);
            let (mut m2, mut m4, mut m22) = (0.0, 0.0, 0.0);
            for_each_offset::<2>(&k, dp, |x, r| {
                let f = dp * dp * k.g(r) * w.at(&x);
                m2 -= f * x[0] * x[0];
                m4 += f * x[0].powi(4) / (dp * dp);
                m22 += f * x[0] * x[0] * x[1] * x[1] / (dp * dp);
            });
            assert!((m2 - 1.0).abs() < 1e-12, "h/dp {hr}: M2 {m2}");
            assert!(
                m4.abs() < 1e-12 && m22.abs() < 1e-12,
                "h/dp {hr}: {m4} {m22}"
            );
            assert!(w.c[1].abs() > 1e-3 && w.c[2].abs() > 1e-3, "{:?}", w.c);
        }
    }

    #[test]
    fn fourth_order_decay_on_a_smooth_field() {
        assert_orders(GradientCorrection::FourthOrder, 3.8..4.3);
    }

    /// The observed orders of eq. 4 and 5 on the smooth field between dp = 0.1, 0.05 and
    /// 0.025 lie in `range`.
    fn assert_orders(corr: GradientCorrection, range: std::ops::Range<f64>) {
        let e: Vec<(f64, f64)> = [0.1, 0.05, 0.025]
            .iter()
            .map(|&dp| smooth_errors(dp, corr))
            .collect();
        for w in e.windows(2) {
            let og = (w[0].0 / w[1].0).log2();
            let ol = (w[0].1 / w[1].1).log2();
            assert!(range.contains(&og), "{corr:?}: gradient order {og}: {e:?}");
            assert!(range.contains(&ol), "{corr:?}: Laplacian order {ol}: {e:?}");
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
        assert_orders(GradientCorrection::Lattice, 1.9..2.1);
        let dps = [0.1, 0.05, 0.025];
        // The plain operator decays at second order until the lattice moment error of
        // 7.8e-3 takes over: it stays above that floor and falls towards it.
        let p: Vec<(f64, f64)> = dps
            .iter()
            .map(|&dp| smooth_errors(dp, GradientCorrection::None))
            .collect();
        assert!(p[0].0 > p[1].0 && p[1].0 > p[2].0, "{p:?}");
        assert!(p[2].0 > 7.0e-3 && p[2].0 < 1.2e-2, "{p:?}");
    }

    /// The symbols predict the operators' error on a field of diagonal modes exactly
    /// (every particle that evaluates a sum has a full support), and the truncation error
    /// falls at each set's order (the paper's set: towards its lattice-moment plateau).
    #[test]
    fn symbols_predict_the_operators_errors() {
        let k = std::f64::consts::PI;
        for corr in [
            GradientCorrection::None,
            GradientCorrection::Lattice,
            GradientCorrection::FourthOrder,
        ] {
            for dp in [0.1, 0.05, 0.025] {
                let kernel = Wendland::new(2, 2f64.sqrt() * dp);
                let w = PairWeight::new::<2>(&kernel, dp, corr);
                let (g, l) = symbol_errors::<2>(&kernel, dp, &w, [k, k]);
                let (eg, el) = smooth_errors(dp, corr);
                assert!((g / eg - 1.0).abs() < 1e-6, "{corr:?} dp {dp}: {g} vs {eg}");
                assert!((l / el - 1.0).abs() < 1e-6, "{corr:?} dp {dp}: {l} vs {el}");
            }
        }
        let eps = |corr, dp: f64| {
            let kernel = Wendland::new(3, 2f64.sqrt() * dp);
            let w = PairWeight::new::<3>(&kernel, dp, corr);
            truncation_error::<3>(&kernel, dp, &w, 2.0 * k)
        };
        for (corr, order) in [
            (GradientCorrection::Lattice, 2.0),
            (GradientCorrection::FourthOrder, 4.0),
        ] {
            let o = (eps(corr, 0.02) / eps(corr, 0.01)).log2();
            assert!((o - order).abs() < 0.05, "{corr:?}: order {o}");
        }
        let m = lattice_moment::<3>(&Wendland::new(3, 2f64.sqrt() * 1e-3), 1e-3);
        let plateau = eps(GradientCorrection::None, 1e-3);
        assert!(
            (plateau / (m - 1.0).abs() - 1.0).abs() < 0.05,
            "{plateau} vs {m}"
        );
    }
}
