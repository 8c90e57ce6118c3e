//! The host memory a run of a profile will take, estimated from the particle counts alone
//! (before any particle exists), and the memory this host has for it: what `check` and
//! `run` compare before they allocate, so that a profile too large for the machine is an
//! error naming `particles.dp` rather than an allocation abort or the OOM killer.
//!
//! The terms follow what the run allocates (bytes a particle, n particles, a fraction f of
//! them fluid or wall with a neighbour list of k entries): the global lattice and each
//! worker's copy of its part, the neighbour lists (4 B an entry) and stored kernel
//! coefficients (8 B an entry), the fields (u, u*, p, rhs and the kept last good state),
//! the PPE rows (12 B a non-zero) while they are handed to the solver, hypre's matrix with
//! an AMG hierarchy of about its size again, and GMRES's `restart` Krylov vectors.
//! `eisph check` prints it beside the sizes of the structures it builds; `eisph run`
//! measures the real peak (`memory.json`).

use super::{CoefficientStorage, Profile, SolverLocation};

/// A host-memory estimate, by term.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub terms: Vec<(&'static str, f64)>,
}

impl Estimate {
    /// Bytes in all.
    pub fn total(&self) -> f64 {
        self.terms.iter().map(|t| t.1).sum()
    }
}

/// Lattice points within the support 2h of a point (itself and those at exactly 2h, where
/// W = ∇W = 0, left out): the neighbour-list length of an interior particle.
pub fn neighbours_per_particle(dimensions: usize, h_over_dp: f64) -> f64 {
    let r = 2.0 * h_over_dp;
    let r2 = r * r * (1.0 - 1e-12);
    let m = r.ceil() as i64;
    let mut count = 0u64;
    let third = if dimensions == 3 { m } else { 0 };
    for i in -m..=m {
        for j in -m..=m {
            for k in -third..=third {
                let d2 = (i * i + j * j + k * k) as f64;
                if d2 > 0.0 && d2 < r2 {
                    count += 1;
                }
            }
        }
    }
    count as f64
}

/// The estimate for a run of `p` whose SPH steps run on a GPU or not (`gpu`).
pub fn host_bytes(p: &Profile, gpu: bool) -> Estimate {
    let d = p.dimensions as f64;
    let n = p.particle_count();
    let inside: f64 = p
        .domain
        .length
        .iter()
        .map(|l| (l / p.particles.dp).round() + 1.0)
        .product();
    let listed = inside.min(n);
    let k = neighbours_per_particle(p.dimensions, p.particles.h_over_dp);
    let nnz = listed * (k + 1.0) + (n - listed) * 3.0;
    let mut terms = vec![
        (
            "lattice (global and the workers' parts)",
            n * (2.0 * (8.0 * d + 1.0) + 4.0 + 12.0),
        ),
        ("neighbour lists", listed * k * 4.0 + n * 8.0),
    ];
    if !gpu {
        if p.operators.storage == CoefficientStorage::Stored {
            terms.push(("stored kernel coefficients", listed * k * 8.0));
        }
        let kept = if p.output.keep_last_good {
            d + 1.0
        } else {
            0.0
        };
        // A multi-stage time scheme keeps uⁿ beside u (Backend::keep_step_start).
        let start = if p.time.scheme.stages().len() > 1 {
            d
        } else {
            0.0
        };
        terms.push(("fields", n * 8.0 * (2.0 * d + 2.0 + kept + start)));
        terms.push(("PPE rows handed to the solver", nnz * 12.0 + n * 8.0));
    }
    if gpu {
        terms.push(("PPE layout", n * 17.0));
    }
    if p.solver.location() == SolverLocation::Host || !gpu {
        terms.push((
            "hypre matrix and AMG hierarchy",
            2.0 * (nnz * 12.0 + n * 8.0),
        ));
        terms.push((
            "GMRES Krylov vectors",
            (p.solver.restart as f64 + 5.0) * n * 8.0,
        ));
    }
    terms.push(("fields gathered at the end", n * 8.0 * (d + 1.0)));
    Estimate { terms }
}

/// The memory this host can give a run (bytes): MemAvailable, or the cgroup's limit less
/// its usage where that is lower. None where neither can be read.
pub fn available_bytes() -> Option<f64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
        let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024.0)
    });
    let read = |f: &str| -> Option<f64> {
        std::fs::read_to_string(format!("/sys/fs/cgroup/{f}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let cgroup = match (read("memory.max"), read("memory.current")) {
        (Some(max), Some(cur)) => Some((max - cur).max(0.0)),
        _ => None,
    };
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbour_counts_are_the_lattice_points_in_the_support() {
        // h/dp = √2: 2h = 2√2 dp, the points with i² + j² < 8 (20 in 2D), 80 in 3D.
        assert_eq!(neighbours_per_particle(2, 2f64.sqrt()), 20.0);
        assert_eq!(neighbours_per_particle(3, 2f64.sqrt()), 80.0);
    }
}
