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

/// One limit on the memory a run may take: what sets it and how many bytes it leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryLimit {
    pub what: String,
    pub bytes: f64,
    /// A hard limit: the process is refused memory past it whatever the host has free (a
    /// resource limit, a cgroup's), unlike MemAvailable, which `--memory-limit-gib` may
    /// override.
    pub hard: bool,
}

/// Every limit on the memory this process can still take that can be read here:
/// `MemAvailable`; `RLIMIT_AS` less the address space in use (`VmSize`) and
/// `RLIMIT_DATA` less the data in use (`VmData`), from `ulimit -v` and `ulimit -d`; the
/// cgroup's `memory.max` (v2) or `memory.limit_in_bytes` (v1) less its usage, for this
/// process's cgroup and the ones above it.
pub fn memory_limits() -> Vec<MemoryLimit> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    let cgroups = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    let rlimit = |r| {
        let mut l = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit writes one rlimit into the struct it is given.
        let ok = unsafe { libc::getrlimit(r, &mut l) } == 0;
        (ok && l.rlim_cur != libc::RLIM_INFINITY).then_some(l.rlim_cur as f64)
    };
    let cgroup_file = |path: &str| std::fs::read_to_string(path).ok();
    limits_from(
        &meminfo,
        &status,
        rlimit(libc::RLIMIT_AS),
        rlimit(libc::RLIMIT_DATA),
        &cgroups,
        cgroup_file,
    )
}

/// [`memory_limits`] from the texts it reads (for the tests).
fn limits_from(
    meminfo: &str,
    status: &str,
    rlimit_as: Option<f64>,
    rlimit_data: Option<f64>,
    cgroups: &str,
    read: impl Fn(&str) -> Option<String>,
) -> Vec<MemoryLimit> {
    let kib = |text: &str, key: &str| -> Option<f64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        Some(line.split_whitespace().nth(1)?.parse::<f64>().ok()? * 1024.0)
    };
    let mut out = Vec::new();
    if let Some(a) = kib(meminfo, "MemAvailable:") {
        out.push(MemoryLimit {
            what: "the memory this host has available (MemAvailable)".into(),
            bytes: a,
            hard: false,
        });
    }
    for (lim, used, name) in [
        (
            rlimit_as,
            "VmSize:",
            "the address-space limit (RLIMIT_AS, ulimit -v)",
        ),
        (
            rlimit_data,
            "VmData:",
            "the data limit (RLIMIT_DATA, ulimit -d)",
        ),
    ] {
        if let Some(l) = lim {
            out.push(MemoryLimit {
                what: name.into(),
                bytes: (l - kib(status, used).unwrap_or(0.0)).max(0.0),
                hard: true,
            });
        }
    }
    let number = |t: Option<String>| t.and_then(|t| t.trim().parse::<f64>().ok());
    for line in cgroups.lines() {
        // "0::/path" (v2) or "N:memory:/path" (v1, also "N:memory,…:/path").
        let mut f = line.splitn(3, ':');
        let (_, ctl, path) = (f.next(), f.next().unwrap_or(""), f.next().unwrap_or(""));
        let (root, max, cur) = if ctl.is_empty() {
            ("/sys/fs/cgroup", "memory.max", "memory.current")
        } else if ctl.split(',').any(|c| c == "memory") {
            (
                "/sys/fs/cgroup/memory",
                "memory.limit_in_bytes",
                "memory.usage_in_bytes",
            )
        } else {
            continue;
        };
        // This cgroup and each above it ("/" included) may set a limit.
        let mut dir = std::path::PathBuf::from(path);
        loop {
            let base = format!("{root}{}", dir.display()).replace("//", "/");
            let base = base.trim_end_matches('/');
            if let (Some(m), Some(c)) = (
                number(read(&format!("{base}/{max}"))),
                number(read(&format!("{base}/{cur}"))),
            ) {
                // v1 says "no limit" with a huge number (the page-rounded i64 maximum).
                if m < 1e18 {
                    out.push(MemoryLimit {
                        what: format!("the cgroup's {max} ({base})"),
                        bytes: (m - c).max(0.0),
                        hard: true,
                    });
                }
            }
            if !dir.pop() {
                break;
            }
        }
    }
    out
}

/// The memory this process can give a run (bytes) and what sets it: the smallest of
/// [`memory_limits`]. None where none can be read.
pub fn available_bytes() -> Option<MemoryLimit> {
    memory_limits()
        .into_iter()
        .min_by(|a, b| a.bytes.total_cmp(&b.bytes))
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

    #[test]
    fn every_memory_limit_is_read_and_the_smallest_wins() {
        let meminfo = "MemTotal: 24000000 kB\nMemAvailable: 20000000 kB\n";
        let status = "VmSize:   100000 kB\nVmData:    50000 kB\n";
        let files = |p: &str| -> Option<String> {
            match p {
                "/sys/fs/cgroup/user.slice/memory.max" => Some("2000000000\n".into()),
                "/sys/fs/cgroup/user.slice/memory.current" => Some("500000000\n".into()),
                "/sys/fs/cgroup/memory.max" => Some("max\n".into()),
                "/sys/fs/cgroup/memory/job/memory.limit_in_bytes" => {
                    Some("9223372036854771712".into())
                }
                "/sys/fs/cgroup/memory/job/memory.usage_in_bytes" => Some("1".into()),
                _ => None,
            }
        };
        let cg = "0::/user.slice\n5:memory:/job\n3:cpu:/x\n";
        let l = limits_from(meminfo, status, Some(4.096e9), None, cg, files);
        let by = |w: &str| l.iter().find(|m| m.what.contains(w)).map(|m| m.bytes);
        assert_eq!(by("MemAvailable"), Some(20000000.0 * 1024.0));
        assert_eq!(by("RLIMIT_AS"), Some(4.096e9 - 100000.0 * 1024.0));
        assert_eq!(by("memory.max"), Some(1.5e9));
        assert!(
            by("RLIMIT_DATA").is_none() && by("limit_in_bytes").is_none(),
            "{l:?}"
        );
        let min = l.iter().min_by(|a, b| a.bytes.total_cmp(&b.bytes)).unwrap();
        assert!(min.what.contains("memory.max") && min.hard);
        // A v1 limit that is set counts, less its usage.
        let files1 = |p: &str| match p {
            "/sys/fs/cgroup/memory/job/memory.limit_in_bytes" => Some("1000".to_string()),
            "/sys/fs/cgroup/memory/job/memory.usage_in_bytes" => Some("400".to_string()),
            _ => None,
        };
        let l = limits_from("", "", None, None, "5:memory:/job\n", files1);
        assert_eq!(l.len(), 1);
        assert_eq!(l[0].bytes, 600.0);
    }
}
