//! The run's error type and its exit codes: 2 for the user's bad input, 1 for a failed run.

use crate::profile::ProfileError;
use crate::solver::SolverError;
use crate::solver::result::HypreError;
use thiserror::Error;

/// `eisph: error: …` on standard error in one write: mpirun's own abort message shares the
/// stream and would otherwise land inside the line (a pipe keeps one write of under 4 KiB
/// whole).
pub fn say(e: &dyn std::fmt::Display) {
    use std::io::Write;
    let line = format!("eisph: error: {e}\n");
    let _ = std::io::stderr().lock().write_all(line.as_bytes());
}

#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The user's input: a command-line value, a file or directory given, a machine that
    /// lacks what the user asked for (exit 2).
    #[error("{0}")]
    Usage(String),
    /// A failure of this machine or of the run's own machinery — shared memory, the GPU,
    /// a thread, MPI, a run of a study — not of the input (exit 1).
    #[error("{0}")]
    Internal(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Solver(#[from] SolverError),
    #[error(transparent)]
    Hypre(#[from] HypreError),
    #[error("step {step}, t = {time:.6}: blow-up: {what}; the run stopped")]
    BlowUp { step: u64, time: f64, what: String },
    #[error("{}", match partition { Some(k) => format!("worker ST{k}: {message}"), None => message.clone() })]
    Worker {
        partition: Option<usize>,
        message: String,
    },
    #[error("rank {rank}, step {step}: injected failure (--inject-failure {option})")]
    Injected {
        rank: usize,
        step: u64,
        option: String,
    },
    /// A solver rank that did not answer in time (stopped, hung or gone).
    #[error("step {step}: solver rank {rank} {what} (waited {waited:.1} s)")]
    RankSilent {
        rank: usize,
        step: u64,
        waited: f64,
        what: String,
    },
    #[error("step {step}: reached time.max_steps before end_time (t = {time:.6} of {end_time})")]
    MaxSteps { step: u64, time: f64, end_time: f64 },
    /// A failure after which the last good state was written to its own file.
    #[error(
        "{source}; the last good state (step {step}, t = {time:.6}, max |u| = {umax:.4}) is in \
         {file}: {advice}, then continue from it with `eisph run --resume {file}`"
    )]
    KeptState {
        source: Box<RunError>,
        step: u64,
        time: f64,
        /// max |u| of the kept state.
        umax: f64,
        /// Where it is.
        file: String,
        /// What to change in the run directory's profile.json first.
        advice: String,
    },
}

/// A failure of the shared buffers between threads and ranks (host shared memory or
/// CUDA IPC): never the user's input.
impl From<ipc::IpcError> for RunError {
    fn from(e: ipc::IpcError) -> Self {
        RunError::Internal(format!("shared memory: {e}"))
    }
}

impl RunError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            RunError::KeptState { source, .. } => source.exit_code(),
            RunError::Profile(_) | RunError::Usage(_) => 2,
            RunError::Io { .. }
            | RunError::Internal(_)
            | RunError::Solver(_)
            | RunError::Hypre(_)
            | RunError::BlowUp { .. }
            | RunError::MaxSteps { .. }
            | RunError::Worker { .. }
            | RunError::RankSilent { .. }
            | RunError::Injected { .. } => 1,
        }
    }

    /// The step a failed run stopped at, where the error knows it.
    pub fn step(&self) -> Option<u64> {
        match self {
            RunError::KeptState { source, .. } => source.step(),
            RunError::BlowUp { step, .. }
            | RunError::MaxSteps { step, .. }
            | RunError::RankSilent { step, .. }
            | RunError::Injected { step, .. } => Some(*step),
            RunError::Solver(SolverError::NotConverged { step, .. })
            | RunError::Solver(SolverError::NonFinite { step, .. })
            | RunError::Solver(SolverError::NonFiniteRhs { step, .. }) => Some(*step),
            RunError::Profile(_)
            | RunError::Usage(_)
            | RunError::Internal(_)
            | RunError::Io { .. }
            | RunError::Solver(
                SolverError::Hypre { .. }
                | SolverError::Setting { .. }
                | SolverError::UnresolvedTolerance,
            )
            | RunError::Hypre(_)
            | RunError::Worker { .. } => None,
        }
    }

    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        RunError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
