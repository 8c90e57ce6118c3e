//! eisph: Eulerian incompressible SPH with an implicit AMG-preconditioned GMRES pressure
//! solve (hypre). See `DESIGN.md` in the shared folder and the README.

pub mod kernel;
pub mod lattice;
pub mod neighbours;
pub mod operators;
pub mod profile;
