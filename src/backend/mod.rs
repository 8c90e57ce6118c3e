//! The backend trait: the operations of the main loop on one partition's particles.
//! The CPU implementation is the reference (a worker thread is its "device"); the CUDA
//! one implements the same formulas on the same structure-of-arrays layout.

pub mod cpu;

/// Which velocity field a boundary update applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Velocity {
    /// uⁿ, at the start of the step.
    Current,
    /// u*, with the boundary values of t^{n+1}.
    Intermediate,
}

/// The SPH side of one time step.
pub trait Backend<const D: usize> {
    /// Backend name, as the profile and reports spell it.
    fn name(&self) -> &'static str;
    /// Wall velocities at time t, then the dummies by eq. 11.
    fn velocity_bc(&mut self, which: Velocity, t: f64);
    /// Eq. 8 on the fluid.
    fn intermediate_velocity(&mut self, dt: f64);
    /// The PPE right-hand side for t^{n+1} = t_next.
    fn set_rhs(&mut self, dt: f64, t_next: f64);
    /// Eq. 10 on the fluid; returns max_i |u^{n+1}_i − uⁿ_i| over the fluid.
    fn project_velocity(&mut self, dt: f64) -> f64;
    /// max |u| over fluid and wall particles (for Δt); NaN if any velocity is not finite.
    fn max_speed(&self) -> f64;
    /// What the solve reads and writes: the right-hand side (one entry per PPE row) and
    /// the pressure (initial guess in, solution out).
    fn solve_io(&mut self) -> (&[f64], &mut [f64]);
    /// The current velocity and pressure (on the host).
    fn fields(&self) -> (&[Vec<f64>; D], &[f64]);
}
