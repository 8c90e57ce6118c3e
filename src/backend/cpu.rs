//! The CPU backend: the reference implementation of [`Backend`].

use super::{Backend, BackendError, BackendResult, HaloField, Velocity};
use crate::bc::{self, Boundaries};
use crate::flows::{Flow, Singular};
use crate::lattice::Kind;
use crate::operators::Sph;
use crate::ppe::Ppe;
use crate::steps::{intermediate_velocity, project_velocity, set_rhs};
use std::ops::{DerefMut, Range};

/// One partition's particles and fields on the host. The pressure and the right-hand
/// side live in `S`: a `Vec`, or a shared-memory buffer that a solver rank maps.
pub struct CpuBackend<'a, const D: usize, S = Vec<f64>> {
    pub sph: &'a Sph<'a, D>,
    pub bnd: &'a Boundaries,
    pub flow: Flow,
    pub ppe: &'a Ppe,
    pub g: [f64; D],
    pub u: [Vec<f64>; D],
    pub ustar: [Vec<f64>; D],
    pub p: S,
    pub rhs: S,
    /// The last good state ([`Backend::keep_good`]).
    pub good: Option<([Vec<f64>; D], Vec<f64>)>,
    /// max |u^{n+1} − uⁿ| since the last [`Backend::take_change`].
    pub change: f64,
    /// The velocity at the start of a multi-stage step ([`Backend::keep_step_start`]).
    pub start: Option<[Vec<f64>; D]>,
    /// Δt of the step under way (the incremental boundary data's factor).
    pub last_dt: f64,
    /// Intermediate-velocity boundary conditions applied so far, and whether the run
    /// started impulsively from rest (`Flow::starts_impulsively` with a zero pressure):
    /// the incremental data then skip the stage after the first solve, whose pressure is
    /// the start's impulse.
    intermediate_bcs: u64,
    impulsive: bool,
    /// The pressure before a settling solve ([`Backend::settle_velocity`]).
    settled: Vec<f64>,
    /// The subtracted singular velocity and its gradient at each local particle
    /// ([`Flow::singular_at`]), evaluated once: the particles do not move.
    singular: Option<Vec<Singular<D>>>,
}

impl<'a, const D: usize, S: DerefMut<Target = [f64]>> CpuBackend<'a, D, S> {
    /// `p` holds every local particle (initial values in), `rhs` every owned row.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sph: &'a Sph<'a, D>,
        bnd: &'a Boundaries,
        flow: Flow,
        ppe: &'a Ppe,
        g: [f64; D],
        u: [Vec<f64>; D],
        p: S,
        rhs: S,
    ) -> Self {
        assert_eq!(p.len(), sph.lat.len(), "pressure over every local particle");
        assert_eq!(
            rhs.len(),
            sph.lat.owned,
            "one right-hand side per owned row"
        );
        let impulsive = flow.starts_impulsively() && p.iter().all(|&v| v == 0.0);
        let lat = sph.lat;
        // None at once where nothing is subtracted.
        let singular = (0..lat.len())
            .map(|i| flow.singular_at::<D>(&lat.x(i)))
            .collect();
        CpuBackend {
            sph,
            bnd,
            flow,
            ppe,
            g,
            ustar: u.clone(),
            u,
            p,
            rhs,
            good: None,
            change: 0.0,
            start: None,
            last_dt: 0.0,
            intermediate_bcs: 0,
            impulsive,
            settled: Vec::new(),
            singular,
        }
    }

    /// What the solve reads and writes: the right-hand side (one entry per owned row) and
    /// the pressure (initial guess in, solution out; owned rows first).
    pub fn solve_io(&mut self) -> (&[f64], &mut [f64]) {
        (&self.rhs, &mut self.p)
    }

    fn velocity_mut(&mut self, f: HaloField) -> Option<&mut [Vec<f64>; D]> {
        match f {
            HaloField::Velocity => Some(&mut self.u),
            HaloField::Intermediate => Some(&mut self.ustar),
            HaloField::Pressure => None,
        }
    }
}

