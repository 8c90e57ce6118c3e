//! The PPE and hypre solve on a manufactured Poisson problem, in one process (MPI
//! singleton). One test function: MPI is initialised once per process.
#![allow(clippy::needless_range_loop)]

use eisph::bc::Boundaries;
use eisph::flows::{Flow, FlowKind};
use eisph::lattice::{Kind, Lattice};
use eisph::neighbours::Neighbours;
use eisph::operators::Sph;
use eisph::ppe::{Ppe, RowKind};
use eisph::profile::{CoefficientStorage, GradientCorrection, SolverOptions};
use eisph::solver::{HypreLibrary, PpeSolver, SolverError};
use std::f64::consts::PI;
use std::sync::Arc;

fn exact(x: [f64; 2]) -> (f64, f64) {
    // p = sin(πx) sin(πy) + x y, ∇²p = −2π² sin(πx) sin(πy).
    let s = (PI * x[0]).sin() * (PI * x[1]).sin();
    (s + x[0] * x[1], -2.0 * PI * PI * s)
}

/// The PPE of the unit square at spacing dp, h/dp = √2, Dirichlet pressure on every wall.
fn dirichlet_ppe(dp: f64, corr: GradientCorrection) -> (Lattice<2>, Ppe) {
    let hr = 2f64.sqrt();
    let n = (1.0 / dp).round() as usize;
    let lat = Lattice::<2>::new(dp, [n, n], 3);
    let nb = Neighbours::build(&lat, 2.0 * hr * dp);
    let sph = Sph::new(&lat, &nb, hr * dp, CoefficientStorage::Stored, corr);
    let flow = Flow {
        case: FlowKind::TaylorGreen { k: 2.0 * PI },
        nu: 0.01,
        rho: 1.0,
        length: 1.0,
        dummy_velocity: eisph::profile::DummyVelocityMode::Extrapolated,
        closure: eisph::profile::WallClosure::Mirror,
        incremental: false,
        singular: None,
    };
    let bnd = Boundaries::new(&flow, &lat);
    let ppe = Ppe::assemble(&sph, &bnd, &flow, None, None);
    (lat, ppe)
}

/// Solve ∇²p = f with Dirichlet p on the walls; returns (relative L2 error over the
/// fluid, iterations, residual).
fn manufactured(
    lib: &Arc<HypreLibrary>,
    comm: &mpi::topology::SimpleCommunicator,
    dp: f64,
    corr: GradientCorrection,
    opts: &SolverOptions,
) -> (f64, u32, f64) {
    let (lat, ppe) = dirichlet_ppe(dp, corr);
    let b: Vec<f64> = (0..lat.len())
        .map(|i| match ppe.kind[i] {
            RowKind::Laplace => ppe.value[i] * exact(lat.x(i)).1,
            RowKind::ExactDirichlet => exact(lat.x(i)).0,
            RowKind::DummyDirichlet => 0.0,
            RowKind::DummyNeumann | RowKind::DummyMomentum | RowKind::Pin => ppe.value[i],
        })
        .collect();
    let mut solver = PpeSolver::new(Arc::clone(lib), comm, ppe.local_rows(), opts).unwrap();
    let mut x = vec![0.0; lat.len()];
    let info = solver.solve(&b, &mut x, 0).unwrap();
    // The solution satisfies the assembled system to the tolerance.
    let r = ppe.matvec(&x);
    let rn: f64 = r
        .iter()
        .zip(&b)
        .map(|(a, c)| (a - c).powi(2))
        .sum::<f64>()
        .sqrt();
    let bn: f64 = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(rn / bn < 1e-11, "residual {}", rn / bn);
    let (mut e, mut nrm) = (0.0, 0.0);
    for i in 0..lat.len() {
        if lat.kind[i] == Kind::Fluid {
            let p = exact(lat.x(i)).0;
            e += (x[i] - p).powi(2);
            nrm += p * p;
        }
    }
    ((e / nrm).sqrt(), info.iterations, info.residual)
}

