//! Fixtures shared by the unit tests.

use crate::flows::{Flow, FlowKind};
use crate::lattice::Lattice;
use crate::neighbours::Neighbours;
use crate::profile::{DummyVelocityMode, LidProfile, WallClosure};

/// A 2D unit-square lattice of spacing dp with ⌈2 h/dp⌉ dummy layers, and its neighbours.
pub fn grid2(dp: f64, h_over_dp: f64) -> (Lattice<2>, Neighbours) {
    let n = (1.0 / dp).round() as usize;
    let layers = (2.0 * h_over_dp - 1e-9).ceil() as usize;
    let lat = Lattice::<2>::new(dp, [n, n], layers);
    let nb = Neighbours::build(&lat, 2.0 * h_over_dp * dp);
    (lat, nb)
}

/// The 2D cavity, uniform lid, ν = 0.01.
pub fn cavity_flow() -> Flow {
    Flow {
        case: FlowKind::Cavity {
            lid: LidProfile::Uniform,
            speed: 1.0,
        },
        nu: 0.01,
        rho: 1.0,
        length: 1.0,
        dummy_velocity: DummyVelocityMode::Extrapolated,
        closure: WallClosure::Mirror,
        incremental: false,
        singular: None,
    }
}

/// 2D Taylor–Green, k = 2π, ν = 0.001.
pub fn tg_flow() -> Flow {
    Flow {
        case: FlowKind::TaylorGreen {
            k: 2.0 * std::f64::consts::PI,
        },
        nu: 0.001,
        rho: 1.0,
        length: 1.0,
        dummy_velocity: DummyVelocityMode::Extrapolated,
        closure: WallClosure::Mirror,
        incremental: false,
        singular: None,
    }
}

/// The 2D test grid with its operators (stored coefficients, no gradient correction),
/// handed to `f`: the set-up the PPE and error tests share.
pub fn with_grid_sph<R>(
    dp: f64,
    h_over_dp: f64,
    f: impl FnOnce(&Lattice<2>, &crate::operators::Sph<'_, 2>) -> R,
) -> R {
    let (lat, nb) = grid2(dp, h_over_dp);
    let sph = crate::operators::Sph::new(
        &lat,
        &nb,
        h_over_dp * dp,
        crate::profile::CoefficientStorage::Stored,
        crate::profile::GradientCorrection::None,
    );
    f(&lat, &sph)
}
