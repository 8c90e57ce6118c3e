//! eisph: Eulerian incompressible SPH with an implicit AMG-preconditioned GMRES pressure
//! solve (hypre). See `DESIGN.md` in the shared folder and the README.
// Structure-of-arrays loops index several arrays (one per component) by the same
// index; iterator forms of them read worse and compile to the same code.
#![allow(clippy::needless_range_loop)]

pub mod backend;
pub mod bc;
pub mod cases;
pub mod cli;
pub mod driver;
pub mod error;
pub mod halo;
pub mod kernel;
pub mod lattice;
pub mod memory;
pub mod neighbours;
pub mod operators;
pub mod output;
pub mod partition;
pub mod ppe;
pub mod profile;
pub mod solver;
pub mod solver_rank;
pub mod steps;
#[cfg(test)]
mod test_support;
pub mod trace;
