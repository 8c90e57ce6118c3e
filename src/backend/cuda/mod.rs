//! The CUDA backend: the same operations as [`crate::backend::cpu`], one kernel each in
//! `cuda/*.cu`, on the same structure-of-arrays layout (positions, neighbour CSR, stored
//! coefficients, fields) in device memory.
//!
//! Ordering: every kernel of a worker runs on its compute stream, without a wait after the
//! launch (each launch's event pair is read at the stage's end, where a fault surfaces).
//! A halo stays where it is: the sender records a per-field "ready" event and posts where
//! its rows lie ([`DeviceSource`]); the receiver's copy stream waits on that event, copies
//! device to device (peer to peer between GPUs) while the core kernel runs, and the compute
//! stream waits on the copy before the rows beside the halo (Fig. 5). After Set RHS an
//! inter-process event tells the solver rank the RHS is complete. The synchronous
//! [`DevBuf`] copies run on the legacy null stream, which the (blocking) streams order with.
//!
//! Boundary values that come from the BC table and the analytic solution (wall velocities,
//! exact dummy velocities, Dirichlet wall pressures, the PPE's boundary rows) are evaluated
//! on the host with the CPU's own functions and scattered by a kernel: they touch only the
//! boundary, and one formula then serves both backends. Everything per particle — the PPE's
//! Laplace rows and the error norms included — runs on the GPU.

pub mod device;
mod halo;
mod kernels;
pub mod launch;
mod park;
mod ppe;
mod steps;

use park::Parked;

use super::{
    Backend, BackendError, BackendResult, DeviceSource, ErrorSums, HaloCopies, HaloField, Velocity,
};
use crate::bc::{self, Boundaries, DummyVelocity};
use crate::flows::Flow;
use crate::lattice::Lattice;
use crate::operators::Sph;
use crate::ppe::{Ppe, RowKind};
use device::{CudaError, DevBuf, Event, Gpu, Stream};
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
    /// The pair weight's c₀, c₁, c₂ and 1/dp² ([`crate::operators::PairWeight`]).
    c0: f64,
    nb_slot: u64,
    stencil: u64,
    stencil_len: i64,
    c1: f64,
    c2: f64,
    inv_dp2: f64,
}

/// `struct Vec3` / `CVec3` of cuda/common.cuh.
#[repr(C)]
#[derive(Clone, Copy)]
struct Vec3Arg {
    c: [u64; 3],
}

// SAFETY: the layouts of `struct Vec3` and `struct CVec3` (cuda/common.cuh), checked by
// the test the_structs_passed_by_value_have_their_c_layout.
unsafe impl device::KernelArg for Vec3Arg {
    const C_TYPES: &'static [&'static str] = &["Vec3", "CVec3"];
}

fn vec3<const D: usize>(b: &[DevBuf<f64>; D]) -> Vec3Arg {
    let mut c = [0u64; 3];
    for a in 0..D {
        c[a] = b[a].ptr();
    }
    Vec3Arg { c }
}

/// `FLOW_TAYLOR_GREEN` and `FLOW_ANTUONO` of cuda/errors.cu: `ExactArg::kind`.
const FLOW_TAYLOR_GREEN: i32 = 0;
const FLOW_ANTUONO: i32 = 1;

/// `struct Exact` of cuda/errors.cu.
#[repr(C)]
#[derive(Clone, Copy)]
struct ExactArg {
    kind: i32,
    k: f64,
    theta: f64,
    phi: f64,
    psi: f64,
    nu: f64,
    rho: f64,
}

// SAFETY: the layout of `struct Sph` (cuda/common.cuh), checked by the test
// the_kernel_structs_have_the_rust_layouts.
unsafe impl device::KernelArg for SphArg {
    const C_TYPES: &'static [&'static str] = &["Sph"];
}

// SAFETY: the layout of `struct Exact` (cuda/errors.cu), checked by the same test.
unsafe impl device::KernelArg for ExactArg {
    const C_TYPES: &'static [&'static str] = &["Exact"];
}

/// The PPE's CSR arrays in device memory (the matrix the solver ranks open).
pub struct DevicePpe {
    pub row_start: DevBuf<usize>,
    pub col: DevBuf<u32>,
    pub val: DevBuf<f64>,
}

