//! The quintic Wendland (C2) kernel, support radius 2h (paper §4).
//!
//! W(q) = α_D (1 − q/2)⁴ (2q + 1), q = r/h ∈ [0, 2], with α_2 = 7/(4πh²) and
//! α_3 = 21/(16πh³). Both SPH operators (eq. 4 and 5) need the kernel only through
//! G(r) = W'(r)/r, because ∇_iW_ij = x_ij W'(r)/r and x_ij·∇_iW_ij / r² = W'(r)/r.
//! For this kernel G(r) = −5 α_D (1 − q/2)³ / h², finite at r = 0.

use std::f64::consts::PI;

/// The kernel for a given dimension and smoothing length.
#[derive(Debug, Clone, Copy)]
pub struct Wendland {
    pub h: f64,
    alpha: f64,
}

impl Wendland {
    pub fn new(dim: usize, h: f64) -> Self {
        let alpha = match dim {
            2 => 7.0 / (4.0 * PI * h * h),
            3 => 21.0 / (16.0 * PI * h * h * h),
            _ => panic!("Wendland kernel defined for 2D and 3D only, got {dim}D"),
        };
        Wendland { h, alpha }
    }

    /// The normalisation α_D.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Support radius 2h.
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// Whether two particles `r2` = r² apart interact: r < 2h, less a relative 1e-9 for
    /// rounding. Pairs at the support radius have W = ∇W = 0 (the kernel's zero there is
    /// of order three: a pair within 1e-9 of it adds under 1e-27 of the kernel's peak),
    /// so they are left out of the neighbour lists and the PPE holds no structural zeros.
    /// With h/dp = √2 the lattice has points at exactly 2h: 4 of 25 per row in 2D, 12 of
    /// 93 in 3D.
    #[inline]
    pub fn interacts(r2: f64, support: f64) -> bool {
        r2 < support * support * (1.0 - 1e-9)
    }

    /// W(r).
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r / self.h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        let t2 = t * t;
        self.alpha * t2 * t2 * (2.0 * q + 1.0)
    }

    /// dW/dr.
    #[inline]
    pub fn dw(&self, r: f64) -> f64 {
        self.g(r) * r
    }

    /// G(r) = W'(r)/r.
    #[inline]
    pub fn g(&self, r: f64) -> f64 {
        let q = r / self.h;
        if q >= 2.0 {
            return 0.0;
        }
        let t = 1.0 - 0.5 * q;
        -5.0 * self.alpha * t * t * t / (self.h * self.h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ W dV = 1, by quadrature in polar/spherical coordinates.
    #[test]
    fn normalised_in_2d_and_3d() {
        for dim in [2usize, 3] {
            let k = Wendland::new(dim, 0.7);
            let n = 20000;
            let dr = k.support() / n as f64;
            let mut s = 0.0;
            for i in 0..n {
                let r = (i as f64 + 0.5) * dr;
                let shell = if dim == 2 {
                    2.0 * PI * r
                } else {
                    4.0 * PI * r * r
                };
                s += k.w(r) * shell * dr;
            }
            assert!((s - 1.0).abs() < 1e-8, "{dim}D integral {s}");
        }
    }

    #[test]
    fn derivative_matches_finite_difference_and_vanishes_at_support() {
        let k = Wendland::new(3, 1.3);
        for &r in &[0.1, 0.5, 1.0, 2.0, 2.5] {
            let e = 1e-6;
            let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
            assert!((fd - k.dw(r)).abs() < 1e-7 * (1.0 + fd.abs()), "r={r}");
        }
        assert!(!Wendland::interacts(k.support().powi(2), k.support()));
        assert!(Wendland::interacts(
            (k.support() * (1.0 - 1e-6)).powi(2),
            k.support()
        ));
        assert_eq!(k.w(k.support()), 0.0);
        assert_eq!(k.g(k.support()), 0.0);
        assert!(k.g(0.0).is_finite() && k.g(0.0) < 0.0);
    }
}
