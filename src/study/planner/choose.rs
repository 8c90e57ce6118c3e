//! The choice: targets, each group's candidate for a target, the ranking, the
//! calibration runs it asks for, and the chosen candidate's profile.

use super::fit::{Cost, power_fit};
use crate::error::RunError;
use crate::profile::{GradientCorrection, Profile, TimeScheme, Tolerance};
use crate::study::sweep::{Point, Sweep};
use serde::{Deserialize, Serialize};

/// An accuracy target is planned for target / SAFETY: the error laws are fitted to runs
/// coarser than the chosen one, and an order that falls with refinement (a time error
/// taking over) would otherwise leave the run just short of its target.
pub const SAFETY: f64 = 1.2;

/// The finest a prediction may go past a group's finest swept spacing (dp ratio).
pub const MAX_EXTRAPOLATION: f64 = 8.0;

/// What the plan must meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Target {
    /// The sweep's error measure at most this.
    Error(f64),
    /// The GCI of a named output at most this (the output's units).
    Gci { output: String, value: f64 },
    /// The most accurate setting within this wall time (s).
    WallSeconds(f64),
    /// The most accurate setting within this peak memory (GiB).
    MemoryGib(f64),
}

impl std::str::FromStr for Target {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, v) = s.split_once('=').ok_or_else(|| {
            format!("{s:?}: expected KIND=VALUE (error=1e-4, gci:u_min=1e-3, wall=600, memory=4)")
        })?;
        let x: f64 = v
            .parse()
            .map_err(|_| format!("{s:?}: {v:?} is not a number"))?;
        if !(x.is_finite() && x > 0.0) {
            return Err(format!("{s:?}: the value must be a positive number"));
        }
        match k {
            "error" => Ok(Target::Error(x)),
            "wall" => Ok(Target::WallSeconds(x)),
            "memory" => Ok(Target::MemoryGib(x)),
            _ => match k.strip_prefix("gci:") {
                Some(o) if !o.is_empty() => Ok(Target::Gci {
                    output: o.to_string(),
                    value: x,
                }),
                _ => Err(format!(
                    "{s:?}: unknown target {k:?} (error, gci:OUTPUT, wall, memory)"
                )),
            },
        }
    }
}

/// One group's fits and what it predicts for the target.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Candidate {
    pub operators: String,
    /// `operators.wall_closure` (None: the profile's).
    #[serde(default)]
    pub wall_closure: Option<String>,
    pub scheme: String,
    /// `time.dt_factor` C (None: the profile's).
    pub dt_factor: Option<f64>,
    pub tolerance: String,
    pub h_over_dp: f64,
    pub backend: String,
    /// Partitions (MPI ranks) of the group's runs.
    #[serde(default = "one")]
    pub partitions: usize,
    /// error ≈ c dp^p (or the output's GCI, for a gci target).
    pub error_fit: (f64, f64),
    /// The cost model fitted to the group's runs.
    pub cost: Option<Cost>,
    pub finest_swept_dp: f64,
    /// The spacing chosen for the target.
    pub dp: f64,
    pub predicted_error: f64,
    pub predicted_wall_seconds: f64,
    pub predicted_memory_bytes: Option<f64>,
    /// Why the group cannot meet the target, if it cannot.
    pub refused: Option<String>,
}

fn one() -> usize {
    1
}

/// The plan: the target, every group's candidate, the chosen profile.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    pub profile: String,
    pub target: Target,
    pub candidates: Vec<Candidate>,
    pub chosen: Option<usize>,
}

/// Whether spacing `dp` lies more than [`MAX_EXTRAPOLATION`] times below `finest`.
fn past_extrapolation(dp: f64, finest: f64) -> bool {
    dp < finest / MAX_EXTRAPOLATION * (1.0 - 1e-9)
}

impl Candidate {
    /// Refused only because its spacing lies more than [`MAX_EXTRAPOLATION`] times below
    /// the group's finest run (the first refusal [`plan`] checks once it has a spacing):
    /// a run nearer it may bring it within reach.
    pub fn too_far(&self) -> bool {
        self.refused.is_some() && past_extrapolation(self.dp, self.finest_swept_dp)
    }

