//! Run profiles: plain data read from JSON (`profiles/*.json`).
//!
//! Every field is documented with its unit; unknown fields are rejected; methods are named
//! enum variants. [`load`] parses with the field path kept on error, then [`check`] runs
//! the cross-field checks. Quantities are non-dimensional (paper §4): lengths in units of
//! L_ref, velocities of u_ref, times of L_ref/u_ref, density of ρ_ref.

mod check;
pub mod estimate;
mod numbers;
pub mod reference;
pub mod resolve;

pub use check::check;

use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// Longest profile name (bytes): the run directory, the studies' point names and the
/// temporary files beside them must stay under the file system's 255-byte name limit.
pub const MAX_NAME_LEN: usize = 100;
/// Most partitions a profile may ask for.
pub const MAX_PARTITIONS: usize = 4096;
/// Most dummy layers (h/dp ≤ 4 needs at most 8).
pub const MAX_DUMMY_LAYERS: usize = 16;
/// Most particles of a lattice: the global numbering is 32-bit, and hypre's indices are
/// 32-bit signed integers.
pub const MAX_PARTICLES: f64 = (u32::MAX / 2) as f64;
/// Most steps a profile may imply without `time.max_steps` saying so.
pub const DEFAULT_STEP_LIMIT: f64 = 1e7;
/// Bounds of the solver's integers, each passed to hypre as a 32-bit `int`: far above any
/// useful value, far below what makes hypre allocate without end or overflow.
pub const MAX_RESTART: u32 = 1000;
pub const MAX_ITERATIONS: u32 = 1_000_000;
pub const MAX_SWEEPS: u32 = 100;
pub const MAX_LEVELS: u32 = 64;
pub const MAX_INTERP_ELEMENTS: u32 = 1000;
pub const MAX_ROW_BLOCKS: u32 = 4096;

/// A bad profile: the field path and why.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("profile error at `{path}`: {reason}")]
pub struct ProfileError {
    /// Dotted path of the offending field (`particles.dp`), or `.` for the whole file.
    pub path: String,
    pub reason: String,
}

impl ProfileError {
    /// An error at `path`; a number in `reason` written out to more than 20 characters (a
    /// huge or tiny float in plain notation) is put in scientific notation.
    pub fn new(path: impl Into<String>, reason: impl Into<String>) -> Self {
        ProfileError {
            path: path.into(),
            reason: numbers::tidy_numbers(&reason.into()),
        }
    }
}

/// One run of eisph.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Name of the run; the default run directory is `runs/<name>`. Letters, digits, `-`, `_`,
    /// `.`, at most [`MAX_NAME_LEN`] of them, not starting with `.`.
    pub name: String,
    /// Number of spatial dimensions: 2 or 3.
    pub dimensions: usize,
    /// The flow being solved, with its boundary conditions.
    pub case: Case,
    /// The box [0, L_0] × [0, L_1] (× [0, L_2]).
    pub domain: Domain,
    /// The particle lattice and the kernel.
    pub particles: Particles,
    /// Fluid properties.
    pub fluid: Fluid,
    /// Time stepping.
    pub time: Time,
    /// Pressure reference.
    #[serde(default)]
    pub pressure: Pressure,
    /// How the SPH operators are evaluated.
    #[serde(default)]
    pub operators: Operators,
    /// The PPE solver (hypre GMRES + BoomerAMG).
    #[serde(default)]
    pub solver: SolverOptions,
    /// What the run writes.
    #[serde(default)]
    pub output: Output,
    /// Number of partitions (= MPI ranks = GPUs, one each), 1 ..= [`MAX_PARTITIONS`].
    /// Absent: the `mpirun -np` count (1 for a plain `eisph run`); present, it must equal
    /// that count. The resolved profile of a run records the count it ran with.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partitions: Option<usize>,
}

/// The flows eisph knows: the paper's validation cases (§4).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Case {
    /// 2D Taylor–Green vortex, eq. 13–15: analytic Dirichlet velocity and pressure on the
    /// walls, errors against the analytic solution.
    TaylorGreen {
        /// Wavenumber k (1/L_ref); 2π for the paper's unit square.
        wavenumber: f64,
        /// Velocity of the dummy particles (see the table in `bc`).
        #[serde(default)]
        dummy_velocity: DummyVelocityMode,
    },
    /// 3D Antuono (2020) Beltrami flow, eq. 16–19: analytic Dirichlet velocity and pressure.
    Antuono {
        /// Wavenumber k (1/L_ref); 2π in the paper.
        wavenumber: f64,
        /// Phase parameter R (dimensionless); 0 in the paper.
        #[serde(default)]
        phase_r: f64,
        /// Velocity of the dummy particles (see the table in `bc`).
        #[serde(default)]
        dummy_velocity: DummyVelocityMode,
    },
    /// Lid-driven cavity: no-slip walls, the lid on the top face (y = L in 2D, z = L in 3D)
    /// moving in +x, zero-Neumann pressure on every wall (pin one particle).
    LidDrivenCavity {
        /// Velocity profile of the lid.
        lid: LidProfile,
        /// Lid speed (u_ref); the Reynolds number uses it.
        #[serde(default = "one_f64")]
        lid_speed: f64,
    },
}

fn one_f64() -> f64 {
    1.0
}

/// How an analytic case sets the velocity of its dummy particles.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum DummyVelocityMode {
    /// u_D = 2u_W − u_I (eq. 11), as in the paper.
    #[default]
    Extrapolated,
    /// u_D = u_exact(x_D, t): consistent where ∂p/∂n ≠ 0 on the walls (Antuono).
    Exact,
    /// u_D = u_exact(x_D, t) and p_D = p_exact(x_D, t): the dummies carry the analytic
    /// state, so that no wall extrapolation (eq. 11 is second order) limits the interior
    /// operators' order (the `fourth_order` set's verification, `docs/validation/`).
    ExactState,
}

