//! The backend trait: the operations of the main loop on one partition's particles.
//! The CPU implementation is the reference (a worker thread is its "device"); the CUDA
//! one implements the same formulas on the same structure-of-arrays layout.

pub mod cpu;
pub mod cuda;

use std::ops::Range;

/// Which velocity field a boundary update applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Velocity {
    /// uⁿ, at the start of the step.
    Current,
    /// u*, with the boundary values of t^{n+1}.
    Intermediate,
}

/// A field that crosses a partition boundary (the three transfers of a step, Fig. 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HaloField {
    /// uⁿ, read by step 1.
    Velocity,
    /// u*, read by step 2.
    Intermediate,
    /// pⁿ⁺¹, read by step 3.
    Pressure,
}

impl HaloField {
    /// Values per particle.
    pub fn width(self, d: usize) -> usize {
        match self {
            HaloField::Velocity | HaloField::Intermediate => d,
            HaloField::Pressure => 1,
        }
    }
}

/// The SPH side of one time step on one partition. Steps take the range of owned rows
/// to compute, so that a worker computes its core before its halo arrives and the rows
/// beside the halo after (Fig. 5).
pub trait Backend<const D: usize> {
    /// Backend name, as the profile and reports spell it.
    fn name(&self) -> &'static str;
    /// Owned wall velocities at time t, then the owned dummies by the BC table.
    fn velocity_bc(&mut self, which: Velocity, t: f64);
    /// Eq. 8 on the fluid rows of `rows`.
    fn intermediate_velocity(&mut self, dt: f64, rows: Range<usize>);
    /// The PPE right-hand side of `rows` for t^{n+1} = t_next.
    fn set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>);
    /// Eq. 10 on the fluid rows of `rows` (walls and dummies take u*); returns
    /// max_i |u^{n+1}_i − uⁿ_i| over those fluid rows.
    fn project_velocity(&mut self, dt: f64, rows: Range<usize>) -> f64;
    /// GPU time (CUDA events) of the device work since the last call, in seconds; None on
    /// a host backend. The stage spans take their time from it on the GPU.
    fn take_device_seconds(&mut self) -> Option<f64> {
        None
    }
    /// max |u| over owned fluid and wall particles (for Δt); NaN if one is not finite.
    fn max_speed(&self) -> f64;
    /// The velocity and pressure, local numbering, on the host (a device backend copies
    /// them back first).
    fn fields(&mut self) -> (&[Vec<f64>; D], &[f64]);
    /// Keep a copy of the velocity and pressure as they are now (the last good state),
    /// in place of the one kept before. Costs (D + 1) doubles a particle.
    fn keep_good(&mut self);
    /// The kept state, local numbering, on the host; None when nothing was kept.
    fn good_fields(&mut self) -> Option<([Vec<f64>; D], Vec<f64>)>;
    /// Append the values of `f` at local particles `rows` to `out`, component by component.
    fn pack(&self, f: HaloField, rows: Range<usize>, out: &mut Vec<f64>);
    /// Write values packed as by [`Backend::pack`] into local particles `rows`.
    fn unpack(&mut self, f: HaloField, rows: Range<usize>, data: &[f64]);
}
