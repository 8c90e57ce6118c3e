//! eisph: Eulerian incompressible SPH with an implicit AMG-preconditioned GMRES pressure
//! solve (hypre): the SPH method on a fixed lattice, its operators and boundary
//! conditions, the PPE, and the multi-process design that runs it on CPUs or GPUs.
//! docs/architecture.md draws the modules and their imports.
// Structure-of-arrays loops index several arrays (one per component) by the same
// index; iterator forms of them read worse and compile to the same code.
#![allow(clippy::needless_range_loop)]

pub mod backend;
pub mod bc;
pub mod cli;
pub mod error;
pub mod files;
pub mod flows;
pub mod kernel;
pub mod lattice;
pub mod measure;
pub mod neighbours;
pub mod operators;
pub mod output;
pub mod parallel;
pub mod plot;
pub mod ppe;
pub mod profile;
pub mod report;
pub mod richardson;
pub mod solver;
pub mod steps;
pub mod study;
pub mod table;
#[cfg(test)]
mod test_support;
