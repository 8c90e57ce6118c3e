//! What a run uses — its backend, its GPU, where hypre solves and which hypre — said in
//! one line at start-up and kept in `metrics.json`.

use crate::backend::{BackendChoice, BackendKind};
use crate::profile::Profile;

/// The file a library loaded as `name` is (this process's memory map names it), or the
/// name where the map does not.
fn loaded_path(name: &str) -> String {
    let base = std::path::Path::new(name)
        .file_name()
        .map(|b| b.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = base.split(".so").next().unwrap_or(&base).to_string();
    std::fs::read_to_string("/proc/self/maps")
        .ok()
        .and_then(|m| {
            m.lines()
                .filter_map(|l| l.split_whitespace().nth(5))
                .find(|p| {
                    std::path::Path::new(p)
                        .file_name()
                        .is_some_and(|f| f.to_string_lossy().starts_with(&stem))
                })
                .map(str::to_string)
        })
        .unwrap_or_else(|| name.to_string())
}

/// What a run uses: its backend, its GPU, where it solves and with which hypre.
#[derive(Debug, Clone)]
pub struct Uses {
    pub backend: BackendKind,
    /// Why `--backend auto` chose the CPU, where it did.
    pub fell_back: Option<String>,
    pub gpu: Option<String>,
    pub solver_location: crate::profile::SolverLocation,
    pub hypre: String,
    pub hypre_version: Option<String>,
    pub partitions: usize,
    /// GMRES's relative tolerance (resolved from "auto" where asked); None with fixed
    /// iterations.
    pub tolerance: Option<f64>,
    /// The nodes, where the job has several ([`super::nodes::Nodes::describe`]).
    pub nodes: Option<String>,
}

impl Uses {
    pub fn now(
        p: &Profile,
        backend: BackendKind,
        asked: BackendChoice,
        gpu: Option<&crate::backend::cuda::device::Gpu>,
        partitions: usize,
    ) -> Self {
        let api = crate::solver::sys::api();
        Uses {
            backend,
            fell_back: match (asked, backend) {
                (BackendChoice::Auto, BackendKind::Cpu) => {
                    asked.resolve_saying().ok().and_then(|r| r.1)
                }
                _ => None,
            },
            gpu: gpu.map(|g| g.name.clone()).or_else(|| {
                (backend == BackendKind::Cuda)
                    .then(|| crate::backend::cuda::device::Gpu::context(0).ok())
                    .flatten()
                    .map(|g| g.name.clone())
            }),
            solver_location: p.solver.location(),
            hypre: loaded_path(&api.path),
            hypre_version: api.version(),
            partitions,
            tolerance: p.solver.enforced_tolerance(),
            nodes: None,
        }
    }

    /// The start-up line.
    pub fn line(&self) -> String {
        let on = match (&self.gpu, self.backend) {
            (Some(g), BackendKind::Cuda) => format!("cuda on {g}"),
            _ => self.backend.name().to_string(),
        };
        let note = self
            .fell_back
            .as_ref()
            .map_or(String::new(), |w| format!(" ({w})"));
        let until = self
            .tolerance
            .map_or("a fixed number of iterations".into(), |t| {
                format!("a relative residual of {t:.2e}")
            });
        format!(
            "backend {on}{note}, {} partition(s), the PPE solved on the {} by hypre {} ({}) \
             to {until}",
            self.partitions,
            match self.solver_location {
                crate::profile::SolverLocation::Host => "host",
                crate::profile::SolverLocation::Device => "device",
            },
            self.hypre_version
                .as_deref()
                .unwrap_or("of unknown version"),
            self.hypre
        ) + &self.nodes.as_ref().map_or(String::new(), |n| {
            format!(
                "; on {n}, the halos between nodes packed on the host and sent over MPI \
                 (no CUDA-aware MPI used)"
            )
        })
    }

    /// The same, on `nodes` where the job has several.
    pub fn on_nodes(mut self, nodes: Option<&super::nodes::Nodes>) -> Self {
        self.nodes = nodes.filter(|n| n.count() > 1).map(|n| n.describe());
        self
    }
}
