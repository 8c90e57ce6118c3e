//! `eisph bench`: measured figures of the CPU backend (not a test).
//!
//! For a 2D and a 3D problem: neighbour build, PPE assembly, each SPH step, solver set-up
//! and one solve; the SPH steps as particle-steps per second and their compulsory memory
//! traffic as a fraction of the copy bandwidth measured in the same run; peak RSS.

use crate::backend::Backend;
use crate::backend::Velocity;
use crate::backend::cpu::CpuBackend;
use crate::bc::Boundaries;
use crate::error::RunError;
use crate::flows::Flow;
use crate::parallel::plan::{Geometry, pin_of, time_step};
use crate::ppe::Ppe;
use crate::profile::{CoefficientStorage, Profile};
use crate::solver::{HypreLibrary, PpeSolver};
use mpi::topology::SimpleCommunicator;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct StepFigure {
    pub name: String,
    pub seconds: f64,
    pub particle_steps_per_second: f64,
    /// Compulsory bytes: every input read once, every output written once.
    pub bytes: f64,
    pub bandwidth_gb_s: f64,
    pub fraction_of_copy: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CaseFigures {
    pub case: String,
    pub storage: CoefficientStorage,
    pub particles: usize,
    pub fluid: usize,
    pub neighbours_seconds: f64,
    pub coefficients_seconds: f64,
    pub ppe_assembly_seconds: f64,
    pub solver_setup_seconds: f64,
    pub solve_seconds: f64,
    pub solve_iterations: u32,
    pub steps: Vec<StepFigure>,
    pub sph_step_seconds: f64,
    pub peak_rss_bytes: Option<u64>,
    pub peak_rss_bytes_per_particle: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub copy_bandwidth_gb_s: f64,
    pub threads: usize,
    pub cases: Vec<CaseFigures>,
}

/// Copy bandwidth: bytes read plus bytes written by a large copy, best of five.
pub fn copy_bandwidth() -> f64 {
    let n = 64 << 20; // 64 Mi f64 = 512 MiB each way
    let src: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let mut dst = vec![0.0f64; n];
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        dst.copy_from_slice(&src);
        best = best.min(t.elapsed().as_secs_f64());
        std::hint::black_box(&dst);
    }
    (2 * n * 8) as f64 / best / 1e9
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Benchmark one profile (its `dp` sets the size).
pub fn bench_case<const D: usize>(
    p: &Profile,
    comm: &SimpleCommunicator,
    lib: &Arc<HypreLibrary>,
    repeats: usize,
) -> Result<CaseFigures, RunError> {
    let flow = Flow::from_profile(p);
    let t = Instant::now();
    let geo = Geometry::<D>::build(p)?;
    let neighbours_seconds = t.elapsed().as_secs_f64();
    let lat = &geo.lat;
    let t = Instant::now();
    let sph = geo.sph(p);
    let coefficients_seconds = t.elapsed().as_secs_f64();
    let bnd = Boundaries::new(&flow, lat);
    let t = Instant::now();
    let ppe = Ppe::assemble(&sph, &bnd, &flow, None, pin_of(p, lat));
    let ppe_assembly_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut solver = PpeSolver::new(Arc::clone(lib), comm, ppe.local_rows(), &p.solver)?;
    let solver_setup_seconds = t.elapsed().as_secs_f64();
    let n = lat.len();
    let (u, p0) = flow.initial_fields(lat);
    let g = [0.0; D];
    let mut be = CpuBackend::new(&sph, &bnd, flow, &ppe, g, u, p0, vec![0.0; n]);
    be.velocity_bc(Velocity::Current, 0.0, None)?;
    let dt = time_step(p, be.max_speed()?, 0.0);
    let (mut iv, mut rhs, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    let mut solve = (0.0, 0u32);
    for r in 0..repeats {
        let t = Instant::now();
        be.intermediate_velocity(dt, 0.0, 0..n)?;
        iv.push(t.elapsed().as_secs_f64());
        be.velocity_bc(Velocity::Intermediate, dt, None)?;
        let t = Instant::now();
        be.set_rhs(dt, dt, 0..n)?;
        rhs.push(t.elapsed().as_secs_f64());
        if r == 0 {
            let t = Instant::now();
            let (rhs, pressure) = be.solve_io();
            let info = solver.solve(rhs, pressure, 0)?;
            solve = (t.elapsed().as_secs_f64(), info.iterations);
        }
        let t = Instant::now();
        be.project_velocity(dt, 0..n)?;
        std::hint::black_box(be.take_change()?);
        pv.push(t.elapsed().as_secs_f64());
    }
    let (fluid, _, _) = lat.counts();
    let times = [median(iv), median(rhs), median(pv)];
    let steps = figures::<D>(p, &geo, fluid, times).steps;
    let rss = crate::output::peak_rss_bytes();
    Ok(CaseFigures {
        case: p.name.clone(),
        storage: p.operators.storage,
        particles: n,
        fluid,
        neighbours_seconds,
        coefficients_seconds,
        ppe_assembly_seconds,
        solver_setup_seconds,
        solve_seconds: solve.0,
        solve_iterations: solve.1,
        sph_step_seconds: times.iter().sum(),
        steps,
        peak_rss_bytes: rss,
        peak_rss_bytes_per_particle: rss.map(|r| r as f64 / n as f64),
    })
}

impl CaseFigures {
    /// Fill in each step's fraction of the copy bandwidth.
    pub fn set_copy_bandwidth(&mut self, copy_gb_s: f64) {
        for s in &mut self.steps {
            s.fraction_of_copy = s.bandwidth_gb_s / copy_gb_s;
        }
    }
}

/// Render the report as a markdown table.
pub fn render(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "copy bandwidth (read + write): {:.2} GB/s, {} thread(s)\n",
        r.copy_bandwidth_gb_s, r.threads
    );
    for c in &r.cases {
        let _ = writeln!(
            s,
            "## {} ({} particles, {} fluid, coefficients {:?})",
            c.case, c.particles, c.fluid, c.storage
        );
        let _ = writeln!(
            s,
            "neighbours {:.3} s | coefficients {:.3} s | PPE assembly {:.3} s | solver set-up {:.3} s | one solve {:.3} s ({} its)",
            c.neighbours_seconds,
            c.coefficients_seconds,
            c.ppe_assembly_seconds,
            c.solver_setup_seconds,
            c.solve_seconds,
            c.solve_iterations
        );
        let mut t =
            crate::table::Table::new(["step", "time (s)", "particle-steps/s", "GB/s", "of copy"]);
        for st in &c.steps {
            t.row([
                st.name.to_string(),
                format!("{:.4}", st.seconds),
                format!("{:.3e}", st.particle_steps_per_second),
                format!("{:.2}", st.bandwidth_gb_s),
                format!("{:.0} %", 100.0 * st.fraction_of_copy),
            ]);
        }
        s.push_str(&t.render());
        if let (Some(b), Some(bp)) = (c.peak_rss_bytes, c.peak_rss_bytes_per_particle) {
            let _ = writeln!(
                s,
                "peak RSS {:.1} MiB = {:.0} B/particle (process high-water mark: this case, solver included)\n",
                b as f64 / 1048576.0,
                bp
            );
        }
    }
    s
}

/// The same case on the CUDA backend: each SPH kernel timed by CUDA events (median of
/// `repeats`), against the device copy bandwidth measured in the same run; the host↔device
/// copies a solve needs (RHS down, pressure up); device memory per particle. The solve
/// itself is hypre on the CPU, measured by the CPU bench.
pub fn bench_case_cuda<const D: usize>(
    p: &Profile,
    repeats: usize,
) -> Result<(CaseFigures, CudaFigures), RunError> {
    use crate::backend::cuda::CudaBackend;
    use crate::backend::cuda::device::Gpu;
    let cuda = |e: crate::backend::cuda::device::CudaError| RunError::Internal(e.to_string());
    let gpu = Gpu::open(0).map_err(cuda)?;
    let copy = gpu.copy_bandwidth().map_err(cuda)?;
    let (free0, total) = gpu.mem_info().map_err(cuda)?;
    let flow = Flow::from_profile(p);
    let t = Instant::now();
    let geo = Geometry::<D>::build(p)?;
    let neighbours_seconds = t.elapsed().as_secs_f64();
    let lat = &geo.lat;
    let t = Instant::now();
    let sph = geo.sph(p);
    let coefficients_seconds = t.elapsed().as_secs_f64();
    let bnd = Boundaries::new(&flow, lat);
    let t = Instant::now();
    let mut ppe = Ppe::assemble(&sph, &bnd, &flow, None, pin_of(p, lat));
    let ppe_assembly_seconds = t.elapsed().as_secs_f64();
    let n = lat.len();
    let (u, p0) = flow.initial_fields(lat);
    // The PPE assembled on the GPU, as a CUDA run does, against the host's.
    let (layout, fixed) = Ppe::layout(&sph, &bnd, &flow, None, pin_of(p, lat));
    let mut be =
        CudaBackend::new(gpu.clone(), &sph, &bnd, flow, &layout, [0.0; D], u, p0).map_err(cuda)?;
    be.take_device_seconds()?;
    let dppe = be.assemble_ppe(&layout, &fixed).map_err(cuda)?;
    let ppe_device_seconds = be.take_device_seconds()?.unwrap_or(f64::NAN);
    let ppe_check = {
        let mut rs = vec![0usize; dppe.row_start.len()];
        let mut col = vec![0u32; dppe.col.len()];
        let mut val = vec![0.0; dppe.val.len()];
        dppe.row_start.read(0, &mut rs).map_err(cuda)?;
        dppe.col.read(0, &mut col).map_err(cuda)?;
        dppe.val.read(0, &mut val).map_err(cuda)?;
        let mut scale = vec![0.0; n];
        be.read_rhs_scale(&mut scale).map_err(cuda)?;
        PpeCheck {
            structure_equal: rs == ppe.row_start && col == ppe.col,
            max_abs_difference: val
                .iter()
                .zip(&ppe.val)
                .chain(scale.iter().zip(&ppe.value))
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs())),
            host_seconds: ppe_assembly_seconds,
            device_seconds: ppe_device_seconds,
        }
    };
    drop(dppe);
    ppe.free_matrix();
    let (free1, _) = gpu.mem_info().map_err(cuda)?;
    be.velocity_bc(Velocity::Current, 0.0, None)?;
    let dt = time_step(p, be.max_speed()?, 0.0);
    let (mut iv, mut rhs, mut pv, mut down, mut up) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut host = vec![0.0; n];
    for _ in 0..repeats {
        let (r, ms) = gpu
            .time_ms(|| be.intermediate_velocity(dt, 0.0, 0..n))
            .map_err(cuda)?;
        r?;
        iv.push(ms * 1e-3);
        be.velocity_bc(Velocity::Intermediate, dt, None)?;
        let (r, ms) = gpu.time_ms(|| be.set_rhs(dt, dt, 0..n)).map_err(cuda)?;
        r?;
        rhs.push(ms * 1e-3);
        let t = Instant::now();
        be.rhs.read(0, &mut host).map_err(cuda)?;
        down.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        be.p.write(0, &host).map_err(cuda)?;
        up.push(t.elapsed().as_secs_f64());
        let (r, ms) = gpu
            .time_ms(|| be.project_velocity(dt, 0..n))
            .map_err(cuda)?;
        r?;
        pv.push(ms * 1e-3);
        be.take_change()?;
        be.take_device_seconds()?;
    }
    let (fluid, _, _) = lat.counts();
    let times = [median(iv), median(rhs), median(pv)];
    let mut fig = figures::<D>(p, &geo, fluid, times);
    fig.neighbours_seconds = neighbours_seconds;
    fig.coefficients_seconds = coefficients_seconds;
    fig.ppe_assembly_seconds = ppe_assembly_seconds;
    fig.set_copy_bandwidth(copy / 1e9);
    let used = free0.saturating_sub(free1);
    Ok((
        fig,
        CudaFigures {
            gpu: gpu.name.clone(),
            device_total_bytes: total,
            copy_bandwidth_gb_s: copy / 1e9,
            rhs_down_seconds: median(down),
            pressure_up_seconds: median(up),
            device_bytes: used,
            device_bytes_per_particle: used as f64 / n as f64,
            ppe_on_device: ppe_check,
        },
    ))
}

