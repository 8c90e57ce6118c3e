//! The backend trait: the operations of the main loop on one partition's particles.
//! The CPU implementation is the reference (a worker thread is its "device"); the CUDA
//! one implements the same formulas on the same structure-of-arrays layout.

/// The backend the workers run, resolved from `--backend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackendKind {
    Cpu,
    Cuda,
}

impl BackendKind {
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Cuda => "cuda",
        }
    }
}

/// `--backend`: cpu, cuda, or auto (CUDA when this binary has kernels and the machine a
/// driver and a GPU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum BackendChoice {
    Cpu,
    Cuda,
    #[default]
    Auto,
}

impl BackendChoice {
    /// The value as `--backend` takes it.
    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Cpu => "cpu",
            BackendChoice::Cuda => "cuda",
            BackendChoice::Auto => "auto",
        }
    }

    /// The backend to run, or why CUDA cannot be.
    pub fn resolve(self) -> Result<BackendKind, crate::error::RunError> {
        self.resolve_saying().map(|r| r.0)
    }

    /// The backend to run and, where `auto` fell back to the CPU, why.
    pub fn resolve_saying(self) -> Result<(BackendKind, Option<String>), crate::error::RunError> {
        match self {
            BackendChoice::Cpu => Ok((BackendKind::Cpu, None)),
            BackendChoice::Cuda => crate::backend::cuda::device::device_count()
                .map(|_| (BackendKind::Cuda, None))
                .map_err(|e| crate::error::RunError::Usage(format!("--backend cuda: {e}"))),
            BackendChoice::Auto => Ok(match crate::backend::cuda::device::device_count() {
                Ok(_) => (BackendKind::Cuda, None),
                Err(e) => (
                    BackendKind::Cpu,
                    Some(format!(
                        "auto: no GPU here, {}",
                        e.0.trim_start_matches("CUDA: ")
                    )),
                ),
            }),
        }
    }
}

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
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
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

/// A halo left in device memory for its receiver to copy (device backends, Fig. 5): the
/// sender's field at the rows it sends, valid once `event` (recorded on the sender's
/// compute stream after the field's last write) has completed. Raw CUDA handles, as
/// integers; the sender keeps them alive for the whole main loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceSource {
    /// Each component's device address at the first sent row (unused components 0).
    pub ptr: [u64; 3],
    pub rows: usize,
    /// The sender's context (a peer copy when it is not the receiver's).
    pub ctx: usize,
    pub event: usize,
}

/// What a worker's device-to-device halo copies moved, from CUDA events on its copy stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HaloCopies {
    pub copies: u64,
    pub bytes: u64,
    pub seconds: f64,
    /// Copies from another GPU (cuMemcpyPeerAsync).
    pub peer_copies: u64,
}

/// Partial sums of the error norms over a partition's owned fluid particles against the
/// analytic flow at t, with d = p − p_e − c_d and e = p_e − c_e for shifts (c_d, c_e)
/// that every partition is given: Σ|u − u_e|², Σ|u_e|², Σd², Σe², Σd, Σe, count. Rank 0
/// adds the partitions' sums (`output::errors_from_sums`). The shifts are the means of a
/// first pass: Σ(d − d̄)² taken as Σd² − m d̄² loses every digit where the pressure's free
/// constant is far from the exact one's and its error is small (a settled pressure at
/// dp = 0.005 read 0.0).
pub type ErrorSums = [f64; 7];

/// The error of a backend without the settling solve (`output.settle_pressure`).
fn settle_unsupported(backend: &str) -> BackendError {
    BackendError(format!(
        "output.settle_pressure runs on the CPU backend only, not on {backend}"
    ))
}

/// A backend operation that failed: the device's error, with what was being done.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct BackendError(pub String);

impl From<cuda::device::CudaError> for BackendError {
    fn from(e: cuda::device::CudaError) -> Self {
        BackendError(e.to_string())
    }
}

impl From<BackendError> for crate::error::RunError {
    fn from(e: BackendError) -> Self {
        crate::error::RunError::Internal(e.0)
    }
}

/// What a backend operation returns.
pub type BackendResult<T> = Result<T, BackendError>;

/// A partition's velocity components and pressure, local numbering, on the host.
pub type HostFields<const D: usize> = ([Vec<f64>; D], Vec<f64>);

