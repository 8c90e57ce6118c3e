//! `eisph check PROFILE`: validate and print the resolved problem.

use crate::backend::cpu::CpuBackend;
use crate::backend::{Backend, Velocity};
use crate::bc::Boundaries;
use crate::error::RunError;
use crate::flows::Flow;
use crate::parallel::partition::Decomposition;
use crate::parallel::plan::{Geometry, pin_of, time_step};
use crate::ppe::Ppe;
use crate::profile::Profile;
use serde::Serialize;

/// The resolved problem, as `eisph check` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct Resolved {
    pub name: String,
    pub dimensions: usize,
    pub particles: crate::output::ParticleCounts,
    pub dummy_layers: usize,
    pub h: f64,
    pub viscosity: f64,
    pub neighbours_min: usize,
    pub neighbours_mean: f64,
    pub neighbours_max: usize,
    pub ppe_rows: usize,
    pub ppe_nonzeros: usize,
    pub pinned_particle: Option<usize>,
    /// First Δt from the initial velocity (L_ref/u_ref).
    pub first_dt: f64,
    /// GMRES's relative tolerance (what `"auto"` resolved to, where the profile says so);
    /// None where the iterations are fixed.
    pub solver_tolerance: Option<f64>,
    /// The operators' relative truncation error at the case's wavenumber and this dp, what
    /// `"auto"` follows ([`crate::ppe::auto_tolerance`]).
    pub truncation_error: f64,
    /// The wavenumber it is taken at (1/L_ref).
    pub truncation_wavenumber: f64,
    /// Bytes of each structure, and the estimated total.
    pub memory_bytes: Vec<(String, u64)>,
    pub memory_bytes_per_particle: f64,
    /// The estimate from the particle counts alone that `check` and `run` compare with the
    /// available memory before they allocate ([`crate::profile::estimate`]).
    pub host_estimate_bytes: f64,
    /// The 1D decomposition for the profile's partition count (or `--partitions`), or why
    /// it was refused.
    #[serde(with = "decomposition_json")]
    pub decomposition: Result<Vec<PartitionSummary>, String>,
    /// Largest core over the mean core, minus 1.
    pub imbalance: Option<f64>,
}

/// The decomposition as `{"partitions": [...]}` or `{"refused": "why"}`.
mod decomposition_json {
    use super::PartitionSummary;
    use serde::Serializer;
    use serde::ser::SerializeMap;
    pub fn serialize<S: Serializer>(
        d: &Result<Vec<PartitionSummary>, String>,
        s: S,
    ) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(1))?;
        match d {
            Ok(parts) => m.serialize_entry("partitions", parts)?,
            Err(e) => m.serialize_entry("refused", e)?,
        }
        m.end()
    }
}

/// One partition as `check` reports it.
#[derive(Debug, Clone, Serialize)]
pub struct PartitionSummary {
    pub core: usize,
    pub halo: usize,
    /// Global particle range of the core.
    pub first: usize,
    pub last: usize,
}

/// Resolve a profile for `partitions` partitions (the profile's count, else 1).
pub fn resolve(p: &Profile, partitions: Option<usize>) -> Result<Resolved, RunError> {
    let n = partitions.or(p.partitions).unwrap_or(1);
    match p.dimensions {
        2 => resolve_dim::<2>(p, n),
        _ => resolve_dim::<3>(p, n),
    }
}

