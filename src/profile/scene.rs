//! The scene of a profile: the case, the domain, the particles and the fluid.

#[cfg(doc)]
use super::MAX_DUMMY_LAYERS;
use serde::{Deserialize, Serialize};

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
        /// How the uniform lid's singular top corners are treated (2D).
        #[serde(default)]
        corners: CornerTreatment,
    },
    /// 2D manufactured flow in the unit square (Roache; Salari & Knupp), for the order of
    /// the whole method, walls and corners included: the stream function
    /// ψ = a(t) S(x) S(y) / (4π) with S(z) = sin²(πz) + sin³(πz), so u = ψ_y, v = −ψ_x
    /// vanish on the walls while the wall-normal second derivative of the tangential
    /// velocity does not (S'''(0) = 6π³: a field odd about the walls would be reproduced
    /// by eq. 11's mirror exactly and hide its error); p = ρ a(t)² cos(πx) sin(πy), with
    /// a(t) = 1 + ½ sin(2πt/T), held by the body force that makes it an exact solution of
    /// the Navier–Stokes equations; Neumann pressure walls (pin one particle), errors
    /// against the exact field.
    Manufactured {
        /// Period T of the amplitude a(t) (L_ref/u_ref), > 0.
        #[serde(default = "one_f64")]
        period: f64,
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

/// `case.corners` of the lid-driven cavity.
#[derive(
    Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum CornerTreatment {
    /// The lattice resolves the corners as it can: the walls' velocity jumps from U to 0
    /// at each top corner, where p ~ 1/r.
    #[default]
    Discretised,
    /// The corners' leading singular part, the Stokes flow of a sliding wall meeting a wall
    /// at rest (u ~ r⁰, p ~ 1/r; Botella & Peyret 1998), is known in closed form and
    /// subtracted: the particles carry u − u_s, whose wall values are continuous, the
    /// momentum equation gains the convection of and by u_s, and every output (lines,
    /// fields, VTK, probes) is the sum again (the pressure pin holds p − p_s, so the
    /// whole pressure there is p_s's). 2D, uniform lid, CPU backend. Its steady
    /// state does not carry the corner pressure's O(1/Δt) source that makes the
    /// discretised corners' answer depend on `time.dt_factor`.
    Subtracted,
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