/// Lid velocity profile.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LidProfile {
    /// u = U on the lid (Ghia et al. 1982); the corners stay at rest.
    Uniform,
    /// u = U (1 − (2x − 1)¹⁴)² in 2D (eq. 20), and U (1 − (2x − 1)¹⁴)² (1 − (2y − 1)¹⁴)²
    /// in 3D (x, y scaled by the domain length), following Lind & Stansby.
    Regularised,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    /// Edge lengths of the box, one per dimension (L_ref); each a whole number of `dp`.
    pub length: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Particles {
    /// Particle spacing dp (L_ref), > 0.
    pub dp: f64,
    /// Smoothing length over spacing h/dp (dimensionless), ≥ 1; √2 (default) or √3 in the paper.
    #[serde(default = "sqrt2")]
    pub h_over_dp: f64,
    /// Dummy layers outside each wall, at most [`MAX_DUMMY_LAYERS`]; default: the fewest
    /// that cover the support 2h.
    #[serde(default)]
    pub dummy_layers: Option<usize>,
}

fn sqrt2() -> f64 {
    std::f64::consts::SQRT_2
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    /// Density ρ (ρ_ref), in [1e-3, 1e3]: a non-dimensional density far from 1 is a unit
    /// mistake.
    #[serde(default = "one_f64")]
    pub density: f64,
    /// Reynolds number Re = u_ref L_ref / ν (dimensionless), in (0, 1e8]; u_ref is 1 for the
    /// analytic cases and the lid speed for the cavity, L_ref the first domain length.
    pub reynolds: f64,
    /// Body force g per unit mass (u_ref²/L_ref), one component per dimension, each of size
    /// at most 1e6; default none.
    #[serde(default)]
    pub body_force: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// End time (L_ref/u_ref), > 0.
    pub end_time: f64,
    /// C in Δt = dp / (C u_max) (dimensionless), > 0; 20 in the paper, 10 for its cavity.
    #[serde(default = "twenty")]
    pub dt_factor: f64,
    /// C_ν in Δt ≤ C_ν dp² / ν (dimensionless), > 0: the viscous limit of the explicit step.
    #[serde(default = "viscous_default")]
    pub viscous_dt_factor: f64,
    /// Stop earlier once max |u^{n+1} − u^n| / Δt over the fluid falls below this
    /// (u_ref²/L_ref); default: run to `end_time`.
    #[serde(default)]
    pub steady_tolerance: Option<f64>,
    /// Stop with an error after this many steps (steps), ≥ 1. Absent: a profile whose end
    /// time needs more than [`DEFAULT_STEP_LIMIT`] steps (estimated from Δt at the flow's
    /// own speed u_ref) is refused; set this to allow more.
    #[serde(default)]
    pub max_steps: Option<u64>,
    /// A velocity magnitude above this (u_ref units: velocities as the profile gives them) is
    /// a blow-up and stops the run, > 0. Absent: 5 u_ref (5 × the lid speed of a cavity,
    /// 5 for the analytic flows, whose largest speed is about 1).
    #[serde(default)]
    pub max_velocity: Option<f64>,
    /// A step that multiplies max |u| by more than this (dimensionless, > 1), once max |u|
    /// is above u_ref, is a blow-up: an instability grows the speed by 20–30 % a step
    /// (seen on the 2D Taylor–Green flow at C = 0.5) long before it reaches
    /// `max_velocity`, while a flow's own speed changes by a few per cent a step at most
    /// (Δt = dp/(C u_max)). Default 1.2.
    #[serde(default = "growth_default")]
    pub max_speed_growth: f64,
    /// A flow without forcing (the Taylor–Green and Antuono flows, no body force) only
    /// slows down: max |u| risen past this factor (dimensionless, > 1) over its lowest
    /// value so far is a blow-up, however small the speed (an instability that grows from
    /// below u_ref is caught too). Default 1.5.
    #[serde(default = "rise_default")]
    pub max_speed_rise: f64,
    /// The time integration: `euler` (the paper's projection step, eq. 8–10, first order
    /// in Δt), or `ssp_rk2` / `ssp_rk3` (strong-stability-preserving Runge–Kutta of
    /// second / third order, Shu–Osher form: each stage is one projection step of eq. 8–10,
    /// so one PPE solve, and the stages are blended with uⁿ). Default `euler`.
    #[serde(default)]
    pub scheme: TimeScheme,
    /// The boundary data of each projection step from t to t + Δt on the analytic walls:
    /// `paper` (u* = u_exact(t + Δt) on the walls and exact dummies, the Dirichlet pressure
    /// p_exact(t + Δt), as eq. 8–10 read), or `consistent` (u* = u_exact(t + Δt) +
    /// (Δt/ρ)∇p_exact(t), what eq. 8 gives where the flow is exact, and the Dirichlet
    /// pressure p_exact(t), which the projection step recovers: no O(Δt) boundary layer,
    /// so that the space error shows; the pressure then belongs to the start of the step's
    /// last stage). `consistent` needs an analytic case without a body force. Default
    /// `paper`.
    #[serde(default)]
    pub boundary_data: BoundaryData,
}

/// `time.boundary_data`.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryData {
    #[default]
    Paper,
    Consistent,
}

