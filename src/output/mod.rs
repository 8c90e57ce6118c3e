//! What a run writes: the run directory, `metrics.json`, line profiles.

pub mod checkpoint;
pub mod last_word;
pub mod lines;
pub mod norms;
pub mod outputs;
pub mod references;
pub mod rundir;
pub mod vtk;

pub use rundir::RunDir;

/// Mark the run whose `metrics.json` is at `path` failed, with `error` and the step (for
/// a process other than rank 0, which holds the run's record: a failing solver rank).
/// The record rank 0 wrote is kept but for the status, error and step.
pub fn record_failure(
    path: &std::path::Path,
    error: &str,
    step: Option<u64>,
) -> Result<(), crate::error::RunError> {
    record_status(path, Status::Failed, error, step, Flush::Durable)
}

/// Whether the `metrics.json` at `path` records a solver rank's failure already (which
/// [`record_failure`] writes as "rank K: …"): rank 0's own later record of the job's end
/// must not hide its cause.
pub fn recorded_failure(path: &std::path::Path) -> bool {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| {
            v["status"] == "failed"
                && v["error"]
                    .as_str()
                    .is_some_and(|e| e.starts_with("rank ") && !e.starts_with("rank 0"))
        })
}

/// How a record replaces `metrics.json`: flushed to the disk before the rename, or at
/// once ([`crate::files::replace_now`]: a signal's record, which must be in place before
/// mpirun's kill, however busy the disk).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flush {
    Durable,
    Now,
}

/// Set the status, the error (what happened) and the step of the record in the
/// `metrics.json` at `path`, keeping the rest of it.
pub fn record_status(
    path: &std::path::Path,
    status: Status,
    error: &str,
    step: Option<u64>,
    flush: Flush,
) -> Result<(), crate::error::RunError> {
    let io = |e| crate::error::RunError::io(path, e);
    let text = std::fs::read_to_string(path).map_err(io)?;
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
    if !v.is_object() {
        v = serde_json::json!({});
    }
    v["status"] = serde_json::to_value(status).unwrap_or_default();
    v["error"] = error.into();
    v["failed_at_step"] = step.into();
    match flush {
        Flush::Durable => rundir::write_json_atomic(path, &v),
        Flush::Now => {
            crate::files::replace_now(path, rundir::pretty_json(&v).as_bytes()).map_err(io)
        }
    }
}

use serde::{Deserialize, Serialize};

/// Particle counts by kind.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ParticleCounts {
    pub total: usize,
    pub fluid: usize,
    pub wall: usize,
    pub dummy: usize,
}

/// Relative L2 errors over the fluid particles at the end time.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Errors {
    /// ‖u − u_exact‖ / ‖u_exact‖ (vector norm over fluid particles).
    pub velocity_l2: f64,
    /// ‖(p − p̄) − (p_exact − p̄_exact)‖ / ‖p_exact − p̄_exact‖, the means over the fluid
    /// removed: the pressure of an incompressible flow is defined up to a constant, and a
    /// large mean (the Antuono flow's) would hide the error of its variation.
    pub pressure_l2: f64,
    /// ‖p − p_exact‖ / ‖p_exact‖ with the means kept, where the boundary conditions fix
    /// the pressure absolutely (the analytic flows' Dirichlet walls); None elsewhere.
    pub pressure_l2_absolute: Option<f64>,
    /// max |u − u_exact| / max |u_exact| over the fluid ([`norms::max_norms`]; older
    /// runs: absent).
    #[serde(default)]
    pub velocity_linf: Option<f64>,
    /// max |(p − p̄) − (p_exact − p̄_exact)| / max |p_exact − p̄_exact| over the fluid.
    #[serde(default)]
    pub pressure_linf: Option<f64>,
    /// The velocity's maximum over the fluid within the kernel support 2h of a wall, over
    /// the same max |u_exact| as `velocity_linf` (None without walls).
    #[serde(default)]
    pub velocity_linf_near_wall: Option<f64>,
    /// The pressure's maximum within 2h of a wall, over `pressure_linf`'s denominator.
    #[serde(default)]
    pub pressure_linf_near_wall: Option<f64>,
}

impl Errors {
    /// With the maximum norms of the gathered fields.
    pub fn with_max_norms(mut self, m: Option<norms::MaxNorms>) -> Self {
        if let Some(m) = m {
            self.velocity_linf = Some(m.velocity);
            self.pressure_linf = Some(m.pressure);
            self.velocity_linf_near_wall = m.velocity_near_wall;
            self.pressure_linf_near_wall = m.pressure_near_wall;
        }
        self
    }
}