    /// The backend to launch it on: what its group's runs ran on.
    pub fn backend_choice(&self) -> crate::backend::BackendChoice {
        if self.backend.starts_with("cuda") {
            crate::backend::BackendChoice::Cuda
        } else {
            crate::backend::BackendChoice::Cpu
        }
    }
}

/// The finest spacing ≤ dp that divides every domain length: L0/n, n = ⌈L0/dp⌉ or more.
fn lattice_dp(p: &Profile, dp: f64) -> f64 {
    let l0 = p.domain.length.iter().copied().fold(f64::MAX, f64::min);
    let mut n = (l0 / dp - 1e-9).ceil().max(1.0);
    for _ in 0..10_000 {
        let d = l0 / n;
        if p.domain
            .length
            .iter()
            .all(|l| ((l / d) - (l / d).round()).abs() < 1e-6)
        {
            return d;
        }
        n += 1.0;
    }
    l0 / n
}

/// Whether two points share every setting but the spacing and C: operators, wall
/// closure, scheme, tolerance, h/dp, backend and partitions (the cost fit's pool).
fn same_but_c(s: &Sweep, a: &Point, b: &Point) -> bool {
    a.operators == b.operators
        && a.wall_closure == b.wall_closure
        && a.scheme == b.scheme
        && a.tolerance == b.tolerance
        && a.h_over_dp == b.h_over_dp
        && a.backend == b.backend
        && a.partitions_in(s) == b.partitions_in(s)
}

/// The points of one group: same settings as [`same_but_c`], and the same C.
fn groups(s: &Sweep) -> Vec<Vec<&Point>> {
    let mut g: Vec<Vec<&Point>> = Vec::new();
    for p in s.points.iter().filter(|p| p.status == "completed") {
        let same = |q: &&Point| same_but_c(s, q, p) && q.dt_factor == p.dt_factor;
        match g.iter_mut().find(|v| same(&v[0])) {
            Some(v) => v.push(p),
            None => g.push(vec![p]),
        }
    }
    for v in &mut g {
        v.sort_by(|a, b| a.dp.total_cmp(&b.dp));
    }
    g
}

/// The error law of a group for the target: (c, p) with error ≈ c dp^p.
fn error_law(pts: &[&Point], target: &Target) -> Result<(f64, f64), String> {
    match target {
        Target::Gci { output, .. } => {
            let levels: Vec<crate::richardson::Level> = pts
                .iter()
                .filter_map(|p| {
                    Some(crate::richardson::Level {
                        h: p.dp,
                        f: *p.outputs.get(output)?,
                    })
                })
                .collect();
            if levels.len() < 3 {
                return Err(format!(
                    "{} of its runs report `{output}`: a GCI needs three",
                    levels.len()
                ));
            }
            let formal = if pts[0].operators == "fourth_order" {
                4.0
            } else {
                2.0
            };
            let e = crate::richardson::estimate(&levels, formal)?;
            if e.observed_order.is_none() {
                return Err(format!(
                    "`{output}` converges {:?} over the swept spacings: no order to plan with",
                    e.convergence
                ));
            }
            // f ≈ f₀ + c h^p, |f − f₀| = |c| h^p at the finest: GCI(h) ≈ F_s |c| h^p.
            let c = e.error() / e.h.powf(e.order);
            Ok((1.25 * c, e.order))
        }
        _ => {
            let pts_formal_fourth = pts[0].operators == "fourth_order";
            // The two finest spacings: the coarse ones are often short of the asymptotic
            // range, and the calibration runs (see [`calibrations`]) sit near the target.
            let pts: Vec<(f64, f64)> = pts
                .iter()
                .filter_map(|p| Some((p.dp, p.velocity_error?)))
                .take(2)
                .collect();
            // The order no higher than the set's formal one: a higher observed order is a
            // coincidence of the spacings (as in the GCI), and extrapolating with it plans
            // too coarse a run.
            let formal = if pts_formal_fourth { 4.0 } else { 2.0 };
            let (c, p) = power_fit(&pts).ok_or("fewer than two spacings with an error")?;
            if p <= formal {
                return Ok((c, p));
            }
            let (h, e) = pts[0];
            Ok((e / h.powf(formal), formal))
        }
    }
}

