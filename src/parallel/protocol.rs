//! What crosses between rank 0's main thread (MT), its workers (ST0 …) and the solver
//! ranks: channel messages inside rank 0, and the start-up message each solver rank gets
//! over MPI.

use ipc::Handle;

/// MT → worker (over MPI to a worker on another node: [`super::bridge`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Command {
    /// Every solver has set up AMG and closed the PPE rows: free them.
    FreePpe,
    /// Every solver rank has set up: bring the SPH buffers moved to the host back
    /// (`solver.sph_state_during_setup = host`).
    Restore,
    /// Run steps 1 and 2 of time step `step` (or of one of its Runge–Kutta stages, see
    /// `time.scheme`) from the state at t with Δt.
    Go {
        step: u64,
        t: f64,
        dt: f64,
        stage: StageCommand,
    },
    /// After the last step: the right-hand side of one solve that settles the pressure
    /// at t, the velocity held ([`crate::profile::Output::settle_pressure`]); `step` is
    /// the solve's own number (past the run's steps), for the solver ranks' marks.
    Settle { step: u64, t: f64, dt: f64 },
    /// The pressure of the current step is in place: run step 3.
    PressureReady,
    /// Send the core's velocity and pressure: as they are, or (`good`) the state kept at
    /// the start of the last step (the last good state).
    Gather { good: bool },
    /// Send the error sums against the analytic flow at t, shifted by `shift`
    /// ([`crate::backend::ErrorSums`]).
    ErrorSums { t: f64, shift: [f64; 2] },
    /// Write this partition's VTK piece of step `step`.
    Vtk { step: u64 },
    /// The time loop is over: the workers' Main Loop span ends here, as the MT's does
    /// (Table 2's Main Loop is the time loop's, not the outputs' after it).
    EndLoop,
    /// Leave.
    Stop,
}

/// Worker → MT (over MPI from a worker on another node: [`super::bridge`]).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub enum Report<const D: usize> {
    /// Local PPE built and exported; `pairs` neighbour pairs in the core's lists.
    Exported { exports: Box<Exports>, pairs: usize },
    /// The PPE rows are freed and the SPH buffers moved to the host: the solver ranks may
    /// set up (`solver.sph_state_during_setup = host`).
    Parked,
    /// Fields are ready for a step: u_max over the core and, after a step, the largest
    /// velocity change of the projection. The first also says that the PPE rows are freed.
    Ready { umax: f64, change: f64 },
    /// The RHS of the current step is in place (for Synchronise, pre-solve).
    RhsReady,
    /// The core's fields, answering [`Command::Gather`].
    Fields {
        #[serde(with = "components")]
        u: [Vec<f64>; D],
        p: Vec<f64>,
    },
    /// The VTK piece is written (its file name in `vtk/`).
    VtkWritten(String),
    /// Answering [`Command::ErrorSums`].
    ErrorSums(crate::backend::ErrorSums),
    /// Seconds the worker waited for halo messages and (device backends) what its halo
    /// copies moved, answering [`Command::Stop`].
    Done {
        halo_wait_seconds: f64,
        halo_copies: Option<crate::backend::HaloCopies>,
        /// What crossed to and from other nodes' partitions.
        between_nodes: BetweenNodes,
    },
    /// The worker failed; it has stopped. `neighbour_stopped`: because a neighbour stopped
    /// first (that neighbour's own report explains the failure).
    Failed {
        message: String,
        neighbour_stopped: bool,
    },
}

/// The handles of one partition's PPE rows, right-hand side and pressure.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Exports {
    /// Global index of the first row.
    pub first: u64,
    /// Rows (= core particles).
    pub rows: u64,
    /// Local particles (core + halo): the pressure buffer's length.
    pub local: u64,
    pub nnz: u64,
    /// The GPU holding the buffers (CUDA IPC handles), or −1 (host shared memory).
    pub device: i32,
    pub row_start: Handle,
    pub col: Handle,
    pub val: Handle,
    pub rhs: Handle,
    pub pressure: Handle,
    /// The inter-process event recorded after each step's RHS (CUDA IPC), or a placeholder.
    pub rhs_ready: Handle,
}

