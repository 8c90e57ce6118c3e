//! The main loop on rank 0 (Fig. 4 g–k): each step's blow-up test, Δt, steps 1–2 on the
//! workers, the solve on every rank, step 3; the periodic checkpoints, the VTK series, a
//! signal's stop and the steady state.

use super::blowup::{Speeds, blown_up};
use super::coordinator::{Coordinator, History, Kept, LoopEnd, Solve0, ring};
use super::plan::time_step;
use super::protocol::{Command, Injection, Report, StageCommand, control};
use crate::backend::cuda::device::Gpu;
use crate::error::RunError;
use crate::measure::memory;
use crate::measure::stage;
use crate::profile::{BoundaryData, ProgressMode};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::Ordering;
use std::time::Instant;
use tracing::info_span;

/// A solve's figures and the workers' reports after it: (max |u|, change) each.
type Solved = (crate::solver::SolveInfo, Vec<(f64, f64)>);

impl<const D: usize> Coordinator<'_, D> {
    /// The main loop: steps until the end time, a steady state, a signal or a failure.
    pub(super) fn main_loop(
        &self,
        solve: &mut Solve0,
        h: &mut History,
        mut ready: Vec<f64>,
    ) -> Result<LoopEnd, RunError> {
        let (p, end) = (self.p, self.p.time.end_time);
        let bar = if self.opts.quiet || p.output.progress == ProgressMode::Never {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::with_draw_target(Some(1000), ProgressDrawTarget::stderr());
            if let Ok(style) =
                ProgressStyle::with_template("{bar:30} {percent:>3}% eta {eta} | {msg}")
            {
                b.set_style(style);
            }
            b
        };
        let mut series = Vec::new();
        self.write_vtk(h.step, h.t, &mut series)?;
        if let Some(Injection::Disk { bytes }) = self.opts.inject {
            let lim = libc::rlimit {
                rlim_cur: bytes,
                rlim_max: bytes,
            };
            // SAFETY: setrlimit reads the struct it is given; it limits this process only.
            unsafe { libc::setrlimit(libc::RLIMIT_FSIZE, &lim) };
        }
        let loop_start = Instant::now();
        let _watching = solve.watch.start();
        let mut last_checkpoint = Instant::now();
        let main_loop = info_span!(stage::MAIN_LOOP).entered();
        let mut kept: Option<Kept> = None;
        // max |u| at the start of the step before, for the one-step growth test.
        let mut before: Option<f64> = None;
        let mut speeds = Speeds::new(p);
        let (mut steady, mut terminated) = (false, false);
        while h.t < end * (1.0 - 1e-12) {
            if let Some(m) = p.time.max_steps
                && h.step >= m
            {
                return Err(RunError::MaxSteps {
                    step: h.step,
                    time: h.t,
                    end_time: end,
                });
            }
            let umax = ready
                .iter()
                .fold(0.0f64, |m, &u| if u.is_nan() { f64::NAN } else { m.max(u) });
            tracing::debug!(step = h.step, t = h.t, umax, "start of step");
            if let Some(what) = blown_up(p, umax, before).or_else(|| speeds.rose(p, umax)) {
                let e = RunError::BlowUp {
                    step: h.step,
                    time: h.t,
                    what,
                };
                return Err(self.keep_last_good(e, kept, h));
            }
            // The workers keep the state at the start of this step as the last good one,
            // unless it shows growth already: then the kept one stays the state from
            // before growth began.
            let keep_this = speeds.keep(p, umax);
            speeds.see(umax, h.step);
            before = Some(umax);
            let start = Kept {
                step: h.step,
                t: h.t,
                len: h.dts.len(),
                umax,
            };
            solve.watch.progress(h.step);
            let step_start = Instant::now();
            let (after, change) = match self.step(solve, h, umax, keep_this) {
                Ok(r) => r,
                Err((e, keep)) => {
                    return Err(if keep {
                        self.keep_last_good(e, if keep_this { Some(start) } else { kept }, h)
                    } else {
                        e
                    });
                }
            };
            solve.watch.step_took(step_start.elapsed().as_secs_f64());
            solve.watch.progress(h.step);
            if keep_this {
                kept = Some(start);
            }
            ready = after;
            let dt = *h.dts.last().unwrap_or(&0.0);
            bar.set_position((1000.0 * h.t / end) as u64);
            bar.set_message(format!(
                "step {} t = {:.4} solver its {}",
                h.step,
                h.t,
                h.its.last().copied().unwrap_or(0)
            ));
            if p.output
                .vtk_interval_steps
                .is_some_and(|k| h.step.is_multiple_of(k))
            {
                self.write_vtk(h.step, h.t, &mut series)?;
            }
            if self.signalled() {
                self.checkpoint_now(solve, h, true)?;
                terminated = true;
                break;
            }
            let every = p.output.checkpoint_interval_seconds;
            if p.output
                .checkpoint_interval_steps
                .is_some_and(|k| h.step.is_multiple_of(k))
                || (every > 0.0 && last_checkpoint.elapsed().as_secs_f64() >= every)
            {
                self.checkpoint_now(solve, h, false)?;
                last_checkpoint = Instant::now();
            }
            if let Some(tol) = p.time.steady_tolerance
                && change / dt < tol
            {
                steady = true;
                break;
            }
        }
        // A signal that came in the last step: the job stops as for any signal (mpirun ends
        // it with exit 1 whatever this rank does), with its checkpoint, not "completed".
        if !terminated && self.signalled() {
            self.checkpoint_now(solve, h, true)?;
            terminated = true;
        }
        // The pressure settled at the end time (output.settle_pressure), the velocity held:
        // each solve one defect-correction step, numbered past the run's steps.
        let mut settle_changes = Vec::new();
        if let (false, Some(&dt)) = (terminated, h.dts.last()) {
            for k in 0..u64::from(p.output.settle_pressure) {
                let step = h.step + 1 + k;
                self.broadcast(Command::Settle { step, t: h.t, dt })?;
                let (info, after) = self.solve_once(solve, step).map_err(|(e, _)| e)?;
                let change = after.iter().fold(0.0f64, |m, a| m.max(a.1));
                tracing::info!(
                    solve = k + 1,
                    iterations = info.iterations,
                    change,
                    "the pressure settled at the end time"
                );
                settle_changes.push(change);
            }
        }
        drop(main_loop);
        self.broadcast(Command::EndLoop)?;
        memory::checkpoint(
            stage::END_MAIN_LOOP,
            solve.gpu.as_deref().and_then(Gpu::used_bytes),
        );
        self.write_vtk(h.step, h.t, &mut series)?;
        bar.finish_and_clear();
        Ok(LoopEnd {
            steady,
            terminated,
            settle_changes,
            main_loop_seconds: loop_start.elapsed().as_secs_f64(),
        })
    }

    /// The periodic checkpoint, told to the watch; after a signal (`signal`) also recorded
    /// in metrics.json as the signal's own, in case the process is killed before the
    /// run's final record.
    fn checkpoint_now(&self, solve: &Solve0, h: &History, signal: bool) -> Result<(), RunError> {
        solve
            .watch
            .checkpointing(h.step, || self.save_periodic(h))?;
        if signal {
            solve.watch.record_signal(h.step);
        }
        Ok(())
    }

    /// Whether a signal asked the run to stop.
    fn signalled(&self) -> bool {
        self.opts
            .terminate
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// One time step from the history's end: Δt, then each stage of `time.scheme` (steps
    /// 1–2 on the workers, the solve on every rank, step 3 and the stage's blend). Returns
    /// each worker's max |u| after it and the largest velocity change; an error says
    /// whether the last good state is worth keeping for it. The step's iterations are
    /// its stages' sum, its residual their largest.
    fn step(
        &self,
        solve: &mut Solve0,
        h: &mut History,
        umax: f64,
        keep_good: bool,
    ) -> Result<(Vec<f64>, f64), (RunError, bool)> {
        let (p, end, step, t) = (self.p, self.p.time.end_time, h.step, h.t);
        crate::output::last_word::at_step(step);
        if self.opts.inject == Some(Injection::Memory { step }) {
            // A petabyte: more than any host's memory or address space.
            let v: Vec<u8> = Vec::with_capacity(std::hint::black_box(1usize << 50));
            std::hint::black_box(&v);
        }
        let plain = |e: RunError| (e, false);
        let dt = time_step(p, umax, t);
        let stages = p.time.scheme.stages();
        let (mut iterations, mut residual) = (0u32, 0.0f64);
        let mut after = Vec::new();
        for (k, st) in stages.iter().enumerate() {
            let this = StageCommand {
                first: k == 0,
                keep_good: k == 0 && keep_good,
                keep_start: k == 0 && stages.len() > 1,
                keep: st.keep,
                t_end: t + st.end * dt,
                consistent: p.time.boundary_data == BoundaryData::Consistent,
            };
            self.broadcast(Command::Go {
                step,
                t: t + st.start * dt,
                dt,
                stage: this,
            })
            .map_err(plain)?;
            let (info, ready) = self.solve_once(solve, step)?;
            iterations += info.iterations;
            residual = residual.max(info.residual);
            after = ready;
        }
        let change = after.iter().fold(0.0f64, |m, a| m.max(a.1));
        h.t = if end - (t + dt) < 1e-9 * dt {
            end
        } else {
            t + dt
        };
        h.step += 1;
        h.dts.push(dt);
        h.its.push(iterations);
        h.res.push(residual);
        Ok((after.iter().map(|a| a.0).collect(), change))
    }

    /// One solve of `step`'s PPE on every rank, once the workers' right-hand sides are in
    /// place: the solver ranks rung and awaited, hypre run, the workers told; their
    /// reports after it (max |u|, change). An error says whether the last good state is
    /// worth keeping for it.
    fn solve_once(&self, solve: &mut Solve0, step: u64) -> Result<Solved, (RunError, bool)> {
        let plain = |e: RunError| (e, false);
        {
            let _s = info_span!(stage::SYNCHRONISE_PRE_SOLVE).entered();
            self.gather("the right-hand sides", |_, r| {
                matches!(r, Report::RhsReady).then_some(())
            })
            .map_err(plain)?;
        }
        let info = {
            let _s = info_span!(stage::SOLVE_PPE).entered();
            self.order_nodes(super::bridge::NodeCommand::Solve { step })
                .map_err(plain)?;
            for ctl in solve.controls.iter() {
                ring(ctl, control::SOLVE, step);
            }
            // No collective before every rank has taken the solve up: a rank that
            // does not answer is named, and a signal is heard, while rank 0 waits.
            solve.watch.await_taken(step).map_err(plain)?;
            if self.opts.inject == Some(Injection::Rank { k: 0, step }) {
                return Err(plain(RunError::Injected {
                    rank: 0,
                    step,
                    option: format!("rank:0:{step}"),
                }));
            }
            let io = solve.io.as_mut().ok_or_else(|| {
                plain(RunError::Internal(
                    "partition 0's solver buffers are closed".into(),
                ))
            })?;
            match io.solve(&mut solve.solver, solve.owned, step, &mut solve.guess) {
                Ok(info) => info,
                Err(e @ RunError::Solver(_)) => return Err((e, true)),
                Err(e) => return Err(plain(e)),
            }
        };
        {
            let _s = info_span!(stage::SYNCHRONISE_POST_SOLVE).entered();
            // Every rank has written its pressure.
            super::watch::quiet_barrier(self.world);
        }
        self.broadcast(Command::PressureReady).map_err(plain)?;
        let after = self
            .gather("the projected velocity", |_, r| match r {
                Report::Ready { umax, change } => Some((umax, change)),
                _ => None,
            })
            .map_err(plain)?;
        Ok((info, after))
    }
}
