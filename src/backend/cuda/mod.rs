//! The CUDA backend: the same operations as [`crate::backend::cpu`], one kernel each in
//! `cuda/*.cu`, on the same structure-of-arrays layout (positions, neighbour CSR, stored
//! coefficients, fields) in device memory.
//!
//! Boundary values that come from the BC table and the analytic solution (wall velocities,
//! exact dummy velocities, Dirichlet wall pressures) are evaluated on the host with the
//! CPU's own functions and scattered by a kernel: they touch only the boundary, and one
//! formula then serves both backends. Everything per particle runs on the GPU.

pub mod device;

use super::{Backend, HaloField, Velocity};
use crate::bc::{self, Boundaries, DummyVelocity};
use crate::cases::Flow;
use crate::lattice::Lattice;
use crate::operators::Sph;
use crate::ppe::{Ppe, RowKind};
use device::{CudaError, DevBuf, Gpu};
use std::ffi::c_void;
use std::ops::Range;
use std::sync::Arc;

/// `struct Sph` of cuda/common.cuh.
#[repr(C)]
#[derive(Clone, Copy)]
struct SphArg {
    pos: [u64; 3],
    nb_start: u64,
    nb_j: u64,
    vg: u64,
    vol: f64,
    h: f64,
    alpha: f64,
    scale: f64,
}

/// `struct Vec3` / `CVec3` of cuda/common.cuh.
#[repr(C)]
#[derive(Clone, Copy)]
struct Vec3Arg {
    c: [u64; 3],
}

fn vec3<const D: usize>(b: &[DevBuf<f64>; D]) -> Vec3Arg {
    let mut c = [0u64; 3];
    for a in 0..D {
        c[a] = b[a].ptr();
    }
    Vec3Arg { c }
}

fn p<T>(x: &mut T) -> *mut c_void {
    (x as *mut T).cast()
}

/// One partition's particles and fields on a GPU.
pub struct CudaBackend<'a, const D: usize> {
    gpu: Arc<Gpu>,
    lat: &'a Lattice<D>,
    bnd: &'a Boundaries,
    flow: Flow,
    g: [f64; D],
    sph: SphArg,
    _pos: [DevBuf<f64>; D],
    kind: DevBuf<u8>,
    _nb_start: DevBuf<i64>,
    _nb_j: DevBuf<u32>,
    _vg: Option<DevBuf<f64>>,
    row_kind: DevBuf<u8>,
    value: DevBuf<f64>,
    u: [DevBuf<f64>; D],
    ustar: [DevBuf<f64>; D],
    pub p: DevBuf<f64>,
    pub rhs: DevBuf<f64>,
    walls: DevBuf<u32>,
    wall_vals: DevBuf<f64>,
    ext: [DevBuf<u32>; 3],
    exact_dummies: Vec<u32>,
    exact_idx: DevBuf<u32>,
    exact_vals: DevBuf<f64>,
    dir_rows: Vec<u32>,
    dir_idx: DevBuf<u32>,
    dir_vals: DevBuf<f64>,
    /// p_exact(x_W, 0) of the Dirichlet rows, when the flow decays uniformly.
    dir_p0: Option<DevBuf<f64>>,
    scratch: DevBuf<f64>,
    u_host: [Vec<f64>; D],
    p_host: Vec<f64>,
    /// The last good state on the device ([`Backend::keep_good`]), allocated at first use.
    good: Option<([DevBuf<f64>; D], DevBuf<f64>)>,
}