/// The plan from a sweep.
pub fn plan(p: &Profile, s: &Sweep, target: &Target, limits: &Limits) -> Plan {
    let mut candidates = Vec::new();
    for g in groups(s) {
        let first = g[0];
        let finest = first.dp;
        let pool: Vec<&Point> = s
            .points
            .iter()
            .filter(|q| q.status == "completed" && same_but_c(s, q, first))
            .collect();
        let cost = Cost::fit(&g, &pool, p.dimensions as u32);
        let mut c = Candidate {
            operators: first.operators.clone(),
            wall_closure: first.wall_closure.clone(),
            scheme: first.scheme.clone(),
            dt_factor: first.dt_factor,
            tolerance: first.tolerance.to_string(),
            h_over_dp: first.h_over_dp,
            backend: first.backend.clone(),
            partitions: first.partitions_in(s),
            error_fit: (f64::NAN, f64::NAN),
            cost,
            finest_swept_dp: finest,
            dp: f64::NAN,
            predicted_error: f64::NAN,
            predicted_wall_seconds: f64::NAN,
            predicted_memory_bytes: None,
            refused: None,
        };
        let Some(cost) = cost.filter(|_| g.len() >= 2) else {
            c.refused = Some("fewer than two completed spacings".into());
            candidates.push(c);
            continue;
        };
        let (ce, pe) = match error_law(&g, target) {
            Ok(f) => f,
            Err(e) => {
                c.refused = Some(e);
                candidates.push(c);
                continue;
            }
        };
        c.error_fit = (ce, pe);
        if pe < 0.3 {
            c.refused = Some(format!(
                "its error does not fall with dp over the sweep (order {pe:.2})"
            ));
            candidates.push(c);
            continue;
        }
        let wall = |dp: f64| cost.wall_seconds(dp);
        let mem = |dp: f64| cost.memory_bytes(dp);
        let finest_allowed = finest / MAX_EXTRAPOLATION;
        let coarsest = p.domain.length.iter().copied().fold(f64::MAX, f64::min) / 4.0;
        // The spacing the target asks of this group, before rounding to the lattice.
        let want = match target {
            Target::Error(e) | Target::Gci { value: e, .. } => (e / SAFETY / ce).powf(1.0 / pe),
            Target::WallSeconds(w) => match Cost::finest_within(wall, *w, finest_allowed, coarsest)
            {
                Some(d) => d,
                None => {
                    c.refused = Some(format!(
                        "even dp {coarsest} is predicted to take more than {w} s"
                    ));
                    candidates.push(c);
                    continue;
                }
            },
            Target::MemoryGib(gib) => match cost.memory {
                Some(_) => match Cost::finest_within(
                    |d| mem(d).unwrap_or(0.0),
                    gib * 1073741824.0,
                    finest_allowed,
                    coarsest,
                ) {
                    Some(d) => d,
                    None => {
                        c.refused = Some(format!(
                            "even dp {coarsest} is predicted to need more than {gib} GiB"
                        ));
                        candidates.push(c);
                        continue;
                    }
                },
                None => {
                    c.refused = Some("no peak memory measured".into());
                    candidates.push(c);
                    continue;
                }
            },
        };
        let budget = matches!(target, Target::WallSeconds(_) | Target::MemoryGib(_));
        // A budget takes the finest spacing that fits (rounded coarser); an accuracy target
        // the coarsest that meets it (rounded finer).
        let mut dp = if budget {
            let d = lattice_dp(p, want);
            if d < want * (1.0 - 1e-9) {
                // one step coarser: L0/(n − 1)
                let l0 = p.domain.length.iter().copied().fold(f64::MAX, f64::min);
                let n = (l0 / d).round();
                if n > 1.0 {
                    lattice_dp(p, l0 / (n - 1.0))
                } else {
                    d
                }
            } else {
                d
            }
        } else {
            lattice_dp(p, want)
        };
        if budget {
            dp = dp.max(finest_allowed);
        }
        c.dp = dp;
        c.predicted_error = ce * dp.powf(pe);
        c.predicted_wall_seconds = wall(dp);
        c.predicted_memory_bytes = mem(dp);
        if past_extrapolation(dp, finest) {
            c.refused = Some(format!(
                "needs dp {dp:.3e}, more than {MAX_EXTRAPOLATION}× finer than its finest swept \
                 spacing {finest}"
            ));
        } else if c.predicted_wall_seconds > limits.wall_seconds {
            c.refused = Some(format!(
                "predicted wall time {:.0} s exceeds the limit {:.0} s",
                c.predicted_wall_seconds, limits.wall_seconds
            ));
        } else if c
            .predicted_memory_bytes
            .is_some_and(|m| m > limits.memory_bytes)
        {
            c.refused = Some(format!(
                "predicted peak memory {:.2} GiB exceeds the limit {:.2} GiB",
                c.predicted_memory_bytes.unwrap_or(0.0) / 1073741824.0,
                limits.memory_bytes / 1073741824.0
            ));
        } else if budget && dp > coarsest * (1.0 + 1e-9) {
            c.refused = Some("the budget does not reach a spacing of four cells".into());
        }
        candidates.push(c);
    }
    // Rank: the cheapest (accuracy targets) or the most accurate (budgets) first.
    let budget = matches!(target, Target::WallSeconds(_) | Target::MemoryGib(_));
    candidates.sort_by(|a, b| {
        a.refused.is_some().cmp(&b.refused.is_some()).then_with(|| {
            if budget {
                a.predicted_error.total_cmp(&b.predicted_error)
            } else {
                a.predicted_wall_seconds
                    .total_cmp(&b.predicted_wall_seconds)
            }
        })
    });
    let chosen = candidates
        .first()
        .filter(|c| c.refused.is_none())
        .map(|_| 0);
    Plan {
        profile: p.name.clone(),
        target: target.clone(),
        candidates,
        chosen,
    }
}

