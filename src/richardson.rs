//! Discretisation-error estimates from a family of runs that differ only in spacing:
//! Richardson extrapolation with the observed order, and Roache's grid convergence index
//! (GCI), by the procedure of Celik et al. (2008, J. Fluids Eng. 130, 078001), which the
//! ASME V&V 20 standard adopts.
//!
//! With spacings h1 < h2 < h3 (r21 = h2/h1, r32 = h3/h2) and values f1, f2, f3:
//! ε21 = f2 − f1, ε32 = f3 − f2, s = sign(ε32/ε21); the observed order p solves
//! p = |ln|ε32/ε21| + q(p)| / ln r21, q(p) = ln((r21^p − s)/(r32^p − s)) (fixed-point
//! iteration; q = 0 for a constant ratio). Then f_ext = (r21^p f1 − f2)/(r21^p − 1), and
//! GCI = F_s |f1 − f2| / (r21^p − 1), an absolute band on f1 that the true error should
//! lie within with 95 % confidence: F_s = 1.25 with three or more spacings, 3 with two
//! (Roache 1998).
//!
//! The order used is the observed one capped at the method's formal order (a higher
//! observed order is a coincidence of the spacings, not something to extrapolate with);
//! where no order can be observed — oscillatory or diverging values, or only two
//! spacings — the formal order with F_s = 3. Asymptotic range: the values converge
//! monotonically at an order between 0.5 and the formal order + 0.5, and with four or
//! more spacings the two finest triplets' orders agree within 25 %.

/// One run's value of an output at its spacing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    pub h: f64,
    pub f: f64,
}

/// How the three finest values approach each other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Convergence {
    /// Differences of one sign, shrinking: an order can be observed.
    Monotone,
    /// Differences of alternating sign.
    Oscillatory,
    /// Differences that grow with refinement.
    Divergent,
    /// The finest two values agree to rounding: nothing left to estimate.
    Converged,
    /// Two spacings: no order can be observed.
    TwoLevels,
}

/// The estimate for the finest run's value.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    /// The finest run's spacing and value.
    pub h: f64,
    pub value: f64,
    /// Richardson's extrapolation to h = 0 with the order used.
    pub extrapolated: f64,
    /// The order from the three finest values, where they converge monotonically.
    pub observed_order: Option<f64>,
    /// The order the extrapolation and the GCI use.
    pub order: f64,
    /// F_s.
    pub safety_factor: f64,
    /// GCI of the finest value, absolute (the output's units).
    pub gci: f64,
    pub convergence: Convergence,
    /// See the module doc.
    pub asymptotic: bool,
}

impl Estimate {
    /// |value − extrapolated|: the estimated error itself, without the safety factor.
    pub fn error(&self) -> f64 {
        (self.value - self.extrapolated).abs()
    }
}

/// The observed order of three values at h1 < h2 < h3 (Celik et al.), if they converge
/// monotonically. `None` where the differences change sign or grow.
pub fn observed_order(l1: Level, l2: Level, l3: Level) -> Option<f64> {
    let (e21, e32) = (l2.f - l1.f, l3.f - l2.f);
    if e21 == 0.0 || e32 == 0.0 || e21.signum() != e32.signum() {
        return None;
    }
    let (r21, r32) = (l2.h / l1.h, l3.h / l2.h);
    let ratio = (e32 / e21).abs();
    if ratio <= 1.0 {
        return None;
    }
    // s = +1 (monotone); the iteration converges fast for ratios near each other.
    let mut p = ratio.ln() / r21.ln();
    for _ in 0..200 {
        let q = ((r21.powf(p) - 1.0) / (r32.powf(p) - 1.0)).ln();
        let next = (ratio.ln() + q).abs() / r21.ln();
        if (next - p).abs() < 1e-12 {
            return Some(next);
        }
        p = next;
    }
    p.is_finite().then_some(p)
}

