//! `eisph plan PROFILE --target …`: the cheapest setting that meets an accuracy target,
//! or the most accurate within a wall-time or memory budget.
//!
//! From a sweep (`--from DIR`, or one it runs itself into `OUT/sweep` over coarse
//! spacings), each group of points that differ only in spacing — one operator set, time
//! scheme, C, tolerance, h/dp and backend — gets two models:
//! - its error against dp, a power law c dp^p through its two finest spacings, the order
//!   no higher than the set's formal one (4 for `fourth_order`, else 2);
//! - its cost ([`Cost`]): particles from the lattice's D-th power law, steps from a power
//!   law in dp, the main loop as particle-steps times a cost per particle-step that may
//!   grow slowly with N, the set-up and output linear in N, peak memory linear in N — all
//!   as the sweep measured them on this machine and backend.
//!
//! A target gives each group its spacing, rounded to the next finer one that divides the
//! domain:
//! - `error=E`: the sweep's error (relative L2 against the exact solution, or the cavity's
//!   max |u − reference|) at most E / [`SAFETY`];
//! - `gci:OUTPUT=E`: the grid convergence index of a named output (metrics.json
//!   `outputs`, e.g. `u_min`, `kinetic_energy`) at most E / [`SAFETY`], from Richardson's
//!   fit of the output's values, f ≈ f₀ + c dp^p, GCI ≈ 1.25 |c| dp^p;
//! - `wall=S` / `memory=GIB`: the finest spacing whose predicted wall time / peak memory
//!   fits, and of those groups the one with the smallest predicted error.
//!
//! For an accuracy target, the three cheapest candidates whose spacing lies far below
//! their group's finest run get a calibration run at twice their spacing
//! ([`calibrations`]), and the plan is made again, up to three rounds, so that the chosen
//! setting's error and cost are extrapolated by a factor of two at most. The chosen one
//! and the next two are printed, the chosen profile written. Predictions more than
//! [`MAX_EXTRAPOLATION`] times finer than a group's finest run, past the wall-time or
//! memory limits, or from a group whose error does not fall with dp, are not made: where
//! no group remains, the target cannot be met and the message says why (exit 2).

mod choose;
mod fit;
mod table;

pub use choose::{
    Candidate, Limits, MAX_EXTRAPOLATION, Plan, SAFETY, Target, calibrations, meets, plan,
    profile_of,
};
pub use fit::{Cost, linear_fit, power_fit};
pub use table::{describe, markdown, write};
