//! A worker's main loop (the paper's ST): each step's stages around the halo exchange
//! (Fig. 5), the outputs it is asked for, and why it stops.

use super::halo::Links;
use super::handoff::{await_pressure, send_fields};
use super::partition::Part;
use super::protocol::{Command, Injection, Report};
use crate::backend::cuda::device;
use crate::backend::{Backend, HaloField, Velocity};
use crate::lattice::Lattice;
use crate::measure::memory;
use crate::measure::stage;
use crossbeam_channel::Receiver;
use tracing::info_span;

/// Why a worker stopped: its own fault, or a neighbour that stopped first (then the
/// neighbour's report is the one that explains the job's end).
#[derive(Debug)]
pub struct Failure {
    pub message: String,
    pub neighbour_stopped: bool,
}

impl From<String> for Failure {
    fn from(message: String) -> Self {
        Failure {
            message,
            neighbour_stopped: false,
        }
    }
}

impl From<ipc::IpcError> for Failure {
    fn from(e: ipc::IpcError) -> Self {
        Failure::from(crate::error::RunError::from(e).to_string())
    }
}

impl From<crate::backend::BackendError> for Failure {
    fn from(e: crate::backend::BackendError) -> Self {
        Failure::from(e.0)
    }
}

impl From<crate::parallel::halo::HaloError> for Failure {
    fn from(e: crate::parallel::halo::HaloError) -> Self {
        Failure {
            neighbour_stopped: matches!(e, crate::parallel::halo::HaloError::Disconnected { .. }),
            message: e.to_string(),
        }
    }
}
/// On a device backend, the stage span about to close takes its time from the GPU's
/// events (its kernels' time); its host time is kept beside it (trace.rs).
pub(super) fn device_time<const D: usize, B: Backend<D>>(be: &mut B) -> Result<(), Failure> {
    if let Some(s) = be.take_device_seconds()? {
        crate::measure::trace::span_device_seconds(s);
    }
    Ok(())
}

/// The main loop of a worker, on either backend.
#[allow(clippy::too_many_arguments)]
pub(super) fn drive<const D: usize, B: Backend<D>>(
    mut be: B,
    lat: &Lattice<D>,
    flow: &crate::flows::Flow,
    dir: &crate::output::RunDir,
    links: &mut Links,
    commands: &Receiver<Command>,
    send: &dyn Fn(Report<D>) -> Result<(), String>,
    part: &Part,
    inject: Option<Injection>,
    gpu: Option<&device::Gpu>,
    t_start: f64,
    keep: bool,
) -> Result<(), Failure> {
    let k = part.index;
    memory::checkpoint(
        stage::START_MAIN_LOOP,
        gpu.and_then(device::Gpu::used_bytes),
    );
    be.velocity_bc(Velocity::Current, t_start, None)?;
    send(Report::Ready {
        umax: be.max_speed()?,
        change: f64::NAN,
    })?;
    let inner = part.inner.clone();
    let [b0, b1] = part.boundary_rows();
    // The main loop starts with the first command, as the coordinator's and the solver
    // ranks' do: the wait for the others' set-up before it is not the loop's time.
    let Ok(first) = commands.recv() else {
        return Ok(());
    };
    let mut first = Some(first);
    // The time of the state the backend holds. A step leaves u* on the walls and dummies
    // (eq. 8's boundary values; with the incremental or consistent data u_bc + (Δt/ρ)∇p,
    // not the wall's velocity): an output sets them to uⁿ's first, as the next step does.
    let mut t_now = t_start;
    let mut main_loop = Some(info_span!(stage::MAIN_LOOP).entered());
    loop {
        let cmd = match first.take().map_or_else(|| commands.recv(), Ok) {
            Ok(c) => c,
            Err(_) => return Ok(()),
        };
        match cmd {
            Command::Go {
                step,
                t,
                dt,
                stage: this,
            } => {
                if inject == Some(Injection::Worker { k, step }) {
                    return Err(format!(
                        "step {step}: injected failure (--inject-failure worker:{k}:{step})"
                    )
                    .into());
                }
                if keep && this.keep_good {
                    be.keep_good()?;
                }
                if this.keep_start {
                    be.keep_step_start()?;
                }
                {
                    let _s = info_span!(stage::INTERMEDIATE_VELOCITY).entered();
                    be.take_device_seconds()?;
                    step_one(links, &mut be, step, t, dt, &inner, [&b0, &b1])?;
                    be.velocity_bc(
                        Velocity::Intermediate,
                        t + dt,
                        this.consistent.then_some((dt, t)),
                    )?;
                    device_time(&mut be)?;
                }
                {
                    let _s = info_span!(stage::SET_RHS).entered();
                    step_two(links, &mut be, step, &inner, [&b0, &b1], |be, r| {
                        be.set_rhs(dt, if this.consistent { t } else { t + dt }, r)
                    })?;
                    device_time(&mut be)?;
                }
                send(Report::RhsReady)?;
                if !await_pressure(&mut be, commands, send, part, step)? {
                    return Ok(());
                }
                let change = {
                    let _s = info_span!(stage::PROJECT_VELOCITY).entered();
                    be.take_device_seconds()?;
                    exchange(
                        links,
                        &mut be,
                        HaloField::Pressure,
                        step,
                        |be, r| be.project_velocity(dt, r),
                        &inner,
                        [&b0, &b1],
                    )?;
                    let mut change = be.take_change()?;
                    if this.keep > 0.0 {
                        be.blend_step_start(this.keep)?;
                        be.velocity_bc(Velocity::Current, this.t_end, None)?;
                        change = be.take_change()?;
                    }
                    device_time(&mut be)?;
                    change
                };
                t_now = if this.keep > 0.0 { this.t_end } else { t + dt };
                send(Report::Ready {
                    umax: be.max_speed()?,
                    change,
                })?;
            }
            Command::Settle { step, t, dt } => {
                t_now = t;
                {
                    let _s = info_span!(stage::INTERMEDIATE_VELOCITY).entered();
                    step_one(links, &mut be, step, t, dt, &inner, [&b0, &b1])?;
                    be.velocity_bc(Velocity::Intermediate, t + dt, None)?;
                    be.settle_velocity(dt, t)?;
                }
                {
                    let _s = info_span!(stage::SET_RHS).entered();
                    step_two(links, &mut be, step, &inner, [&b0, &b1], |be, r| {
                        be.set_rhs_settle(dt, t, r)
                    })?;
                }
                send(Report::RhsReady)?;
                if !await_pressure(&mut be, commands, send, part, step)? {
                    return Ok(());
                }
                // The settled pressure's halo, for the next settling solve's gradients.
                exchange(
                    links,
                    &mut be,
                    HaloField::Pressure,
                    step,
                    |_, _| Ok(()),
                    &inner,
                    [&b0, &b1],
                )?;
                send(Report::Ready {
                    umax: be.max_speed()?,
                    change: be.settle_change()?,
                })?;
            }
            Command::Gather { good } => {
                if !good {
                    be.velocity_bc(Velocity::Current, t_now, None)?;
                }
                send_fields(&mut be, part, good, send)?
            }
            Command::ErrorSums { t, shift } => {
                be.velocity_bc(Velocity::Current, t_now, None)?;
                send(Report::ErrorSums(be.error_sums(t, shift)?))?
            }
            Command::Vtk { step } => {
                be.velocity_bc(Velocity::Current, t_now, None)?;
                let (u, pr) = be.fields()?;
                let piece = match &flow.singular {
                    // The whole fields: the subtracted singular part added back.
                    Some(_) => {
                        let (mut u, mut pr) = (u.clone(), pr.to_vec());
                        flow.add_singular(lat, &mut u, &mut pr);
                        crate::output::vtk::Piece::of(lat, &u, &pr, k as i32)
                    }
                    None => crate::output::vtk::Piece::of(lat, u, pr, k as i32),
                };
                let name = crate::output::vtk::piece_name(step, k);
                dir.make_folder("vtk").map_err(|e| e.to_string())?;
                dir.write(&format!("vtk/{name}"), &crate::output::vtk::vtu(&piece))
                    .map_err(|e| e.to_string())?;
                send(Report::VtkWritten(name))?;
            }
            Command::EndLoop => {
                if main_loop.take().is_some() {
                    memory::checkpoint(stage::END_MAIN_LOOP, gpu.and_then(device::Gpu::used_bytes));
                }
            }
            Command::Stop => {
                if main_loop.take().is_some() {
                    memory::checkpoint(stage::END_MAIN_LOOP, gpu.and_then(device::Gpu::used_bytes));
                }
                send(Report::Done {
                    halo_wait_seconds: links.waited.as_secs_f64(),
                    halo_copies: be.halo_copies()?,
                    between_nodes: links.between,
                })?;
                return Ok(());
            }
            c => return Err(format!("unexpected {c:?} in the main loop").into()),
        }
    }
}

