//! The planner's models: power laws and linear fits by least squares, and a group's cost
//! model ([`Cost`]).

use crate::study::sweep::Point;
use serde::{Deserialize, Serialize};

/// y ≈ a x^b fitted by least squares in log–log; (a, b). None with fewer than two points
/// or one spacing.
pub fn power_fit(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let l: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if l.len() < 2 {
        return None;
    }
    let n = l.len() as f64;
    let (mx, my) = (
        l.iter().map(|p| p.0).sum::<f64>() / n,
        l.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = l.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx < 1e-12 {
        return None;
    }
    let b = l.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    Some(((my - b * mx).exp(), b))
}

/// A group's cost model, fitted to its runs (module doc of [`Cost::fit`]).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Cost {
    /// Particles N ≈ n_f (dp_f/dp)^D from the finest run.
    pub finest_dp: f64,
    pub finest_particles: f64,
    pub dimensions: u32,
    /// Steps ≈ s dp^e.
    pub steps: (f64, f64),
    /// Main-loop seconds per particle-step ≈ k N^g (g in [0, 0.5]: the solve's iterations
    /// and the caches grow slowly with N).
    pub per_particle_step: (f64, f64),
    /// The rest of the wall time (set-up, output) ≈ r0 + r1 N (s).
    pub rest: (f64, f64),
    /// Peak memory ≈ m0 + m1 N (bytes), where measured.
    pub memory: Option<(f64, f64)>,
}

/// y ≈ a + b x by least squares, b ≥ 0 (a mean where the slope would be negative).
pub fn linear_fit(pts: &[(f64, f64)]) -> Option<(f64, f64)> {
    let n = pts.len() as f64;
    if pts.is_empty() {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let b = if sxx > 0.0 {
        pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx
    } else {
        0.0
    };
    if b < 0.0 {
        return Some((my, 0.0));
    }
    Some((my - b * mx, b))
}

impl Cost {
    /// Fit the model to a group's runs (finest first) and its pool (the runs that differ
    /// from the group's in C at most): the particles from the lattice's D-th power law,
    /// the steps from a power law in dp over the group's runs, the main loop as
    /// particle-steps times a cost per particle-step that may grow slowly with N, the rest
    /// linear in N, over the pool.
    /// Wall time itself is not fitted as a power of dp: at coarse spacings the fixed costs
    /// dominate and such a fit predicts fine runs far too cheap.
    pub fn fit(pts: &[&Point], pool: &[&Point], dimensions: u32) -> Option<Cost> {
        let rows = |pts: &[&Point]| -> Vec<(f64, f64, f64, f64, f64)> {
            pts.iter()
                .filter_map(|p| {
                    Some((
                        p.dp,
                        p.particles? as f64,
                        p.steps? as f64,
                        p.wall_seconds?,
                        p.main_loop_seconds?,
                    ))
                })
                .collect()
        };
        let own = rows(pts);
        let finest = *own.first()?;
        let steps = power_fit(&own.iter().map(|r| (r.0, r.2)).collect::<Vec<_>>())
            .map(|(a, b)| (a, b.clamp(-2.5, 0.0)))
            .unwrap_or((finest.2, 0.0));
        // The cost of a particle-step, the rest and the memory from every run of the pool
        // (the group's runs at every C: C changes the steps, not what a step costs), the
        // largest run first.
        let mut all = rows(pool);
        if all.is_empty() {
            all = own.clone();
        }
        all.sort_by(|a, b| b.1.total_cmp(&a.1));
        let pps: Vec<(f64, f64)> = all.iter().map(|r| (r.1, r.4 / (r.1 * r.2))).collect();
        let per_particle_step = match power_fit(&pps) {
            Some((_, g)) => {
                let g = g.clamp(0.0, 0.5);
                // Through the largest run, with the fitted growth.
                (pps[0].1 / pps[0].0.powf(g), g)
            }
            None => (pps[0].1, 0.0),
        };
        let rest = linear_fit(
            &all.iter()
                .map(|r| (r.1, (r.3 - r.4).max(0.0)))
                .collect::<Vec<_>>(),
        )?;
        let memory = linear_fit(
            &pool
                .iter()
                .chain(pts)
                .filter_map(|p| Some((p.particles? as f64, p.peak_memory_bytes? as f64)))
                .collect::<Vec<_>>(),
        );
        Some(Cost {
            finest_dp: finest.0,
            finest_particles: finest.1,
            dimensions,
            steps,
            per_particle_step,
            rest,
            memory,
        })
    }

    pub fn particles(&self, dp: f64) -> f64 {
        self.finest_particles * (self.finest_dp / dp).powi(self.dimensions as i32)
    }

    pub fn wall_seconds(&self, dp: f64) -> f64 {
        let n = self.particles(dp);
        let steps = self.steps.0 * dp.powf(self.steps.1);
        let k = self.per_particle_step.0 * n.powf(self.per_particle_step.1);
        k * n * steps + self.rest.0 + self.rest.1 * n
    }

    pub fn memory_bytes(&self, dp: f64) -> Option<f64> {
        self.memory.map(|(a, b)| a + b * self.particles(dp))
    }

    /// The finest spacing in [lo, hi] at which `f`, falling as dp grows, is at most
    /// `value` (bisection on log dp); None where even hi is above it.
    pub fn finest_within(f: impl Fn(f64) -> f64, value: f64, lo: f64, hi: f64) -> Option<f64> {
        if f(lo) <= value {
            return Some(lo);
        }
        if f(hi) > value {
            return None;
        }
        let (mut a, mut b) = (lo.ln(), hi.ln());
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            if f(m.exp()) <= value {
                b = m;
            } else {
                a = m;
            }
        }
        Some(b.exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_fits_recover_their_laws() {
        let pts: Vec<(f64, f64)> = [0.1, 0.05, 0.025]
            .iter()
            .map(|&h| (h, 3.0 * h * h))
            .collect();
        let (a, b) = power_fit(&pts).unwrap();
        assert!((a - 3.0).abs() < 1e-9 && (b - 2.0).abs() < 1e-12);
        assert!(power_fit(&pts[..1]).is_none());
        assert!(power_fit(&[(0.1, 1.0), (0.1, 2.0)]).is_none());
    }
}