/// Comparison with one tabulated reference (the cavity's: [`references::cavity_references`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ReferenceComparison {
    /// The reference's citation.
    pub source: String,
    /// Line name → max |computed − reference| over the tabulated points (empty for a
    /// reference of extrema alone).
    pub max_abs_error: std::collections::BTreeMap<String, f64>,
    /// The centre-line extrema ("u_min", "v_max", "v_min") against the tabulated ones
    /// (older runs and references without extrema: empty).
    #[serde(default)]
    pub extrema: std::collections::BTreeMap<String, ExtremumComparison>,
    /// Why the reference's problem is not this run's (a regularised lid against tables
    /// for a uniform one): then it is only beside the run, never its reference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub differs: Option<String>,
}

/// A centre-line extremum against the reference's (velocities in u_ref, coordinates in
/// L_ref).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct ExtremumComparison {
    /// Where on the line the computed extremum lies (the parabola through the extreme
    /// sample and its neighbours).
    pub coordinate: f64,
    pub computed: f64,
    pub reference: f64,
    /// computed − reference.
    pub error: f64,
}

impl ReferenceComparison {
    /// From a comparison made at the end of a run or from saved lines.
    pub fn from_compared(c: &lines::Compared) -> Self {
        Self {
            source: references::citation(c.source).into(),
            differs: c.differs.map(String::from),
            max_abs_error: c.lines.clone(),
            extrema: c
                .extrema
                .iter()
                .map(|(q, e)| {
                    let v = ExtremumComparison {
                        coordinate: e.coordinate,
                        computed: e.computed,
                        reference: e.reference,
                        error: e.computed - e.reference,
                    };
                    (q.clone(), v)
                })
                .collect(),
        }
    }

    /// The largest |computed − reference| over the lines and the extrema.
    pub fn worst(&self) -> f64 {
        self.max_abs_error
            .values()
            .copied()
            .chain(self.extrema.values().map(|e| e.error.abs()))
            .fold(0.0, f64::max)
    }

    /// One line a line and an extremum, for the run's summary and the report.
    pub fn summary(&self) -> Vec<String> {
        let mut v: Vec<String> = self
            .max_abs_error
            .iter()
            .map(|(k, e)| format!("{k}: max |computed - reference| {e:.4}"))
            .collect();
        for (q, e) in &self.extrema {
            v.push(format!(
                "{q}: {:.5} at {:.4} (reference {:.5}, error {:+.5})",
                e.computed, e.coordinate, e.reference, e.error
            ));
        }
        v
    }
}

/// A run's state, as `metrics.json` says it. Only `completed` is a result.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Written before the first step: a run that dies leaves this, never a result.
    Running,
    /// Reached the end time (or a steady state): every output is written.
    Completed,
    /// Stopped by a signal after writing a checkpoint: `eisph run --resume` goes on.
    Terminated,
    /// Failed: `error` says why.
    Failed,
}

/// `metrics.json` of a run that is still running or has failed: what is known before the
/// end (a finished run writes [`Metrics`]).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Progress {
    pub status: Status,
    pub profile: String,
    /// [`crate::profile::fingerprint`] of the run's resolved profile (`profile.json`).
    pub profile_hash: String,
    /// The step the run started from (0, or the checkpoint's step after `--resume`).
    pub resumed_from_step: u64,
    pub error: Option<String>,
    pub failed_at_step: Option<u64>,
}