fn resolve_dim<const D: usize>(p: &Profile, partitions: usize) -> Result<Resolved, RunError> {
    let flow = Flow::from_profile(p);
    let geo = Geometry::<D>::build(p)?;
    let lat = &geo.lat;
    let sph = geo.sph(p);
    let bnd = Boundaries::new(&flow, lat);
    let pin = pin_of(p, lat);
    let ppe = Ppe::assemble(&sph, &bnd, &flow, p.fluid.body_force.as_deref(), pin);
    let counts: Vec<usize> = (0..lat.len())
        .filter(|&i| lat.kind[i] != crate::lattice::Kind::Dummy)
        .map(|i| geo.nb.of(i).len())
        .collect();
    let n = lat.len() as u64;
    // The run's first Δt: its initial fields, their boundary values, its u_max.
    let (u0, p0) = flow.initial_fields(lat);
    let mut be = CpuBackend::new(
        &sph,
        &bnd,
        flow,
        &ppe,
        [0.0; D],
        u0,
        p0,
        vec![0.0; lat.len()],
    );
    // The CPU backend's operations cannot fail: a NaN (never seen) would show as such.
    let first_dt = be
        .velocity_bc(Velocity::Current, 0.0, None)
        .and_then(|()| be.max_speed())
        .map_or(f64::NAN, |u| time_step(p, u, 0.0));
    let nnz = ppe.nnz() as u64;
    let memory: Vec<(String, u64)> = vec![
        ("positions and kinds".into(), n * (8 * D as u64 + 1)),
        ("dummy links".into(), lat.dummies.len() as u64 * 12),
        ("neighbour lists".into(), geo.nb.bytes() as u64),
        (
            "stored kernel coefficients".into(),
            sph.coefficient_bytes() as u64,
        ),
        ("fields u, u*, p, rhs".into(), n * 8 * (2 * D as u64 + 2)),
        ("PPE rules (kind, scale)".into(), n * 9),
        // hypre's ParCSR copy (8 B value + 4 B column a non-zero, row pointers) and an AMG
        // hierarchy of about the same size again: an estimate, measured by `eisph run`.
        (
            "hypre matrix + AMG (estimate)".into(),
            2 * (nnz * 12 + n * 8),
        ),
        (
            "GMRES Krylov vectors (restart+5)".into(),
            (u64::from(p.solver.restart) + 5) * n * 8,
        ),
    ];
    let dec = Decomposition::new(lat, 2.0 * p.h(), partitions);
    let imbalance = dec.as_ref().ok().map(Decomposition::imbalance);
    let decomposition = dec
        .map(|d| {
            d.parts
                .iter()
                .map(|q| PartitionSummary {
                    core: q.owned(),
                    halo: q.left.len() + q.right.len(),
                    first: q.core.start,
                    last: q.core.end - 1,
                })
                .collect()
        })
        .map_err(|e| e.to_string());
    let total: u64 = memory.iter().map(|(_, b)| b).sum();
    let mut memory_bytes = memory;
    memory_bytes.push(("total (estimate)".into(), total));
    let auto = crate::ppe::auto_tolerance(p);
    Ok(Resolved {
        name: p.name.clone(),
        dimensions: D,
        particles: geo.counts(),
        dummy_layers: lat.layers,
        h: p.h(),
        viscosity: flow.nu,
        neighbours_min: counts.iter().copied().min().unwrap_or(0),
        neighbours_mean: geo.mean_neighbours(),
        neighbours_max: counts.iter().copied().max().unwrap_or(0),
        ppe_rows: ppe.rows(),
        ppe_nonzeros: ppe.nnz(),
        pinned_particle: pin.map(|(i, _)| i),
        first_dt,
        solver_tolerance: p.solver.enforced_tolerance(),
        truncation_error: auto.truncation_error,
        truncation_wavenumber: auto.wavenumber,
        memory_bytes_per_particle: total as f64 / n as f64,
        host_estimate_bytes: crate::profile::estimate::host_bytes(p, false).total(),
        memory_bytes,
        decomposition,
        imbalance,
    })
}

/// Human-readable summary.
pub fn render(r: &Resolved) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "profile {} ({}D) is valid", r.name, r.dimensions);
    let c = &r.particles;
    let _ = writeln!(
        s,
        "particles      {} total: {} fluid, {} wall, {} dummy ({} dummy layers)",
        c.total, c.fluid, c.wall, c.dummy, r.dummy_layers
    );
    let _ = writeln!(
        s,
        "kernel         h = {:.6}, viscosity ν = {:.6e}",
        r.h, r.viscosity
    );
    let _ = writeln!(
        s,
        "neighbours     min {} / mean {:.2} / max {} per fluid or wall particle",
        r.neighbours_min, r.neighbours_mean, r.neighbours_max
    );
    let _ = writeln!(
        s,
        "PPE            {} rows, {} non-zeros",
        r.ppe_rows, r.ppe_nonzeros
    );
    if let Some(pin) = r.pinned_particle {
        let _ = writeln!(s, "pin            particle {pin}");
    }
    let _ = writeln!(s, "first Δt       {:.6e}", r.first_dt);
    let _ = writeln!(
        s,
        "solver         tolerance {}; the operators' truncation error at k = {:.4}: {:.3e}",
        r.solver_tolerance
            .map_or("none (fixed iterations)".into(), |t| format!("{t:.3e}")),
        r.truncation_wavenumber,
        r.truncation_error
    );
    match (&r.decomposition, r.imbalance) {
        (Ok(parts), Some(imb)) => {
            let _ = writeln!(
                s,
                "partitions     {} along x, imbalance {:.2} % (largest core over the mean)",
                parts.len(),
                100.0 * imb
            );
            for (k, q) in parts.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "  ST{k:<3}        core {} particles [{}..={}], halo {}",
                    q.core, q.first, q.last, q.halo
                );
            }
        }
        (Err(e), _) => {
            let _ = writeln!(s, "partitions     refused: {e}");
        }
        (Ok(_), None) => {}
    }
    let _ = writeln!(s, "memory (bytes, estimate)");
    for (k, v) in &r.memory_bytes {
        let _ = writeln!(s, "  {k:<32} {v:>14}");
    }
    let _ = writeln!(
        s,
        "  {:<32} {:>14.1}",
        "per particle", r.memory_bytes_per_particle
    );
    let _ = writeln!(
        s,
        "  {:<32} {:>14.0}",
        "estimate from the counts", r.host_estimate_bytes
    );
    s
}

#[cfg(test)]
mod tests {
    /// The estimate made before anything is allocated agrees with the structures built,
    /// within a factor of 2 either way (it counts the transient copies the table leaves out).
    #[test]
    fn the_count_estimate_matches_the_built_structures() {
        for name in ["tgv2d", "tgv3d", "ldc2d"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("profiles/{name}.json"));
            let p = crate::profile::load(&path).unwrap();
            let r = super::resolve(&p, None).unwrap();
            let built = r.memory_bytes.last().unwrap().1 as f64;
            let ratio = r.host_estimate_bytes / built;
            assert!((0.5..2.0).contains(&ratio), "{name}: {ratio}");
        }
    }
}