/// The calibration runs an accuracy target's plan asks for: for each of the three
/// cheapest candidates (the chosen one and the next two) whose spacing lies more than 2.5
/// times finer than its group's finest swept one, a run at twice its spacing (rounded to
/// the lattice) — an eighth of the chosen run's cost in 2D, a sixteenth in 3D — so that
/// the final fit extrapolates by 2 at most. Where no candidate is left and some were
/// refused only as too far (coarse runs short of the asymptotic range understate the
/// order), the three cheapest of those within [`MAX_EXTRAPOLATION`]² of their finest run
/// (a target far past that is out of reach, not short of a run) get a run at half their
/// finest swept spacing, and the next round fits through it. Returns (candidate, spacing).
pub fn calibrations(p: &Profile, plan: &Plan) -> Vec<(usize, f64)> {
    if matches!(plan.target, Target::WallSeconds(_) | Target::MemoryGib(_)) {
        return Vec::new();
    }
    let near: Vec<(usize, f64)> = plan
        .candidates
        .iter()
        .enumerate()
        .take(3)
        .filter(|(_, c)| c.refused.is_none() && c.finest_swept_dp / c.dp > 2.5)
        .map(|(k, c)| (k, lattice_dp(p, 2.0 * c.dp)))
        .collect();
    if plan.chosen.is_some() {
        return near;
    }
    plan.candidates
        .iter()
        .enumerate()
        .filter(|(_, c)| c.too_far() && c.finest_swept_dp / c.dp <= MAX_EXTRAPOLATION.powi(2))
        .take(3)
        .map(|(k, c)| (k, lattice_dp(p, 0.5 * c.finest_swept_dp)))
        .collect()
}

/// Whether a run's point meets an accuracy target (budgets: whether it completed; a GCI
/// target: the plan cannot tell from one run, so completing is what counts).
pub fn meets(target: &Target, point: Option<&Point>) -> bool {
    let Some(p) = point.filter(|p| p.status == "completed") else {
        return false;
    };
    match target {
        Target::Error(e) => p.velocity_error.is_some_and(|v| v <= *e),
        Target::Gci { .. } | Target::WallSeconds(_) | Target::MemoryGib(_) => true,
    }
}

/// The limits a candidate must keep within.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub wall_seconds: f64,
    pub memory_bytes: f64,
}

