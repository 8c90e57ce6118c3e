//! The three steps of the method and the boundary values around them, one kernel launch
//! each (cuda/velocity_bc.cu, intermediate_velocity.cu, set_rhs.cu, project_velocity.cu),
//! the reductions of max |u| and of the velocity change, the kept last good state and the
//! error sums (cuda/reduce.cu, errors.cu).

use super::device::{Args, CudaError, DevBuf};
use super::{CudaBackend, ExactArg, FLOW_ANTUONO, FLOW_TAYLOR_GREEN, Vec3Arg, by_dim, vec3};
use crate::backend::{ErrorSums, Velocity};
use crate::flows::FlowKind;
use std::ops::Range;

impl<const D: usize> CudaBackend<'_, D> {
    pub(super) fn try_velocity_bc(
        &mut self,
        which: Velocity,
        t: f64,
        pressure: crate::bc::PressureTerm,
    ) -> Result<(), CudaError> {
        // The walls' and exact dummies' t = 0 velocities times one factor: no host work
        // and no copy a call; the same for the pressure term.
        let factor = self.flow.velocity_decay(t);
        let term = pressure.and_then(|(dt, tp)| Some(dt * self.flow.pressure_decay(tp)?));
        let f = self.field(which);
        self.scatter_scaled(f, &self.walls, &self.wall_vals0, factor)?;
        if let Some(c) = term {
            self.scatter("scatter_add_scaled", f, &self.walls, &self.wall_grad0, c)?;
        }
        let ne = self.ext[0].len();
        let args = Args::new()
            .val(f)
            .val(D as i32)
            .buf(&self.ext[0])
            .buf(&self.ext[1])
            .buf(&self.ext[2])
            .val(ne as i64);
        // SAFETY: the dummy, wall and interpolation indices are local particles.
        unsafe { self.gpu.launch(&self.s, "extrapolate_dummies", ne, args)? };
        self.scatter_scaled(f, &self.exact_idx, &self.exact_vals0, factor)?;
        match term {
            Some(c) => self.scatter(
                "scatter_add_scaled",
                f,
                &self.exact_idx,
                &self.exact_grad0,
                c,
            ),
            None => Ok(()),
        }
    }

    /// `f` at the particles `idx` = `vals0` (their t = 0 values, component-major) ×
    /// `factor`, on the compute stream.
    pub(super) fn scatter_scaled(
        &self,
        f: Vec3Arg,
        idx: &DevBuf<u32>,
        vals0: &DevBuf<f64>,
        factor: f64,
    ) -> Result<(), CudaError> {
        self.scatter("scatter_scaled_values", f, idx, vals0, factor)
    }

    /// One of cuda/velocity_bc.cu's scatters (`scatter_scaled_values`: `f` at `idx` =
    /// `vals0` × `factor`; `scatter_add_scaled`: += it), on the compute stream.
    fn scatter(
        &self,
        kernel: &'static str,
        f: Vec3Arg,
        idx: &DevBuf<u32>,
        vals0: &DevBuf<f64>,
        factor: f64,
    ) -> Result<(), CudaError> {
        let n = idx.len();
        if n == 0 {
            return Ok(());
        }
        let args = Args::new()
            .val(f)
            .val(D as i32)
            .buf(idx)
            .buf(vals0)
            .val(factor)
            .val(n as i64);
        // SAFETY: f's components hold every local particle; idx holds n local particles and
        // vals0 D·n values.
        unsafe { self.gpu.launch(&self.s, kernel, n, args) }
    }

    pub(super) fn try_intermediate(
        &mut self,
        dt: f64,
        rows: Range<usize>,
    ) -> Result<(), CudaError> {
        let name = by_dim::<D>("intermediate_velocity_2d", "intermediate_velocity_3d");
        let args = Args::new()
            .val(self.sph())
            .buf(&self.kind)
            .val(vec3(&self.u))
            .val(vec3(&self.ustar))
            .val(self.flow.nu)
            .val(dt)
            .val(rows.start as i64)
            .val(rows.end as i64);
        // SAFETY: rows lie in the owned particles; every array spans the local particles.
        unsafe { self.gpu.launch(&self.s, name, rows.len(), args) }
    }

    pub(super) fn try_set_rhs(
        &mut self,
        dt: f64,
        t_next: f64,
        rows: Range<usize>,
    ) -> Result<(), CudaError> {
        let name = by_dim::<D>("set_rhs_2d", "set_rhs_3d");
        let args = Args::new()
            .val(self.sph())
            .buf(&self.row_kind)
            .buf(&self.value)
            .val(vec3(&self.ustar))
            .buf(&self.rhs)
            .val(dt)
            .val(rows.start as i64)
            .val(rows.end as i64);
        // SAFETY: rows lie in the owned rows; rhs holds every owned row.
        unsafe { self.gpu.launch(&self.s, name, rows.len(), args)? };
        // Dirichlet walls in these rows: p_exact(x_W, t^{n+1}) from the host.
        let lo = self
            .dir_rows
            .partition_point(|&r| (r as usize) < rows.start);
        let hi = self.dir_rows.partition_point(|&r| (r as usize) < rows.end);
        if hi > lo
            && let (Some(p0), Some(f)) = (&self.dir_p0, self.flow.pressure_decay(t_next))
        {
            let args = Args::new()
                .buf(&self.rhs)
                .buf_at(&self.dir_idx, lo)
                .buf_at(p0, lo)
                .val(f)
                .val((hi - lo) as i64);
            // SAFETY: the index and value ranges [lo, hi) lie in their buffers.
            unsafe { self.gpu.launch(&self.s, "scatter_scaled", hi - lo, args)? };
        } else if hi > lo {
            let vals: Vec<f64> = self.dir_rows[lo..hi]
                .iter()
                .map(|&r| {
                    self.flow
                        .exact::<D>(&self.lat.x(r as usize), t_next)
                        .map_or(0.0, |(_, p)| p)
                })
                .collect();
            self.dir_vals.write(lo, &vals)?;
            let args = Args::new()
                .buf(&self.rhs)
                .buf_at(&self.dir_idx, lo)
                .buf_at(&self.dir_vals, lo)
                .val((hi - lo) as i64);
            // SAFETY: the index and value ranges [lo, hi) lie in their buffers.
            unsafe { self.gpu.launch(&self.s, "scatter_scalar", hi - lo, args)? };
        }
        Ok(())
    }

    pub(super) fn try_project(&mut self, dt: f64, rows: Range<usize>) -> Result<(), CudaError> {
        let name = by_dim::<D>("project_velocity_2d", "project_velocity_3d");
        let g = |a: usize| if a < D { self.g[a] } else { 0.0 };
        let args = Args::new()
            .val(self.sph())
            .buf(&self.kind)
            .buf(&self.p)
            .val(vec3(&self.ustar))
            .val(vec3(&self.u))
            .val(self.flow.rho)
            .val(g(0))
            .val(g(1))
            .val(g(2))
            .val(dt)
            .val(rows.start as i64)
            .val(rows.end as i64)
            .buf(&self.change);
        // SAFETY: rows lie in the owned particles; change holds one double.
        unsafe { self.gpu.launch(&self.s, name, rows.len(), args)? };
        Ok(())
    }

    pub(super) fn try_keep_step_start(&mut self) -> Result<(), CudaError> {
        if self.start.is_none() {
            self.start = Some(velocity_like(&self.u)?);
        }
        copy_velocity(self.start.as_ref().expect("allocated above"), &self.u)
    }

    pub(super) fn try_blend_step_start(&mut self, keep: f64) -> Result<(), CudaError> {
        let u0 = self
            .start
            .as_ref()
            .ok_or_else(|| CudaError("a stage's blend without the step's start state".into()))?;
        // Into the change since the last take_change (Backend::blend_step_start).
        let args = Args::new()
            .buf(&self.kind)
            .val(vec3(u0))
            .val(vec3(&self.u))
            .val(D as i32)
            .val(keep)
            .val(self.lat.owned as i64)
            .buf(&self.change);
        // SAFETY: kind, u0 and u span the owned particles; change holds one double.
        unsafe {
            self.gpu
                .launch(&self.s, "blend_stage", self.lat.owned, args)?
        };
        Ok(())
    }

    pub(super) fn try_take_change(&mut self) -> Result<f64, CudaError> {
        let mut out = [0.0];
        self.change.read(0, &mut out)?;
        self.change.write(0, &[0.0])?;
        Ok(out[0])
    }

    pub(super) fn try_max_speed(&self) -> Result<f64, CudaError> {
        self.scratch.write(0, &[0.0])?;
        let args = Args::new()
            .buf(&self.kind)
            .val(vec3(&self.u))
            .val(D as i32)
            .val(self.lat.owned as i64)
            .buf(&self.scratch);
        // SAFETY: kind and u span the owned particles; scratch holds one double.
        unsafe {
            self.gpu
                .launch(&self.s, "max_speed", self.lat.owned, args)?
        };
        let mut out = [0.0];
        self.scratch.read(0, &mut out)?;
        Ok(if out[0].is_finite() {
            out[0].sqrt()
        } else {
            f64::NAN
        })
    }

    pub(super) fn try_keep_good(&mut self) -> Result<(), CudaError> {
        if self.good.is_none() {
            self.good = Some((velocity_like(&self.u)?, DevBuf::zeros(self.p.len())?));
        }
        let (u, p) = self.good.as_ref().expect("allocated above");
        copy_velocity(u, &self.u)?;
        p.copy_from(&self.p)
    }

    pub(super) fn try_error_sums(
        &mut self,
        t: f64,
        shift: [f64; 2],
    ) -> Result<ErrorSums, CudaError> {
        let (kind, k, theta, phi, psi) = match self.flow.case {
            FlowKind::TaylorGreen { k } => (FLOW_TAYLOR_GREEN, k, 0.0, 0.0, 0.0),
            FlowKind::Antuono { k, theta, phi, psi } => (FLOW_ANTUONO, k, theta, phi, psi),
            FlowKind::Cavity { .. } => return Ok([0.0; 7]),
            FlowKind::Manufactured { .. } => {
                return Err(CudaError(
                    "the manufactured flow runs on the CPU backend only".into(),
                ));
            }
        };
        let (nu, rho) = (self.flow.nu, self.flow.rho);
        let f = ExactArg {
            kind,
            k,
            theta,
            phi,
            psi,
            nu,
            rho,
        };
        self.sums.write(0, &[0.0; 7])?;
        let name = by_dim::<D>("error_sums_2d", "error_sums_3d");
        let args = Args::new()
            .val(self.sph())
            .buf(&self.kind)
            .val(vec3(&self.u))
            .buf(&self.p)
            .val(f)
            .val(t)
            .val(shift[0])
            .val(shift[1])
            .val(self.lat.owned as i64)
            .buf(&self.sums);
        // SAFETY: kind, u and p span the owned particles; sums holds seven doubles.
        unsafe { self.gpu.launch(&self.s, name, self.lat.owned, args)? };
        let mut out = [0.0; 7];
        self.sums.read(0, &mut out)?;
        Ok(out)
    }
}

/// D device buffers of the sizes of `u`'s (zeroed): a kept copy of the velocity.
fn velocity_like<const D: usize>(u: &[DevBuf<f64>; D]) -> Result<[DevBuf<f64>; D], CudaError> {
    let v: Vec<DevBuf<f64>> = u
        .iter()
        .map(|c| DevBuf::zeros(c.len()))
        .collect::<Result<_, _>>()?;
    v.try_into().map_err(|_| CudaError("dimension".into()))
}

/// `dst` = `src`, component by component (device to device).
fn copy_velocity<const D: usize>(
    dst: &[DevBuf<f64>; D],
    src: &[DevBuf<f64>; D],
) -> Result<(), CudaError> {
    for (d, s) in dst.iter().zip(src) {
        d.copy_from(s)?;
    }
    Ok(())
}
