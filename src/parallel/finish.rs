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
        self.order_nodes(super::bridge::NodeCommand::Stop { step: h.step })?;
        drop(solve.io.take());
        // Table 2 and the memory checkpoints: this process's records, then every rank's
        // (the other nodes' leaders send theirs once their workers have stopped).
        let receive = |k: usize| -> Result<super::solver_rank::RankRecords, RunError> {
            let (bytes, _) = self.world.process_at_rank(k as i32).receive_vec::<u8>();
            serde_json::from_slice(&bytes)
                .map_err(|e| RunError::Internal(format!("rank {k} sent unreadable records: {e}")))
        };
        let mut records: Vec<Option<super::solver_rank::RankRecords>> =
            (0..n).map(|_| None).collect();
        for k in (1..n).filter(|k| !self.leaders.contains(k)) {
            records[k] = Some(receive(k)?);
        }
        // The fields, in global numbering: the cores in partition order.
        let (mut u, mut pr) = self.gather_fields(false)?;
        let flow = self.plan.flow;
        // The outputs are of the whole fields: a subtracted singular part added back.
        flow.add_singular(lat, &mut u, &mut pr);
        // The error norms, each partition's sums from its backend (a kernel on the GPU).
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
                between_nodes,
            } => Some((halo_wait_seconds, halo_copies, between_nodes)),
            _ => None,
        })?;
        for &k in &self.leaders {
            records[k] = Some(receive(k)?);
        }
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
        records[0] = Some(super::solver_rank::RankRecords {
            timing: trace::snapshot(),
            memory: memory::RankMemory::now(0, memory::take()),
            events: if self.opts.trace.is_some() {
                trace::take_events()
            } else {
                Vec::new()
            },
        });
        let (mut per_rank, mut ranks, mut events) = (Vec::new(), Vec::new(), Vec::new());
        for (k, r) in records.into_iter().enumerate() {
            let r = r.ok_or_else(|| RunError::Internal(format!("no records of rank {k}")))?;
            per_rank.push(r.timing);
            ranks.push(r.memory);
            events.push(r.events);
        }
        if let Some(path) = &self.opts.trace {
            let j = trace::chrome_trace(&events);
            output::rundir::write_atomic(path, j.to_string().as_bytes())?;
        }
        let mem = memory::MemoryReport { ranks };
        let dir = self.dir;
        dir.write_json("memory.json", &mem)?;
        dir.write("memory.md", memory::markdown(&mem).as_bytes())?;
        dir.write("memory.svg", memory::svg(&mem).as_bytes())?;
        let nodes = self.opts.nodes.as_deref().map(|j| &j.nodes.node_of[..]);
        let table = trace::table(&per_rank, nodes);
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
        // This process's steps (a resumed run's segment), for the per-step figures.
        let from = self.opts.resume.as_ref().map_or(0, |c| c.step);
        let segment_steps = h.step.saturating_sub(from).max(1) as f64;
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
            nodes: self.leaders.len() + 1,
            between_nodes: done
                .iter()
                .enumerate()
                .filter(|(_, d)| d.2.messages_sent > 0)
                .map(|(k, d)| {
                    let per = |x: f64| x / segment_steps;
                    output::BetweenNodesFigures {
                        partition: k,
                        messages_sent: d.2.messages_sent,
                        bytes_sent: d.2.bytes_sent,
                        bytes_sent_per_step: per(d.2.bytes_sent as f64),
                        wait_seconds: d.2.wait_seconds,
                        wait_seconds_per_step: per(d.2.wait_seconds),
                    }
                })
                .collect(),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flows::Flow;
    use crate::lattice::Lattice;
    use crate::output::Errors;

    /// Relative L2 errors over the fluid at time t.
    fn errors<const D: usize>(
        lat: &Lattice<D>,
        flow: &Flow,
        u: &[Vec<f64>; D],
        p: &[f64],
        t: f64,
    ) -> Option<Errors> {
        if !flow.has_exact() {
            return None;
        }
        let fluid: Vec<usize> = (0..lat.len())
            .filter(|&i| lat.kind[i] == crate::lattice::Kind::Fluid)
            .collect();
        let exact: Vec<([f64; D], f64)> = fluid
            .iter()
            .map(|&i| flow.exact::<D>(&lat.x(i), t).expect("analytic case"))
            .collect();
        let (mut eu, mut nu) = (0.0, 0.0);
        for (k, &i) in fluid.iter().enumerate() {
            for a in 0..D {
                eu += (u[a][i] - exact[k].0[a]).powi(2);
                nu += exact[k].0[a].powi(2);
            }
        }
        let m = fluid.len() as f64;
        let (mp, me) = (
            fluid.iter().map(|&i| p[i]).sum::<f64>() / m,
            exact.iter().map(|e| e.1).sum::<f64>() / m,
        );
        let (mut ep, mut np, mut ea, mut na) = (0.0, 0.0, 0.0, 0.0);
        for (k, &i) in fluid.iter().enumerate() {
            ep += ((p[i] - mp) - (exact[k].1 - me)).powi(2);
            np += (exact[k].1 - me).powi(2);
            ea += (p[i] - exact[k].1).powi(2);
            na += exact[k].1.powi(2);
        }
        Some(Errors {
            velocity_l2: (eu / nu).sqrt(),
            pressure_l2: (ep / np).sqrt(),
            pressure_l2_absolute: flow.pressure_is_absolute().then(|| (ea / na).sqrt()),
            velocity_linf: None,
            pressure_linf: None,
            velocity_linf_near_wall: None,
            pressure_linf_near_wall: None,
        })
    }

    /// The error norms from the backend's partial sums are the norms computed over the
    /// lattice's fluid at once (the host formula, kept here as the oracle). Partitions'
    /// sums add: tests/partitions.rs compares the errors of N = 1, 2, 4.
    #[test]
    fn error_sums_give_the_host_norms() {
        use crate::backend::Backend;
        use crate::backend::cpu::CpuBackend;
        use crate::bc::Boundaries;
        let flow = crate::test_support::tg_flow();
        crate::test_support::with_grid_sph(0.05, 2f64.sqrt(), |lat, sph| {
            let bnd = Boundaries::new(&flow, lat);
            let ppe = crate::ppe::Ppe::assemble(sph, &bnd, &flow, None, None);
            let (mut u, mut p) = flow.initial_fields(lat);
            // A perturbed state, so that the errors are not zero.
            for i in 0..lat.len() {
                u[0][i] *= 1.0 + 0.01 * (i % 7) as f64;
                p[i] += 1e-3 * (i % 5) as f64;
            }
            let t = 0.05;
            let host = errors(lat, &flow, &u, &p, t).unwrap();
            // Two passes, as the coordinator takes them: the means, then the sums about them.
            let two_pass = |be: &mut CpuBackend<'_, 2, Vec<f64>>| {
                let s = be.error_sums(t, [0.0; 2]).unwrap();
                let shift = [s[4] / s[6], s[5] / s[6]];
                let s = be.error_sums(t, shift).unwrap();
                output::errors_from_sums(&s, shift, flow.pressure_is_absolute())
            };
            let backend = |u: [Vec<f64>; 2], p: Vec<f64>| {
                CpuBackend::new(sph, &bnd, flow, &ppe, [0.0; 2], u, p, vec![0.0; lat.len()])
            };
            let mut be = backend(u.clone(), p.clone());
            let e = two_pass(&mut be);
            assert!(host.velocity_l2 > 1e-4 && host.pressure_l2 > 1e-4);
            assert!((e.velocity_l2 - host.velocity_l2).abs() < 1e-12 * host.velocity_l2);
            assert!((e.pressure_l2 - host.pressure_l2).abs() < 1e-12 * host.pressure_l2);
            let (a, b) = (
                e.pressure_l2_absolute.unwrap(),
                host.pressure_l2_absolute.unwrap(),
            );
            assert!((a - b).abs() < 1e-12 * b && a != e.pressure_l2);
            // A pressure 1e3 above the exact one's constant, its error 1e-8: about zero the
            // sums lose every digit (Σd² − m d̄² is rounding), about the means they do not.
            let exact_p: Vec<f64> = (0..lat.len())
                .map(|i| flow.exact::<2>(&lat.x(i), t).map_or(0.0, |e| e.1))
                .collect();
            let near: Vec<f64> = (0..lat.len())
                .map(|i| exact_p[i] + 1e3 + 1e-8 * ((i % 5) as f64 - 2.0))
                .collect();
            let host = errors(lat, &flow, &u, &near, t).unwrap();
            let mut be = backend(u, near);
            let one = be.error_sums(t, [0.0; 2]).unwrap();
            let one = output::errors_from_sums(&one, [0.0; 2], false).pressure_l2;
            let two = two_pass(&mut be).pressure_l2;
            assert!(host.pressure_l2 > 1e-9, "{}", host.pressure_l2);
            assert!(
                (two - host.pressure_l2).abs() < 1e-3 * host.pressure_l2,
                "{two}"
            );
            assert!(
                (one - host.pressure_l2).abs() > 0.1 * host.pressure_l2,
                "{one}"
            );
        });
    }
}