/// The profile of a candidate.
pub fn profile_of(p: &Profile, c: &Candidate) -> Result<Profile, RunError> {
    let mut q = p.clone();
    q.name = format!("{}-plan", p.name);
    q.particles.dp = c.dp;
    q.particles.h_over_dp = c.h_over_dp;
    q.operators.gradient_correction = parse_name::<GradientCorrection>(&c.operators)?;
    if let Some(w) = &c.wall_closure {
        q.operators.wall_closure = parse_name::<crate::profile::WallClosure>(w)?;
    }
    q.time.scheme = parse_name::<TimeScheme>(&c.scheme)?;
    if let Some(f) = c.dt_factor {
        q.time.dt_factor = f;
    }
    q.solver.tolerance = c
        .tolerance
        .parse::<Tolerance>()
        .map_err(|e| RunError::Internal(format!("tolerance {}: {e}", c.tolerance)))?;
    // The written profile asks for the partitions chosen (run it under `mpirun -np N`).
    q.partitions = (c.partitions > 1).then_some(c.partitions);
    crate::profile::check(&q)?;
    Ok(q)
}

fn parse_name<T: serde::de::DeserializeOwned>(s: &str) -> Result<T, RunError> {
    serde_json::from_value(serde_json::Value::String(s.to_string()))
        .map_err(|e| RunError::Internal(format!("{s:?}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_or_say_why() {
        assert_eq!("error=1e-4".parse::<Target>(), Ok(Target::Error(1e-4)));
        assert_eq!(
            "gci:u_min=0.001".parse::<Target>(),
            Ok(Target::Gci {
                output: "u_min".into(),
                value: 1e-3
            })
        );
        assert_eq!("wall=600".parse::<Target>(), Ok(Target::WallSeconds(600.0)));
        assert_eq!("memory=2".parse::<Target>(), Ok(Target::MemoryGib(2.0)));
        for bad in [
            "error", "error=-1", "error=x", "speed=3", "gci:=1", "wall=inf",
        ] {
            assert!(bad.parse::<Target>().is_err(), "{bad}");
        }
    }

    fn candidate(dp: f64, finest: f64, too_far: bool) -> Candidate {
        Candidate {
            operators: "fourth_order".into(),
            wall_closure: None,
            scheme: "euler".into(),
            dt_factor: None,
            tolerance: "1e-8".into(),
            h_over_dp: 1.5,
            backend: "cpu".into(),
            partitions: 1,
            error_fit: (1.0, 1.0),
            cost: None,
            finest_swept_dp: finest,
            dp,
            predicted_error: 0.0,
            predicted_wall_seconds: 1.0,
            predicted_memory_bytes: None,
            refused: too_far.then(|| "too far".to_string()),
        }
    }

    /// Coarse runs short of the asymptotic range: a group refused only as too far gets a
    /// run at half its finest spacing when nothing else is left, unless the target lies
    /// past 64 times its finest run; a chosen candidate gets its usual run at twice its
    /// spacing.
    #[test]
    fn a_group_refused_as_too_far_gets_a_nearer_run_first() {
        let p = crate::profile::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("profiles/tgv2d.json"),
        )
        .unwrap();
        let l0 = p.domain.length[0];
        let mut plan = Plan {
            profile: p.name.clone(),
            target: Target::Error(1e-3),
            candidates: vec![
                candidate(l0 / 337.0, l0 / 32.0, true),
                candidate(l0 / 32.0 / 100.0, l0 / 32.0, true),
            ],
            chosen: None,
        };
        let cal = calibrations(&p, &plan);
        assert_eq!(cal.len(), 1, "{cal:?}");
        assert_eq!(cal[0].0, 0);
        assert!((cal[0].1 - l0 / 64.0).abs() < 1e-12, "{cal:?}");
        plan.candidates = vec![candidate(l0 / 100.0, l0 / 32.0, false)];
        plan.chosen = Some(0);
        let cal = calibrations(&p, &plan);
        assert_eq!(cal.len(), 1);
        assert!((cal[0].1 - l0 / 50.0).abs() < 1e-12, "{cal:?}");
    }
}
