//! What a run is, computed once from its resolved profile before anything is made: the
//! checks that need the whole profile (the decomposition, the memory, hypre's sizes), the
//! geometry, the time step, the pin and the body force, and which start-up steps the
//! workers and the coordinator take together (the SPH state parked, the matrix lent).
//! The coordinator and the workers read it; neither asks the other.

use crate::backend::{BackendChoice, BackendKind};
use crate::error::RunError;
use crate::flows::Flow;
use crate::lattice::Lattice;
use crate::measure::{memory, stage};
use crate::neighbours::Neighbours;
use crate::operators::Sph;
use crate::output::ParticleCounts;
use crate::parallel::partition::Decomposition;
use crate::profile::{Profile, ProfileError};
use tracing::info_span;

/// A run's plan: the flow and the answers the coordinator and its workers share.
#[derive(Debug, Clone, Copy)]
pub struct RunPlan<const D: usize> {
    pub flow: Flow,
    /// The body force per unit mass (u_ref²/L_ref), zero where the profile has none.
    pub g: [f64; D],
    pub backend: BackendKind,
    /// The workers move their SPH buffers to the host during the solver's set-up
    /// (`solver.sph_state_during_setup = host`, CUDA workers only).
    pub parks: bool,
    /// The solver ranks take the workers' exported columns and values as hypre's diag
    /// blocks (`solver.assembly = in_place` with the solve on the GPU): the workers free
    /// only the row offsets at Free Original PPE and keep the rest, lent, to the end.
    pub lends_ppe: bool,
    /// Each step's starting state is kept, for last-good.bin (`output.keep_last_good`).
    pub keep_last_good: bool,
}

impl<const D: usize> RunPlan<D> {
    pub fn new(p: &Profile, backend: BackendKind) -> Self {
        use crate::profile::{Assembly, Residence, SolverLocation};
        let cuda = backend == BackendKind::Cuda;
        RunPlan {
            flow: Flow::from_profile(p),
            g: p.fluid
                .body_force
                .as_ref()
                .map_or([0.0; D], |g| std::array::from_fn(|a| g[a])),
            backend,
            parks: cuda && p.solver.sph_state_during_setup == Residence::Host,
            lends_ppe: cuda
                && p.solver.location() == SolverLocation::Device
                && p.solver.assembly == Assembly::InPlace,
            keep_last_good: p.output.keep_last_good,
        }
    }
}

/// The profile's lattice (the Create Particles stage); an error naming `particles.dp`
/// where it cannot be allocated.
pub fn lattice<const D: usize>(p: &Profile) -> Result<Lattice<D>, RunError> {
    let _s = info_span!(stage::CREATE_PARTICLES).entered();
    let cells: [usize; D] = std::array::from_fn(|a| p.cells()[a]);
    let mut lat = Lattice::<D>::try_new(p.particles.dp, cells, p.dummy_layers())
        .map_err(|e| RunError::Profile(ProfileError::new("particles.dp", e)))?;
    if p.operators.wall_closure.uses_lines() {
        lat.build_lines()
            .map_err(|e| RunError::Profile(ProfileError::new("operators.wall_closure", e)))?;
    }
    Ok(lat)
}

/// The fixed geometry of a run: lattice and neighbour lists.
pub struct Geometry<const D: usize> {
    pub lat: Lattice<D>,
    pub nb: Neighbours,
}

