//! The time stepping of a profile (`time`).

#[cfg(doc)]
use super::DEFAULT_STEP_LIMIT;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// End time (L_ref/u_ref), > 0.
    pub end_time: f64,
    /// C in Δt = dp / (C u_max) (dimensionless), > 0; 20 in the paper, 10 for its cavity.
    /// A steady state depends on it too, the projection being approximate: its error is
    /// of order Δt, on the uniform-lid cavity largest by its singular corners unless
    /// `case.corners = "subtracted"` (docs/validation/cavity-references).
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
    /// last stage). `consistent` needs an analytic case without a body force.
    /// `incremental` is its form for any flow (Kim & Moin 1985): u* = u_bc(t + Δt) +
    /// (Δt/ρ)∇pⁿ on every wall, ∇pⁿ the SPH gradient (eq. 4) of the last pressure at the
    /// wall particle, the dummies extrapolated from it; a flow started impulsively from
    /// rest (the cavity) skips the step after its first solve, whose pressure is the
    /// start's impulse, and the walls within one spacing of a jump in the wall velocity
    /// (the uniform lid's edges, where p is singular) keep u_bc; CPU backend. Default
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
    Incremental,
}

/// `time.scheme`.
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
