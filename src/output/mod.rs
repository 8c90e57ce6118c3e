//! What a run writes: the run directory, `metrics.json`, line profiles.

pub mod checkpoint;
pub mod lines;
pub mod rundir;
pub mod vtk;

pub use rundir::RunDir;

use serde::Serialize;

/// Particle counts by kind.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ParticleCounts {
    pub total: usize,
    pub fluid: usize,
    pub wall: usize,
    pub dummy: usize,
}

/// Relative L2 errors over the fluid particles at the end time.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Errors {
    /// ‖u − u_exact‖ / ‖u_exact‖ (vector norm over fluid particles).
    pub velocity_l2: f64,
    /// ‖p − p_exact‖ / ‖p_exact‖; compared up to the mean where the pressure is defined
    /// only up to a constant.
    pub pressure_l2: f64,
    /// Whether the means were removed before comparing pressure.
    pub pressure_mean_removed: bool,
}

/// Comparison with tabulated reference data (Ghia et al. 1982 for the 2D cavity).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ReferenceComparison {
    pub source: String,
    /// Line name → max |computed − reference| over the tabulated points.
    pub max_abs_error: std::collections::BTreeMap<String, f64>,
}

/// `metrics.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    pub status: String,
    pub error: Option<String>,
    pub profile: String,
    pub backend: String,
    pub partitions: usize,
    /// Largest core over the mean core, minus 1.
    pub partition_imbalance: f64,
    pub particles: ParticleCounts,
    pub neighbours_per_particle: f64,
    pub ppe_rows: usize,
    pub ppe_nonzeros: usize,
    pub steps: u64,
    pub end_time: f64,
    pub wall_seconds: f64,
    pub setup_seconds: f64,
    pub main_loop_seconds: f64,
    /// Per worker: seconds spent waiting for a neighbour's halo message.
    pub halo_wait_seconds: Vec<f64>,
    /// Per worker (device backends): its device-to-device halo copies, with their GPU time
    /// from CUDA events and the bandwidth that gives (bytes / seconds).
    pub halo_copies: Option<Vec<HaloCopyFigures>>,
    pub steady_state_reached: bool,
    pub dt: Vec<f64>,
    pub solver_iterations: Vec<u32>,
    pub solver_residual: Vec<f64>,
    pub errors: Option<Errors>,
    pub reference: Option<ReferenceComparison>,
    /// Peak resident memory of this process (bytes), from /proc/self/status VmHWM.
    pub peak_rss_bytes: Option<u64>,
}

/// One worker's halo copies (`metrics.json`).
#[derive(Debug, Clone, Serialize)]
pub struct HaloCopyFigures {
    #[serde(flatten)]
    pub copies: crate::backend::HaloCopies,
    /// bytes / seconds (GB/s); 0 without copies.
    pub bandwidth_gb_s: f64,
}

/// Peak resident set size of this process, in bytes (Linux).
pub fn peak_rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