/// `time.scheme`.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum TimeScheme {
    /// uⁿ⁺¹ = E(uⁿ), E the projection step of eq. 8–10 (one solve a step).
    #[default]
    Euler,
    /// u¹ = E(uⁿ); uⁿ⁺¹ = ½uⁿ + ½E(u¹) (two solves a step).
    SspRk2,
    /// u¹ = E(uⁿ); u² = ¾uⁿ + ¼E(u¹); uⁿ⁺¹ = ⅓uⁿ + ⅔E(u²) (three solves a step).
    SspRk3,
}

/// One stage of a [`TimeScheme`]: E from the state at tⁿ + `start` Δt, then
/// u = `keep` uⁿ + (1 − `keep`) E(u), a state at tⁿ + `end` Δt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stage {
    pub start: f64,
    pub keep: f64,
    pub end: f64,
}

impl TimeScheme {
    /// The stages, in order (Shu & Osher 1988; Gottlieb, Shu & Tadmor 2001).
    pub fn stages(self) -> &'static [Stage] {
        const fn st(start: f64, keep: f64, end: f64) -> Stage {
            Stage { start, keep, end }
        }
        const EULER: [Stage; 1] = [st(0.0, 0.0, 1.0)];
        const RK2: [Stage; 2] = [st(0.0, 0.0, 1.0), st(1.0, 0.5, 1.0)];
        const RK3: [Stage; 3] = [
            st(0.0, 0.0, 1.0),
            st(1.0, 0.75, 0.5),
            st(0.5, 1.0 / 3.0, 1.0),
        ];
        match self {
            TimeScheme::Euler => &EULER,
            TimeScheme::SspRk2 => &RK2,
            TimeScheme::SspRk3 => &RK3,
        }
    }

    /// The profile's name of this scheme, as it is serialised.
    pub fn name(self) -> &'static str {
        match self {
            TimeScheme::Euler => "euler",
            TimeScheme::SspRk2 => "ssp_rk2",
            TimeScheme::SspRk3 => "ssp_rk3",
        }
    }
}

