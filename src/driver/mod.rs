//! The driver: builds the problem (Fig. 4 a–f) and runs the main loop (Fig. 4 h–m).
//!
//! This is the one-process form (N = 1): the rank that owns partition 0 runs the SPH
//! steps and the solver. Stages carry `tracing` spans with the paper's Table 2 names.

use crate::backend::cpu::CpuBackend;
use crate::backend::{Backend, Velocity};
use crate::bc::Boundaries;
use crate::cases::Flow;
use crate::error::RunError;
use crate::lattice::Lattice;
use crate::neighbours::Neighbours;
use crate::operators::Sph;
use crate::output::{self, Errors, Metrics, ParticleCounts, ReferenceComparison, RunDir};
use crate::ppe::Ppe;
use crate::profile::{Case, Profile, ProgressMode};
use crate::solver::{HypreLibrary, PpeSolver};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mpi::topology::SimpleCommunicator;
use std::sync::Arc;
use std::time::Instant;
use tracing::info_span;

/// The fixed geometry of a run: lattice and neighbour lists.
pub struct Geometry<const D: usize> {
    pub lat: Lattice<D>,
    pub nb: Neighbours,
}

impl<const D: usize> Geometry<D> {
    pub fn build(p: &Profile) -> Self {
        let cells: [usize; D] = std::array::from_fn(|a| p.cells()[a]);
        let lat = {
            let _s = info_span!("Create Particles").entered();
            Lattice::<D>::new(p.particles.dp, cells, p.dummy_layers())
        };
        let nb = {
            let _s = info_span!("Create Neighbour List").entered();
            Neighbours::build(&lat, 2.0 * p.h())
        };
        Geometry { lat, nb }
    }

    pub fn counts(&self) -> ParticleCounts {
        let (fluid, wall, dummy) = self.lat.counts();
        ParticleCounts {
            total: self.lat.len(),
            fluid,
            wall,
            dummy,
        }
    }

    /// The SPH operators over this geometry, as the profile configures them.
    pub fn sph(&self, p: &Profile) -> Sph<'_, D> {
        Sph::new(
            &self.lat,
            &self.nb,
            p.h(),
            p.operators.storage,
            p.operators.gradient_correction,
        )
    }

    /// Mean neighbours over the particles that have a list (fluid and wall).
    pub fn mean_neighbours(&self) -> f64 {
        let c = self.counts();
        self.nb.pairs() as f64 / (c.fluid + c.wall) as f64
    }
}

/// The pinned particle of a profile, if any.
pub fn pin_of<const D: usize>(p: &Profile, lat: &Lattice<D>) -> Option<(usize, f64)> {
    p.pressure
        .pin
        .as_ref()
        .map(|x| (lat.nearest_inside(x), p.pressure.pin_value))
}

fn body_force<const D: usize>(p: &Profile) -> [f64; D] {
    p.fluid
        .body_force
        .as_ref()
        .map_or([0.0; D], |g| std::array::from_fn(|a| g[a]))
}

/// Δt = min(dp / (C u_max), C_ν dp² / ν) (the viscous limit alone while at rest), then
/// shortened so that the steps left to the end time are equal.
///
/// Shortening only the last step would change Δt by an arbitrary ratio in one step, and
/// the projection's RHS (1/Δt)∇·u* carries the divergence left by the previous step
/// divided by the new Δt: a step of a tenth of the others puts ten times that residual
/// into the final pressure (seen as a jump of the 2D Taylor–Green pressure error from
/// 1.2e-2 to 7.5e-2 in the last step). Equal steps keep Δt_n/Δt_{n-1} within (n-1)/n.
pub fn time_step(p: &Profile, nu: f64, umax: f64, t: f64) -> f64 {
    let dp = p.particles.dp;
    let mut dt = p.time.viscous_dt_factor * dp * dp / nu;
    if umax > 0.0 {
        dt = dt.min(dp / (p.time.dt_factor * umax));
    }
    let left = p.time.end_time - t;
    if left <= 0.0 {
        return dt;
    }
    // A tolerance so that rounding does not add a step of nearly zero length.
    let steps = (left / dt * (1.0 - 1e-9)).ceil().max(1.0);
    left / steps
}

/// Options of `eisph run` that are not in the profile.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub quiet: bool,
}

/// What a finished run returns.
pub struct RunOutcome {
    pub metrics: Metrics,
}

/// Run a profile in this process, writing into `dir`.
pub fn run(
    p: &Profile,
    dir: &RunDir,
    comm: &SimpleCommunicator,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    match p.dimensions {
        2 => run_dim::<2>(p, dir, comm, opts),
        3 => run_dim::<3>(p, dir, comm, opts),
        d => Err(RunError::Usage(format!("dimensions {d} is not supported"))),
    }
}

