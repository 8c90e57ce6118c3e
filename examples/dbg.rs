use eisph::bc::{self, Boundaries};
use eisph::cases::Flow;
use eisph::lattice::{Kind, Lattice};
use eisph::neighbours::Neighbours;
use eisph::operators::Sph;
use eisph::profile::*;
fn main() {
    for dp in [0.1, 0.05, 0.025] {
        let text = std::fs::read_to_string("profiles/tgv3d.json").unwrap();
        let mut p = parse(&text).unwrap();
        p.particles.dp = dp;
        let flow = Flow::from_profile(&p);
        let n = (1.0 / dp).round() as usize;
        let lat = Lattice::<3>::new(dp, [n, n, n], 3);
        let nb = Neighbours::build(&lat, 2.0 * p.h());
        let sph = Sph::new(
            &lat,
            &nb,
            p.h(),
            CoefficientStorage::Stored,
            GradientCorrection::None,
        );
        let bnd = Boundaries::new(&flow, &lat);
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; lat.len()]);
        let mut pe = vec![0.0; lat.len()];
        for i in 0..lat.len() {
            let (ue, pp) = flow.exact::<3>(&lat.x(i), 0.0).unwrap();
            for a in 0..3 {
                u[a][i] = ue[a];
            }
            pe[i] = pp;
        }
        let mut ud = u.clone();
        bc::apply_velocity(&lat, &bnd, &flow, &mut ud, 0.0);
        let (mut m1, mut m2, mut m3) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..lat.len() {
            if lat.kind[i] == Kind::Fluid {
                m1 = m1.max(sph.divergence(i, &u).abs());
                m2 = m2.max(sph.divergence(i, &ud).abs());
                m3 = m3.max(sph.laplacian(i, &pe).abs());
            }
        }
        let mut dd = 0.0f64;
        for a in 0..3 {
            for d in &lat.dummies {
                dd = dd.max((ud[a][d.dummy as usize] - u[a][d.dummy as usize]).abs());
            }
        }
        println!(
            "dp {dp}: max|D u_exact| {m1:.3e}, max|D u_bc| {m2:.3e}, max|L p| {m3:.3e}, max dummy extrapolation error {dd:.3e}"
        );
    }
}