/// `metrics.json` of a finished run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Metrics {
    pub status: Status,
    pub error: Option<String>,
    pub profile: String,
    /// [`crate::profile::fingerprint`] of the run's resolved profile (`profile.json`).
    /// The fields marked "older: absent" are missing from the metrics.json of earlier eisph
    /// versions, which still read back (empty, 0 or None).
    #[serde(default)]
    pub profile_hash: String,
    /// The GPU the CUDA backend ran on (partition 0's), or None on the CPU backend.
    #[serde(default)]
    pub gpu: Option<String>,
    /// Where hypre solved the PPE: "host" or "device" (older: absent).
    #[serde(default)]
    pub solver_location: String,
    /// The hypre library loaded, and its version where it says (older: absent).
    #[serde(default)]
    pub hypre: String,
    #[serde(default)]
    pub hypre_version: Option<String>,
    pub backend: String,
    pub partitions: usize,
    /// Largest core over the mean core, minus 1.
    pub partition_imbalance: f64,
    pub particles: ParticleCounts,
    pub neighbours_per_particle: f64,
    pub ppe_rows: usize,
    pub ppe_nonzeros: usize,
    /// Steps of the whole run, from t = 0 (a resumed run's earlier segments included).
    pub steps: u64,
    /// The step this process started from: 0, or the checkpoint's after `--resume`
    /// (older: absent).
    #[serde(default)]
    pub resumed_from_step: u64,
    pub end_time: f64,
    /// Wall-clock seconds of this process's segment of the run (s).
    pub wall_seconds: f64,
    /// Wall-clock seconds of every segment that led to this result (s): `wall_seconds`
    /// plus what the checkpoint it resumed from had accumulated (older: absent).
    #[serde(default)]
    pub wall_seconds_total: f64,
    pub setup_seconds: f64,
    pub main_loop_seconds: f64,
    /// Per worker: seconds spent waiting for a neighbour's halo message.
    pub halo_wait_seconds: Vec<f64>,
    /// Per worker (device backends): its device-to-device halo copies, with their GPU time
    /// from CUDA events and the bandwidth that gives (bytes / seconds).
    pub halo_copies: Option<Vec<HaloCopyFigures>>,
    /// The nodes the job ran on: 1, or more (real ones, or `EISPH_PRETEND_NODES`' pretend
    /// ones) (older: absent, read as 1).
    #[serde(default = "one")]
    pub nodes: usize,
    /// Per worker with a neighbour on another node: the halos that crossed between nodes
    /// over MPI (empty on one node).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub between_nodes: Vec<BetweenNodesFigures>,
    pub steady_state_reached: bool,
    pub dt: Vec<f64>,
    pub solver_iterations: Vec<u32>,
    pub solver_residual: Vec<f64>,
    /// The relative tolerance ‖r‖/‖b‖ the solves were held to: the profile's, or what
    /// `solver.tolerance = "auto"` resolved to; None where the iterations were fixed
    /// (older: absent).
    #[serde(default)]
    pub solver_tolerance: Option<f64>,
    pub errors: Option<Errors>,
    /// The comparison with the most accurate reference tabulated for the case.
    pub reference: Option<ReferenceComparison>,
    /// The comparisons with the other references kept beside it (the cavity at Re 100
    /// and 1000: Ghia et al. 1982); older runs: empty.
    #[serde(default)]
    pub references_beside: Vec<ReferenceComparison>,
    /// Peak resident memory of this process (bytes), from /proc/self/status VmHWM.
    pub peak_rss_bytes: Option<u64>,
    /// The scalar outputs of the final fields ([`outputs`]): kinetic energy, the
    /// probes' velocities, a cavity's centre-line extrema (older: empty).
    #[serde(default)]
    pub outputs: std::collections::BTreeMap<String, f64>,
    /// The same outputs of the exact solution at the end time, where the case has one.
    #[serde(default)]
    pub outputs_exact: Option<std::collections::BTreeMap<String, f64>>,
    /// Each solve of `output.settle_pressure`: the largest change of p it made, relative
    /// to max |p| (empty where the pressure is the last stage's own).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pressure_settle_changes: Vec<f64>,
}

fn one() -> usize {
    1
}

/// What one worker's halos to and from other nodes' partitions moved over MPI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BetweenNodesFigures {
    pub partition: usize,
    /// Halo messages sent to another node, and their data (bytes), in all and per step.
    pub messages_sent: u64,
    pub bytes_sent: u64,
    pub bytes_sent_per_step: f64,
    /// Seconds waited for halos from another node, in all and per step (s).
    pub wait_seconds: f64,
    pub wait_seconds_per_step: f64,
}

/// `metrics.json` read back: a finished run's [`Metrics`] (completed, or terminated with a
/// checkpoint) or the [`Progress`] record of a run still running or failed.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum MetricsFile {
    Finished(Box<Metrics>),
    Progress(Progress),
}

impl MetricsFile {
    /// Read `path`; None where it is missing or is not a record eisph writes.
    pub fn read(path: &std::path::Path) -> Option<Self> {
        serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
    }

