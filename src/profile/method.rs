//! The pressure's pin and the SPH operators of a profile (`pressure`, `operators`).

use serde::{Deserialize, Serialize};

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
    /// How the dummies close the walls: `mirror` (the paper's eq. 11–12: u_D = 2u_W − u_I,
    /// p_D − p_I = 2Δξ ρ g·n), or `quadratic`, `cubic` or `polynomial` (degree 4): dummy
    /// velocities extrapolated along the line through the wall particle by a polynomial
    /// of that degree, Dirichlet pressures too, the Neumann slope of the pressure from
    /// the wall's momentum balance ∇p = ρ(g + ν∇²u); CPU backend. With the incremental
    /// boundary data `quadratic` is stable, `cubic` (which extrapolates the data's pressure
    /// increment at degree 2) with the fourth-order operators, and `polynomial` is not; on
    /// the manufactured flow `cubic` converges at fourth order in velocity, on the uniform
    /// lid's cavity it is less accurate than `quadratic` (docs/validation). By the uniform
    /// lid's corners `cubic` and `polynomial` take the quadratic weights. A steady state
    /// with `quadratic` depends on the time step more than the mirror's where the corners
    /// are discretised: on the cavity it needs `time.dt_factor` 40 at least, or
    /// `case.corners = "subtracted"`, with which C = 10 is as accurate
    /// (docs/validation/cavity-references).
    #[serde(default)]
    pub wall_closure: WallClosure,
}

/// Points the polynomial wall closures keep along each dummy's line into the fluid,
/// beyond the wall particle (the highest degree's; a lower degree reads the first ones).
pub const WALL_LINE_POINTS: usize = 4;

/// `operators.wall_closure`.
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
#[value(rename_all = "snake_case")]
pub enum WallClosure {
    /// Eq. 11–12 of the paper: linear mirror extrapolation.
    #[default]
    Mirror,
    /// Degree-2 extrapolation along each dummy's line (u_D = 3u_W − 3u_1 + u_2), the
    /// Neumann slope from the wall's momentum balance.
    Quadratic,
    /// Degree 3 (u_D = 4u_W − 6u_1 + 4u_2 − u_3), the Neumann slope as `quadratic`'s;
    /// the incremental data's pressure increment (Δt/ρ)∇pⁿ extrapolated at degree 2.
    Cubic,
    /// Degree 4 (u_D = 5u_W − 10u_1 + 10u_2 − 5u_3 + u_4), the Neumann slope as
    /// `quadratic`'s.
    Polynomial,
}

impl WallClosure {
    /// The profile's name of this closure.
    pub fn name(self) -> &'static str {
        match self {
            WallClosure::Mirror => "mirror",
            WallClosure::Quadratic => "quadratic",
            WallClosure::Cubic => "cubic",
            WallClosure::Polynomial => "polynomial",
        }
    }

    /// Whether the dummies extrapolate along their lines (every closure but the mirror).
    pub fn uses_lines(self) -> bool {
        match self {
            WallClosure::Mirror => false,
            WallClosure::Quadratic | WallClosure::Cubic | WallClosure::Polynomial => true,
        }
    }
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