/// A halo copy in flight: its timing events, bytes and whether it came from another GPU.
struct CopyTimer {
    start: Event,
    end: Event,
    bytes: u64,
    peer: bool,
}

/// A kernel's name for dimension D (its 2D and 3D entry points).
fn by_dim<const D: usize>(two: &'static str, three: &'static str) -> &'static str {
    if D == 2 { two } else { three }
}

/// One partition's particles and fields on a GPU.
pub struct CudaBackend<'a, const D: usize> {
    lat: &'a Lattice<D>,
    flow: Flow,
    g: [f64; D],
    /// V, h, the kernel's α, the pair weight's c₀, c₁, c₂ and 1/dp², for
    /// [`CudaBackend::sph`].
    consts: [f64; 7],
    _pos: [DevBuf<f64>; D],
    kind: DevBuf<u8>,
    /// The neighbour lists: explicit (CSR over every particle) with stored coefficients,
    /// else in stencil form (`nb_slot` and `stencil` too; [`crate::neighbours::StencilNeighbours`]).
    _nb_start: DevBuf<i64>,
    _nb_j: DevBuf<u32>,
    _nb_slot: Option<DevBuf<u32>>,
    _stencil: Option<DevBuf<i64>>,
    _vg: Option<DevBuf<f64>>,
    row_kind: DevBuf<u8>,
    value: DevBuf<f64>,
    u: [DevBuf<f64>; D],
    ustar: [DevBuf<f64>; D],
    pub p: DevBuf<f64>,
    pub rhs: DevBuf<f64>,
    walls: DevBuf<u32>,
    /// The walls' velocities at t = 0 (component-major); at t they are these times
    /// [`Flow::velocity_decay`].
    wall_vals0: DevBuf<f64>,
    ext: [DevBuf<u32>; 3],
    exact_idx: DevBuf<u32>,
    /// The exact dummies' velocities at t = 0, as for the walls.
    exact_vals0: DevBuf<f64>,
    /// ∇p_exact(x, 0)/ρ at the walls with an exact velocity (0 at the others) and at the
    /// exact dummies, component-major: the pressure term of `time.boundary_data`.
    wall_grad0: DevBuf<f64>,
    exact_grad0: DevBuf<f64>,
    dir_rows: Vec<u32>,
    dir_idx: DevBuf<u32>,
    dir_vals: DevBuf<f64>,
    /// p_exact(x_W, 0) of the Dirichlet rows, when the flow decays uniformly.
    dir_p0: Option<DevBuf<f64>>,
    scratch: DevBuf<f64>,
    /// max |u^{n+1} − uⁿ| of the projections since the last [`Backend::take_change`].
    change: DevBuf<f64>,
    sums: DevBuf<f64>,
    /// The compute stream (every kernel) and the halo copy stream (Fig. 5).
    s: Stream,
    copy: Stream,
    /// Per field: recorded after the field's last write, before its halo is posted.
    ready: [Event; 3],
    /// Recorded after a halo copy; the compute stream waits on it.
    copied: Event,
    timers: Vec<CopyTimer>,
    spare_timers: Vec<(Event, Event)>,
    copies: HaloCopies,
    /// Contexts whose memory this one reaches directly (peer access enabled, or tried).
    peers: Vec<usize>,
    /// The inter-process event the solver rank waits on before it reads the RHS.
    pub rhs_event: ipc::cuda::CudaEvent,
    u_host: [Vec<f64>; D],
    p_host: Vec<f64>,
    /// The last good state on the device ([`Backend::keep_good`]), allocated at first use.
    good: Option<([DevBuf<f64>; D], DevBuf<f64>)>,
    /// The velocity at the start of a multi-stage step ([`Backend::keep_step_start`]),
    /// allocated at first use.
    start: Option<[DevBuf<f64>; D]>,
    /// The buffers [`CudaBackend::park`] moved to host memory, until `restore`.
    parked: Option<Parked<D>>,
    /// Last: fields drop in order, and the buffers, streams and events above must go
    /// while the context this may be the last holder of is alive.
    gpu: Arc<Gpu>,
}