#[test]
fn manufactured_poisson_and_solver_errors() {
    let universe = mpi::initialize().unwrap();
    let world = universe.world();
    let lib = HypreLibrary::init().unwrap();
    let def = SolverOptions::default();

    // Lattice-corrected operator: second order.
    let (e1, it1, r1) = manufactured(&lib, &world, 0.05, GradientCorrection::Lattice, &def);
    let (e2, it2, r2) = manufactured(&lib, &world, 0.025, GradientCorrection::Lattice, &def);
    let order = (e1 / e2).log2();
    eprintln!(
        "manufactured Poisson, lattice-corrected: {e1:.3e} ({it1} its, {r1:.1e}) -> {e2:.3e} ({it2} its, {r2:.1e}), order {order:.2}"
    );
    assert!(r1 <= 1e-12 && r2 <= 1e-12);
    assert!(order > 1.8, "order {order}");
    assert!(e2 < 2e-3, "error {e2}");
    // The paper's operator: the lattice moment error (0.78 %) sets a floor.
    let (e3, _, _) = manufactured(&lib, &world, 0.025, GradientCorrection::None, &def);
    eprintln!("manufactured Poisson, plain operator at dp = 0.025: {e3:.3e}");
    assert!(e3 < 2e-2 && e3 > e2, "plain {e3} vs corrected {e2}");

    // Aggressive coarsening of the first level (the GPU's options otherwise): the same
    // solution to the tolerance, from a different hierarchy (other iteration counts).
    let mut gpu_like = SolverOptions::default();
    gpu_like.amg.coarsening = Some(eisph::profile::Coarsening::Pmis);
    gpu_like.amg.interpolation = Some(eisph::profile::Interpolation::ExtendedI);
    gpu_like.amg.smoother = Some(eisph::profile::Smoother::L1Jacobi);
    gpu_like.amg.max_interp_elements = 4;
    gpu_like.amg.relax_order = Some(0);
    let mut aggressive = gpu_like.clone();
    aggressive.amg.aggressive_levels = 1;
    aggressive.amg.aggressive_interpolation =
        Some(eisph::profile::AggressiveInterpolation::TwoStageExtendedMm);
    let (ep, itp, _) = manufactured(&lib, &world, 0.025, GradientCorrection::Lattice, &gpu_like);
    let (ea, ita, _) = manufactured(
        &lib,
        &world,
        0.025,
        GradientCorrection::Lattice,
        &aggressive,
    );
    let mut multipass = aggressive.clone();
    multipass.amg.aggressive_interpolation =
        Some(eisph::profile::AggressiveInterpolation::Multipass);
    let (em, itm, _) = manufactured(&lib, &world, 0.025, GradientCorrection::Lattice, &multipass);
    eprintln!(
        "aggressive coarsening: error {ep:.6e} ({itp} its) plain, {ea:.6e} ({ita} its) two-stage extended, {em:.6e} ({itm} its) multipass"
    );
    for e in [ep, ea, em] {
        assert!((e - e2).abs() < 1e-8 * e2, "{e} vs {e2}");
    }
    assert!(
        ita != itp || itm != itp,
        "aggressive coarsening left the hierarchy as it was"
    );

    // A solve that cannot reach its tolerance is an error carrying its numbers.
    let (lat, ppe) = dirichlet_ppe(0.05, GradientCorrection::None);
    let rows = ppe.local_rows();
    let opts = SolverOptions {
        max_iterations: 2,
        ..SolverOptions::default()
    };
    let mut s = PpeSolver::new(Arc::clone(&lib), &world, rows, &opts).unwrap();
    let b: Vec<f64> = (0..lat.len())
        .map(|i| ((i * 7919) % 13) as f64 - 6.0)
        .collect();
    let mut x = vec![0.0; lat.len()];
    match s.solve(&b, &mut x, 41) {
        Err(SolverError::NotConverged {
            rank,
            step,
            iterations,
            residual,
            tolerance,
        }) => {
            assert_eq!((rank, step, iterations), (0, 41, 2));
            assert!(residual > tolerance && tolerance == 1e-12);
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
    // Fixed iterations: exactly k iterations, whatever the residual, and no error.
    let opts = SolverOptions {
        fixed_iterations: Some(3),
        ..SolverOptions::default()
    };
    let mut s = PpeSolver::new(Arc::clone(&lib), &world, rows, &opts).unwrap();
    let mut x = vec![0.0; lat.len()];
    let info = s.solve(&b, &mut x, 0).unwrap();
    assert_eq!(info.iterations, 3);
    assert!(info.residual > 0.0 && info.residual < 1.0);
}