fn twenty() -> f64 {
    20.0
}
fn growth_default() -> f64 {
    1.2
}
fn rise_default() -> f64 {
    1.5
}
fn viscous_default() -> f64 {
    0.125
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Pressure {
    /// Position of one particle whose pressure is held at `pin_value` (L_ref, one
    /// coordinate per dimension); the nearest fluid or wall particle is pinned. Needed
    /// where every wall is Neumann (the cavity), else the PPE is singular.
    #[serde(default)]
    pub pin: Option<Vec<f64>>,
    /// Pressure of the pinned particle (ρ_ref u_ref²).
    #[serde(default)]
    pub pin_value: f64,
    /// Allow a cavity without a pin: the all-Neumann PPE is then singular (the pressure
    /// is defined up to a constant) and GMRES may or may not converge on it — the paper's
    /// §4.2 experiment. Default false (a cavity must pin).
    #[serde(default)]
    pub allow_singular: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Operators {
    /// Whether the kernel factor G_ij = W'(r)/r of each neighbour pair is stored (8 bytes
    /// a pair, no kernel evaluation per step) or recomputed from positions every step.
    #[serde(default)]
    pub storage: CoefficientStorage,
    /// The operator set: `lattice` (second-order consistent operators), `fourth_order`
    /// (fourth-order weights) or `none` (the paper's operators, also spelt `paper`).
    #[serde(default)]
    pub gradient_correction: GradientCorrection,
}

#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum CoefficientStorage {
    #[default]
    Stored,
    Recomputed,
}

#[derive(
    Debug,
    Clone,
    Copy,
    Serialize,
    Deserialize,
    PartialEq,
    Eq,
    Default,
    schemars::JsonSchema,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum GradientCorrection {
    /// The paper's operators, eq. 4–5, as written (also spelt `paper`): on a fixed lattice
    /// with h/dp fixed their error levels off (the paper's Fig. 8 plateau).
    #[serde(alias = "paper")]
    #[value(alias = "paper")]
    None,
    /// Divide G by the lattice moment M = −Σ_j V_j G_ij x_ij,x² (one constant: every
    /// particle that evaluates a sum has a full support on the same lattice), which makes
    /// eq. 4 exact for linear fields and eq. 5 exact for quadratic ones: second order
    /// without the plateau, at the same cost (`docs/validation/`).
    #[default]
    Lattice,
    /// Fourth-order weights: G times a polynomial p = c₀ + c₁ s² + c₂ Σ_a s_a⁴ of the
    /// pair's offset s = x_ij/dp, its three coefficients fixed by the lattice moments so
    /// that eq. 4 is exact for fields of degree ≤ 4 and eq. 5 for degree ≤ 5: fourth order
    /// on the lattice, interior and next to the dummy layers, at the cost of the
    /// polynomial per pair (`crate::operators::PairWeight`).
    #[value(name = "fourth_order")]
    FourthOrder,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolverOptions {
    /// Krylov restart length of GMRES (vectors), 1 ..= [`MAX_RESTART`]; GMRES keeps this
    /// many vectors of the PPE's rows (the memory estimate counts them).
    #[serde(default = "restart_default")]
    pub restart: u32,
    /// GMRES's relative residual tolerance ‖r‖/‖b‖: a number in (0, 1), or `"auto"`:
    /// the operators' relative truncation error at the case's wavenumber and this dp
    /// (what `eisph check` prints), times [`AUTO_TOLERANCE_FACTOR`], within 1e-12 ..= 1e-5
    /// (`crate::ppe::auto_tolerance`; the start-up line and `metrics.json` give the value
    /// used).
    #[serde(default = "tol_default")]
    pub tolerance: Tolerance,
    /// Most GMRES iterations before the solve is an error, 1 ..= [`MAX_ITERATIONS`].
    #[serde(default = "maxit_default")]
    pub max_iterations: u32,
    /// Run exactly this many GMRES iterations every step, whatever the residual (scaling
    /// studies), 1 ..= [`MAX_ITERATIONS`]; `tolerance` is then not enforced.
    #[serde(default)]
    pub fixed_iterations: Option<u32>,
    /// GMRES's initial guess each step: `previous` (the last step's pressure), `linear`
    /// (2pⁿ − pⁿ⁻¹) or `quadratic` (3pⁿ − 3pⁿ⁻¹ + pⁿ⁻²), extrapolated from the last
    /// solutions (one or two more pressure vectors a solver rank; the first steps of a run,
    /// and of a resumed one, use what history there is). The converged pressure does not
    /// depend on it beyond the tolerance; the iterations do.
    #[serde(default)]
    pub initial_guess: InitialGuess,
    /// The BoomerAMG preconditioner.
    #[serde(default)]
    pub amg: AmgOptions,
    /// Where hypre solves: `host` (the solver rank's CPU core; with `--backend cuda` the
    /// RHS goes down and the pressure up every step) or `device` (the CUDA build of hypre
    /// that `scripts/setup.sh --gpu` makes, given the device buffers opened through CUDA
    /// IPC: the matrix once, RHS and pressure every step, no host round trip; needs the
    /// CUDA backend and AMG options that hypre runs on a GPU). Absent: `device` where the
    /// SPH steps run on a GPU and the CUDA hypre is found, else `host`; the run's
    /// `profile.json` records the choice.
    #[serde(default)]
    pub location: Option<SolverLocation>,
    /// How a CUDA hypre (`location = device`) gets its copy of the matrix: `ij` (hypre's
    /// IJ interface, whose device assembly sorts a COO copy: a spike of several matrices),
    /// `direct` (eisph splits the exported rows into hypre's diag and offd blocks in the
    /// arrays hypre allocates: one copy; needs hypre 2.32) or `in_place` (as `direct`, but
    /// hypre's diag block is the worker's exported columns and values themselves, rewritten
    /// in place: no copy at all, so no window holding two matrices; they stay allocated,
    /// lent to hypre, for the run; needs hypre 2.32 and a CUDA worker). Ignored on the
    /// host.
    #[serde(default)]
    pub assembly: Assembly,
    /// When the workers free the PPE rows they exported: `before_setup` (once every
    /// solver rank holds its copy, before the AMG set-up: the paper's Fig. 13 order, the
    /// set-up's peak does not hold both) or `after_setup` (the whole set-up done first).
    #[serde(default)]
    pub free_exported: FreeExported,
    /// Sparse matrix products of a CUDA hypre's AMG set-up (`location = device`): `hypre`
    /// (its own kernels, which size each row exactly first) or `cusparse` (hypre's default
    /// with cuSPARSE, whose work buffers make a set-up spike). Ignored on the host.
    #[serde(default)]
    pub spgemm: SpGemm,
    /// The AMG set-up's Galerkin products R·A·P in this many row blocks of R, each block's
    /// product staged in host memory (`location = device` only): the fine level's A·P,
    /// the largest array of a 3D set-up, is never formed. Needs the CUDA hypre of
    /// `scripts/setup.sh --gpu` (it carries `scripts/hypre-cuda/rap-chunks.patch`); 0 or
    /// 1: hypre's own product; at most
    /// [`MAX_ROW_BLOCKS`].
    #[serde(default)]
    pub galerkin_row_blocks: u32,
    /// Where a CUDA worker keeps the SPH buffers it does not export (positions, neighbour
    /// lists, both velocities, stored coefficients) between the PPE's assembly and the
    /// end of the AMG set-up: `device`, or `host` (copied to host memory once the PPE is
    /// built and back once every solver rank has set up, so the matrix's copy and the
    /// set-up's working set are all the large things on the GPU then; one copy each way,
    /// once a run). Ignored by the CPU backend.
    #[serde(default)]
    pub sph_state_during_setup: Residence,
}

/// `solver.tolerance = "auto"` is the operators' relative truncation error at the case's
/// wavenumber (`crate::operators::truncation_error`) times this factor: the measured
/// errors of a run stay within 1 % of those of a 1e-12 solve (`docs/performance.md`).
pub const AUTO_TOLERANCE_FACTOR: f64 = 1e-3;
/// The bounds of an automatic tolerance: no tighter than 1e-12, and no looser than 1e-5,
/// the loosest that kept the errors within 1 % at every lattice spacing measured (at
/// 1e-4 the previous step's pressure often passes with no iteration, and lags a step).
pub const AUTO_TOLERANCE_BOUNDS: (f64, f64) = (1e-12, 1e-5);

/// GMRES's stopping test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tolerance {
    /// Stop once ‖r‖/‖b‖ falls below this, in (0, 1).
    Relative(f64),
    /// `"auto"`: a relative tolerance from the discretisation's error (see
    /// [`SolverOptions::tolerance`]); a run resolves it to a number before it starts.
    Auto,
}

impl Tolerance {
    /// The relative tolerance, once resolved (`None` for an unresolved `"auto"`).
    pub fn relative(self) -> Option<f64> {
        match self {
            Tolerance::Relative(t) => Some(t),
            Tolerance::Auto => None,
        }
    }
}

impl std::fmt::Display for Tolerance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tolerance::Relative(t) => write!(f, "{t:e}"),
            Tolerance::Auto => f.write_str("auto"),
        }
    }
}

impl std::str::FromStr for Tolerance {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(Tolerance::Auto);
        }
        s.parse::<f64>()
            .map(Tolerance::Relative)
            .map_err(|_| format!("expected a number in (0, 1) or \"auto\", got {s:?}"))
    }
}