impl<'a, const D: usize> CudaBackend<'a, D> {
    /// Upload a partition. `u` and `p` hold every local particle's initial values.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        gpu: Arc<Gpu>,
        sph: &Sph<'a, D>,
        bnd: &Boundaries,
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
        let vg = sph
            .stored_coefficients()
            .map(DevBuf::from_slice)
            .transpose()?;
        // Stored coefficients are indexed by pair, so their lists stay explicit.
        let (nb_start, nb_j, nb_slot, stencil) = if vg.is_some() {
            let start = sph.nb.start.iter().map(|&s| s as i64).collect::<Vec<_>>();
            (
                DevBuf::from_slice(&start)?,
                DevBuf::from_slice(&sph.nb.j)?,
                None,
                None,
            )
        } else {
            let f = sph.nb.stencil_form();
            (
                DevBuf::from_slice(&f.start)?,
                DevBuf::from_slice(&f.j)?,
                Some(DevBuf::from_slice(&f.slot)?),
                Some(DevBuf::from_slice(&f.stencil)?),
            )
        };
        let consts = [
            sph.vol,
            sph.kernel.h,
            sph.kernel.alpha(),
            sph.weight.c[0],
            sph.weight.c[1],
            sph.weight.c[2],
            sph.weight.inv_dp2,
        ];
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
        let wall_vals0 = DevBuf::from_slice(&component_major(
            bnd.walls
                .iter()
                .map(|&(w, b)| bc::wall_velocity::<D>(b, &flow, &lat.x(w as usize), 0.0)),
        ))?;
        let (mut ed, mut ew, mut ei, mut exact) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (d, b) in lat.dummies.iter().zip(&bnd.dummies) {
            match bc::rule(*b).dummy_velocity {
                DummyVelocity::Extrapolated => {
                    ed.push(d.dummy);
                    ew.push(d.wall);
                    ei.push(d.interp);
                }
                DummyVelocity::Exact => exact.push(d.dummy),
                DummyVelocity::Polynomial => {
                    return Err(CudaError(
                        "the polynomial wall closure runs on the CPU backend only".into(),
                    ));
                }
            }
        }
        let ext = [
            DevBuf::from_slice(&ed)?,
            DevBuf::from_slice(&ew)?,
            DevBuf::from_slice(&ei)?,
        ];
        let dir_rows: Vec<u32> = (0..owned)
            .filter(|&i| ppe.kind[i] == RowKind::ExactDirichlet)
            .map(|i| i as u32)
            .collect();
        Ok(CudaBackend {
            lat,
            flow,
            g,
            consts,
            _pos: pos,
            kind,
            _nb_start: nb_start,
            _nb_j: nb_j,
            _nb_slot: nb_slot,
            _stencil: stencil,
            _vg: vg,
            row_kind,
            value,
            u: ud,
            ustar: usd,
            p: DevBuf::from_slice(&p)?,
            rhs: DevBuf::zeros(owned)?,
            walls,
            wall_vals0,
            ext,
            exact_idx: DevBuf::from_slice(&exact)?,
            exact_vals0: DevBuf::from_slice(&component_major(exact.iter().map(|&i| {
                flow.exact::<D>(&lat.x(i as usize), 0.0)
                    .map_or([0.0; D], |(u, _)| u)
            })))?,
            wall_grad0: DevBuf::from_slice(&component_major(bnd.walls.iter().map(|&(w, b)| {
                let exact = bc::rule(b).velocity == bc::WallVelocity::Exact;
                exact
                    .then(|| flow.exact_pressure_gradient::<D>(&lat.x(w as usize), 0.0))
                    .flatten()
                    .unwrap_or([0.0; D])
            })))?,
            exact_grad0: DevBuf::from_slice(&component_major(exact.iter().map(|&i| {
                flow.exact_pressure_gradient::<D>(&lat.x(i as usize), 0.0)
                    .unwrap_or([0.0; D])
            })))?,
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
            change: DevBuf::zeros(1)?,
            sums: DevBuf::zeros(7)?,
            s: Stream::new()?,
            copy: Stream::new()?,
            ready: [Event::new(false)?, Event::new(false)?, Event::new(false)?],
            copied: Event::new(false)?,
            timers: Vec::new(),
            spare_timers: Vec::new(),
            copies: HaloCopies::default(),
            peers: Vec::new(),
            rhs_event: ipc::cuda::CudaEvent::new().map_err(|e| CudaError(e.to_string()))?,
            u_host: std::array::from_fn(|_| vec![0.0; n]),
            p_host: vec![0.0; n],
            good: None,
            start: None,
            parked: None,
            gpu,
        })
    }

    /// The kernels' geometry argument, from the buffers as they are now (park and
    /// restore replace them).
    fn sph(&self) -> SphArg {
        let mut pos = [0u64; 3];
        for a in 0..D {
            pos[a] = self._pos[a].ptr();
        }
        let [vol, h, alpha, c0, c1, c2, inv_dp2] = self.consts;
        SphArg {
            pos,
            nb_start: self._nb_start.ptr(),
            nb_j: self._nb_j.ptr(),
            vg: self._vg.as_ref().map_or(0, |v| v.ptr()),
            vol,
            h,
            alpha,
            c0,
            nb_slot: self._nb_slot.as_ref().map_or(0, |b| b.ptr()),
            stencil: self._stencil.as_ref().map_or(0, |b| b.ptr()),
            stencil_len: self._stencil.as_ref().map_or(0, |b| b.len() as i64),
            c1,
            c2,
            inv_dp2,
        }
    }

    fn field(&self, which: Velocity) -> Vec3Arg {
        match which {
            Velocity::Current => vec3(&self.u),
            Velocity::Intermediate => vec3(&self.ustar),
        }
    }
}

