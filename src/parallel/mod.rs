//! The multi-process design of the paper (§3, Fig. 2–5): rank 0's coordinator (MT) and its
//! worker threads (one per partition), the 1D decomposition and its halo exchange, the
//! PPE exported to the solver ranks and the ranks themselves, and what crosses between
//! them.

pub mod blowup;
pub mod bridge;
pub mod coordinator;
pub mod exports;
mod finish;
pub mod guess;
pub mod halo;
mod handoff;
pub mod leader;
mod main_loop;
pub mod nodes;
pub mod partition;
pub mod plan;
pub mod protocol;
mod reports;
pub mod solver_rank;
mod spawn;
pub mod split;
pub mod uses;
pub mod watch;
pub mod worker;
mod worker_loop;

pub use coordinator::{RunOptions, RunOutcome, run};
pub use plan::{preflight, resolve_profile};