impl<const D: usize, S: DerefMut<Target = [f64]>> Backend<D> for CpuBackend<'_, D, S> {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn error_sums(&mut self, t: f64, shift: [f64; 2]) -> BackendResult<super::ErrorSums> {
        // The formula of cuda/errors.cu.
        let lat = self.sph.lat;
        let mut v = [0.0; 7];
        for i in 0..lat.owned {
            if lat.kind[i] != Kind::Fluid {
                continue;
            }
            let Some((ue, pe)) = self.flow.exact::<D>(&lat.x(i), t) else {
                continue;
            };
            for a in 0..D {
                let d = self.u[a][i] - ue[a];
                v[0] += d * d;
                v[1] += ue[a] * ue[a];
            }
            let (d, e) = (self.p[i] - pe - shift[0], pe - shift[1]);
            v[2] += d * d;
            v[3] += e * e;
            v[4] += d;
            v[5] += e;
            v[6] += 1.0;
        }
        Ok(v)
    }

    fn velocity_bc(
        &mut self,
        which: Velocity,
        t: f64,
        pressure: bc::PressureTerm,
    ) -> BackendResult<()> {
        let field = match which {
            Velocity::Current => &mut self.u,
            Velocity::Intermediate => &mut self.ustar,
        };
        bc::apply_velocity(self.sph.lat, self.bnd, &self.flow, field, t, pressure);
        let impulse = self.impulsive && self.intermediate_bcs == 1;
        if which == Velocity::Intermediate {
            self.intermediate_bcs += 1;
        }
        if which == Velocity::Intermediate && self.flow.incremental && !impulse {
            // u*_W = u_bc + (Δt/ρ)∇pⁿ_W, then the dummies again from the corrected walls.
            let f = (self.last_dt / self.flow.rho, &mut self.ustar);
            let lat = self.sph.lat;
            for &(w, _) in &self.bnd.walls {
                if bc::near_velocity_jump(&self.flow, lat, w as usize) {
                    continue;
                }
                let g = self.sph.gradient(w as usize, &self.p);
                for a in 0..D {
                    f.1[a][w as usize] += f.0 * g[a];
                }
            }
            bc::set_dummies(
                self.sph.lat,
                self.bnd,
                &self.flow,
                &mut self.ustar,
                t,
                pressure,
            );
            let (sph, p, flow) = (self.sph, &self.p, &self.flow);
            bc::correct_increment(
                lat,
                self.bnd,
                flow,
                &mut self.ustar,
                self.last_dt / flow.rho,
                |j| sph.gradient(j, p),
            );
        }
        Ok(())
    }

    fn intermediate_velocity(&mut self, dt: f64, t: f64, rows: Range<usize>) -> BackendResult<()> {
        self.last_dt = dt;
        let nu = self.flow.nu;
        let lat = self.sph.lat;
        for i in rows {
            if lat.kind[i] == Kind::Fluid {
                let f = self.flow.body_force_at::<D>(&lat.x(i), t);
                let s = self.singular.as_ref().map(|s| s[i]);
                let v = intermediate_velocity::at(self.sph, &self.u, nu, dt, f, s, i);
                for a in 0..D {
                    self.ustar[a][i] = v[a];
                }
            }
        }
        Ok(())
    }

    fn set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>) -> BackendResult<()> {
        for i in rows.clone() {
            self.rhs[i] = set_rhs::at(
                self.sph,
                self.ppe.kind[i],
                self.ppe.value[i],
                &self.flow,
                &self.ustar,
                dt,
                t_next,
                i,
            );
        }
        for m in &self.ppe.momentum {
            let i = m.row as usize;
            if rows.contains(&i) {
                self.rhs[i] += set_rhs::momentum(self.sph, m, &self.flow, &self.u, t_next);
            }
        }
        Ok(())
    }

    fn project_velocity(&mut self, dt: f64, rows: Range<usize>) -> BackendResult<()> {
        let lat = self.sph.lat;
        let mut change = self.change;
        for i in rows {
            if lat.kind[i] == Kind::Fluid {
                let v = project_velocity::at(
                    self.sph,
                    &self.p,
                    &self.ustar,
                    self.flow.rho,
                    &self.g,
                    dt,
                    i,
                );
                let mut d2 = 0.0;
                for a in 0..D {
                    d2 += (v[a] - self.u[a][i]).powi(2);
                    self.u[a][i] = v[a];
                }
                change = change.max(d2.sqrt());
            } else {
                for a in 0..D {
                    self.u[a][i] = self.ustar[a][i];
                }
            }
        }
        self.change = change;
        Ok(())
    }

    fn settle_velocity(&mut self, dt: f64, t: f64) -> BackendResult<()> {
        let lat = self.sph.lat;
        for i in 0..lat.owned {
            match lat.kind[i] {
                Kind::Fluid => {
                    let g = self.sph.gradient(i, &self.p);
                    for a in 0..D {
                        self.ustar[a][i] -= self.u[a][i] + dt * g[a] / self.flow.rho;
                    }
                }
                Kind::Wall => {
                    for a in 0..D {
                        self.ustar[a][i] = 0.0;
                    }
                }
                _ => {}
            }
        }
        bc::set_dummies(lat, self.bnd, &self.flow, &mut self.ustar, t, None);
        self.settled.clear();
        self.settled.extend_from_slice(&self.p);
        Ok(())
    }

    fn set_rhs_settle(&mut self, dt: f64, t: f64, rows: Range<usize>) -> BackendResult<()> {
        self.set_rhs(dt, t, rows.clone())?;
        for i in rows {
            if self.ppe.kind[i] == crate::ppe::RowKind::Laplace {
                // The assembled row's product with the pressure kept.
                let lp = crate::ppe::laplace_product(self.sph, self.flow.rho, i, &self.settled);
                self.rhs[i] += self.ppe.value[i] * lp;
            }
        }
        Ok(())
    }

    fn settle_change(&mut self) -> BackendResult<f64> {
        let owned = self.sph.lat.owned;
        let (mut d, mut m) = (0.0f64, 0.0f64);
        for i in 0..owned.min(self.settled.len()) {
            d = d.max((self.p[i] - self.settled[i]).abs());
            m = m.max(self.p[i].abs());
        }
        Ok(if m > 0.0 { d / m } else { d })
    }

    fn keep_step_start(&mut self) -> BackendResult<()> {
        match &mut self.start {
            Some(u0) => {
                for a in 0..D {
                    u0[a].copy_from_slice(&self.u[a]);
                }
            }
            None => self.start = Some(self.u.clone()),
        }
        Ok(())
    }

    fn blend_step_start(&mut self, keep: f64) -> BackendResult<()> {
        let u0 = self
            .start
            .as_ref()
            .ok_or_else(|| BackendError("a stage's blend without the step's start state".into()))?;
        let kind = &self.sph.lat.kind;
        let mut change = self.change;
        for i in 0..self.sph.lat.owned {
            if kind[i] != Kind::Fluid {
                continue;
            }
            let mut d2 = 0.0;
            for a in 0..D {
                let v = keep * u0[a][i] + (1.0 - keep) * self.u[a][i];
                d2 += (v - u0[a][i]).powi(2);
                self.u[a][i] = v;
            }
            change = change.max(d2.sqrt());
        }
        self.change = change;
        Ok(())
    }

    fn take_change(&mut self) -> BackendResult<f64> {
        Ok(std::mem::take(&mut self.change))
    }

    fn max_speed(&self) -> BackendResult<f64> {
        let mut m = 0.0f64;
        let kind = &self.sph.lat.kind;
        for i in 0..self.sph.lat.owned {
            if kind[i] == Kind::Dummy {
                // Dummies carry extrapolated values (above a lid, 2U − u_I), not the flow.
                continue;
            }
            let s: f64 = (0..D).map(|a| self.u[a][i] * self.u[a][i]).sum();
            if !s.is_finite() {
                return Ok(f64::NAN);
            }
            m = m.max(s);
        }
        Ok(m.sqrt())
    }

    fn fields(&mut self) -> BackendResult<(&[Vec<f64>; D], &[f64])> {
        Ok((&self.u, &self.p))
    }

    fn keep_good(&mut self) -> BackendResult<()> {
        match &mut self.good {
            Some((u, p)) => {
                for a in 0..D {
                    u[a].copy_from_slice(&self.u[a]);
                }
                p.copy_from_slice(&self.p);
            }
            None => self.good = Some((self.u.clone(), self.p.to_vec())),
        }
        Ok(())
    }

    fn good_fields(&mut self) -> BackendResult<Option<super::HostFields<D>>> {
        Ok(self.good.clone())
    }

    fn pack(&self, f: HaloField, rows: Range<usize>, out: &mut Vec<f64>) -> BackendResult<()> {
        match f {
            HaloField::Velocity => self
                .u
                .iter()
                .for_each(|c| out.extend_from_slice(&c[rows.clone()])),
            HaloField::Intermediate => self
                .ustar
                .iter()
                .for_each(|c| out.extend_from_slice(&c[rows.clone()])),
            HaloField::Pressure => out.extend_from_slice(&self.p[rows]),
        }
        Ok(())
    }

    fn unpack(&mut self, f: HaloField, rows: Range<usize>, data: &[f64]) -> BackendResult<()> {
        let n = rows.len();
        if data.len() != n * f.width(D) {
            return Err(BackendError(format!(
                "a halo message of {} values for {n} rows of {f:?}",
                data.len()
            )));
        }
        match self.velocity_mut(f) {
            Some(v) => {
                for (a, c) in v.iter_mut().enumerate() {
                    c[rows.clone()].copy_from_slice(&data[a * n..(a + 1) * n]);
                }
            }
            None => self.p[rows].copy_from_slice(data),
        }
        Ok(())
    }
}