/// Per-entry vectors in the kernels' component-major layout (component a of entry k at
/// a·n + k).
fn component_major<const D: usize>(v: impl ExactSizeIterator<Item = [f64; D]>) -> Vec<f64> {
    let n = v.len();
    let mut out = vec![0.0; D * n];
    for (k, x) in v.enumerate() {
        for a in 0..D {
            out[a * n + k] = x[a];
        }
    }
    out
}

/// `f` on each buffer of a per-axis array.
fn each<T, R, const D: usize>(
    b: &mut [T; D],
    mut f: impl FnMut(&mut T) -> Result<R, CudaError>,
) -> Result<[R; D], CudaError> {
    let v: Vec<R> = b.iter_mut().map(&mut f).collect::<Result<_, _>>()?;
    v.try_into().map_err(|_| CudaError("dimension".into()))
}

impl<const D: usize> Backend<D> for CudaBackend<'_, D> {
    fn name(&self) -> &'static str {
        "cuda"
    }

    fn velocity_bc(
        &mut self,
        which: Velocity,
        t: f64,
        pressure: crate::bc::PressureTerm,
    ) -> BackendResult<()> {
        Ok(self.try_velocity_bc(which, t, pressure)?)
    }

    fn intermediate_velocity(&mut self, dt: f64, _t: f64, rows: Range<usize>) -> BackendResult<()> {
        // The CUDA backend refuses the flows with a body-force field (their force needs t).
        Ok(self.try_intermediate(dt, rows)?)
    }

    fn set_rhs(&mut self, dt: f64, t_next: f64, rows: Range<usize>) -> BackendResult<()> {
        Ok(self.try_set_rhs(dt, t_next, rows)?)
    }

    fn project_velocity(&mut self, dt: f64, rows: Range<usize>) -> BackendResult<()> {
        Ok(self.try_project(dt, rows)?)
    }

    fn keep_step_start(&mut self) -> BackendResult<()> {
        Ok(self.try_keep_step_start()?)
    }

    fn blend_step_start(&mut self, keep: f64) -> BackendResult<()> {
        Ok(self.try_blend_step_start(keep)?)
    }

    fn take_change(&mut self) -> BackendResult<f64> {
        Ok(self.try_take_change()?)
    }

    fn take_device_seconds(&mut self) -> BackendResult<Option<f64>> {
        let s = device::take_busy_seconds()?;
        self.drain_timers()?;
        Ok(Some(s))
    }

    fn post_device(
        &mut self,
        f: HaloField,
        rows: Range<usize>,
    ) -> BackendResult<Option<DeviceSource>> {
        Ok(Some(self.try_post_device(f, rows)?))
    }

    fn receive_device(
        &mut self,
        f: HaloField,
        rows: Range<usize>,
        src: &DeviceSource,
    ) -> BackendResult<()> {
        Ok(self.try_receive_device(f, rows, src)?)
    }

    fn halo_copies(&mut self) -> BackendResult<Option<HaloCopies>> {
        self.drain_timers()?;
        Ok(Some(self.copies))
    }

    fn rhs_ready(&mut self) -> BackendResult<()> {
        // SAFETY: the event and the stream belong to this GPU's context.
        unsafe { self.rhs_event.record(self.s.raw()) }.map_err(|e| BackendError(e.to_string()))
    }

    fn error_sums(&mut self, t: f64, shift: [f64; 2]) -> BackendResult<ErrorSums> {
        Ok(self.try_error_sums(t, shift)?)
    }

    fn max_speed(&self) -> BackendResult<f64> {
        Ok(self.try_max_speed()?)
    }

    fn fields(&mut self) -> BackendResult<(&[Vec<f64>; D], &[f64])> {
        for a in 0..D {
            self.u[a].read(0, &mut self.u_host[a])?;
        }
        self.p.read(0, &mut self.p_host)?;
        Ok((&self.u_host, &self.p_host))
    }

    fn keep_good(&mut self) -> BackendResult<()> {
        Ok(self.try_keep_good()?)
    }

    fn good_fields(&mut self) -> BackendResult<Option<super::HostFields<D>>> {
        let Some((u, p)) = self.good.as_ref() else {
            return Ok(None);
        };
        let mut uh: [Vec<f64>; D] = std::array::from_fn(|a| vec![0.0; u[a].len()]);
        let mut ph = vec![0.0; p.len()];
        for a in 0..D {
            u[a].read(0, &mut uh[a])?;
        }
        p.read(0, &mut ph)?;
        Ok(Some((uh, ph)))
    }

    fn pack(&self, f: HaloField, rows: Range<usize>, out: &mut Vec<f64>) -> BackendResult<()> {
        for b in self.bufs(f) {
            let s = out.len();
            out.resize(s + rows.len(), 0.0);
            b.read(rows.start, &mut out[s..])?;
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
        for (a, b) in self.bufs(f).into_iter().enumerate() {
            b.write(rows.start, &data[a * n..(a + 1) * n])?;
        }
        Ok(())
    }
}

