//! A blow-up, seen early: the test the coordinator makes of max |u| at the start of every
//! step, and the advice it gives with the last good state.

use crate::error::RunError;
use crate::output;
use crate::profile::Profile;

/// Why max |u| = `umax` at the start of a step is a blow-up, if it is: non-finite, above
/// the profile's bound, or grown by more than `time.max_speed_growth` in one step (from
/// `before`, the start of the previous step) once above the flow's own speed.
pub fn blown_up(p: &Profile, umax: f64, before: Option<f64>) -> Option<String> {
    if !umax.is_finite() {
        return Some("a non-finite velocity".into());
    }
    let bound = p.max_velocity();
    if umax > bound {
        return Some(format!(
            "max |u| = {umax:.4e} passed time.max_velocity = {bound}"
        ));
    }
    let growth = p.time.max_speed_growth;
    match before {
        Some(u0) if umax > p.u_ref() && umax > growth * u0 => Some(format!(
            "max |u| grew from {u0:.4e} to {umax:.4e} in one step (× {:.3}, more than \
             time.max_speed_growth = {growth})",
            umax / u0
        )),
        _ => None,
    }
}

/// Below this max |u| (in u_ref) a flow's speed is rounding, and its rise no sign of
/// growth.
pub const RISE_FLOOR: f64 = 1e-9;
/// The state at a step's start is kept as the last good one while max |u| is within this
/// fraction above its lowest value so far (a flow without forcing), or within this
/// fraction above u_ref (a forced one, whose speed the lid or the force sets).
pub const KEEP_SLACK: f64 = 1e-3;
/// ... for a forced flow: max |u| up to this many u_ref.
pub const FORCED_KEEP: f64 = 1.05;

/// max |u| over a run, for the tests that see growth before it is large and for the
/// choice of the state kept as the last good one: the state from before growth began.
#[derive(Debug, Clone, Copy)]
pub struct Speeds {
    /// No forcing: the speed may only fall.
    unforced: bool,
    /// The lowest max |u| so far, and its step.
    min: f64,
    min_step: u64,
}

impl Speeds {
    pub fn new(p: &Profile) -> Self {
        use crate::profile::Case;
        Speeds {
            unforced: matches!(p.case, Case::TaylorGreen { .. } | Case::Antuono { .. })
                && p.fluid.body_force.is_none(),
            min: f64::INFINITY,
            min_step: 0,
        }
    }

    /// Whether the state at the start of `step`, with max |u| = `umax`, is one to keep as
    /// the last good state: not yet grown (above).
    pub fn keep(&self, p: &Profile, umax: f64) -> bool {
        umax.is_finite()
            && if self.unforced {
                umax <= self.min.min(umax) * (1.0 + KEEP_SLACK) || self.min.is_infinite()
            } else {
                umax <= FORCED_KEEP * p.u_ref()
            }
    }

    /// Why `umax` at the start of `step` shows growth in a flow without forcing, if it
    /// does: risen past `time.max_speed_rise` over the lowest max |u| so far.
    pub fn rose(&self, p: &Profile, umax: f64) -> Option<String> {
        let rise = p.time.max_speed_rise;
        (self.unforced && umax > RISE_FLOOR * p.u_ref() && umax > rise * self.min).then(|| {
            format!(
                "max |u| rose from {:.4e} (its lowest, at step {}) to {umax:.4e} (× {:.3}, \
                 more than time.max_speed_rise = {rise}): a flow without forcing only slows \
                 down",
                self.min,
                self.min_step,
                umax / self.min
            )
        })
    }

    /// Take the start of `step` in.
    pub fn see(&mut self, umax: f64, step: u64) {
        if umax < self.min {
            self.min = umax;
            self.min_step = step;
        }
    }
}

/// What to change in the run directory's profile.json before resuming from the last good
/// state after `e`; `umax` is that state's max |u|, from which the failed step's Δt and
/// its viscous number ν Δt / dp² follow.
pub fn advice(p: &Profile, e: &RunError, dir: &std::path::Path, umax: f64) -> String {
    use crate::solver::SolverError;
    let c = p.time.dt_factor;
    let profile = dir.join("profile.json");
    let dp = p.particles.dp;
    let cv = p.time.viscous_dt_factor;
    let viscous = cv * dp * dp / p.viscosity();
    let advective = if umax > 0.0 {
        dp / (c * umax)
    } else {
        f64::INFINITY
    };
    // An instability has grown for some steps before it is caught: where the kept state's
    // max |u| is already off the flow's, an older periodic checkpoint is the better start.
    let older = if dir.join(output::checkpoint::FILE).exists() {
        format!(
            " (if its max |u| is already off the flow's, resume from the periodic \
             {} or an older checkpoint-<step>.bin instead)",
            output::checkpoint::FILE
        )
    } else {
        String::new()
    };
    let sigma = viscous.min(advective) * p.viscosity() / (dp * dp);
    // Above the explicit viscous step's bound (1/8, the default C_ν) the viscous term may
    // be what failed: lower C_ν too.
    let viscous_too = if sigma > 0.125 {
        format!(
            ", and lower time.viscous_dt_factor (now {cv}, the bound of ν Δt/dp², which was \
             {sigma:.3} in the failed step) to {}",
            (cv / 4.0).min(0.125)
        )
    } else {
        String::new()
    };
    let dt = format!(
        "Δt = dp/(C u_max) with C = time.dt_factor = {c}: raise it (to {} for a quarter of \
         the step){viscous_too} in {}{older}",
        4.0 * c,
        profile.display()
    );
    match e {
        RunError::Solver(SolverError::NotConverged { .. }) => format!(
            "the solve did not converge: raise solver.max_iterations (now {}) or \
             solver.tolerance (now {}) in {}, or, if the velocity was growing, shorten \
             the step: {dt}",
            p.solver.max_iterations,
            p.solver.tolerance,
            profile.display()
        ),
        _ => dt,
    }
}