impl<const D: usize> Geometry<D> {
    /// The lattice and its neighbour lists; an error naming `particles.dp` where the
    /// lattice cannot be allocated.
    pub fn build(p: &Profile) -> Result<Self, RunError> {
        let lat = lattice(p)?;
        let nb = {
            let _s = info_span!(stage::CREATE_NEIGHBOUR_LIST).entered();
            Neighbours::build(&lat, 2.0 * p.h())
        };
        Ok(Geometry { lat, nb })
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

/// The pinned particle of a profile, if any: its global index and value.
pub fn pin_of<const D: usize>(p: &Profile, lat: &Lattice<D>) -> Option<(usize, f64)> {
    p.pressure
        .pin
        .as_ref()
        .map(|x| (lat.nearest_inside(x), p.pressure.pin_value))
}

/// Δt = min(dp / (C u_max), C_ν dp² / ν) (the viscous limit alone while at rest), then
/// shortened so that the steps left to the end time are equal.
///
/// Shortening only the last step would change Δt by an arbitrary ratio in one step, and
/// the projection's RHS (1/Δt)∇·u* carries the divergence left by the previous step
/// divided by the new Δt: a step of a tenth of the others puts ten times that residual
/// into the final pressure (seen as a jump of the 2D Taylor–Green pressure error from
/// 1.2e-2 to 7.5e-2 in the last step). Equal steps keep Δt_n/Δt_{n-1} within (n-1)/n.
pub fn time_step(p: &Profile, umax: f64, t: f64) -> f64 {
    let dt = p.dt_at_speed(umax);
    let left = p.time.end_time - t;
    if left <= 0.0 {
        return dt;
    }
    // A tolerance so that rounding does not add a step of nearly zero length.
    let steps = (left / dt * (1.0 - 1e-9)).ceil().max(1.0);
    left / steps
}

/// What a run of `p` over `partitions` partitions needs before anything is made: a
/// decomposition of its lattice into that many, and the host memory it will take (the
/// estimate from its counts, against `limit_gib` or else what this host has available).
/// Both follow from the profile alone, so every rank finds the same.
pub fn preflight(
    p: &Profile,
    partitions: usize,
    gpu: bool,
    limit_gib: Option<f64>,
) -> Result<(), RunError> {
    use crate::parallel::partition::Shape;
    memory_fits(p, gpu, limit_gib)?;
    let dec = Decomposition::of_shape(Shape::of_profile(p), 2.0 * p.h(), partitions)
        .map_err(|e| RunError::Profile(ProfileError::new("partitions", e.0)))?;
    // hypre's local sizes are 32-bit: a partition's PPE non-zeros must fit.
    let k = crate::profile::estimate::neighbours_per_particle(p.dimensions, p.particles.h_over_dp);
    let largest = dec.parts.iter().map(|q| q.owned()).max().unwrap_or(0) as f64;
    if largest * (k + 1.0) > i32::MAX as f64 {
        return Err(RunError::Profile(ProfileError::new(
            "partitions",
            format!(
                "a partition of {largest:.3e} particles has about {:.3e} PPE non-zeros, more \
                 than hypre's 32-bit indices hold: use more partitions",
                largest * (k + 1.0)
            ),
        )));
    }
    Ok(())
}

/// The host-memory estimate of a run of `p` fits what this process may take: the
/// smallest of its hard limits (`ulimit -v`/`-d`, the cgroup's) and `limit_gib`, else of
/// those and the host's available memory ([`crate::profile::estimate::memory_limits`]).
pub fn memory_fits(p: &Profile, gpu: bool, limit_gib: Option<f64>) -> Result<(), RunError> {
    use crate::profile::estimate;
    const GIB: f64 = 1024.0 * 1024.0 * 1024.0;
    if let Some(g) = limit_gib
        && !(g.is_finite() && g > 0.0)
    {
        return Err(RunError::Usage(format!(
            "--memory-limit-gib: a number of GiB > 0, got {g}"
        )));
    }
    let mut limits = estimate::memory_limits();
    if let Some(g) = limit_gib {
        limits.retain(|l| l.hard);
        limits.push(estimate::MemoryLimit {
            what: "--memory-limit-gib".into(),
            bytes: g * GIB,
            hard: false,
        });
    }
    let Some(limit) = limits
        .into_iter()
        .min_by(|a, b| a.bytes.total_cmp(&b.bytes))
    else {
        return Ok(());
    };
    let need = estimate::host_bytes(p, gpu).total();
    if need > limit.bytes {
        let advice = if limit.hard {
            "raise that limit, or use a larger dp (--memory-limit-gib cannot lift it)"
        } else {
            "use a larger dp, or give --memory-limit-gib where the estimate is too cautious"
        };
        return Err(RunError::Profile(ProfileError::new(
            "particles.dp",
            format!(
                "{:.3e} particles need about {:.2} GiB of host memory (estimate from the \
                 counts), more than {} leaves ({:.2} GiB): {advice}",
                p.particle_count(),
                need / GIB,
                limit.what,
                limit.bytes / GIB
            ),
        )));
    }
    Ok(())
}

/// `p` resolved for this machine and `backend`: the solve's location and AMG options
/// ([`crate::profile::resolve::for_run`]), with the CUDA hypre looked for where the
/// workers run on a GPU, and `solver.tolerance = "auto"` as its number
/// ([`crate::ppe::auto_tolerance`]).
pub fn resolve_profile(p: &Profile, backend: BackendKind) -> Result<Profile, RunError> {
    let gpu = backend == BackendKind::Cuda;
    let lib = crate::solver::sys::cuda_hypre();
    let lib = match &lib {
        Ok(l) => Ok(l.as_path()),
        Err(e) => Err(e.as_str()),
    };
    let mut q = crate::profile::resolve::for_run(p, gpu, lib)?;
    if q.solver.tolerance == crate::profile::Tolerance::Auto {
        let a = crate::ppe::auto_tolerance(&q);
        tracing::debug!(
            "solver.tolerance = auto: {:.2e} (the operators' truncation error {:.2e} at \
             wavenumber {:.4} and dp {})",
            a.tolerance,
            a.truncation_error,
            a.wavenumber,
            q.particles.dp
        );
        q.solver.tolerance = crate::profile::Tolerance::Relative(a.tolerance);
    }
    Ok(q)
}

/// Why a profile runs on the CPU backend only, if it does: what the CUDA kernels lack.
pub(super) fn cpu_only(p: &Profile) -> Option<&'static str> {
    if matches!(p.case, crate::profile::Case::Manufactured { .. }) {
        Some("the manufactured flow's body-force field runs on the CPU backend only")
    } else if p.operators.wall_closure.uses_lines() {
        Some("operators.wall_closure other than \"mirror\" runs on the CPU backend only")
    } else if p.time.boundary_data == crate::profile::BoundaryData::Incremental {
        Some("time.boundary_data = \"incremental\" runs on the CPU backend only")
    } else if matches!(
        p.case,
        crate::profile::Case::LidDrivenCavity {
            corners: crate::profile::CornerTreatment::Subtracted,
            ..
        }
    ) {
        Some("case.corners = \"subtracted\" runs on the CPU backend only")
    } else if p.output.settle_pressure > 0 {
        Some("output.settle_pressure runs on the CPU backend only")
    } else {
        None
    }
}

/// The backend the workers run: the asked one, or the CPU where the profile needs it.
pub(super) fn backend_of(p: &Profile, asked: BackendChoice) -> Result<BackendKind, RunError> {
    match (asked, cpu_only(p)) {
        (BackendChoice::Cuda, Some(why)) => Err(RunError::Usage(format!(
            "--backend cuda: {why}; use --backend cpu"
        ))),
        (BackendChoice::Auto, Some(_)) => Ok(BackendKind::Cpu),
        _ => asked.resolve(),
    }
}

/// The particles and their partitions, the same on every node leader.
pub(super) fn layout<const D: usize>(
    p: &Profile,
    n: usize,
) -> Result<(Lattice<D>, Decomposition), RunError> {
    let lat = lattice::<D>(p)?;
    memory::checkpoint(stage::CREATE_PARTICLES, None);
    let dec = Decomposition::new(&lat, 2.0 * p.h(), n)
        .map_err(|e| RunError::Profile(ProfileError::new("partitions", e.0)))?;
    Ok((lat, dec))
}