impl<'a, const D: usize> CudaBackend<'a, D> {
    /// Upload a partition. `u` and `p` hold every local particle's initial values.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gpu: Arc<Gpu>,
        sph: &Sph<'a, D>,
        bnd: &'a Boundaries,
        flow: Flow,
        ppe: &Ppe,
        g: [f64; D],
        u: [Vec<f64>; D],
        p: Vec<f64>,
    ) -> Result<Self, CudaError> {
        gpu.bind()?;
        let lat = sph.lat;
        let n = lat.len();
        let owned = lat.owned;
        let pos: [DevBuf<f64>; D] = {
            let v: Vec<DevBuf<f64>> = (0..D)
                .map(|a| DevBuf::from_slice(&lat.pos[a]))
                .collect::<Result<_, _>>()?;
            v.try_into().map_err(|_| CudaError("dimension".into()))?
        };
        let kind = DevBuf::from_slice(&lat.kind.iter().map(|k| *k as u8).collect::<Vec<_>>())?;
        let nb_start =
            DevBuf::from_slice(&sph.nb.start.iter().map(|&s| s as i64).collect::<Vec<_>>())?;
        let nb_j = DevBuf::from_slice(&sph.nb.j)?;
        let vg = sph
            .stored_coefficients()
            .map(DevBuf::from_slice)
            .transpose()?;
        let mut posp = [0u64; 3];
        for a in 0..D {
            posp[a] = pos[a].ptr();
        }
        let arg = SphArg {
            pos: posp,
            nb_start: nb_start.ptr(),
            nb_j: nb_j.ptr(),
            vg: vg.as_ref().map_or(0, |v| v.ptr()),
            vol: sph.vol,
            h: sph.kernel.h,
            alpha: sph.kernel.alpha(),
            scale: sph.kernel.gradient_scale,
        };
        let row_kind = DevBuf::from_slice(&ppe.kind.iter().map(|k| *k as u8).collect::<Vec<_>>())?;
        let value = DevBuf::from_slice(&ppe.value)?;
        let up = |v: &[Vec<f64>; D]| -> Result<[DevBuf<f64>; D], CudaError> {
            let b: Vec<DevBuf<f64>> = v
                .iter()
                .map(|c| DevBuf::from_slice(c))
                .collect::<Result<_, _>>()?;
            b.try_into().map_err(|_| CudaError("dimension".into()))
        };
        let ud = up(&u)?;
        let usd = up(&u)?;
        let walls = DevBuf::from_slice(&bnd.walls.iter().map(|w| w.0).collect::<Vec<_>>())?;
        let wall_vals = DevBuf::zeros(D * bnd.walls.len())?;
        let (mut ed, mut ew, mut ei, mut exact) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (d, b) in lat.dummies.iter().zip(&bnd.dummies) {
            match bc::rule(*b).dummy_velocity {
                DummyVelocity::Extrapolated => {
                    ed.push(d.dummy);
                    ew.push(d.wall);
                    ei.push(d.interp);
                }
                DummyVelocity::Exact => exact.push(d.dummy),
            }
        }
        let ext = [
            DevBuf::from_slice(&ed)?,
            DevBuf::from_slice(&ew)?,
            DevBuf::from_slice(&ei)?,
        ];
        let dir_rows: Vec<u32> = (0..owned)
            .filter(|&i| ppe.kind[i] == RowKind::WallDirichlet)
            .map(|i| i as u32)
            .collect();
        Ok(CudaBackend {
            lat,
            bnd,
            flow,
            g,
            sph: arg,
            _pos: pos,
            kind,
            _nb_start: nb_start,
            _nb_j: nb_j,
            _vg: vg,
            row_kind,
            value,
            u: ud,
            ustar: usd,
            p: DevBuf::from_slice(&p)?,
            rhs: DevBuf::zeros(owned)?,
            walls,
            wall_vals,
            ext,
            exact_idx: DevBuf::from_slice(&exact)?,
            exact_vals: DevBuf::zeros(D * exact.len())?,
            exact_dummies: exact,
            dir_idx: DevBuf::from_slice(&dir_rows)?,
            dir_p0: match flow.pressure_decay(0.0) {
                Some(_) => Some(DevBuf::from_slice(
                    &dir_rows
                        .iter()
                        .map(|&r| {
                            flow.exact::<D>(&lat.x(r as usize), 0.0)
                                .map_or(0.0, |(_, p)| p)
                        })
                        .collect::<Vec<_>>(),
                )?),
                None => None,
            },
            dir_vals: DevBuf::zeros(dir_rows.len())?,
            dir_rows,
            scratch: DevBuf::zeros(1)?,
            u_host: std::array::from_fn(|_| vec![0.0; n]),
            p_host: vec![0.0; n],
            good: None,
            gpu,
        })
    }

    fn field(&self, which: Velocity) -> Vec3Arg {
        match which {
            Velocity::Current => vec3(&self.u),
            Velocity::Intermediate => vec3(&self.ustar),
        }
    }

    fn try_velocity_bc(&mut self, which: Velocity, t: f64) -> Result<(), CudaError> {
        let nw = self.bnd.walls.len();
        let mut vals = vec![0.0; D * nw];
        for (k, &(w, b)) in self.bnd.walls.iter().enumerate() {
            let v = bc::wall_velocity::<D>(b, &self.flow, &self.lat.x(w as usize), t);
            for a in 0..D {
                vals[a * nw + k] = v[a];
            }
        }
        self.wall_vals.write(0, &vals)?;
        let mut f = self.field(which);
        let mut d = D as i32;
        let (mut idx, mut vp, mut n) = (self.walls.ptr(), self.wall_vals.ptr(), nw as i64);
        // SAFETY: u's components hold every local particle; idx/vals hold n entries.
        unsafe {
            self.gpu.launch(
                "scatter_values",
                nw,
                &mut [p(&mut f), p(&mut d), p(&mut idx), p(&mut vp), p(&mut n)],
            )?
        };
        let ne = self.ext[0].len();
        let (mut a0, mut a1, mut a2, mut m) = (
            self.ext[0].ptr(),
            self.ext[1].ptr(),
            self.ext[2].ptr(),
            ne as i64,
        );
        // SAFETY: the dummy, wall and interpolation indices are local particles.
        unsafe {
            self.gpu.launch(
                "extrapolate_dummies",
                ne,
                &mut [
                    p(&mut f),
                    p(&mut d),
                    p(&mut a0),
                    p(&mut a1),
                    p(&mut a2),
                    p(&mut m),
                ],
            )?
        };
        let nx = self.exact_dummies.len();
        if nx > 0 {
            let mut v = vec![0.0; D * nx];
            for (k, &i) in self.exact_dummies.iter().enumerate() {
                let e = self
                    .flow
                    .exact::<D>(&self.lat.x(i as usize), t)
                    .map_or([0.0; D], |(u, _)| u);
                for a in 0..D {
                    v[a * nx + k] = e[a];
                }
            }
            self.exact_vals.write(0, &v)?;
            let (mut i2, mut v2, mut n2) = (self.exact_idx.ptr(), self.exact_vals.ptr(), nx as i64);
            // SAFETY: as for the walls.
            unsafe {
                self.gpu.launch(
                    "scatter_values",
                    nx,
                    &mut [p(&mut f), p(&mut d), p(&mut i2), p(&mut v2), p(&mut n2)],
                )?
            };
        }
        Ok(())
    }

    fn try_intermediate(&mut self, dt: f64, rows: Range<usize>) -> Result<(), CudaError> {
        let name = if D == 2 {
            "intermediate_velocity_2d"
        } else {
            "intermediate_velocity_3d"
        };
        let (mut s, mut k, mut u, mut us) =
            (self.sph, self.kind.ptr(), vec3(&self.u), vec3(&self.ustar));
        let (mut nu, mut dtt, mut b, mut e) =
            (self.flow.nu, dt, rows.start as i64, rows.end as i64);
        // SAFETY: rows lie in the owned particles; every array spans the local particles.
        unsafe {
            self.gpu.launch(
                name,
                rows.len(),
                &mut [
                    p(&mut s),
                    p(&mut k),
                    p(&mut u),
                    p(&mut us),
                    p(&mut nu),
                    p(&mut dtt),
                    p(&mut b),
                    p(&mut e),
                ],
            )
        }
    }

    fn try_set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>) -> Result<(), CudaError> {
        let name = if D == 2 { "set_rhs_2d" } else { "set_rhs_3d" };
        let (mut s, mut rk, mut v, mut us, mut out) = (
            self.sph,
            self.row_kind.ptr(),
            self.value.ptr(),
            vec3(&self.ustar),
            self.rhs.ptr(),
        );
        let (mut dtt, mut b, mut e) = (dt, rows.start as i64, rows.end as i64);
        // SAFETY: rows lie in the owned rows; rhs holds every owned row.
        unsafe {
            self.gpu.launch(
                name,
                rows.len(),
                &mut [
                    p(&mut s),
                    p(&mut rk),
                    p(&mut v),
                    p(&mut us),
                    p(&mut out),
                    p(&mut dtt),
                    p(&mut b),
                    p(&mut e),
                ],
            )?
        };
        // Dirichlet walls in these rows: p_exact(x_W, t^{n+1}) from the host.
        let lo = self
            .dir_rows
            .partition_point(|&r| (r as usize) < rows.start);
        let hi = self.dir_rows.partition_point(|&r| (r as usize) < rows.end);
        if hi > lo
            && let (Some(p0), Some(f)) = (&self.dir_p0, self.flow.pressure_decay(t_next))
        {
            let (mut o, mut i, mut v, mut fac, mut n) = (
                self.rhs.ptr(),
                self.dir_idx.ptr() + 4 * lo as u64,
                p0.ptr() + 8 * lo as u64,
                f,
                (hi - lo) as i64,
            );
            // SAFETY: the index and value ranges [lo, hi) lie in their buffers.
            unsafe {
                self.gpu.launch(
                    "scatter_scaled",
                    hi - lo,
                    &mut [p(&mut o), p(&mut i), p(&mut v), p(&mut fac), p(&mut n)],
                )?
            };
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
            let (mut o, mut i, mut vv, mut n) = (
                self.rhs.ptr(),
                self.dir_idx.ptr() + 4 * lo as u64,
                self.dir_vals.ptr() + 8 * lo as u64,
                (hi - lo) as i64,
            );
            // SAFETY: the index and value ranges [lo, hi) lie in their buffers.
            unsafe {
                self.gpu.launch(
                    "scatter_scalar",
                    hi - lo,
                    &mut [p(&mut o), p(&mut i), p(&mut vv), p(&mut n)],
                )?
            };
        }
        Ok(())
    }

    fn try_project(&mut self, dt: f64, rows: Range<usize>) -> Result<f64, CudaError> {
        let name = if D == 2 {
            "project_velocity_2d"
        } else {
            "project_velocity_3d"
        };
        self.scratch.write(0, &[0.0])?;
        let g = |a: usize| if a < D { self.g[a] } else { 0.0 };
        let (mut s, mut k, mut pp, mut us, mut u) = (
            self.sph,
            self.kind.ptr(),
            self.p.ptr(),
            vec3(&self.ustar),
            vec3(&self.u),
        );
        let (mut rho, mut g0, mut g1, mut g2) = (self.flow.rho, g(0), g(1), g(2));
        let (mut dtt, mut b, mut e, mut c) =
            (dt, rows.start as i64, rows.end as i64, self.scratch.ptr());
        // SAFETY: rows lie in the owned particles; scratch holds one double.
        unsafe {
            self.gpu.launch(
                name,
                rows.len(),
                &mut [
                    p(&mut s),
                    p(&mut k),
                    p(&mut pp),
                    p(&mut us),
                    p(&mut u),
                    p(&mut rho),
                    p(&mut g0),
                    p(&mut g1),
                    p(&mut g2),
                    p(&mut dtt),
                    p(&mut b),
                    p(&mut e),
                    p(&mut c),
                ],
            )?
        };
        let mut out = [0.0];
        self.scratch.read(0, &mut out)?;
        Ok(out[0])
    }

    fn try_max_speed(&self) -> Result<f64, CudaError> {
        self.scratch.write(0, &[0.0])?;
        let (mut k, mut u, mut d, mut n, mut o) = (
            self.kind.ptr(),
            vec3(&self.u),
            D as i32,
            self.lat.owned as i64,
            self.scratch.ptr(),
        );
        // SAFETY: kind and u span the owned particles; scratch holds one double.
        unsafe {
            self.gpu.launch(
                "max_speed",
                self.lat.owned,
                &mut [p(&mut k), p(&mut u), p(&mut d), p(&mut n), p(&mut o)],
            )?
        };
        let mut out = [0.0];
        self.scratch.read(0, &mut out)?;
        Ok(if out[0].is_finite() {
            out[0].sqrt()
        } else {
            f64::NAN
        })
    }

    fn try_keep_good(&mut self) -> Result<(), CudaError> {
        if self.good.is_none() {
            let u: Vec<DevBuf<f64>> = (0..D)
                .map(|a| DevBuf::zeros(self.u[a].len()))
                .collect::<Result<_, _>>()?;
            let u = u.try_into().map_err(|_| CudaError("dimension".into()))?;
            self.good = Some((u, DevBuf::zeros(self.p.len())?));
        }
        let (u, p) = self.good.as_ref().expect("allocated above");
        for a in 0..D {
            u[a].copy_from(&self.u[a])?;
        }
        p.copy_from(&self.p)
    }

    fn bufs(&self, f: HaloField) -> Vec<&DevBuf<f64>> {
        match f {
            HaloField::Velocity => self.u.iter().collect(),
            HaloField::Intermediate => self.ustar.iter().collect(),
            HaloField::Pressure => vec![&self.p],
        }
    }
}

