//! A node's worker threads spawned: one per partition of the node, on rank 0 and on each
//! other node's leader alike.

use super::halo::Links;
use super::partition::Part;
use super::plan::RunPlan;
use super::protocol::{Command, Injection, Report};
use super::worker::{self, WorkerInput};
use crate::lattice::Lattice;
use crate::profile::Profile;
use crossbeam_channel::{Receiver, Sender};

/// What the workers of one node share.
pub struct NodeInput<'a, const D: usize> {
    pub profile: &'a Profile,
    pub plan: RunPlan<D>,
    pub global: &'a Lattice<D>,
    pub inject: Option<Injection>,
    pub dir: &'a crate::output::RunDir,
    pub start: Option<&'a crate::output::checkpoint::Checkpoint>,
    pub reports: Sender<(usize, Report<D>)>,
}

/// Spawn in `s` the worker threads ST<k> of this node's partitions `parts` (the node's
/// first partition first), with their links and command queues.
pub fn spawn<'scope, 'env: 'scope, const D: usize>(
    s: &'scope std::thread::Scope<'scope, 'env>,
    node: &NodeInput<'env, D>,
    parts: &[Part],
    links: Vec<Links>,
    commands: Vec<Receiver<Command>>,
) -> Result<Vec<std::thread::ScopedJoinHandle<'scope, ()>>, crate::error::RunError> {
    let first = parts.first().map_or(0, |p| p.index);
    let mut workers = Vec::with_capacity(parts.len());
    for ((part, links), commands) in parts.iter().cloned().zip(links).zip(commands) {
        let input = WorkerInput {
            profile: node.profile,
            plan: node.plan,
            global: node.global,
            on_node: part.index - first,
            part,
            links,
            inject: node.inject,
            dir: node.dir,
            start: node.start,
            commands,
            reports: node.reports.clone(),
        };
        let w = std::thread::Builder::new()
            .name(format!("ST{}", input.part.index))
            .spawn_scoped(s, move || worker::run(input))
            .map_err(|e| {
                crate::error::RunError::Internal(format!("cannot spawn a worker thread: {e}"))
            })?;
        workers.push(w);
    }
    Ok(workers)
}