/// A field's D components as a sequence (serde has no impl for arrays of a generic
/// length).
mod components {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, const D: usize>(
        u: &[Vec<f64>; D],
        s: S,
    ) -> Result<S::Ok, S::Error> {
        u.as_slice().serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, const D: usize>(
        d: De,
    ) -> Result<[Vec<f64>; D], De::Error> {
        let v = Vec::<Vec<f64>>::deserialize(d)?;
        let n = v.len();
        v.try_into()
            .map_err(|_| serde::de::Error::custom(format!("{n} velocity components, expected {D}")))
    }
}

/// One halo message: a field's values at the rows the receiver's halo mirrors; `field`
/// `None` is the start-up message with the positions.
#[derive(Debug)]
pub struct HaloMsg {
    pub field: Option<crate::backend::HaloField>,
    pub step: u64,
    pub data: Vec<f64>,
    /// On a device backend: where the values lie, for a device-to-device copy (`data`
    /// is then empty).
    pub device: Option<crate::backend::DeviceSource>,
}

/// What crossed to and from partitions on other nodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BetweenNodes {
    /// Halo messages sent to another node's partition, and their data's bytes.
    pub messages_sent: u64,
    pub bytes_sent: u64,
    /// Seconds waited for a halo that came from another node.
    pub wait_seconds: f64,
}

/// Words of a solver rank's control block (a shared `u32` buffer).
pub mod control {
    /// The doorbell (only through `ipc::host::Doorbell`).
    pub const BELL: usize = 0;
    /// What to do when woken: [`SOLVE`] or [`STOP`].
    pub const COMMAND: usize = 1;
    /// Step number, low and high halves.
    pub const STEP_LO: usize = 2;
    pub const STEP_HI: usize = 3;
    /// Written by the solver rank (atomically): [`mark`] of the step whose command it
    /// took up, then of the step it has solved; rank 0 waits on the first with a bound
    /// and names a rank that does not answer.
    pub const TAKEN: usize = 4;
    pub const SOLVED: usize = 5;
    pub const LEN: usize = 6;
    pub const SOLVE: u32 = 1;
    pub const STOP: u32 = 2;

    /// The word [`TAKEN`] and [`SOLVED`] hold for `step`: never 0, the words' value
    /// before any step (wrapping after 2^32 - 1 steps is harmless: rank 0 waits for one
    /// step at a time).
    pub fn mark(step: u64) -> u32 {
        (step as u32).wrapping_add(1).max(1)
    }
}

/// The start-up message to solver rank k: its partition's exports and its control block.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct StartUp {
    pub exports: Exports,
    pub control: Handle,
    /// Where a solver rank forwards a signal it gets.
    pub signals: SignalTo,
    /// The run's metrics.json, where a solver rank that fails records the failure before
    /// it ends the job (rank 0, ended by mpirun then, cannot).
    pub metrics: std::path::PathBuf,
}

/// Where a solver rank forwards a signal, so that rank 0 checkpoints and stops the job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum SignalTo {
    /// Rank 0's process, on this node: SIGUSR1.
    Process(u32),
    /// Rank 0 on another node: a message over MPI ([`super::bridge`]).
    RankZero,
}

impl StartUp {
    /// The message's bytes (serde JSON, as every message between the ranks).
    pub fn to_bytes(&self) -> Vec<u8> {
        // Plain data: serialising it cannot fail.
        serde_json::to_vec(self).unwrap_or_default()
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, String> {
        serde_json::from_slice(b).map_err(|e| format!("start-up message: {e}"))
    }
}

/// A documented debug option: make one thread or rank fail at a step, to test that the
/// whole job ends (`--inject-failure worker:K:STEP` or `rank:K:STEP`), make rank 0's
/// files stop growing at a size, as on a full disk (`disk:BYTES`), or make rank 0 run out
/// of memory (`memory:STEP`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    /// Worker thread ST<k> fails at the start of step `step`.
    Worker { k: usize, step: u64 },
    /// Solver rank k fails instead of solving step `step` (k = 0: rank 0's main thread).
    Rank { k: usize, step: u64 },
    /// From the main loop on, rank 0 may write no file beyond `bytes` (its file-size limit,
    /// set once the start-up's shared memory exists): a write past it fails with EFBIG, as
    /// one on a full disk fails with ENOSPC.
    Disk { bytes: u64 },
    /// Solver rank k stops itself (SIGSTOP) when rung for step `step`, before it takes
    /// the command up, as a rank stopped by a user or a hung node does.
    Stall { k: usize, step: u64 },
    /// Rank 0 asks for more memory than any host has (a petabyte) at the start of step
    /// `step`, as a run whose memory runs out does.
    Memory { step: u64 },
    /// Rank 0's end of the run (the gathers and the output files, before the final
    /// record) takes `ms` milliseconds longer, as a large run's does: a signal's record
    /// must not wait for it.
    SlowFinish { ms: u64 },
}

