//! What a sweep is: its grid, its points and their fronts, as sweep.json holds them.

use crate::profile::{GradientCorrection, TimeScheme, Tolerance, WallClosure};
use serde::{Deserialize, Serialize};

/// The grid of a sweep.
#[derive(Debug, Clone)]
pub struct Grid {
    pub dp: Vec<f64>,
    pub h_over_dp: Vec<f64>,
    pub tolerance: Vec<Tolerance>,
    /// `operators.gradient_correction` of the runs.
    pub operators: Vec<GradientCorrection>,
    /// `operators.wall_closure` of the runs.
    pub wall_closure: Vec<WallClosure>,
    /// `time.scheme` of the runs.
    pub scheme: Vec<TimeScheme>,
    /// `time.dt_factor` C of the runs.
    pub dt_factor: Vec<f64>,
    pub backend: Vec<crate::backend::BackendChoice>,
    /// Partitions (MPI ranks) of the runs, each count a run of its own.
    pub partitions: Vec<usize>,
}

/// One run of the sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub dp: f64,
    pub h_over_dp: f64,
    /// `solver.tolerance`: a number or "auto".
    pub tolerance: Tolerance,
    /// The relative tolerance the run's solves were held to (what "auto" resolved to).
    #[serde(default)]
    pub tolerance_used: Option<f64>,
    /// `operators.gradient_correction`: "none" (the paper's operators) or "lattice".
    #[serde(default = "paper_operators")]
    pub operators: String,
    /// `operators.wall_closure` (older sweeps: absent, the profile's).
    #[serde(default)]
    pub wall_closure: Option<String>,
    /// `time.scheme` (older sweeps: absent, "euler").
    #[serde(default = "euler")]
    pub scheme: String,
    /// `time.dt_factor` C (older sweeps: absent, the profile's).
    #[serde(default)]
    pub dt_factor: Option<f64>,
    /// What ran: `cpu`, `cuda` (the SPH steps on a GPU, the solve on the host) or
    /// `cuda-device` (the solve in GPU memory too).
    pub backend: String,
    /// Partitions (MPI ranks) of the run (older sweeps: absent, the sweep's).
    #[serde(default)]
    pub partitions: Option<usize>,
    /// "completed" or "failed".
    pub status: String,
    pub error: Option<String>,
    pub particles: Option<u64>,
    pub steps: Option<u64>,
    /// Whole run, set-up included (s).
    pub wall_seconds: Option<f64>,
    pub main_loop_seconds: Option<f64>,
    pub mean_iterations: Option<f64>,
    /// Sum over ranks of the process high-water marks (bytes).
    pub peak_host_bytes: Option<u64>,
    /// Device memory in use at its highest checkpoint (bytes); CUDA points only.
    pub peak_device_bytes: Option<u64>,
    /// The memory the chart uses: device for CUDA points, host otherwise (bytes).
    pub peak_memory_bytes: Option<u64>,
    pub velocity_error: Option<f64>,
    pub pressure_error: Option<f64>,
    /// The run's scalar outputs (metrics.json `outputs`; older sweeps: empty).
    #[serde(default)]
    pub outputs: std::collections::BTreeMap<String, f64>,
    /// On the Pareto front of (wall time, velocity error) / (peak memory, velocity error).
    pub front_time: bool,
    pub front_memory: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sweep {
    pub profile: String,
    /// What velocity_error means for this case.
    pub error_kind: String,
    /// The partitions of its first points (and of every point of a sweep whose points
    /// do not say theirs).
    pub partitions: usize,
    pub points: Vec<Point>,
}

/// An operator set with its wall closure where that is not the mirror (None: the
/// profile's, the mirror by default), as the sweep's and the plan's tables name them.
pub fn operators_label(operators: &str, wall_closure: Option<&str>) -> String {
    match wall_closure {
        None | Some("mirror") => operators.to_string(),
        Some(w) => format!("{operators}, {w} walls"),
    }
}

impl Point {
    /// The operator set, with the wall closure where it is not the mirror.
    pub fn operators_label(&self) -> String {
        operators_label(&self.operators, self.wall_closure.as_deref())
    }

    /// The partitions the point ran on.
    pub fn partitions_in(&self, s: &Sweep) -> usize {
        self.partitions.unwrap_or(s.partitions)
    }
}

fn paper_operators() -> String {
    "none".into()
}

fn euler() -> String {
    "euler".into()
}

/// Which of the points (x, y), both to be small, no other point beats: another point
/// dominates one when it is no worse in both and better in one. NaN points are never on it.
pub fn pareto(pts: &[(f64, f64)]) -> Vec<bool> {
    pts.iter()
        .map(|&(x, y)| {
            x.is_finite()
                && y.is_finite()
                && !pts
                    .iter()
                    .any(|&(a, b)| a <= x && b <= y && (a < x || b < y))
        })
        .collect()
}

impl Sweep {
    /// Take `o`'s points after this sweep's, each with the partitions it ran on.
    pub fn merge(&mut self, o: Sweep) {
        let n = o.partitions;
        self.points.extend(o.points.into_iter().map(|mut p| {
            p.partitions.get_or_insert(n);
            p
        }));
    }

    /// Whether its points ran on more than one partition count.
    pub fn mixed_partitions(&self) -> bool {
        let mut n = self.points.iter().map(|p| p.partitions_in(self));
        n.next().is_some_and(|first| n.any(|k| k != first))
    }
}
