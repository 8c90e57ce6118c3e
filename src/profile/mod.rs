//! Run profiles: plain data read from JSON (`profiles/*.json`).
//!
//! Every field is documented with its unit; unknown fields are rejected; methods are named
//! enum variants. [`load`] parses with the field path kept on error, then [`check`] runs
//! the cross-field checks. Quantities are non-dimensional (paper §4): lengths in units of
//! L_ref, velocities of u_ref, times of L_ref/u_ref, density of ρ_ref.

mod bounds;
mod check;
mod check_case;
pub mod estimate;
mod method;
mod numbers;
mod output;
pub mod reference;
pub mod resolve;
mod scene;
mod solver;
mod time;

pub use check::check;
pub use method::*;
pub use output::*;
pub use scene::*;
pub use solver::*;
pub use time::*;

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
/// Most points of `output.probes`.
pub const MAX_PROBES: usize = 100;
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

impl Profile {
    /// The reference velocity u_ref: the lid speed of a cavity, 1 for the analytic flows.
    pub fn u_ref(&self) -> f64 {
        match self.case {
            Case::LidDrivenCavity { lid_speed, .. } => lid_speed,
            Case::TaylorGreen { .. } | Case::Antuono { .. } | Case::Manufactured { .. } => 1.0,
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

    /// A profile written and read back keeps every number to the bit (serde_json's
    /// `float_roundtrip`): the studies compare a child run's profile fingerprint with the
    /// one they wrote, and a spacing such as 1/101 read one ulp off made a completed run
    /// read as failed.
    #[test]
    fn numbers_survive_a_write_and_a_read() {
        for x in [
            1.0 / 101.0,
            1.0 / 3.0,
            0.1 + 0.2,
            1.0 / 197.0,
            std::f64::consts::PI / 7.0,
        ] {
            let back: f64 = serde_json::from_str(&serde_json::to_string(&x).unwrap()).unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{x}");
        }
    }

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
