//! The end of a run on rank 0: the solver ranks released, every rank's Table 2 records and
//! memory readings gathered, the fields and the error norms, and every output file, with
//! metrics.json last (a run whose outputs are not all written has no completed record).

use super::coordinator::{Coordinator, History, LoopEnd, RunOutcome, Solve0, Started, ring};
use super::protocol::{Command, Report, control};
use crate::error::RunError;
use crate::measure::{memory, trace};
use crate::output::{self, Metrics, ParticleCounts, ReferenceComparison, Status};
use crate::profile::Case;
use mpi::point_to_point::Source;
use mpi::topology::Communicator;
use std::collections::BTreeMap;

impl<const D: usize> Coordinator<'_, D> {
    /// The end: the solver ranks released, every rank's Table 2 records and memory
    /// readings, the fields, the errors, and every output file, metrics.json last.
    pub(super) fn finish(
        self,
        mut solve: Solve0,
        h: History,
        started: Started,
        end: LoopEnd,
    ) -> Result<RunOutcome, RunError> {
        let (p, n, lat) = (self.p, self.n(), self.lat);
        if let Some(super::protocol::Injection::SlowFinish { ms }) = self.opts.inject {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        for ctl in solve.controls.iter() {
            ring(ctl, control::STOP, h.step);
        }
        drop(solve.io.take());
        // Table 2 and the memory checkpoints: this process's records, then every rank's.
        let mut per_rank = vec![BTreeMap::new(); n];
        let mut mem = Vec::with_capacity(n);
        let mut events = vec![Vec::new(); n];
        mem.push(memory::RankMemory::now(0, Vec::new()));
        for (k, slot) in per_rank.iter_mut().enumerate().skip(1) {
            let (bytes, _) = self.world.process_at_rank(k as i32).receive_vec::<u8>();
            let r: super::solver_rank::RankRecords =
                serde_json::from_slice(&bytes).map_err(|e| {
                    RunError::Internal(format!("rank {k} sent unreadable records: {e}"))
                })?;
            *slot = r.timing;
            mem.push(r.memory);
            events[k] = r.events;
        }
        // The fields, in global numbering: the cores in partition order.
        let (u, pr) = self.gather_fields(false)?;
        // The error norms, each partition's sums from its backend (a kernel on the GPU).
        let flow = self.plan.flow;
        let errors = if flow.has_exact() {
            let t = h.t;
            // The partitions' sums about `shift`, added.
            let sums = |shift: [f64; 2]| -> Result<[f64; 7], RunError> {
                self.broadcast(Command::ErrorSums { t, shift })?;
                let parts = self.gather("the error sums", |_, r| match r {
                    Report::ErrorSums(s) => Some(s),
                    _ => None,
                })?;
                let mut total = [0.0; 7];
                for s in &parts {
                    for (a, v) in total.iter_mut().zip(s) {
                        *a += v;
                    }
                }
                Ok(total)
            };
            // Two passes: the first gives the means, the second the sums about them.
            let first = sums([0.0; 2])?;
            let m = first[6].max(1.0);
            let shift = [first[4] / m, first[5] / m];
            let total = sums(shift)?;
            let support = 2.0 * p.particles.h_over_dp * lat.dp;
            let max = output::norms::max_norms(lat, &flow, &u, &pr, h.t, support);
            let absolute = flow.pressure_is_absolute();
            Some(output::errors_from_sums(&total, shift, absolute).with_max_norms(max))
        } else {
            None
        };
        self.broadcast(Command::Stop)?;
        let done = self.gather("the workers' end", |_, r| match r {
            Report::Done {
                halo_wait_seconds,
                halo_copies,
            } => Some((halo_wait_seconds, halo_copies)),
            _ => None,
        })?;
        let halo_copies: Option<Vec<output::HaloCopyFigures>> = done
            .iter()
            .map(|d| {
                d.1.map(|c| output::HaloCopyFigures {
                    copies: c,
                    bandwidth_gb_s: if c.seconds > 0.0 {
                        c.bytes as f64 / c.seconds / 1e9
                    } else {
                        0.0
                    },
                })
            })
            .collect();
        per_rank[0] = trace::snapshot();
        if let Some(path) = &self.opts.trace {
            events[0] = trace::take_events();
            let j = trace::chrome_trace(&events);
            output::rundir::write_atomic(path, j.to_string().as_bytes())?;
        }
        mem[0] = memory::RankMemory::now(0, memory::take());
        let mem = memory::MemoryReport { ranks: mem };
        let dir = self.dir;
        dir.write_json("memory.json", &mem)?;
        dir.write("memory.md", memory::markdown(&mem).as_bytes())?;
        dir.write("memory.svg", memory::svg(&mem).as_bytes())?;
        let table = trace::table(&per_rank);
        dir.write_json("timing.json", &table)?;
        dir.write("timing.md", trace::markdown(&table).as_bytes())?;
        let cavity = matches!(p.case, Case::LidDrivenCavity { .. });
        let (outputs, outputs_exact) =
            output::outputs::outputs(lat, &flow, &u, h.t, &p.output.probes, cavity);
        // The most accurate reference of this run's own problem; the rest beside it.
        let mut references_beside = self.write_lines(&u, &pr, h.t)?;
        let reference = references_beside
            .iter()
            .position(|r| r.differs.is_none())
            .map(|k| references_beside.remove(k));
        if p.output.fields {
            dir.write(
                "fields.csv",
                output::lines::fields_csv(lat, &u, &pr).as_bytes(),
            )?;
        }
        let (fluid, wall, dummy) = lat.counts();
        let wall_seconds = self.t0.elapsed().as_secs_f64();
        let uses = started.uses;
        let metrics = Metrics {
            status: if end.terminated {
                Status::Terminated
            } else {
                Status::Completed
            },
            error: None,
            profile: p.name.clone(),
            profile_hash: crate::profile::fingerprint(p),
            gpu: uses.gpu.clone(),
            solver_location: match uses.solver_location {
                crate::profile::SolverLocation::Host => "host",
                crate::profile::SolverLocation::Device => "device",
            }
            .into(),
            hypre: uses.hypre.clone(),
            hypre_version: uses.hypre_version.clone(),
            backend: self.plan.backend.name().into(),
            partitions: n,
            partition_imbalance: self.dec.imbalance(),
            particles: ParticleCounts {
                total: lat.len(),
                fluid,
                wall,
                dummy,
            },
            neighbours_per_particle: started.pairs as f64 / (fluid + wall) as f64,
            ppe_rows: started.ppe_rows,
            ppe_nonzeros: started.ppe_nnz,
            steps: h.step,
            resumed_from_step: self.opts.resume.as_ref().map_or(0, |c| c.step),
            end_time: h.t,
            wall_seconds,
            wall_seconds_total: self.wall_before + wall_seconds,
            setup_seconds: started.setup_seconds,
            main_loop_seconds: end.main_loop_seconds,
            halo_wait_seconds: done.iter().map(|d| d.0).collect(),
            halo_copies,
            steady_state_reached: end.steady,
            dt: h.dts,
            solver_iterations: h.its,
            solver_residual: h.res,
            solver_tolerance: p.solver.enforced_tolerance(),
            errors,
            reference,
            references_beside,
            peak_rss_bytes: output::peak_rss_bytes(),
            outputs,
            outputs_exact,
            pressure_settle_changes: end.settle_changes,
        };
        let _closed = solve.watch.close();
        dir.write_json("metrics.json", &metrics)?;
        Ok(RunOutcome { metrics })
    }

    /// The line profiles (`lines/*.csv`) and, for a cavity, their comparisons with the
    /// references, the most accurate first.
    fn write_lines(
        &self,
        u: &[Vec<f64>; D],
        pr: &[f64],
        t: f64,
    ) -> Result<Vec<ReferenceComparison>, RunError> {
        let p = self.p;
        if !p.output.lines {
            return Ok(Vec::new());
        }
        let mut references = Vec::new();
        let files = match p.case {
            Case::LidDrivenCavity { .. } => {
                let problem = output::references::CavityProblem::of(p)
                    .ok_or_else(|| RunError::Internal("a cavity without its problem".into()))?;
                let (files, compared) = output::lines::cavity_lines(self.lat, u, &problem);
                references = compared
                    .iter()
                    .map(ReferenceComparison::from_compared)
                    .collect();
                files
            }
            Case::TaylorGreen { .. } | Case::Antuono { .. } | Case::Manufactured { .. } => {
                output::lines::analytic_lines(self.lat, &self.plan.flow, u, pr, t)
            }
        };
        for f in files {
            self.dir
                .write(&format!("lines/{}", f.name), f.csv.as_bytes())?;
        }
        Ok(references)
    }
}