/// The estimate from levels in any order (at least two, distinct spacings).
pub fn estimate(levels: &[Level], formal_order: f64) -> Result<Estimate, String> {
    let mut l: Vec<Level> = levels.to_vec();
    if l.iter()
        .any(|v| !(v.h > 0.0 && v.h.is_finite() && v.f.is_finite()))
    {
        return Err("every level needs a positive spacing and a finite value".into());
    }
    l.sort_by(|a, b| a.h.total_cmp(&b.h));
    if l.len() < 2 {
        return Err(format!(
            "{} spacing(s): an estimate needs two or more",
            l.len()
        ));
    }
    if l.windows(2).any(|w| w[1].h <= w[0].h * (1.0 + 1e-9)) {
        return Err("two runs share a spacing".into());
    }
    let (l1, l2) = (l[0], l[1]);
    let r21 = l2.h / l1.h;
    let scale = l1.f.abs().max(l2.f.abs()).max(f64::MIN_POSITIVE);
    let (convergence, observed) = if (l2.f - l1.f).abs() <= 1e-13 * scale {
        (Convergence::Converged, None)
    } else if l.len() == 2 {
        (Convergence::TwoLevels, None)
    } else {
        let l3 = l[2];
        let (e21, e32) = (l2.f - l1.f, l3.f - l2.f);
        match observed_order(l1, l2, l3) {
            Some(p) => (Convergence::Monotone, Some(p)),
            None if e21.signum() != e32.signum() => (Convergence::Oscillatory, None),
            None => (Convergence::Divergent, None),
        }
    };
    let (order, safety_factor) = match observed {
        Some(p) if p >= 0.5 => (p.min(formal_order), 1.25),
        Some(p) => (p, 3.0),
        None => (formal_order, 3.0),
    };
    let rp = r21.powf(order);
    let extrapolated = (rp * l1.f - l2.f) / (rp - 1.0);
    let gci = safety_factor * (l1.f - l2.f).abs() / (rp - 1.0);
    let asymptotic = match observed {
        Some(p) if (0.5..=formal_order + 0.5).contains(&p) => match l.get(3) {
            Some(&l4) => {
                observed_order(l[1], l[2], l4).is_some_and(|q| (q - p).abs() <= 0.25 * p.max(q))
            }
            None => true,
        },
        _ => convergence == Convergence::Converged,
    };
    Ok(Estimate {
        h: l1.h,
        value: l1.f,
        extrapolated,
        observed_order: observed,
        order,
        safety_factor,
        gci,
        convergence,
        asymptotic,
    })
}