/// The contracts between Rust and the kernels: the `#define`d codes of cuda/*.cu(h) are the
/// Rust enums' discriminants, and each struct passed by value has the layout its C
/// declaration gets on x86-64 (every field at the offset the C rules put it, the same
/// size), read from the kernel sources themselves.
#[cfg(test)]
mod contracts {
    use super::*;
    use crate::lattice::Kind;

    fn source(file: &str) -> String {
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file))
            .unwrap()
    }

    fn define(src: &str, name: &str) -> i64 {
        src.lines()
            .find_map(|l| {
                let mut w = l.split_whitespace();
                (w.next() == Some("#define") && w.next() == Some(name))
                    .then(|| w.next().and_then(|v| v.parse().ok()))
                    .flatten()
            })
            .unwrap_or_else(|| panic!("no #define {name}"))
    }

    /// (size, alignment) of a C field type on x86-64.
    fn c_type(t: &str) -> (usize, usize) {
        if t.contains('*') {
            return (8, 8);
        }
        match t.trim_start_matches("const ").trim() {
            "double" | "long" => (8, 8),
            "int" | "unsigned" => (4, 4),
            "bool" => (1, 1),
            other => panic!("a field type the contract test does not know: {other}"),
        }
    }

    /// The offsets and size of `struct name { … };` in `src`, by the C layout rules.
    fn c_layout(src: &str, name: &str) -> (Vec<usize>, usize) {
        let start = src
            .find(&format!("struct {name} {{"))
            .unwrap_or_else(|| panic!("no struct {name}"));
        let body = &src[start..src[start..].find("};").map(|e| start + e).unwrap()];
        let body: String = body[body.find('{').unwrap() + 1..]
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join(" ");
        let (mut offsets, mut at, mut align) = (Vec::new(), 0usize, 1usize);
        for decl in body.split(';') {
            let decl = decl.trim();
            if decl.is_empty() {
                continue;
            }
            // `double vol, h` or `const double* pos0` or `double* c[3]`: the type is what
            // precedes the first name.
            let first = decl.split(',').next().unwrap();
            let cut = first.rfind(['*', ' ']).unwrap();
            let (ty, names) = (&first[..=cut], decl[cut + 1..].to_string());
            let (size, al) = c_type(ty);
            for n in names.split(',') {
                let count: usize = n
                    .split('[')
                    .nth(1)
                    .map_or(1, |c| c.trim_end_matches(']').trim().parse().unwrap());
                at = at.div_ceil(al) * al;
                for k in 0..count {
                    offsets.push(at + k * size);
                }
                at += size * count;
                align = align.max(al);
            }
        }
        (offsets, at.div_ceil(align) * align)
    }

    /// Every kernel the host code launches by name is declared in cuda/*.cu (its
    /// arguments are then checked against the declaration at each launch).
    #[test]
    fn every_launched_kernel_is_declared() {
        let declared = device::kernel_names();
        let mut launched = 0;
        for file in [
            "src/backend/cuda/steps.rs",
            "src/backend/cuda/ppe.rs",
            "src/parallel/split.rs",
        ] {
            let text = source(file);
            for call in text
                .split("launch(")
                .skip(1)
                .chain(text.split("by_dim::<D>(").skip(1))
            {
                let head = &call[..call.find(')').unwrap_or(call.len())];
                for name in head.split('"').skip(1).step_by(2) {
                    launched += 1;
                    assert!(
                        declared.contains(&name),
                        "{file}: kernel {name} is not declared"
                    );
                }
            }
        }
        assert!(launched >= 20, "{launched} kernel names found");
    }

    #[test]
    fn the_kernels_codes_are_the_rust_enums() {
        let common = source("cuda/common.cuh");
        for (name, v) in [
            ("KIND_FLUID", Kind::Fluid as i64),
            ("KIND_WALL", Kind::Wall as i64),
            ("KIND_DUMMY", Kind::Dummy as i64),
            ("ROW_LAPLACE", RowKind::Laplace as i64),
            ("ROW_EXACT_DIRICHLET", RowKind::ExactDirichlet as i64),
            ("ROW_DUMMY_DIRICHLET", RowKind::DummyDirichlet as i64),
            ("ROW_DUMMY_NEUMANN", RowKind::DummyNeumann as i64),
            ("ROW_PIN", RowKind::Pin as i64),
            ("ROW_DUMMY_MOMENTUM", RowKind::DummyMomentum as i64),
        ] {
            assert_eq!(define(&common, name), v, "{name}");
        }
        let errors = source("cuda/errors.cu");
        assert_eq!(
            define(&errors, "FLOW_TAYLOR_GREEN"),
            FLOW_TAYLOR_GREEN as i64
        );
        assert_eq!(define(&errors, "FLOW_ANTUONO"), FLOW_ANTUONO as i64);
    }

    #[test]
    fn the_structs_passed_by_value_have_their_c_layout() {
        use std::mem::{offset_of, size_of};
        let common = source("cuda/common.cuh");
        let (off, size) = c_layout(&common, "Sph");
        let rust = [
            offset_of!(SphArg, pos),
            offset_of!(SphArg, pos) + 8,
            offset_of!(SphArg, pos) + 16,
            offset_of!(SphArg, nb_start),
            offset_of!(SphArg, nb_j),
            offset_of!(SphArg, vg),
            offset_of!(SphArg, vol),
            offset_of!(SphArg, h),
            offset_of!(SphArg, alpha),
            offset_of!(SphArg, c0),
            offset_of!(SphArg, nb_slot),
            offset_of!(SphArg, stencil),
            offset_of!(SphArg, stencil_len),
            offset_of!(SphArg, c1),
            offset_of!(SphArg, c2),
            offset_of!(SphArg, inv_dp2),
        ];
        assert_eq!(off, rust, "struct Sph");
        assert_eq!(size, size_of::<SphArg>(), "struct Sph");
        let (off, size) = c_layout(&common, "Vec3");
        assert_eq!(off, [0, 8, 16]);
        assert_eq!(size, size_of::<Vec3Arg>());
        let errors = source("cuda/errors.cu");
        let (off, size) = c_layout(&errors, "Exact");
        let rust = [
            offset_of!(ExactArg, kind),
            offset_of!(ExactArg, k),
            offset_of!(ExactArg, theta),
            offset_of!(ExactArg, phi),
            offset_of!(ExactArg, psi),
            offset_of!(ExactArg, nu),
            offset_of!(ExactArg, rho),
        ];
        assert_eq!(off, rust, "struct Exact");
        assert_eq!(size, size_of::<ExactArg>(), "struct Exact");
    }
}