impl Serialize for Tolerance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Tolerance::Relative(t) => s.serialize_f64(*t),
            Tolerance::Auto => s.serialize_str("auto"),
        }
    }
}

// Written by hand: a derived untagged enum's error names neither alternative ("data did
// not match any variant"); this one says what the field takes.
impl<'de> Deserialize<'de> for Tolerance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Tolerance;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a relative tolerance in (0, 1) or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Tolerance, E> {
                Ok(Tolerance::Relative(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Tolerance, E> {
                Ok(Tolerance::Relative(v as f64))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Tolerance, E> {
                Ok(Tolerance::Relative(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Tolerance, E> {
                match v {
                    "auto" => Ok(Tolerance::Auto),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

// Written by hand, with the (de)serialisation above: a number or the one string.
impl schemars::JsonSchema for Tolerance {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Tolerance".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": "GMRES's stopping test: a relative residual tolerance, or \"auto\".",
            "oneOf": [
                {
                    "type": "number",
                    "exclusiveMinimum": 0.0,
                    "exclusiveMaximum": 1.0,
                    "description": "Stop once ‖r‖/‖b‖ falls below this, in (0, 1)."
                },
                {
                    "const": "auto",
                    "description": format!(
                        "The operators' relative truncation error at the case's wavenumber \
                         and this dp, times {AUTO_TOLERANCE_FACTOR:e}, within {:e} ..= {:e}.",
                        AUTO_TOLERANCE_BOUNDS.0, AUTO_TOLERANCE_BOUNDS.1
                    )
                }
            ]
        })
    }
}

/// Where a worker's SPH buffers stay during the solver's set-up.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Residence {
    #[default]
    Device,
    Host,
}

/// Who computes the AMG set-up's sparse products on the GPU.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SpGemm {
    #[default]
    Hypre,
    Cusparse,
}

/// How hypre receives the matrix on the device.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Assembly {
    Ij,
    #[default]
    Direct,
    InPlace,
}

impl GradientCorrection {
    /// The profile's name of this set (`none`, `lattice`, `fourth_order`), as it is
    /// serialised.
    pub fn name(self) -> &'static str {
        match self {
            GradientCorrection::None => "none",
            GradientCorrection::Lattice => "lattice",
            GradientCorrection::FourthOrder => "fourth_order",
        }
    }
}

/// GMRES's initial guess (`solver.initial_guess`).
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum InitialGuess {
    /// The last step's pressure.
    #[default]
    Previous,
    /// 2pⁿ − pⁿ⁻¹: exact for a pressure linear in time.
    Linear,
    /// 3pⁿ − 3pⁿ⁻¹ + pⁿ⁻²: exact for a pressure quadratic in time.
    Quadratic,
}

impl InitialGuess {
    /// The solutions before this one the guess is made from, beyond the last.
    pub fn order(self) -> usize {
        match self {
            InitialGuess::Previous => 0,
            InitialGuess::Linear => 1,
            InitialGuess::Quadratic => 2,
        }
    }

    /// The profile's name of this guess, as it is serialised.
    pub fn name(self) -> &'static str {
        match self {
            InitialGuess::Previous => "previous",
            InitialGuess::Linear => "linear",
            InitialGuess::Quadratic => "quadratic",
        }
    }
}

/// When the exported PPE is freed.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum FreeExported {
    #[default]
    BeforeSetup,
    AfterSetup,
}

/// Where the PPE solve runs.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum SolverLocation {
    #[default]
    Host,
    Device,
}