/// Initial velocity and pressure: the analytic field at t = 0 where one exists, else rest.
pub fn initial_fields<const D: usize>(lat: &Lattice<D>, flow: &Flow) -> ([Vec<f64>; D], Vec<f64>) {
    let n = lat.len();
    let mut u: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; n]);
    let mut pr = vec![0.0; n];
    if flow.has_exact() {
        for i in 0..n {
            if let Some((ue, pe)) = flow.exact::<D>(&lat.x(i), 0.0) {
                for a in 0..D {
                    u[a][i] = ue[a];
                }
                pr[i] = pe;
            }
        }
    }
    (u, pr)
}

/// Relative L2 errors over the fluid at time t.
pub fn errors<const D: usize>(
    lat: &Lattice<D>,
    flow: &Flow,
    u: &[Vec<f64>; D],
    p: &[f64],
    t: f64,
) -> Option<Errors> {
    if !flow.has_exact() {
        return None;
    }
    let fluid: Vec<usize> = (0..lat.len())
        .filter(|&i| lat.kind[i] == crate::lattice::Kind::Fluid)
        .collect();
    let exact: Vec<([f64; D], f64)> = fluid
        .iter()
        .map(|&i| flow.exact::<D>(&lat.x(i), t).expect("analytic case"))
        .collect();
    let (mut eu, mut nu) = (0.0, 0.0);
    for (k, &i) in fluid.iter().enumerate() {
        for a in 0..D {
            eu += (u[a][i] - exact[k].0[a]).powi(2);
            nu += exact[k].0[a].powi(2);
        }
    }
    let mean_removed = !flow.pressure_is_absolute();
    let (mp, me) = if mean_removed {
        let m = fluid.len() as f64;
        (
            fluid.iter().map(|&i| p[i]).sum::<f64>() / m,
            exact.iter().map(|e| e.1).sum::<f64>() / m,
        )
    } else {
        (0.0, 0.0)
    };
    let (mut ep, mut np) = (0.0, 0.0);
    for (k, &i) in fluid.iter().enumerate() {
        ep += ((p[i] - mp) - (exact[k].1 - me)).powi(2);
        np += (exact[k].1 - me).powi(2);
    }
    Some(Errors {
        velocity_l2: (eu / nu).sqrt(),
        pressure_l2: (ep / np).sqrt(),
        pressure_mean_removed: mean_removed,
    })
}

