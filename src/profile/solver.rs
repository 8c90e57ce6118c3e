//! The PPE solver of a profile (`solver`, `solver.amg`).

#[cfg(doc)]
use super::{
    MAX_INTERP_ELEMENTS, MAX_ITERATIONS, MAX_LEVELS, MAX_RESTART, MAX_ROW_BLOCKS, MAX_SWEEPS,
};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolverOptions {
    /// Krylov restart length of GMRES (vectors), 1 ..= [`MAX_RESTART`]; GMRES keeps this
    /// many vectors of the PPE's rows (the memory estimate counts them).
    #[serde(default = "restart_default")]
    pub restart: u32,
    /// GMRES's relative residual tolerance ‖r‖/‖b‖: a number in (0, 1), or `"auto"`:
    /// the operators' relative truncation error at the case's wavenumber and this dp
    /// (what `eisph check` prints; for the paper's operators the smaller of their plateau
    /// and the lattice set's), times [`AUTO_TOLERANCE_FACTOR`], within 1e-12 ..= 1e-5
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
                         and this dp (for the paper's operators the smaller of their plateau \
                         and the lattice set's), times {AUTO_TOLERANCE_FACTOR:e}, within {:e} ..= {:e}.",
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