fn restart_default() -> u32 {
    30
}
fn tol_default() -> Tolerance {
    Tolerance::Relative(1e-12)
}
fn maxit_default() -> u32 {
    500
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            restart: restart_default(),
            tolerance: tol_default(),
            max_iterations: maxit_default(),
            fixed_iterations: None,
            initial_guess: InitialGuess::default(),
            amg: AmgOptions::default(),
            location: None,
            assembly: Assembly::default(),
            free_exported: FreeExported::default(),
            spgemm: SpGemm::default(),
            galerkin_row_blocks: 0,
            sph_state_during_setup: Residence::default(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AmgOptions {
    /// Coarsening; absent: `falgout` on the host, `pmis` on the device (the one of these
    /// that hypre runs on a GPU).
    #[serde(default)]
    pub coarsening: Option<Coarsening>,
    /// Interpolation; absent: `classical` on the host, `extended_i` on the device.
    #[serde(default)]
    pub interpolation: Option<Interpolation>,
    /// Smoother; absent: `symmetric_hybrid_gauss_seidel` on the host, `l1_jacobi` on the
    /// device.
    #[serde(default)]
    pub smoother: Option<Smoother>,
    /// Smoother sweeps on each level, up and down, 1 ..= [`MAX_SWEEPS`].
    #[serde(default = "one_u32")]
    pub sweeps: u32,
    /// Most levels in the hierarchy, 2 ..= [`MAX_LEVELS`].
    #[serde(default = "levels_default")]
    pub max_levels: u32,
    /// Strength-of-connection threshold, in (0, 1); 0.25 suits 2D, 0.5 often 3D.
    #[serde(default = "theta_default")]
    pub strong_threshold: f64,
    /// Most interpolation entries a row (0: no limit), at most [`MAX_INTERP_ELEMENTS`].
    #[serde(default)]
    pub max_interp_elements: u32,
    /// Interpolation truncation, in [0, 1): a row's entries smaller in size than this
    /// fraction of its largest are dropped (hypre's `TruncFactor`); 0: none.
    #[serde(default)]
    pub trunc_factor: f64,
    /// Cycle shape.
    #[serde(default)]
    pub cycle: Cycle,
    /// Relaxation order: 0 lexicographic, 1 C points then F points; absent: hypre's
    /// default on the host, 0 on the device (the one for GPUs).
    #[serde(default)]
    pub relax_order: Option<u32>,
    /// Keep the transposes of the interpolation operators; absent: hypre's default on the
    /// host (not kept), kept on the device. `false` on the GPU makes hypre
    /// transpose each level's P for every restriction: the same answers, a slower solve
    /// (1.5–3.1× the wall time of the GPU sweep's points up to 165,649 particles) and no lower peak.
    #[serde(default)]
    pub keep_transpose: Option<bool>,
    /// Levels coarsened aggressively, from the finest (hypre's `AggNumLevels`); 0: none; at
    /// most `max_levels`.
    /// Fewer and smaller coarse levels: less memory in the set-up and the hierarchy, often
    /// more iterations.
    #[serde(default)]
    pub aggressive_levels: u32,
    /// Interpolation on the aggressively coarsened levels (hypre's `AggInterpType`);
    /// absent: `multipass` on the host, `two_stage_extended_mm` on the device.
    #[serde(default)]
    pub aggressive_interpolation: Option<AggressiveInterpolation>,
    /// Print hypre's set-up statistics once (every level's rows and nonzeros, the
    /// operator and grid complexities: hypre's print level 1) to standard output.
    #[serde(default)]
    pub print_statistics: bool,
}

impl SolverOptions {
    /// The relative tolerance the solves are held to: None where the iterations are fixed
    /// or the tolerance is an unresolved "auto".
    pub fn enforced_tolerance(&self) -> Option<f64> {
        match self.fixed_iterations {
            Some(_) => None,
            None => self.tolerance.relative(),
        }
    }

    /// Where the solve runs: as the profile says or a run resolved it, else the host.
    pub fn location(&self) -> SolverLocation {
        self.location.unwrap_or_default()
    }
}

impl AmgOptions {
    /// The options a solve at `at` uses: each one the profile leaves out takes that
    /// location's default (the field docs say which).
    pub fn resolved(&self, at: SolverLocation) -> AmgOptions {
        let device = at == SolverLocation::Device;
        let (c, i, sm, ai) = if device {
            (
                Coarsening::Pmis,
                Interpolation::ExtendedI,
                Smoother::L1Jacobi,
                AggressiveInterpolation::TwoStageExtendedMm,
            )
        } else {
            (
                Coarsening::Falgout,
                Interpolation::Classical,
                Smoother::SymmetricHybridGaussSeidel,
                AggressiveInterpolation::Multipass,
            )
        };
        AmgOptions {
            coarsening: self.coarsening.or(Some(c)),
            interpolation: self.interpolation.or(Some(i)),
            smoother: self.smoother.or(Some(sm)),
            relax_order: self.relax_order.or(device.then_some(0)),
            keep_transpose: self.keep_transpose.or(device.then_some(true)),
            aggressive_interpolation: self.aggressive_interpolation.or(Some(ai)),
            ..self.clone()
        }
    }

    /// The coarsening, resolved or the host's default.
    pub fn coarsening(&self) -> Coarsening {
        self.coarsening.unwrap_or_default()
    }
    pub fn interpolation(&self) -> Interpolation {
        self.interpolation.unwrap_or_default()
    }
    pub fn smoother(&self) -> Smoother {
        self.smoother.unwrap_or_default()
    }
    pub fn aggressive_interpolation(&self) -> AggressiveInterpolation {
        self.aggressive_interpolation.unwrap_or_default()
    }
}

/// BoomerAMG interpolation on aggressively coarsened levels (hypre's `AggInterpType`).
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AggressiveInterpolation {
    /// Multipass (4), hypre's default; CPU only.
    #[default]
    Multipass,
    /// Two-stage extended+i (1); CPU only.
    TwoStageExtendedI,
    /// Two-stage extended from sparse products (5); runs on the GPU.
    TwoStageExtendedMm,
    /// Two-stage extended+e from sparse products (7); runs on the GPU.
    TwoStageExtendedEMm,
}

fn one_u32() -> u32 {
    1
}
fn levels_default() -> u32 {
    25
}
fn theta_default() -> f64 {
    0.25
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            coarsening: None,
            interpolation: None,
            smoother: None,
            sweeps: 1,
            max_levels: levels_default(),
            strong_threshold: theta_default(),
            max_interp_elements: 0,
            trunc_factor: 0.0,
            cycle: Cycle::default(),
            relax_order: None,
            keep_transpose: None,
            aggressive_levels: 0,
            aggressive_interpolation: None,
            print_statistics: false,
        }
    }
}

/// BoomerAMG coarsening (hypre's `CoarsenType`).
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Coarsening {
    /// Classical Ruge–Stüben with Falgout's parallel boundary treatment (6).
    #[default]
    Falgout,
    /// Classical Ruge–Stüben, third pass on boundaries (3).
    RugeStueben,
    /// Parallel modified independent set (8).
    Pmis,
    /// Hybrid Ruge–Stüben + PMIS (10).
    Hmis,
}

/// BoomerAMG interpolation (hypre's `InterpType`).
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Modified classical (0).
    #[default]
    Classical,
    /// Extended+i (6).
    ExtendedI,
    /// Extended (14).
    Extended,
    /// Extended+i in matrix-matrix form (17), built from sparse products on the GPU.
    MmExtendedI,
}