/// A profile's estimate: the values of each run at the same coordinates (the coarsest
/// run's points, the finer runs interpolated onto them). The order comes from the
/// sequence of max-norm differences (one order for the whole line, so that points where
/// the differences change sign do not break it), and each point gets its GCI with it.
/// Returns the whole line's estimate (of the max |f1 − f2| over points) and each point's
/// GCI.
pub fn profile_estimate(
    h: &[f64],
    values: &[Vec<f64>],
    formal_order: f64,
) -> Result<(Estimate, Vec<f64>), String> {
    if h.len() != values.len() || values.iter().any(|v| v.len() != values[0].len()) {
        return Err("every run needs a value at every point".into());
    }
    let mut idx: Vec<usize> = (0..h.len()).collect();
    idx.sort_by(|&a, &b| h[a].total_cmp(&h[b]));
    // Cumulative differences from the finest run: D_k = max |f_k − f_1|, a monotone
    // sequence whose observed order is the line's.
    let diff = |a: usize, b: usize| {
        values[a]
            .iter()
            .zip(&values[b])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let levels: Vec<Level> = idx
        .iter()
        .map(|&k| Level {
            h: h[k],
            f: diff(k, idx[0]),
        })
        .collect();
    let e = estimate(&levels, formal_order)?;
    let rp = (h[idx[1]] / h[idx[0]]).powf(e.order);
    let each = values[idx[0]]
        .iter()
        .zip(&values[idx[1]])
        .map(|(a, b)| e.safety_factor * (a - b).abs() / (rp - 1.0))
        .collect();
    Ok((e, each))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(hs: &[f64], f: impl Fn(f64) -> f64) -> Vec<Level> {
        hs.iter().map(|&h| Level { h, f: f(h) }).collect()
    }

    /// f = 1 + c h^p with a known p: the order, the extrapolation and the error come back.
    #[test]
    fn a_known_order_is_recovered() {
        for (p, r) in [(2.0, 2.0), (1.0, 2.0), (3.7, 1.5), (2.0, 1.3)] {
            let hs = [0.1, 0.1 * r, 0.1 * r * r];
            let e = estimate(&seq(&hs, |h| 1.0 + 0.3 * h.powf(p)), 4.0).unwrap();
            assert_eq!(e.convergence, Convergence::Monotone);
            let q = e.observed_order.unwrap();
            assert!((q - p).abs() < 1e-9, "p {p} r {r}: {q}");
            assert!((e.extrapolated - 1.0).abs() < 1e-12, "{}", e.extrapolated);
            let truth = 0.3 * 0.1f64.powf(p);
            assert!((e.error() - truth).abs() < 1e-12 * truth.max(1.0));
            assert!(
                e.gci >= truth && e.gci < 1.3 * truth,
                "{} vs {truth}",
                e.gci
            );
            assert!(e.asymptotic);
        }
    }

    /// Unequal ratios (the iteration's q term) and a higher-order perturbation: the order
    /// is near the leading one and the GCI still brackets the true error.
    #[test]
    fn unequal_ratios_and_a_perturbation() {
        let f = |h: f64| 2.0 - 0.5 * h * h + 0.5 * h.powi(3);
        let e = estimate(&seq(&[0.01, 0.017, 0.031, 0.05], f), 2.0).unwrap();
        let q = e.observed_order.unwrap();
        assert!((q - 2.0).abs() < 0.1, "{q}");
        assert!((e.value - 2.0).abs() <= e.gci);
        assert!(e.asymptotic);
    }

    /// A higher observed order than the formal one is not extrapolated with.
    #[test]
    fn the_order_is_capped_at_the_formal_one() {
        let e = estimate(&seq(&[0.1, 0.2, 0.4], |h| 1.0 + h.powi(4)), 2.0).unwrap();
        assert!((e.observed_order.unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(e.order, 2.0);
        assert!(
            !e.asymptotic,
            "order 4 against formal 2 is not the asymptotic range"
        );
        assert!(e.gci > 1e-4, "the capped order gives the larger, safe band");
    }

    #[test]
    fn oscillation_divergence_two_levels_and_convergence() {
        let lv = |h, f| Level { h, f };
        let osc = estimate(&[lv(0.1, 1.0), lv(0.2, 1.1), lv(0.4, 0.9)], 2.0).unwrap();
        assert_eq!(osc.convergence, Convergence::Oscillatory);
        assert_eq!((osc.order, osc.safety_factor), (2.0, 3.0));
        assert!(!osc.asymptotic);
        let div = estimate(&seq(&[0.1, 0.2, 0.4], |h| 1.0 + 1.0 / h), 2.0).unwrap();
        assert_eq!(div.convergence, Convergence::Divergent);
        let two = estimate(&seq(&[0.1, 0.2], |h| 1.0 + h * h), 2.0).unwrap();
        assert_eq!(two.convergence, Convergence::TwoLevels);
        assert_eq!(two.safety_factor, 3.0);
        assert!((two.extrapolated - 1.0).abs() < 1e-12);
        assert!((two.gci - 3.0 * 0.01).abs() < 1e-12);
        let flat = estimate(&seq(&[0.1, 0.2, 0.4], |_| 5.0), 2.0).unwrap();
        assert_eq!((flat.convergence, flat.gci), (Convergence::Converged, 0.0));
        assert!(estimate(&seq(&[0.1], |h| h), 2.0).is_err());
        assert!(estimate(&seq(&[0.1, 0.1], |h| h), 2.0).is_err());
        assert!(
            estimate(
                &[
                    Level {
                        h: 0.1,
                        f: f64::NAN
                    },
                    Level { h: 0.2, f: 1.0 }
                ],
                2.0
            )
            .is_err()
        );
    }

    /// Four spacings whose orders disagree (a pre-asymptotic coarse run) are flagged.
    #[test]
    fn a_fourth_spacing_checks_the_range() {
        let f = |h: f64| 1.0 + h * h + if h > 0.3 { 0.5 } else { 0.0 };
        let e = estimate(&seq(&[0.05, 0.1, 0.2, 0.4], f), 2.0).unwrap();
        assert!((e.observed_order.unwrap() - 2.0).abs() < 1e-9);
        assert!(!e.asymptotic);
    }

    /// A profile f(x) + c h^p g(x) with g changing sign: the line's order is p and every
    /// point's true error lies within its GCI.
    #[test]
    fn a_profile_with_a_sign_change() {
        let xs: Vec<f64> = (0..=10).map(|k| k as f64 / 10.0).collect();
        let hs = [0.02, 0.04, 0.08];
        let vals: Vec<Vec<f64>> = hs
            .iter()
            .map(|&h| {
                xs.iter()
                    .map(|&x| x.sin() + 0.7 * h * h * (6.0 * x).cos())
                    .collect()
            })
            .collect();
        let (e, each) = profile_estimate(&hs, &vals, 2.0).unwrap();
        assert!((e.observed_order.unwrap() - 2.0).abs() < 1e-9);
        for (k, &x) in xs.iter().enumerate() {
            let truth = (vals[0][k] - x.sin()).abs();
            assert!(truth <= each[k] + 1e-15, "x {x}: {truth} > {}", each[k]);
        }
    }
}
