//! The three SPH steps of the main loop (paper eq. 8–10), as per-particle formulas. These
//! are the CPU reference; the CPU backend loops them over its particles.

pub mod intermediate_velocity;
pub mod project_velocity;
pub mod set_rhs;