    pub fn status(&self) -> Status {
        match self {
            MetricsFile::Finished(m) => m.status,
            MetricsFile::Progress(p) => p.status,
        }
    }

    pub fn error(&self) -> Option<&str> {
        match self {
            MetricsFile::Finished(m) => m.error.as_deref(),
            MetricsFile::Progress(p) => p.error.as_deref(),
        }
    }

    pub fn profile_hash(&self) -> &str {
        match self {
            MetricsFile::Finished(m) => &m.profile_hash,
            MetricsFile::Progress(p) => &p.profile_hash,
        }
    }

    /// The step a failed run stopped at, where it says.
    pub fn failed_at_step(&self) -> Option<u64> {
        match self {
            MetricsFile::Finished(_) => None,
            MetricsFile::Progress(p) => p.failed_at_step,
        }
    }

    /// The finished run's figures (completed or terminated).
    pub fn finished(&self) -> Option<&Metrics> {
        match self {
            MetricsFile::Finished(m) => Some(m),
            MetricsFile::Progress(_) => None,
        }
    }

    /// The figures of a completed run: the only status that is a result.
    pub fn completed(&self) -> Option<&Metrics> {
        self.finished().filter(|m| m.status == Status::Completed)
    }
}

impl Metrics {
    /// Whether the run compared itself with any reference table (its own or one beside).
    pub fn compared(&self) -> bool {
        self.reference.is_some() || !self.references_beside.is_empty()
    }

    /// Mean GMRES iterations a step (None before the first step).
    pub fn mean_iterations(&self) -> Option<f64> {
        let v = &self.solver_iterations;
        (!v.is_empty()).then(|| v.iter().map(|&i| f64::from(i)).sum::<f64>() / v.len() as f64)
    }
}

/// One worker's halo copies (`metrics.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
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

/// Relative L2 errors from the partitions' [`ErrorSums`](crate::backend::ErrorSums)
/// (added over the partitions, taken about the shifts c): the pressure's with the means
/// of p and p_exact removed (Σ(d − d̄)² = Σd² − m d̄², d = p − p_exact − c_d, exact in
/// floating point only where c_d is near the mean, as the caller's first pass makes it),
/// and, where the pressure is absolute, also with them kept (Σ(d + c)² = Σd² + 2cΣd + mc²).
pub fn errors_from_sums(
    s: &crate::backend::ErrorSums,
    shift: [f64; 2],
    pressure_is_absolute: bool,
) -> Errors {
    let m = s[6].max(1.0);
    let (dm, pm) = (s[4] / m, s[5] / m);
    let (ep, np) = (s[2] - m * dm * dm, s[3] - m * pm * pm);
    let about_zero = |sq: f64, sum: f64, c: f64| sq + 2.0 * c * sum + m * c * c;
    Errors {
        velocity_l2: (s[0] / s[1]).sqrt(),
        pressure_l2: (ep.max(0.0) / np).sqrt(),
        pressure_l2_absolute: pressure_is_absolute
            .then(|| (about_zero(s[2], s[4], shift[0]) / about_zero(s[3], s[5], shift[1])).sqrt()),
        velocity_linf: None,
        pressure_linf: None,
        velocity_linf_near_wall: None,
        pressure_linf_near_wall: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_read_back_as_what_they_record() {
        let p = Progress {
            status: Status::Failed,
            profile: "p".into(),
            profile_hash: "abc".into(),
            resumed_from_step: 0,
            error: Some("step 7: blow-up".into()),
            failed_at_step: Some(7),
        };
        let m: MetricsFile = serde_json::from_value(serde_json::to_value(&p).unwrap()).unwrap();
        assert!(matches!(m, MetricsFile::Progress(_)));
        assert_eq!(m.status(), Status::Failed);
        assert_eq!(m.failed_at_step(), Some(7));
        assert_eq!(m.profile_hash(), "abc");
        assert!(m.completed().is_none());
        // A finished run's metrics, written by an earlier version (no profile_hash).
        let old = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs/validation/ldc3d/run/metrics.json");
        let m = MetricsFile::read(&old).expect("the 3D cavity's metrics read back");
        let done = m.completed().expect("completed");
        assert_eq!(done.steps, 19200);
        assert_eq!(done.solver_iterations.len(), 19200);
        assert!(done.mean_iterations().is_some_and(|i| i > 1.0 && i < 30.0));
        assert_eq!(m.profile_hash(), "");
    }
}