/// A device failure inside a step cannot be returned through the [`Backend`] trait, whose
/// steps are infallible on the CPU: it panics with the CUDA message, and the worker turns
/// the panic into its failure report (the whole job then ends).
fn or_die<T>(r: Result<T, CudaError>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}

impl<const D: usize> Backend<D> for CudaBackend<'_, D> {
    fn name(&self) -> &'static str {
        "cuda"
    }

    fn velocity_bc(&mut self, which: Velocity, t: f64) {
        or_die(self.try_velocity_bc(which, t))
    }

    fn intermediate_velocity(&mut self, dt: f64, rows: Range<usize>) {
        or_die(self.try_intermediate(dt, rows))
    }

    fn set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>) {
        or_die(self.try_set_rhs(dt, t_next, rows))
    }

    fn project_velocity(&mut self, dt: f64, rows: Range<usize>) -> f64 {
        or_die(self.try_project(dt, rows))
    }

    fn take_device_seconds(&mut self) -> Option<f64> {
        Some(device::take_busy_seconds())
    }

    fn max_speed(&self) -> f64 {
        or_die(self.try_max_speed())
    }

    fn fields(&mut self) -> (&[Vec<f64>; D], &[f64]) {
        for a in 0..D {
            or_die(self.u[a].read(0, &mut self.u_host[a]));
        }
        or_die(self.p.read(0, &mut self.p_host));
        (&self.u_host, &self.p_host)
    }

    fn keep_good(&mut self) {
        or_die(self.try_keep_good())
    }

    fn good_fields(&mut self) -> Option<([Vec<f64>; D], Vec<f64>)> {
        let (u, p) = self.good.as_ref()?;
        let mut uh: [Vec<f64>; D] = std::array::from_fn(|a| vec![0.0; u[a].len()]);
        let mut ph = vec![0.0; p.len()];
        for a in 0..D {
            or_die(u[a].read(0, &mut uh[a]));
        }
        or_die(p.read(0, &mut ph));
        Some((uh, ph))
    }

    fn pack(&self, f: HaloField, rows: Range<usize>, out: &mut Vec<f64>) {
        for b in self.bufs(f) {
            let s = out.len();
            out.resize(s + rows.len(), 0.0);
            or_die(b.read(rows.start, &mut out[s..]));
        }
    }

    fn unpack(&mut self, f: HaloField, rows: Range<usize>, data: &[f64]) {
        let n = rows.len();
        assert_eq!(data.len(), n * f.width(D), "halo message size");
        for (a, b) in self.bufs(f).into_iter().enumerate() {
            or_die(b.write(rows.start, &data[a * n..(a + 1) * n]));
        }
    }
}