/// What only the CUDA bench measures.
#[derive(Debug, Clone, Serialize)]
pub struct CudaFigures {
    pub gpu: String,
    pub device_total_bytes: usize,
    pub copy_bandwidth_gb_s: f64,
    /// One RHS, device to host (s).
    pub rhs_down_seconds: f64,
    /// One pressure, host to device (s).
    pub pressure_up_seconds: f64,
    /// Device memory the backend took (free before − free after upload).
    pub device_bytes: usize,
    pub device_bytes_per_particle: f64,
    /// The PPE assembled on the GPU (cuda/ppe.cu) against the host's (src/ppe.rs).
    pub ppe_on_device: PpeCheck,
}

/// The device PPE assembly against the host's: the same row pointers and columns, the
/// largest difference of a value or a row's RHS scale, and the time of each.
#[derive(Debug, Clone, Serialize)]
pub struct PpeCheck {
    pub structure_equal: bool,
    pub max_abs_difference: f64,
    pub host_seconds: f64,
    /// GPU time of the assembly kernels (CUDA events).
    pub device_seconds: f64,
}

/// The step figures from median times, with the compulsory-traffic model of the CPU bench.
fn figures<const D: usize>(
    p: &Profile,
    geo: &Geometry<D>,
    fluid: usize,
    times: [f64; 3],
) -> CaseFigures {
    let n = geo.lat.len();
    let pairs = geo.nb.pairs() as f64;
    let coef = match p.operators.storage {
        CoefficientStorage::Stored => 8.0,
        CoefficientStorage::Recomputed => 0.0,
    };
    let nf = n as f64;
    let d = D as f64;
    let common = pairs * (4.0 + coef) + nf * 8.0 + nf * 8.0 * d;
    let bytes = [
        (
            "intermediate velocity",
            common + nf * 8.0 * d + fluid as f64 * 8.0 * d + nf,
        ),
        ("set RHS", common + nf * 8.0 * d + nf * 9.0 + nf * 8.0),
        (
            "project velocity",
            common + nf * 8.0 + nf * 8.0 * d * 2.0 + nf * 8.0 * d,
        ),
    ];
    let steps: Vec<StepFigure> = bytes
        .iter()
        .zip(times)
        .map(|((name, b), s)| StepFigure {
            name: name.to_string(),
            seconds: s,
            particle_steps_per_second: fluid as f64 / s,
            bytes: *b,
            bandwidth_gb_s: b / s / 1e9,
            fraction_of_copy: f64::NAN,
        })
        .collect();
    CaseFigures {
        case: p.name.clone(),
        storage: p.operators.storage,
        particles: n,
        fluid,
        neighbours_seconds: 0.0,
        coefficients_seconds: 0.0,
        ppe_assembly_seconds: 0.0,
        solver_setup_seconds: 0.0,
        solve_seconds: 0.0,
        solve_iterations: 0,
        sph_step_seconds: times.iter().sum(),
        steps,
        peak_rss_bytes: None,
        peak_rss_bytes_per_particle: None,
    }
}