fn run_dim<const D: usize>(
    p: &Profile,
    dir: &RunDir,
    comm: &SimpleCommunicator,
    opts: &RunOptions,
) -> Result<RunOutcome, RunError> {
    let t0 = Instant::now();
    let flow = Flow::from_profile(p);
    let geo = Geometry::<D>::build(p);
    let lat = &geo.lat;
    let sph = geo.sph(p);
    let bnd = Boundaries::new(&flow, lat);
    let g = body_force::<D>(p);
    let pin = pin_of(p, lat);
    let mut ppe = {
        let _s = info_span!("Build PPE").entered();
        Ppe::assemble(&sph, &bnd, &flow, p.fluid.body_force.as_deref(), pin)
    };
    let (ppe_rows, ppe_nnz) = (ppe.rows(), ppe.nnz());
    let lib = HypreLibrary::init()?;
    let mut solver = {
        let _s = info_span!("Set Up Solver").entered();
        PpeSolver::new(Arc::clone(&lib), comm, ppe.local_rows(), &p.solver)?
    };
    {
        // hypre holds its own copy now: free the assembled matrix, keep the RHS rules.
        let _s = info_span!("Free Original PPE").entered();
        ppe.col = Vec::new();
        ppe.val = Vec::new();
        ppe.row_start = Vec::new();
    }
    let (u0, p0) = initial_fields(lat, &flow);
    let mut be = CpuBackend::new(&sph, &bnd, flow, &ppe, g, u0, p0);
    be.velocity_bc(Velocity::Current, 0.0);
    let setup_seconds = t0.elapsed().as_secs_f64();

    let nu = flow.nu;
    let end = p.time.end_time;
    let bar = if opts.quiet || p.output.progress == ProgressMode::Never {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{bar:30} {percent:>3}% eta {eta} | {msg}")
                .expect("valid template"),
        );
        b
    };
    let mut t = 0.0f64;
    let mut step = 0u64;
    let (mut dts, mut its, mut res) = (Vec::new(), Vec::new(), Vec::new());
    let mut steady = false;
    let loop_start = Instant::now();
    let main_loop = info_span!("Main Loop").entered();
    while t < end * (1.0 - 1e-12) {
        if let Some(m) = p.time.max_steps
            && step >= m
        {
            return Err(RunError::MaxSteps {
                step,
                time: t,
                end_time: end,
            });
        }
        let umax = be.max_speed();
        if !umax.is_finite() || umax > p.time.max_velocity {
            return Err(RunError::BlowUp {
                step,
                time: t,
                what: if umax.is_finite() {
                    format!("max |u| = {umax:.4e}")
                } else {
                    "a non-finite velocity".into()
                },
                bound: p.time.max_velocity,
            });
        }
        let dt = time_step(p, nu, umax, t);
        {
            let _s = info_span!("Intermediate Velocity").entered();
            be.velocity_bc(Velocity::Current, t);
            be.intermediate_velocity(dt);
            be.velocity_bc(Velocity::Intermediate, t + dt);
        }
        {
            let _s = info_span!("Set RHS").entered();
            be.set_rhs(dt, t + dt);
        }
        let info = {
            let _s = info_span!("Solve PPE").entered();
            let (rhs, pressure) = be.solve_io();
            solver.solve(rhs, pressure, step)?
        };
        let change = {
            let _s = info_span!("Project Velocity").entered();
            be.project_velocity(dt)
        };
        t = if end - (t + dt) < 1e-9 * dt {
            end
        } else {
            t + dt
        };
        step += 1;
        dts.push(dt);
        its.push(info.iterations);
        res.push(info.residual);
        bar.set_position((1000.0 * t / end) as u64);
        bar.set_message(format!(
            "step {step} t = {t:.4} solver its {}",
            info.iterations
        ));
        if let Some(tol) = p.time.steady_tolerance
            && change / dt < tol
        {
            steady = true;
            break;
        }
    }
    drop(main_loop);
    bar.finish_and_clear();
    let main_loop_seconds = loop_start.elapsed().as_secs_f64();

    let (u, pr) = be.fields();
    let errors = errors(lat, &flow, u, pr, t);
    let mut reference = None;
    if p.output.lines {
        let files = match p.case {
            Case::LidDrivenCavity { lid, .. } => {
                let re = (lid == crate::profile::LidProfile::Uniform).then_some(p.fluid.reynolds);
                let (files, errs) = output::lines::cavity_lines(lat, u, re);
                if !errs.is_empty() {
                    reference = Some(ReferenceComparison {
                        source: "Ghia, Ghia & Shin (1982), J. Comput. Phys. 48, 387-411".into(),
                        max_abs_error: errs,
                    });
                }
                files
            }
            Case::TaylorGreen { .. } | Case::Antuono { .. } => {
                output::lines::analytic_lines(lat, &flow, u, pr, t)
            }
        };
        for f in files {
            dir.write(&format!("lines/{}", f.name), f.csv.as_bytes())?;
        }
    }
    let metrics = Metrics {
        status: "completed".into(),
        error: None,
        profile: p.name.clone(),
        backend: be.name().into(),
        partitions: p.partitions,
        particles: geo.counts(),
        neighbours_per_particle: geo.mean_neighbours(),
        ppe_rows,
        ppe_nonzeros: ppe_nnz,
        steps: step,
        end_time: t,
        wall_seconds: t0.elapsed().as_secs_f64(),
        setup_seconds,
        main_loop_seconds,
        steady_state_reached: steady,
        dt: dts,
        solver_iterations: its,
        solver_residual: res,
        errors,
        reference,
        peak_rss_bytes: output::peak_rss_bytes(),
    };
    dir.write_json("metrics.json", &metrics)?;
    Ok(RunOutcome { metrics })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The steps left to the end time are equal and never longer than the stability limit.
    #[test]
    fn steps_to_the_end_time_are_equal() {
        let p = crate::profile::parse(
            r#"{"name": "t", "dimensions": 2,
                "case": {"type": "taylor_green", "wavenumber": 6.283185307179586},
                "domain": {"length": [1.0, 1.0]}, "particles": {"dp": 0.02},
                "fluid": {"density": 1.0, "reynolds": 1000.0},
                "time": {"end_time": 0.1}}"#,
        )
        .unwrap();
        let limit = 0.02 / 20.0;
        let mut t = 0.0;
        let mut dts = Vec::new();
        while t < 0.1 * (1.0 - 1e-12) {
            let dt = time_step(&p, 1e-3, 1.0, t);
            assert!(dt <= limit * (1.0 + 1e-12));
            dts.push(dt);
            t += dt;
        }
        assert_eq!(dts.len(), 100);
        let (lo, hi) = dts
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &d| (a.min(d), b.max(d)));
        assert!((hi - lo) / hi < 1e-9, "equal steps: {lo} .. {hi}");
        assert!((t - 0.1).abs() < 1e-12);
        // 0.1 / 0.00099 is 101.01: 102 equal steps rather than 101 and a sliver.
        let mut q = p.clone();
        q.time.dt_factor = 20.0 / 0.99;
        assert!((time_step(&q, 1e-3, 1.0, 0.0) - 0.1 / 102.0).abs() < 1e-15);
    }
}