/// The SPH side of one time step on one partition. Steps take the range of owned rows
/// to compute, so that a worker computes its core before its halo arrives and the rows
/// beside the halo after (Fig. 5). Every operation that touches a device can fail, and
/// says so (the CPU backend's never do).
pub trait Backend<const D: usize> {
    /// Backend name, as the profile and reports spell it.
    fn name(&self) -> &'static str;
    /// Owned wall velocities at time t, then the owned dummies by the BC table; with a
    /// pressure term, the exact values get it ([`crate::bc::PressureTerm`]).
    fn velocity_bc(
        &mut self,
        which: Velocity,
        t: f64,
        pressure: crate::bc::PressureTerm,
    ) -> BackendResult<()>;
    /// Eq. 8 on the fluid rows of `rows`, from the state at t.
    fn intermediate_velocity(&mut self, dt: f64, t: f64, rows: Range<usize>) -> BackendResult<()>;
    /// The PPE right-hand side of `rows` for t^{n+1} = t_next.
    fn set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>) -> BackendResult<()>;
    /// Eq. 10 on the fluid rows of `rows` (walls and dummies take u*).
    fn project_velocity(&mut self, dt: f64, rows: Range<usize>) -> BackendResult<()>;
    /// Settling the pressure at t ([`crate::profile::Output::settle_pressure`]), after
    /// [`Backend::intermediate_velocity`] and the intermediate wall data: u* becomes
    /// w = u* − u − Δt∇p/ρ on the owned fluid (what one more projection would leave
    /// undone), 0 on the walls (a wall at a steady velocity: its momentum balance), the
    /// dummies from the wall closure; the pressure now is kept for
    /// [`Backend::settle_change`].
    fn settle_velocity(&mut self, _dt: f64, _t: f64) -> BackendResult<()> {
        Err(settle_unsupported(self.name()))
    }
    /// The settling solve's right-hand side on `rows`: the Laplace rows' (1/Δt)∇·w plus
    /// the row's own product with the pressure kept (a defect correction of it); the
    /// boundary rows as [`Backend::set_rhs`] at t.
    fn set_rhs_settle(&mut self, _dt: f64, _t: f64, _rows: Range<usize>) -> BackendResult<()> {
        Err(settle_unsupported(self.name()))
    }
    /// After a settling solve: max |p − p_kept| / max |p| over the owned rows.
    fn settle_change(&mut self) -> BackendResult<f64> {
        Err(settle_unsupported(self.name()))
    }
    /// Keep a copy of the velocity as it is now, the start of a step whose Runge–Kutta
    /// stages blend with it ([`Backend::blend_step_start`]; `time.scheme`). Costs D
    /// doubles a particle, allocated at the first call.
    fn keep_step_start(&mut self) -> BackendResult<()>;
    /// A stage's blend on the owned fluid: u = keep·u₀ + (1 − keep)·u, u₀ the state kept
    /// by [`Backend::keep_step_start`]; max |u − u₀| over them joins the change since the
    /// last [`Backend::take_change`] (the worker takes the projection's first, so that the
    /// change is the blend's; nothing is reset on the device).
    fn blend_step_start(&mut self, keep: f64) -> BackendResult<()>;
    /// max_i |u^{n+1}_i − uⁿ_i| over the fluid rows projected since the last call (kept on
    /// the device until asked, so that the projection's parts run without a wait).
    fn take_change(&mut self) -> BackendResult<f64>;
    /// GPU time (CUDA events) of the device work since the last call, in seconds; None on
    /// a host backend. The stage spans take their time from it on the GPU.
    fn take_device_seconds(&mut self) -> BackendResult<Option<f64>> {
        Ok(None)
    }
    /// max |u| over owned fluid and wall particles (for Δt); NaN if one is not finite.
    fn max_speed(&self) -> BackendResult<f64>;
    /// The velocity and pressure, local numbering, on the host (a device backend copies
    /// them back first).
    fn fields(&mut self) -> BackendResult<(&[Vec<f64>; D], &[f64])>;
    /// Keep a copy of the velocity and pressure as they are now (the last good state),
    /// in place of the one kept before. Costs (D + 1) doubles a particle.
    fn keep_good(&mut self) -> BackendResult<()>;
    /// The kept state, local numbering, on the host; None when nothing was kept.
    fn good_fields(&mut self) -> BackendResult<Option<HostFields<D>>>;
    /// A device backend leaves the halo of `f` in place for the neighbour to copy: it
    /// marks the field ready and names where it is. None: send it packed ([`Backend::pack`]).
    fn post_device(
        &mut self,
        _f: HaloField,
        _rows: Range<usize>,
    ) -> BackendResult<Option<DeviceSource>> {
        Ok(None)
    }
    /// Copy a neighbour's [`DeviceSource`] into my halo rows `rows`, ordered after its ready
    /// event and before my next kernels (on a copy stream, overlapping what runs now).
    /// Only a device backend is ever given one (all partitions share one backend kind).
    fn receive_device(
        &mut self,
        _f: HaloField,
        _rows: Range<usize>,
        _src: &DeviceSource,
    ) -> BackendResult<()> {
        Err(BackendError(
            "a device halo was sent to a host backend".into(),
        ))
    }
    /// What the device halo copies moved so far (None on a host backend).
    fn halo_copies(&mut self) -> BackendResult<Option<HaloCopies>> {
        Ok(None)
    }
    /// The right-hand side of this step is complete in the order of the backend's work
    /// (a device backend records its inter-process event for the solver rank).
    fn rhs_ready(&mut self) -> BackendResult<()> {
        Ok(())
    }
    /// The error sums over the owned fluid ([`ErrorSums`]) at time t (analytic flows),
    /// shifted by (c_d, c_e).
    fn error_sums(&mut self, t: f64, shift: [f64; 2]) -> BackendResult<ErrorSums>;
    /// Append the values of `f` at local particles `rows` to `out`, component by component.
    fn pack(&self, f: HaloField, rows: Range<usize>, out: &mut Vec<f64>) -> BackendResult<()>;
    /// Write values packed as by [`Backend::pack`] into local particles `rows`.
    fn unpack(&mut self, f: HaloField, rows: Range<usize>, data: &[f64]) -> BackendResult<()>;
}
