//! eisph: Eulerian incompressible SPH with an implicit AMG-preconditioned GMRES pressure
//! solve (hypre). See `DESIGN.md` in the shared folder and the README.

pub mod kernel;
pub mod lattice;
pub mod neighbours;
pub mod operators;
pub mod profile;
pub mod bc;
pub mod cases;
pub mod ppe;
pub mod solver;
pub mod backend;
pub mod steps;
pub mod driver;
pub mod error;
pub mod output;
pub mod cli;