/// Step 1 from the state at t: the walls' and dummies' velocity, then eq. 8 around the
/// velocity halo.
fn step_one<const D: usize, B: Backend<D>>(
    links: &mut Links,
    be: &mut B,
    step: u64,
    t: f64,
    dt: f64,
    inner: &std::ops::Range<usize>,
    boundary: [&std::ops::Range<usize>; 2],
) -> Result<(), Failure> {
    be.velocity_bc(Velocity::Current, t, None)?;
    exchange(
        links,
        be,
        HaloField::Velocity,
        step,
        |be, r| be.intermediate_velocity(dt, t, r),
        inner,
        boundary,
    )
}

/// Step 2: the right-hand side (`compute`: a step's or a settling solve's) around the
/// intermediate velocity's halo, then handed to the solve.
fn step_two<const D: usize, B: Backend<D>>(
    links: &mut Links,
    be: &mut B,
    step: u64,
    inner: &std::ops::Range<usize>,
    boundary: [&std::ops::Range<usize>; 2],
    compute: impl FnMut(&mut B, std::ops::Range<usize>) -> crate::backend::BackendResult<()>,
) -> Result<(), Failure> {
    exchange(
        links,
        be,
        HaloField::Intermediate,
        step,
        compute,
        inner,
        boundary,
    )?;
    Ok(be.rhs_ready()?)
}

/// Fig. 5 around one step: poison (if on) → post my halo → compute the inner rows → wait
/// for and copy the neighbours' halos → compute the rows beside the halo.
fn exchange<const D: usize, B: Backend<D>>(
    links: &mut Links,
    be: &mut B,
    f: HaloField,
    step: u64,
    mut compute: impl FnMut(&mut B, std::ops::Range<usize>) -> crate::backend::BackendResult<()>,
    inner: &std::ops::Range<usize>,
    boundary: [&std::ops::Range<usize>; 2],
) -> Result<(), Failure> {
    links.poison(be, f)?;
    links.post(be, f, step)?;
    compute(be, inner.clone())?;
    links.receive(be, f, step)?;
    for r in boundary {
        compute(be, r.clone())?;
    }
    Ok(())
}