/// BoomerAMG smoother (hypre's `RelaxType`).
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Smoother {
    /// Hybrid Gauss–Seidel / Jacobi, symmetric (6).
    #[default]
    SymmetricHybridGaussSeidel,
    /// Hybrid Gauss–Seidel / Jacobi, forward (3).
    HybridGaussSeidel,
    /// ℓ1 Gauss–Seidel (8).
    L1GaussSeidel,
    /// ℓ1 Jacobi (18).
    L1Jacobi,
    /// Weighted Jacobi (0).
    Jacobi,
    /// Two-stage Gauss–Seidel (11): the lower-triangular solve of each rank's block
    /// replaced by one Jacobi–Richardson correction, sparse products only (runs on a
    /// GPU).
    TwoStageGaussSeidel,
    /// Two-stage Gauss–Seidel with a second correction (12; runs on a GPU).
    TwoStageGaussSeidelTwice,
    /// Chebyshev polynomial of order 2 on the upper 30 % of the spectrum (16; runs on a
    /// GPU).
    Chebyshev,
}

#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Cycle {
    #[default]
    V,
    W,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Write line profiles (`lines/*.csv`) at the end.
    #[serde(default = "yes")]
    pub lines: bool,
    /// Write every particle's final velocity and pressure (`fields.csv`, full precision).
    #[serde(default)]
    pub fields: bool,
    /// Write VTK files (`vtk/`, for ParaView) every this many steps (steps), and at the
    /// start and the end; absent: none.
    #[serde(default)]
    pub vtk_interval_steps: Option<u64>,
    /// Write `checkpoint.bin` every this many steps (steps), for `eisph run --resume`; a
    /// run stopped by a signal writes one too. Absent: only on a signal.
    #[serde(default)]
    pub checkpoint_interval_steps: Option<u64>,
    /// Also write `checkpoint.bin` once this much wall time (s) has passed since the last
    /// one, so that a job killed outright (SIGKILL, a lost node) loses at most about this
    /// much work; 0: none of these. Default 600.
    #[serde(default = "ten_minutes")]
    pub checkpoint_interval_seconds: f64,
    /// Checkpoints kept, 1 ..= 1000: `checkpoint.bin` (the newest) and the
    /// `checkpoint-<step>.bin` before it; default 2.
    #[serde(default = "two_u32")]
    pub checkpoints_kept: u32,
    /// Show a progress bar on a terminal.
    #[serde(default)]
    pub progress: ProgressMode,
    /// Keep a copy of each step's starting velocity and pressure ((D + 1) doubles a
    /// particle, on the device for CUDA), so that a run that blows up or whose solve fails
    /// writes the last good state to `last-good.bin`; default true.
    #[serde(default = "yes")]
    pub keep_last_good: bool,
}

fn yes() -> bool {
    true
}
fn two_u32() -> u32 {
    2
}
fn ten_minutes() -> f64 {
    600.0
}

impl Default for Output {
    fn default() -> Self {
        Output {
            lines: true,
            fields: false,
            vtk_interval_steps: None,
            checkpoint_interval_steps: None,
            checkpoint_interval_seconds: ten_minutes(),
            checkpoints_kept: 2,
            progress: ProgressMode::Auto,
            keep_last_good: true,
        }
    }
}

#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ProgressMode {
    /// A bar on a terminal, nothing otherwise.
    #[default]
    Auto,
    Never,
}

impl Profile {
    /// The reference velocity u_ref: the lid speed of a cavity, 1 for the analytic flows.
    pub fn u_ref(&self) -> f64 {
        match self.case {
            Case::LidDrivenCavity { lid_speed, .. } => lid_speed,
            Case::TaylorGreen { .. } | Case::Antuono { .. } => 1.0,
        }
    }

    /// Kinematic viscosity ν = u_ref L_ref / Re.
    pub fn viscosity(&self) -> f64 {
        self.u_ref() * self.domain.length[0] / self.fluid.reynolds
    }

    /// Smoothing length h.
    pub fn h(&self) -> f64 {
        self.particles.h_over_dp * self.particles.dp
    }

    /// Dummy layers used: given, or the fewest with layers·dp ≥ 2h.
    pub fn dummy_layers(&self) -> usize {
        self.particles.dummy_layers.unwrap_or_else(|| {
            let need = 2.0 * self.particles.h_over_dp;
            (need - 1e-9).ceil().max(1.0) as usize
        })
    }

    /// The blow-up bound on |u|: `time.max_velocity`, or 5 u_ref.
    pub fn max_velocity(&self) -> f64 {
        self.time.max_velocity.unwrap_or(5.0 * self.u_ref())
    }

    /// Particles of the lattice, counted in floating point (so that any profile, however
    /// absurd, gives a number rather than an overflow): Π (L_a/dp + 1 + 2 m).
    pub fn particle_count(&self) -> f64 {
        let m = self.dummy_layers() as f64;
        self.domain
            .length
            .iter()
            .map(|l| (l / self.particles.dp).round() + 1.0 + 2.0 * m)
            .product()
    }

    /// The time step at the flow's own speed u_ref (the run takes u_max from the field
    /// each step): [`Profile::dt_at_speed`] of u_ref.
    pub fn nominal_dt(&self) -> f64 {
        self.dt_at_speed(self.u_ref())
    }

    /// The time step at the speed `umax`, min(dp/(C umax), C_ν dp²/ν) (the viscous limit
    /// alone where `umax` is 0), before the steps left are made equal.
    pub fn dt_at_speed(&self, umax: f64) -> f64 {
        let dp = self.particles.dp;
        let viscous = self.time.viscous_dt_factor * dp * dp / self.viscosity();
        if umax > 0.0 {
            viscous.min(dp / (self.time.dt_factor * umax))
        } else {
            viscous
        }
    }

    /// Lattice cells per axis, L/dp (checked to be whole by [`check`]).
    pub fn cells(&self) -> Vec<usize> {
        self.domain
            .length
            .iter()
            .map(|l| (l / self.particles.dp).round() as usize)
            .collect()
    }
}