impl std::str::FromStr for Injection {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || {
            format!(
                "expected worker:K:STEP, rank:K:STEP, stall:K:STEP, disk:BYTES, memory:STEP \
                     or slow-finish:MS, got {s:?}"
            )
        };
        let parts: Vec<&str> = s.split(':').collect();
        if let ["disk", b] = parts[..] {
            return Ok(Injection::Disk {
                bytes: b.parse().map_err(|_| bad())?,
            });
        }
        if let ["slow-finish", ms] = parts[..] {
            return Ok(Injection::SlowFinish {
                ms: ms.parse().map_err(|_| bad())?,
            });
        }
        if let ["memory", k] = parts[..] {
            return Ok(Injection::Memory {
                step: k.parse().map_err(|_| bad())?,
            });
        }
        if parts.len() != 3 {
            return Err(bad());
        }
        let k: usize = parts[1].parse().map_err(|_| bad())?;
        let step: u64 = parts[2].parse().map_err(|_| bad())?;
        match parts[0] {
            "worker" => Ok(Injection::Worker { k, step }),
            "rank" => Ok(Injection::Rank { k, step }),
            "stall" if k > 0 => Ok(Injection::Stall { k, step }),
            _ => Err(bad()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc::{ElemType, TransportKind};

    #[test]
    fn start_up_round_trips() {
        let h = |len| Handle {
            transport: TransportKind::HostShm,
            elem: ElemType::F64,
            len,
            token: vec![7; 16],
        };
        let s = StartUp {
            exports: Exports {
                first: 10,
                rows: 20,
                local: 30,
                nnz: 40,
                device: 2,
                row_start: h(21),
                col: h(40),
                val: h(40),
                rhs: h(20),
                pressure: h(30),
                rhs_ready: h(0),
            },
            control: h(4),
            signals: SignalTo::Process(77),
            metrics: "runs/x/metrics.json".into(),
        };
        let b = s.to_bytes();
        let r = StartUp::from_bytes(&b).unwrap();
        assert_eq!(r.exports.local, 30);
        assert_eq!(r.exports.device, 2);
        assert_eq!(r.exports.pressure, h(30));
        assert_eq!(r.exports.rhs_ready, h(0));
        assert_eq!(r.control, h(4));
        assert_eq!(r.signals, SignalTo::Process(77));
        assert!(StartUp::from_bytes(&b[..b.len() - 1]).is_err());
        assert_eq!(
            "worker:1:5".parse::<Injection>(),
            Ok(Injection::Worker { k: 1, step: 5 })
        );
        assert!("gpu:1:5".parse::<Injection>().is_err());
    }
}

/// A stage of a step, as the workers run it ([`crate::profile::Stage`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageCommand {
    /// The step's first stage.
    pub first: bool,
    /// Keep the state this stage starts from as the last good one (a first stage whose
    /// state shows no growth yet: `blowup::Speeds::keep`).
    pub keep_good: bool,
    /// The first stage of a multi-stage step: keep uⁿ first.
    pub keep_start: bool,
    /// After step 3, u = keep·uⁿ + (1 − keep)·u (0: no blend).
    pub keep: f64,
    /// The time of the stage's blended state, for its wall and dummy velocities.
    pub t_end: f64,
    /// `time.boundary_data = consistent`.
    pub consistent: bool,
}
