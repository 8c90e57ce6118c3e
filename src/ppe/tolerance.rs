//! The tolerance the PPE's solve needs: `solver.tolerance = "auto"` resolved from the
//! operators' truncation error at the case's wavenumber and the profile's dp.

/// What `solver.tolerance = "auto"` resolves to for a profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoTolerance {
    /// The wavenumber the estimate is taken at (1/L_ref): the case's own for the analytic
    /// flows, 2π over the shortest edge for a cavity.
    pub wavenumber: f64,
    /// The operators' relative truncation error there
    /// ([`crate::operators::truncation_error`]).
    pub truncation_error: f64,
    /// The relative tolerance: the error times
    /// [`crate::profile::AUTO_TOLERANCE_FACTOR`], within
    /// [`crate::profile::AUTO_TOLERANCE_BOUNDS`].
    pub tolerance: f64,
}

/// `solver.tolerance = "auto"`: a solve that stops where its error is well below the
/// discretisation's. The factor is measured (`docs/performance.md`, "The tolerance"):
/// with it the errors of every case there stay within 1 % of a 1e-12 solve's.
pub fn auto_tolerance(p: &crate::profile::Profile) -> AutoTolerance {
    use crate::operators::{PairWeight, truncation_error};
    use crate::profile::{AUTO_TOLERANCE_BOUNDS, AUTO_TOLERANCE_FACTOR, Case};
    let wavenumber = match p.case {
        Case::TaylorGreen { wavenumber, .. } | Case::Antuono { wavenumber, .. } => wavenumber,
        // sin(2πy) is its finest mode.
        Case::Manufactured { .. } => 2.0 * std::f64::consts::PI,
        Case::LidDrivenCavity { .. } => {
            let edge = p
                .domain
                .length
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            2.0 * std::f64::consts::PI / edge
        }
    };
    let dp = p.particles.dp;
    let h = p.particles.h_over_dp * dp;
    let set = p.operators.gradient_correction;
    fn error<const D: usize>(
        h: f64,
        dp: f64,
        set: crate::profile::GradientCorrection,
        k: f64,
    ) -> f64 {
        let kernel = crate::kernel::Wendland::new(D, h);
        truncation_error::<D>(&kernel, dp, &PairWeight::new::<D>(&kernel, dp, set), k)
    }
    let of = |set| {
        if p.dimensions == 3 {
            error::<3>(h, dp, set, wavenumber)
        } else {
            error::<2>(h, dp, set, wavenumber)
        }
    };
    // The paper's set: its symbol levels off at the lattice-moment plateau while its
    // solutions' errors go on falling with dp (at t = 0.2 on the Taylor–Green flow they
    // are close to the lattice set's), and a tolerance held at the plateau lets the
    // previous step's pressure pass unsolved once its change a step (∝ Δt) falls below it:
    // on the H200 at dp = 0.001 (1.5 iterations a step) the pressure error came out 11 %
    // above the 1e-12 solve's. So its estimate is the smaller of its own and the
    // consistent set's, which falls as dp².
    let truncation_error = match set {
        crate::profile::GradientCorrection::None => {
            of(set).min(of(crate::profile::GradientCorrection::Lattice))
        }
        _ => of(set),
    };
    let (lo, hi) = AUTO_TOLERANCE_BOUNDS;
    AutoTolerance {
        wavenumber,
        truncation_error,
        tolerance: (AUTO_TOLERANCE_FACTOR * truncation_error).clamp(lo, hi),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// "auto" is the factor times the operators' truncation error at the case's
    /// wavenumber, falls with dp at the set's order, and stays within its bounds.
    #[test]
    fn the_automatic_tolerance_follows_the_truncation_error() {
        use crate::profile::{AUTO_TOLERANCE_BOUNDS, AUTO_TOLERANCE_FACTOR, GradientCorrection};
        let profile = |case: &str, dp: f64, set: GradientCorrection| {
            let mut p = crate::profile::parse(&format!(
                r#"{{"name": "t", "dimensions": 2, "case": {case},
                    "domain": {{"length": [1.0, 1.0]}}, "particles": {{"dp": {dp}}},
                    "fluid": {{"reynolds": 100.0}}, "time": {{"end_time": 0.1}},
                    "pressure": {{"pin": [0.0, 0.5]}},
                    "solver": {{"tolerance": "auto"}}}}"#
            ))
            .unwrap();
            p.operators.gradient_correction = set;
            auto_tolerance(&p)
        };
        let tgv = r#"{"type": "taylor_green", "wavenumber": 6.283185307179586}"#;
        let a = profile(tgv, 0.02, GradientCorrection::Lattice);
        assert_eq!(a.tolerance, AUTO_TOLERANCE_FACTOR * a.truncation_error);
        let b = profile(tgv, 0.01, GradientCorrection::Lattice);
        assert!(
            (a.tolerance / b.tolerance - 4.0).abs() < 0.05,
            "{a:?} {b:?}"
        );
        let c = profile(tgv, 0.01, GradientCorrection::FourthOrder);
        assert!(c.tolerance < 1e-3 * b.tolerance, "{c:?}");
        // The paper's set's symbol levels off at its plateau: its estimate is the lattice
        // set's where that is smaller, so that it falls with dp as the lattice set's does.
        let d = profile(tgv, 0.001, GradientCorrection::None);
        let l = profile(tgv, 0.001, GradientCorrection::Lattice);
        assert_eq!(d.tolerance, l.tolerance, "{d:?} {l:?}");
        assert!(d.tolerance < 2e-8, "{d:?}");
        let short = r#"{"type": "taylor_green", "wavenumber": 60.0}"#;
        let e = profile(short, 0.02, GradientCorrection::None);
        assert_eq!(e.tolerance, AUTO_TOLERANCE_BOUNDS.1, "{e:?}");
        let cavity = r#"{"type": "lid_driven_cavity", "lid": "uniform"}"#;
        let f = profile(cavity, 0.02, GradientCorrection::Lattice);
        assert_eq!(f.wavenumber, 2.0 * std::f64::consts::PI);
        assert_eq!(f.tolerance, a.tolerance);
    }
}