/// A profile's fingerprint: xxh3-64 (hex) of its canonical JSON (the form `profile.json`
/// holds). `metrics.json` carries it, so that a reader can tell the run of one profile
/// from another's.
pub fn fingerprint(p: &Profile) -> String {
    // A Profile is plain data: serialising it cannot fail.
    let j = serde_json::to_string(p).unwrap_or_default();
    format!("{:016x}", xxhash_rust::xxh3::xxh3_64(j.as_bytes()))
}

/// Parse a profile from JSON text, keeping the field path on error; then check it. The
/// text must be one JSON object and nothing after it (a second object, an "override",
/// would otherwise be dropped unseen).
pub fn parse(text: &str) -> Result<Profile, ProfileError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let profile: Profile = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        ProfileError::new(path, e.into_inner().to_string())
    })?;
    de.end().map_err(|e| {
        ProfileError::new(
            ".",
            format!("text after the profile's JSON object ({e}): a profile is one object"),
        )
    })?;
    check(&profile)?;
    Ok(profile)
}

/// Read, parse and check a profile file.
pub fn load(path: &Path) -> Result<Profile, ProfileError> {
    use std::io::Read;
    let cannot =
        |e: std::io::Error| ProfileError::new(".", format!("cannot read {}: {e}", path.display()));
    let f = std::fs::File::open(path).map_err(cannot)?;
    if f.metadata().map_err(cannot)?.is_dir() {
        return Err(ProfileError::new(
            ".",
            format!("{} is a folder, not a profile", path.display()),
        ));
    }
    // Read no more than a profile can be, so that a device or a huge file (/dev/zero, a
    // data file given by mistake) is refused instead of filling the memory.
    let mut bytes = Vec::new();
    f.take(MAX_PROFILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_PROFILE_BYTES {
        return Err(ProfileError::new(
            ".",
            format!(
                "{} holds more than {} KiB, more than any profile: is it the profile?",
                path.display(),
                MAX_PROFILE_BYTES / 1024
            ),
        ));
    }
    let text = String::from_utf8(bytes).map_err(|e| {
        ProfileError::new(".", format!("{} is not UTF-8 text: {e}", path.display()))
    })?;
    parse(&text)
}

/// The largest profile file read (bytes): a profile is a page of JSON.
pub const MAX_PROFILE_BYTES: u64 = 1 << 20;

#[cfg(test)]
mod tests {
    use super::*;

    /// The operator sets' names in studies and run names are their profile spellings.
    #[test]
    fn operator_set_names_are_the_serialised_ones() {
        for g in [
            GradientCorrection::None,
            GradientCorrection::Lattice,
            GradientCorrection::FourthOrder,
        ] {
            assert_eq!(serde_json::to_value(g).unwrap(), g.name());
        }
        for g in [
            InitialGuess::Previous,
            InitialGuess::Linear,
            InitialGuess::Quadratic,
        ] {
            assert_eq!(serde_json::to_value(g).unwrap(), g.name());
        }
        for s in [TimeScheme::Euler, TimeScheme::SspRk2, TimeScheme::SspRk3] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
    }

    /// Each scheme's stages, applied to du/dt = λu, reproduce e^{λΔt} to its order:
    /// E(v) = (1 + λΔt) v, u = keep·uⁿ + (1 − keep)·E(u), and the stage's end time is the
    /// time its state approximates (du/dt = 1: u = t).
    #[test]
    fn time_schemes_have_their_order_and_stage_times() {
        for (s, order) in [
            (TimeScheme::Euler, 1),
            (TimeScheme::SspRk2, 2),
            (TimeScheme::SspRk3, 3),
        ] {
            let z: f64 = 1e-2;
            let mut u = 1.0;
            let mut clock = 0.0; // du/dt = 1 from u = 0: u is the time of the state
            for st in s.stages() {
                assert!((clock - st.start).abs() < 1e-15, "{s:?}: start {clock}");
                u = st.keep + (1.0 - st.keep) * (1.0 + z) * u;
                clock = st.keep * 0.0 + (1.0 - st.keep) * (clock + 1.0);
                assert!((clock - st.end).abs() < 1e-15, "{s:?}: end {clock}");
            }
            let err = (u - z.exp()).abs();
            let next = z.powi(order + 1);
            assert!(
                err < next && err > 0.01 * next,
                "{s:?}: {err} vs z^{}",
                order + 1
            );
            assert_eq!(s.stages().last().unwrap().end, 1.0);
        }
    }

    /// `solver.tolerance` reads a number or "auto" and writes them back the same way.
    #[test]
    fn a_tolerance_is_a_number_or_auto() {
        for (text, t) in [
            ("1e-8", Tolerance::Relative(1e-8)),
            ("1", Tolerance::Relative(1.0)),
            ("\"auto\"", Tolerance::Auto),
        ] {
            assert_eq!(serde_json::from_str::<Tolerance>(text).unwrap(), t);
            let back = serde_json::to_string(&t).unwrap();
            assert_eq!(serde_json::from_str::<Tolerance>(&back).unwrap(), t);
            assert_eq!(t.to_string().parse::<Tolerance>(), Ok(t));
        }
        for bad in ["\"Auto\"", "null", "[1e-6]", "true"] {
            let e = serde_json::from_str::<Tolerance>(bad)
                .unwrap_err()
                .to_string();
            assert!(e.contains("\"auto\""), "{bad}: {e}");
        }
        assert!("fast".parse::<Tolerance>().is_err());
        assert_eq!(Tolerance::Auto.relative(), None);
    }
}