/// `eisph bench`: each case and storage asked for, on the CPU (every figure, MPI and the
/// CPU hypre started for the PPE solve's figures) or on the GPU (the SPH kernels, the
/// copies and the device memory); printed, and written as JSON where asked.
#[allow(clippy::too_many_arguments)]
pub fn run(
    p2: &Profile,
    p3: &Profile,
    cases: &[super::args::BenchCase],
    storages: &[CoefficientStorage],
    repeats: usize,
    json: Option<&std::path::Path>,
    backend: crate::backend::BackendChoice,
) -> Result<(), RunError> {
    use super::args::BenchCase;
    let (do2, do3) = (
        cases.contains(&BenchCase::D2),
        cases.contains(&BenchCase::D3),
    );
    let with = |p: &Profile, st| {
        let mut q = p.clone();
        q.operators.storage = st;
        q
    };
    let write = |v: &dyn erased::Json| -> Result<(), RunError> {
        match json {
            Some(j) => crate::output::rundir::write_atomic(j, v.pretty().as_bytes()),
            None => Ok(()),
        }
    };
    if backend.resolve()? == crate::backend::BackendKind::Cuda {
        let mut out = Vec::new();
        for &st in storages {
            if do2 {
                out.push(bench_case_cuda::<2>(&with(p2, st), repeats)?);
            }
            if do3 {
                out.push(bench_case_cuda::<3>(&with(p3, st), repeats)?);
            }
        }
        for (c, g) in &out {
            let report = BenchReport {
                copy_bandwidth_gb_s: g.copy_bandwidth_gb_s,
                threads: 0,
                cases: vec![c.clone()],
            };
            print!("{} on {}: ", c.case, g.gpu);
            print!("{}", render(&report));
            println!(
                "device memory {:.1} MiB = {:.0} B/particle; RHS down {:.4} s, pressure up {:.4} s",
                g.device_bytes as f64 / 1048576.0,
                g.device_bytes_per_particle,
                g.rhs_down_seconds,
                g.pressure_up_seconds
            );
            let k = &g.ppe_on_device;
            println!(
                "PPE on the GPU: {:.4} s (host {:.3} s), structure {}, max |Δ| {:.1e}\n",
                k.device_seconds,
                k.host_seconds,
                if k.structure_equal {
                    "equal"
                } else {
                    "DIFFERENT"
                },
                k.max_abs_difference
            );
        }
        return write(&out);
    }
    let universe = mpi::initialize()
        .ok_or_else(|| RunError::Internal("MPI was already initialised".into()))?;
    let world = universe.world();
    let lib = HypreLibrary::init()?;
    let mut out = Vec::new();
    for &st in storages {
        if do2 {
            out.push(bench_case::<2>(&with(p2, st), &world, &lib, repeats)?);
        }
        if do3 {
            out.push(bench_case::<3>(&with(p3, st), &world, &lib, repeats)?);
        }
    }
    // Measured after the cases, so that its buffers stay out of their peak RSS.
    let copy = copy_bandwidth();
    for (k, c) in out.iter_mut().enumerate() {
        c.set_copy_bandwidth(copy);
        if k > 0 {
            // The high-water mark of a later case includes the earlier ones.
            c.peak_rss_bytes = None;
            c.peak_rss_bytes_per_particle = None;
        }
    }
    let report = BenchReport {
        copy_bandwidth_gb_s: copy,
        threads: 1,
        cases: out,
    };
    print!("{}", render(&report));
    write(&report)
}

/// A value written as pretty JSON, whatever its type (the CPU and GPU reports differ).
mod erased {
    pub trait Json {
        fn pretty(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn pretty(&self) -> String {
            // Plain data: serialising it cannot fail.
            serde_json::to_string_pretty(self).unwrap_or_default()
        }
    }
}
